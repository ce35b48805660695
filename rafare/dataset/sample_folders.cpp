#include "rafare/dataset/sample_folders.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <exception>
#include <filesystem>
#include <mutex>
#include <sstream>
#include <thread>

#include "rafare/core/atomic_file.h"
#include "rafare/core/error.h"

namespace fs = std::filesystem;

namespace rafare::dataset {

std::vector<std::string> make_samples_in_parallel(const std::string& samples_dir, int count, int jobs,
                                                  const std::function<std::string(int, const std::string&)>& make,
                                                  const std::function<void(int, int)>& progress, int shard_index,
                                                  int shard_count) {
  const fs::path root(samples_dir);
  fs::create_directories(root);
  std::vector<int> todo;
  for (int i = shard_index; i < count; i += shard_count) todo.push_back(i);
  const int n = static_cast<int>(todo.size());
  if (jobs <= 0) jobs = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  jobs = std::max(1, std::min(jobs, std::max(1, n)));
  std::vector<std::string> made(count);
  std::atomic<int> next{0}, done{0};
  std::mutex mutex;
  std::exception_ptr failure;
  auto worker = [&] {
    while (true) {
      const int k = next++;
      if (k >= n) return;
      const int i = todo[k];
      {
        std::lock_guard<std::mutex> lock(mutex);
        if (failure) return;
      }
      const fs::path tmp_dir = root / (".sample" + std::to_string(i) + ".tmp");
      try {
        fs::remove_all(tmp_dir);
        fs::create_directories(tmp_dir);
        const std::string id = make(i, tmp_dir.string());
        if (id.empty()) {
          fs::remove_all(tmp_dir);
        } else {
          fs::remove_all(root / id);
          fs::rename(tmp_dir, root / id);
          made[i] = id;
        }
      } catch (...) {
        std::error_code ec;
        fs::remove_all(tmp_dir, ec);
        std::lock_guard<std::mutex> lock(mutex);
        if (!failure) failure = std::current_exception();
        return;
      }
      const int d = ++done;
      if (progress) {
        std::lock_guard<std::mutex> lock(mutex);
        progress(d, n);
      }
    }
  };
  // One sample per thread: nested OpenMP regions inside run serially, so the
  // cores are shared by samples, not split inside one.
  std::vector<std::thread> pool;
  for (int t = 1; t < jobs; ++t) pool.emplace_back(worker);
  worker();
  for (auto& t : pool) t.join();
  if (failure) std::rethrow_exception(failure);
  made.erase(std::remove(made.begin(), made.end(), std::string()), made.end());
  return made;
}

std::string holdout_error(double holdout, const std::string& option) {
  if (holdout > 0 && holdout <= 0.4) return "";
  std::ostringstream m;
  m << option << " " << holdout
    << " (expected a fraction in (0, 0.4]: val and test each hold that fraction of the samples; 0.1 gives 80 / 10 / 10)";
  return m.str();
}

std::array<int, 3> split_sizes(int count, double holdout) {
  if (const std::string e = holdout_error(holdout, "split holdout"); !e.empty()) throw Error(e);
  // (count - 1) / 2 keeps a training sample at any holdout
  const int n_test =
      count >= 3 ? std::clamp(static_cast<int>(std::lround(holdout * count)), 1, (count - 1) / 2) : 0;
  const int n_val = n_test;
  return {count - n_val - n_test, n_val, n_test};
}

std::array<int, 3> write_splits(const std::string& root, const std::vector<std::string>& ids, double holdout) {
  const int count = static_cast<int>(ids.size());
  const std::array<int, 3> sizes = split_sizes(count, holdout);
  std::string train, val, test;
  for (int i = 0; i < count; ++i) {
    std::string& s = i >= count - sizes[2] ? test : (i >= sizes[0] ? val : train);
    s += ids[i] + "\n";
  }
  fs::create_directories(fs::path(root) / "splits");
  write_file_atomically((fs::path(root) / "splits" / "train.txt").string(), train);
  write_file_atomically((fs::path(root) / "splits" / "val.txt").string(), val);
  write_file_atomically((fs::path(root) / "splits" / "test.txt").string(), test);
  return sizes;
}

}  // namespace rafare::dataset
