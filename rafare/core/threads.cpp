#include "rafare/core/threads.h"

#include <omp.h>

#include <cstdlib>
#include <string>
#include <thread>

#include "rafare/core/error.h"

namespace rafare {

int set_thread_count(int n) {
  if (n <= 0) {
    if (const char* env = std::getenv("RAFARE_THREADS"); env && *env) {
      try {
        n = std::stoi(env);
      } catch (...) {
        n = 0;
      }
      if (n <= 0) throw Error(std::string("RAFARE_THREADS='") + env + "': expected a positive integer");
    }
  }
  if (n <= 0) n = static_cast<int>(std::thread::hardware_concurrency());
  if (n <= 0) n = 1;
  omp_set_num_threads(n);
  return n;
}

int thread_count() { return omp_get_max_threads(); }

}  // namespace rafare
