#pragma once
// Batches of PairSample and the data loader that makes them: LibTorch's
// StatelessDataLoader (worker threads, in-order delivery) with a collation of
// our own and a sampler whose order is a pure function of (seed, epoch), so a
// run and its resumed copy see the same batches.
//
// Typical loop:
//   PairDataLoader loader = make_data_loader(dataset, 12, 2, true, seed);
//   for (int64_t e = first; e < epochs; ++e) {
//     loader.start_epoch(e);              // dataset draws and order follow e
//     while (auto batch = loader.next()) { ... }
//   }
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <torch/data.h>
#include <torch/types.h>

#include "rafare/data/pair_dataset.h"

namespace rafare {

// PairSample fields stacked along a new leading batch dimension B; shapes as in
// PairSample with B prepended. All tensors CPU, contiguous; a field the
// dataset does not load (PairDatasetOptions::fields) is undefined.
struct PairBatch {
  torch::Tensor input;         // float32 [B, 4, H, W]
  torch::Tensor image;         // float32 [B, 3, H, W]
  torch::Tensor mask;          // float32 [B, 1, H, W]
  torch::Tensor parsing;       // int64   [B, H, W]
  torch::Tensor points;        // float32 [B, N, 3]
  torch::Tensor sdf;           // float32 [B, N]
  torch::Tensor sdf_box;       // float32 [B, N]
  torch::Tensor normal_front;  // float32 [B, 3, H, W]
  torch::Tensor normal_back;   // float32 [B, 3, H, W]
  torch::Tensor calib;         // float32 [B, 4, 4]
  torch::Tensor augmentation;  // float32 [B, 4, 4]
  torch::Tensor index;         // int64   [B]
  std::vector<std::string> ids;

  int64_t size() const { return static_cast<int64_t>(ids.size()); }
  // Bytes the defined tensors hold.
  int64_t nbytes() const;
};

// Stacks samples (>= 1, equal shapes per field). Copies with memcpy rather than
// torch::stack so that worker threads never start intra-op thread pools. A
// field undefined in every sample stays undefined. Throws rafare::Error naming
// the sample and field whose shape or dtype differs, or that only some define.
PairBatch collate(const std::vector<PairSample>& samples);

// Items [begin, end) of a batch (views of its tensors; undefined fields stay
// undefined). Throws rafare::Error unless 0 <= begin < end <= b.size().
PairBatch slice_batch(const PairBatch& b, int64_t begin, int64_t end);

struct PairCollate : torch::data::transforms::BatchTransform<std::vector<PairSample>, PairBatch> {
  PairBatch apply_batch(std::vector<PairSample> samples) override { return collate(samples); }
};

// One rank's part of a distributed run's data: global batch k of an epoch is
// order[k * B, (k + 1) * B) with B = batch * world, and rank r takes its r-th
// slice of `batch` items. The order depends on (seed, epoch) only, so the
// items of a global step are the same at any world size.
struct LoaderShard {
  size_t rank = 0;
  size_t world = 1;
};

// Visits 0..size-1 once per epoch: in order, or shuffled by a generator seeded
// with (seed, epoch) where `epoch` is read at every reset() (the loader resets
// at the start of each epoch). With a shard of world > 1, next(batch) gives
// the rank's slice of the next global batch and stops before a short one.
class SeededShuffleSampler : public torch::data::samplers::Sampler<> {
 public:
  SeededShuffleSampler(size_t size, bool shuffle, uint64_t seed, std::function<int64_t()> epoch,
                       LoaderShard shard = {});

  void reset(torch::optional<size_t> new_size = torch::nullopt) override;
  torch::optional<std::vector<size_t>> next(size_t batch_size) override;
  // Saves/restores epoch and position (the order is recomputed from them).
  void save(torch::serialize::OutputArchive& archive) const override;
  void load(torch::serialize::InputArchive& archive) override;

  const std::vector<size_t>& order() const { return order_; }
  // The order of one epoch.
  static std::vector<size_t> epoch_order(size_t size, bool shuffle, uint64_t seed, int64_t epoch);

 private:
  size_t size_;
  bool shuffle_;
  uint64_t seed_;
  std::function<int64_t()> epoch_fn_;
  LoaderShard shard_;
  int64_t epoch_ = 0;
  std::vector<size_t> order_;
  size_t position_ = 0;
};

class PairDataLoader {
 public:
  using Mapped = torch::data::datasets::MapDataset<PairDataset, PairCollate>;
  using Loader = torch::data::StatelessDataLoader<Mapped, SeededShuffleSampler>;

  PairDataLoader(PairDataset dataset, std::unique_ptr<Loader> loader, size_t batches_per_epoch);

  // Sets the dataset's epoch (point draws, augmentation) and starts that epoch's
  // batches (order seeded by (seed, epoch)). An unfinished previous epoch is
  // drained first: LibTorch 1.13 refuses a new epoch while batches are in flight.
  void start_epoch(int64_t epoch);
  // The next batch of the current epoch, or nullopt once it is exhausted. An
  // error in a worker is rethrown as the original exception (rafare::Error),
  // not LibTorch's WorkerException. Throws if start_epoch was never called.
  std::optional<PairBatch> next();

  size_t batches_per_epoch() const { return batches_per_epoch_; }
  // A handle sharing state (epoch) with the loader's copies.
  const PairDataset& dataset() const { return dataset_; }

 private:
  void drain();

  PairDataset dataset_;
  std::unique_ptr<Loader> loader_;
  size_t batches_per_epoch_;
  std::optional<torch::data::Iterator<PairBatch>> it_;
  bool advance_ = false;  // the batch under it_ was handed out; step before reading
  bool started_ = false;
};

// batch_size >= 1 (per rank: a shard of world W takes batch_size of each
// global batch of batch_size * W); num_workers 0 loads on the calling thread.
// With workers it also calls cv::setNumThreads(1) (process-wide) so that
// OpenCV inside the worker threads does not start its own pools. drop_last
// drops a final short batch; a shard of world > 1 needs it (throws otherwise).
PairDataLoader make_data_loader(const PairDataset& dataset, size_t batch_size, size_t num_workers,
                                bool shuffle, uint64_t seed, bool drop_last = false, LoaderShard shard = {});

}  // namespace rafare
