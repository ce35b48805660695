#include "rafare/engine/tensor_memory.h"

#include <c10/core/CPUAllocator.h>
#include <c10/util/Exception.h>

#include <atomic>
#include <mutex>

namespace rafare {
namespace {

std::atomic<int64_t> g_current{0}, g_peak{0};
std::atomic<bool> g_installed{false};

void add(int64_t n) {
  const int64_t now = g_current.fetch_add(n, std::memory_order_relaxed) + n;
  int64_t peak = g_peak.load(std::memory_order_relaxed);
  while (now > peak && !g_peak.compare_exchange_weak(peak, now, std::memory_order_relaxed)) {
  }
}

// Each block carries its size in a header in front of the data, so a free
// is counted wherever and whenever the storage dies, and the data pointer is
// also the DataPtr's context, as raw_allocate (oneDNN's scratch memory)
// requires. The header keeps c10's 64-byte alignment.
constexpr size_t kHeader = 64;
c10::DeleterFnPtr g_inner_delete = nullptr;

void delete_counted(void *data) {
  if (!data) return;
  void *block = static_cast<char *>(data) - kHeader;
  g_current.fetch_sub(*static_cast<int64_t *>(block), std::memory_order_relaxed);
  g_inner_delete(block);
}

class CountingAllocator final : public c10::Allocator {
 public:
  explicit CountingAllocator(c10::Allocator *inner) : inner_(inner) {}

  c10::DataPtr allocate(size_t n) const override {
    c10::DataPtr p = inner_->allocate(n + kHeader);
    const c10::Device device = p.device();
    TORCH_INTERNAL_ASSERT(p.get() == p.get_context() && p.get_deleter() == g_inner_delete);
    void *block = p.release_context();
    *static_cast<int64_t *>(block) = static_cast<int64_t>(n);
    add(static_cast<int64_t>(n));
    void *data = static_cast<char *>(block) + kHeader;
    return {data, data, &delete_counted, device};
  }
  c10::DeleterFnPtr raw_deleter() const override { return &delete_counted; }

 private:
  c10::Allocator *inner_;
};

}  // namespace

void TensorMemoryMeter::install() {
  static std::once_flag once;
  std::call_once(once, [] {
    // Never destroyed: tensors outlive static destruction.
    c10::Allocator *inner = c10::GetCPUAllocator();
    g_inner_delete = inner->raw_deleter();
    static auto *counting = new CountingAllocator(inner);
    c10::SetCPUAllocator(counting, /*priority=*/1);
    g_installed = true;
  });
}

bool TensorMemoryMeter::installed() { return g_installed; }
int64_t TensorMemoryMeter::current_bytes() { return g_current.load(std::memory_order_relaxed); }
int64_t TensorMemoryMeter::peak_bytes() { return g_peak.load(std::memory_order_relaxed); }
void TensorMemoryMeter::reset_peak() {
  g_peak.store(g_current.load(std::memory_order_relaxed), std::memory_order_relaxed);
}

}  // namespace rafare
