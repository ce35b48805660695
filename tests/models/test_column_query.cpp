// ColumnQuery and the factored head it runs (SdfMlpImpl::project_shared /
// forward_projected): parity with the plain query on every net type.
#include <gtest/gtest.h>

#include <ATen/ops/cat.h>
#include <ATen/ops/eye.h>
#include <ATen/ops/rand.h>
#include <ATen/ops/randint.h>
#include <ATen/ops/randn.h>
#include <ATen/ops/stack.h>
#include <ATen/ops/tensor.h>
#include <c10/core/InferenceMode.h>
#include <torch/types.h>

#include <algorithm>
#include <set>

#include "rafare/models/column_query.h"
#include "rafare/models/sdf_nets.h"
#include "rafare/nn/init_weights.h"
#include "rafare/nn/sdf_mlp.h"
#include "tests/expect_error.h"

namespace rm = rafare::models;
namespace rn = rafare::nn;
using rafare::testing::error_of;
using rafare::testing::expect_mentions;

namespace {

rn::HGFilterOptions small_hg() {
  return rn::HGFilterOptions().num_stacks(2).stem_channels(16).mid_channels(32).features(64).hourglass_dim(32)
      .norm_groups(8);
}

at::Tensor plain_calib() {
  at::Tensor c = at::eye(4).unsqueeze(0);
  c.select(1, 1).select(1, 1).fill_(-1.0);
  return c;
}

// P columns in [-0.95, 0.95]^2 and two outside the image.
at::Tensor some_columns(int64_t p) {
  at::Tensor uv = at::rand({p, 2}) * 1.9 - 0.95;
  return at::cat({uv, at::tensor({1.5f, 0.f, 0.2f, -1.2f}).view({2, 2})}, 0);
}

// net.query at the points (x, y, z) = (u, -v, depth) of the plain camera.
at::Tensor reference(rm::PixelAlignedNetImpl& net, const at::Tensor& uv, const at::Tensor& column,
                     const at::Tensor& depth) {
  const at::Tensor c = uv.index_select(0, column);
  const at::Tensor pts = at::stack({c.select(1, 0), -c.select(1, 1), depth}, 1).unsqueeze(0);
  return net.query(pts, plain_calib()).back().squeeze(0);
}

void expect_parity(rm::PixelAlignedNetImpl& net, int64_t in_channels) {
  torch::NoGradGuard no_grad;
  net.eval();
  net.filter(at::randn({1, in_channels, 64, 64}));
  const at::Tensor uv = some_columns(40);
  const int64_t p = uv.size(0);
  rm::ColumnQuery cq(net, uv);
  // Two calls sharing columns: the second reuses the first's projections.
  for (int call = 0; call < 2; ++call) {
    const at::Tensor column = at::randint(0, p, {300}, at::TensorOptions().dtype(at::kLong));
    const at::Tensor depth = at::rand({300}) * 1.8 - 0.9;
    const at::Tensor got = cq.query(column, depth), want = reference(net, uv, column, depth);
    ASSERT_EQ(got.sizes(), want.sizes());
    const double scale = want.abs().max().item<double>() + 1e-6;
    EXPECT_LT((got - want).abs().max().item<double>(), 1e-5 * scale) << "call " << call;
    // Outside columns predict exactly 0, as query().
    const at::Tensor outside = column >= p - 2;
    if (outside.any().item<bool>()) EXPECT_EQ(got.masked_select(outside).abs().max().item<float>(), 0.f);
  }
  // Computed once per column, or once per feature cell a column reads.
  if (net.query_options().blend() == rn::QueryBlend::kPredictions)
    EXPECT_LE(cq.columns_computed(), std::min(4 * p, net.features().back().size(2) * net.features().back().size(3)));
  else
    EXPECT_LE(cq.columns_computed(), p);
}

}  // namespace

TEST(SdfMlpProjected, MatchesForwardOnThePaperHead) {
  torch::NoGradGuard no_grad;
  rn::SdfMlp head;  // 257-1024-512-256-128-1, res layers 2, 3, 4
  rn::init_weights(*head, 3);
  const at::Tensor shared = at::randn({7, 256});
  const at::Tensor index = at::randint(0, 7, {50}, at::TensorOptions().dtype(at::kLong));
  const at::Tensor last = at::randn({50});
  const at::Tensor want = head->forward(at::cat({shared.index_select(0, index), last.unsqueeze(1)}, 1));
  const at::Tensor got = head->forward_projected(head->project_shared(shared), index, last);
  EXPECT_LT((got - want).abs().max().item<double>(), 1e-5 * (want.abs().max().item<double>() + 1e-6));
  EXPECT_EQ(head->project_shared(shared).size(), 4u);  // layer 0 and the three res layers
}

TEST(SdfMlpProjected, RejectsWrongShapes) {
  rn::SdfMlp head(rn::SdfMlpOptions().filter_channels({9, 8, 1}).res_layers({1}));
  expect_mentions(error_of([&] { head->project_shared(at::zeros({3, 9})); }), {"[P, 8]"});
  expect_mentions(error_of([&] { head->forward_projected({}, at::zeros({2}, at::kLong), at::zeros({2})); }),
                  {"expected 2"});
}

// The small f_base with the given query options, initialised with `seed`.
static rm::BaseSdfNet small_base(const rn::PixelQueryOptions& query, uint64_t seed) {
  rm::BaseSdfNet net(rm::BaseSdfNetOptions()
                         .backbone(small_hg())
                         .head(rn::SdfMlpOptions().filter_channels({33, 64, 32, 16, 8, 1}))
                         .query(query));
  rn::init_weights(*net, seed);
  return net;
}

TEST(ColumnQuery, MatchesQueryOnBaseNet) { expect_parity(*small_base(rn::PixelQueryOptions(), 1), 4); }

TEST(ColumnQuery, MatchesQueryWithBicubicFeatures) {
  expect_parity(*small_base(rn::PixelQueryOptions().interpolation(rn::FeatureInterpolation::kBicubic), 6), 4);
}

TEST(ColumnQuery, MatchesQueryWithPredictionBlend) {
  expect_parity(*small_base(rn::PixelQueryOptions().blend(rn::QueryBlend::kPredictions), 7), 4);
}

TEST(ColumnQuery, MatchesQueryOnFineNet) {
  rm::FineSdfNet net(rm::FineSdfNetOptions()
                         .backbone(rn::EqualConvOptions().stem_channels(16).mid_channels(32).features(32).norm_groups(8))
                         .head(rn::SdfMlpOptions().filter_channels({33, 64, 32, 16, 8, 1})));
  rn::init_weights(*net, 2);
  expect_parity(*net, 4);
}

TEST(ColumnQuery, MatchesQueryOnOccupancyNet) {
  rm::OccupancyNet net(rm::OccupancyNetOptions().backbone(small_hg()).head(
      rn::SdfMlpOptions::pifu_occupancy({33, 64, 32, 16, 8, 1})));
  rn::init_weights(*net, 4);
  expect_parity(*net, 4);
}

TEST(ColumnQuery, ClearErrors) {
  torch::NoGradGuard no_grad;
  rm::BaseSdfNet net(rm::BaseSdfNetOptions().backbone(small_hg()).head(
      rn::SdfMlpOptions().filter_channels({33, 64, 32, 16, 8, 1})));
  net->eval();
  expect_mentions(error_of([&] { rm::ColumnQuery(*net, at::zeros({4, 2})); }), {"filter"});
  net->filter(at::randn({2, 4, 32, 32}));
  expect_mentions(error_of([&] { rm::ColumnQuery(*net, at::zeros({4, 2})); }), {"batch of 2"});
  net->filter(at::randn({1, 4, 32, 32}));
  expect_mentions(error_of([&] { rm::ColumnQuery(*net, at::zeros({4, 3})); }), {"[P, 2]"});
  rm::ColumnQuery cq(*net, at::zeros({4, 2}));
  expect_mentions(error_of([&] { cq.query(at::tensor({0L, 4L}), at::zeros({2})); }), {"column 4", "[0, 4)"});
}

// A given feature map is read in place of the net's own: a query on net A's
// ColumnQuery with image B's map equals the one of a net filtered with B, and
// filtering the net again afterwards changes neither.
TEST(ColumnQuery, ReadsAGivenFeatureMap) {
  torch::NoGradGuard no_grad;
  for (const rn::PixelQueryOptions& q :
       {rn::PixelQueryOptions(), rn::PixelQueryOptions().blend(rn::QueryBlend::kPredictions)}) {
    rm::BaseSdfNet net = small_base(q, 3);
    net->eval();
    const at::Tensor a = at::randn({1, 4, 64, 64}), b = at::randn({1, 4, 64, 64});
    const at::Tensor uv = some_columns(40);
    const at::Tensor column = at::randint(0, uv.size(0), {300}, at::TensorOptions().dtype(at::kLong));
    const at::Tensor depth = at::rand({300}) * 1.8 - 0.9;
    net->filter(b);
    const at::Tensor map_b = net->features().back();
    const at::Tensor want = reference(*net, uv, column, depth);
    rm::ColumnQuery own_b(*net, uv);
    net->filter(a);
    rm::ColumnQuery given_b(*net, uv, map_b);
    const at::Tensor got = given_b.query(column, depth);
    const double scale = want.abs().max().item<double>() + 1e-6;
    EXPECT_LT((got - want).abs().max().item<double>(), 1e-5 * scale);
    EXPECT_TRUE(own_b.query(column, depth).equal(got)) << "the map is the one held at construction";
    EXPECT_GT((rm::ColumnQuery(*net, uv).query(column, depth) - want).abs().max().item<double>(), 1e-3 * scale)
        << "images a and b give the same predictions: the test proves nothing";
    expect_mentions(error_of([&] { rm::ColumnQuery(*net, uv, map_b.narrow(1, 0, 8)); }), {"[1, 32, H, W]"});
  }
}
