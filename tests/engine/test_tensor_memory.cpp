// TensorMemoryMeter counts CPU tensor storage exactly: allocations, frees,
// the peak, and oneDNN's raw allocations (a convolution) through it.
#include "rafare/engine/tensor_memory.h"

#include <gtest/gtest.h>

#include <ATen/ATen.h>

using namespace rafare;

TEST(TensorMemoryMeter, CountsTensorBytesAndTheirFreesExactly) {
  TensorMemoryMeter::install();
  TensorMemoryMeter::install();  // idempotent
  ASSERT_TRUE(TensorMemoryMeter::installed());
  const int64_t before = TensorMemoryMeter::current_bytes();
  TensorMemoryMeter::reset_peak();
  {
    const at::Tensor a = at::empty({1000, 250}, at::kFloat);  // 1,000,000 bytes
    EXPECT_EQ(TensorMemoryMeter::current_bytes() - before, 1000000);
    {
      const at::Tensor b = at::empty({500}, at::kDouble);  // 4,000 bytes
      EXPECT_EQ(TensorMemoryMeter::current_bytes() - before, 1004000);
      const at::Tensor view = a.slice(0, 0, 10);  // no storage of its own
      EXPECT_EQ(TensorMemoryMeter::current_bytes() - before, 1004000);
    }
    EXPECT_EQ(TensorMemoryMeter::current_bytes() - before, 1000000);
  }
  EXPECT_EQ(TensorMemoryMeter::current_bytes(), before);
  EXPECT_EQ(TensorMemoryMeter::peak_bytes() - before, 1004000);
  TensorMemoryMeter::reset_peak();
  EXPECT_EQ(TensorMemoryMeter::peak_bytes(), before);
}

TEST(TensorMemoryMeter, AConvolutionThroughOneDnnWorksAndLeavesNothingCounted) {
  TensorMemoryMeter::install();
  const int64_t before = TensorMemoryMeter::current_bytes();
  {
    const at::Tensor x = at::randn({2, 8, 32, 32});
    const at::Tensor w = at::randn({16, 8, 3, 3});
    const at::Tensor y = at::conv2d(x, w, {}, 1, 1);
    EXPECT_EQ(y.sizes(), (at::IntArrayRef{2, 16, 32, 32}));
    // The same convolution as a matrix product of unfolded patches.
    const at::Tensor cols = at::im2col(x, {3, 3}, {1, 1}, {1, 1}, {1, 1});  // [2, 72, 1024]
    const at::Tensor ref = at::matmul(w.reshape({16, 72}), cols).reshape({2, 16, 32, 32});
    EXPECT_TRUE(at::allclose(y, ref, 1e-4, 1e-4));
  }
  EXPECT_EQ(TensorMemoryMeter::current_bytes(), before);
}
