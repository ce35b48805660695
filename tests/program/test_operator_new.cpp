// The programs' operator new (rafare/program/operator_new.cpp): a failed
// allocation is a std::bad_alloc that names its size, and ordinary ones work.
#include <gtest/gtest.h>

#include <memory>
#include <new>
#include <string>
#include <vector>

namespace {

std::string failure_of(std::size_t bytes, bool aligned) {
  try {
    void* p = aligned ? ::operator new(bytes, std::align_val_t{256}) : ::operator new(bytes);
    ::operator delete(p);
  } catch (const std::bad_alloc& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(OperatorNew, AFailedAllocationNamesItsSize) {
  const std::size_t huge = std::size_t{1} << 50;  // 1 PiB: no machine gives it
  EXPECT_EQ(failure_of(huge, false), "out of memory: an allocation of 1125899906842624 bytes (1.05e+06 GiB) failed");
  EXPECT_EQ(failure_of(huge, true), "out of memory: an allocation of 1125899906842624 bytes (1.05e+06 GiB) failed");
}

TEST(OperatorNew, AVectorThatCannotGrowSaysHowMuchItAskedFor) {
  std::vector<double> v;
  try {
    v.reserve(std::size_t{1} << 47);  // 2^47 doubles = 1 PiB
    FAIL() << "reserve succeeded";
  } catch (const std::bad_alloc& e) {
    EXPECT_NE(std::string(e.what()).find("1125899906842624 bytes"), std::string::npos) << e.what();
  }
}

TEST(OperatorNew, OrdinaryAndOverAlignedAllocationsWork) {
  struct alignas(128) Block {
    char bytes[128];
  };
  auto b = std::make_unique<Block[]>(7);
  EXPECT_EQ(reinterpret_cast<std::uintptr_t>(b.get()) % 128, 0u);
  std::vector<std::string> strings(1000, std::string(100, 'x'));
  EXPECT_EQ(strings[999].size(), 100u);
}
