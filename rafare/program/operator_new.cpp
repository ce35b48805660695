// Linked into every rafare program (cmake/rafare.cmake), never into a library,
// and left out of sanitizer builds (ASan brings its own).
//
// The replaceable global operator new, so that an allocation that fails says
// its size: std::bad_alloc's what() is only "std::bad_alloc", which tells a
// user nothing about what ran out. Tensors do not come here (c10's allocator
// has its own message with the size); vectors, strings, OpenCV and YAML do.
// The nothrow and delete forms stay libstdc++'s: they pair with malloc/free
// as these do.
#include <cstddef>
#include <cstdio>
#include <cstdlib>
#include <new>

namespace {

class OutOfMemory : public std::bad_alloc {
 public:
  explicit OutOfMemory(std::size_t bytes) {
    // Formatted here, into the object: there may be no memory for a string.
    const double gib = static_cast<double>(bytes) / (1024.0 * 1024.0 * 1024.0);
    std::snprintf(text_, sizeof text_, "out of memory: an allocation of %zu bytes (%.3g GiB) failed", bytes, gib);
  }
  const char* what() const noexcept override { return text_; }

 private:
  char text_[96];
};

void* allocate(std::size_t n, std::size_t align) {
  if (n == 0) n = 1;
  for (;;) {
    void* p = nullptr;
    if (align <= alignof(std::max_align_t)) p = std::malloc(n);
    else if (posix_memalign(&p, align, n) != 0) p = nullptr;
    if (p) return p;
    // The standard's loop: a new_handler may free memory and let us retry.
    const std::new_handler handler = std::get_new_handler();
    if (!handler) throw OutOfMemory(n);
    handler();
  }
}

}  // namespace

void* operator new(std::size_t n) { return allocate(n, 0); }
void* operator new[](std::size_t n) { return allocate(n, 0); }
void* operator new(std::size_t n, std::align_val_t a) { return allocate(n, static_cast<std::size_t>(a)); }
void* operator new[](std::size_t n, std::align_val_t a) { return allocate(n, static_cast<std::size_t>(a)); }
