#include "rafare/data/pair_loader.h"

#include <algorithm>
#include <cstring>

#include <opencv2/core.hpp>

#include "rafare/core/error.h"
#include "rafare/core/npy.h"
#include "rafare/core/random.h"

namespace rafare {

namespace {

std::vector<int64_t> dims(const torch::Tensor& t) { return t.sizes().vec(); }

torch::Tensor stack(const std::vector<PairSample>& samples, const char* field,
                    torch::Tensor PairSample::*member) {
  const torch::Tensor& first = samples.front().*member;
  if (!first.defined()) {
    // A field the dataset does not load (PairDatasetOptions::fields): undefined in every sample.
    for (const PairSample& s : samples)
      if ((s.*member).defined())
        throw Error(std::string("collate: sample '") + samples.front().id + "' has no " + field + ", sample '" +
                    s.id + "' has one (samples of datasets with different fields)");
    return {};
  }
  std::vector<int64_t> shape = dims(first);
  shape.insert(shape.begin(), static_cast<int64_t>(samples.size()));
  torch::Tensor out = torch::empty(shape, first.options());
  const size_t bytes = first.numel() * first.element_size();
  char* dst = static_cast<char*>(out.data_ptr());
  for (size_t b = 0; b < samples.size(); ++b) {
    const torch::Tensor& t = samples[b].*member;
    if (!t.defined() || t.sizes() != first.sizes() || t.dtype() != first.dtype())
      throw Error(std::string("collate: ") + field + " of sample '" + samples[b].id + "' is " +
                  (t.defined() ? shape_string(dims(t)) + " " + std::string(t.dtype().name()) : "undefined") +
                  ", expected " + shape_string(dims(first)) + " " + std::string(first.dtype().name()) +
                  " like sample '" + samples.front().id + "'");
    const torch::Tensor c = t.contiguous();
    std::memcpy(dst + b * bytes, c.data_ptr(), bytes);
  }
  return out;
}

}  // namespace

int64_t PairBatch::nbytes() const {
  int64_t n = 0;
  for (const torch::Tensor* t : {&input, &image, &mask, &parsing, &points, &sdf, &sdf_box, &normal_front, &normal_back,
                                 &calib, &augmentation, &index})
    if (t->defined()) n += static_cast<int64_t>(t->nbytes());
  return n;
}

PairBatch slice_batch(const PairBatch& b, int64_t begin, int64_t end) {
  if (begin < 0 || end <= begin || end > b.size())
    throw Error("slice_batch: items [" + std::to_string(begin) + ", " + std::to_string(end) + ") of a batch of " +
                std::to_string(b.size()));
  PairBatch s;
  for (at::Tensor PairBatch::*field :
       {&PairBatch::input, &PairBatch::image, &PairBatch::mask, &PairBatch::parsing, &PairBatch::points,
        &PairBatch::sdf, &PairBatch::sdf_box, &PairBatch::normal_front, &PairBatch::normal_back, &PairBatch::calib,
        &PairBatch::augmentation, &PairBatch::index})
    if ((b.*field).defined()) s.*field = (b.*field).slice(0, begin, end);
  s.ids.assign(b.ids.begin() + begin, b.ids.begin() + end);
  return s;
}

PairBatch collate(const std::vector<PairSample>& samples) {
  if (samples.empty()) throw Error("collate: empty batch, expected at least one sample");
  PairBatch b;
  b.input = stack(samples, "input", &PairSample::input);
  b.image = stack(samples, "image", &PairSample::image);
  b.mask = stack(samples, "mask", &PairSample::mask);
  b.parsing = stack(samples, "parsing", &PairSample::parsing);
  b.points = stack(samples, "points", &PairSample::points);
  b.sdf = stack(samples, "sdf", &PairSample::sdf);
  b.sdf_box = stack(samples, "sdf_box", &PairSample::sdf_box);
  b.normal_front = stack(samples, "normal_front", &PairSample::normal_front);
  b.normal_back = stack(samples, "normal_back", &PairSample::normal_back);
  b.calib = stack(samples, "calib", &PairSample::calib);
  b.augmentation = stack(samples, "augmentation", &PairSample::augmentation);
  b.index = torch::empty({static_cast<int64_t>(samples.size())}, torch::kInt64);
  int64_t* idx = b.index.data_ptr<int64_t>();
  for (size_t i = 0; i < samples.size(); ++i) {
    idx[i] = samples[i].index;
    b.ids.push_back(samples[i].id);
  }
  return b;
}

// ---- SeededShuffleSampler --------------------------------------------------

SeededShuffleSampler::SeededShuffleSampler(size_t size, bool shuffle, uint64_t seed,
                                           std::function<int64_t()> epoch, LoaderShard shard)
    : size_(size), shuffle_(shuffle), seed_(seed), epoch_fn_(std::move(epoch)), shard_(shard) {
  if (shard_.world < 1 || shard_.rank >= shard_.world)
    throw Error("SeededShuffleSampler: rank " + std::to_string(shard_.rank) + " of world " +
                std::to_string(shard_.world) + ", expected 0 <= rank < world");
  reset();
}

std::vector<size_t> SeededShuffleSampler::epoch_order(size_t size, bool shuffle, uint64_t seed,
                                                      int64_t epoch) {
  std::vector<size_t> order(size);
  for (size_t i = 0; i < size; ++i) order[i] = i;
  if (shuffle) {
    std::mt19937_64 rng = make_rng({seed, static_cast<uint64_t>(epoch), 2});
    shuffle_in_place(order, rng);
  }
  return order;
}

void SeededShuffleSampler::reset(torch::optional<size_t> new_size) {
  if (new_size) size_ = *new_size;
  epoch_ = epoch_fn_ ? epoch_fn_() : 0;
  order_ = epoch_order(size_, shuffle_, seed_, epoch_);
  position_ = 0;
}

torch::optional<std::vector<size_t>> SeededShuffleSampler::next(size_t batch_size) {
  if (position_ >= order_.size()) return torch::nullopt;
  if (shard_.world > 1) {
    const size_t global = batch_size * shard_.world;
    if (position_ + global > order_.size()) {
      position_ = order_.size();
      return torch::nullopt;
    }
    const size_t begin = position_ + shard_.rank * batch_size;
    std::vector<size_t> out(order_.begin() + begin, order_.begin() + begin + batch_size);
    position_ += global;
    return out;
  }
  const size_t end = std::min(order_.size(), position_ + batch_size);
  std::vector<size_t> out(order_.begin() + position_, order_.begin() + end);
  position_ = end;
  return out;
}

void SeededShuffleSampler::save(torch::serialize::OutputArchive& archive) const {
  archive.write("epoch", torch::tensor(epoch_, torch::kInt64), /*is_buffer=*/true);
  archive.write("position", torch::tensor(static_cast<int64_t>(position_), torch::kInt64), true);
  archive.write("size", torch::tensor(static_cast<int64_t>(size_), torch::kInt64), true);
}

void SeededShuffleSampler::load(torch::serialize::InputArchive& archive) {
  torch::Tensor epoch = torch::empty({}, torch::kInt64), position = torch::empty({}, torch::kInt64),
                size = torch::empty({}, torch::kInt64);
  archive.read("epoch", epoch, /*is_buffer=*/true);
  archive.read("position", position, true);
  archive.read("size", size, true);
  if (size.item<int64_t>() != static_cast<int64_t>(size_))
    throw Error("SeededShuffleSampler::load: saved for " + std::to_string(size.item<int64_t>()) +
                " samples, this sampler has " + std::to_string(size_));
  epoch_ = epoch.item<int64_t>();
  order_ = epoch_order(size_, shuffle_, seed_, epoch_);
  position_ = std::min(static_cast<size_t>(position.item<int64_t>()), order_.size());
}

// ---- PairDataLoader --------------------------------------------------------

PairDataLoader::PairDataLoader(PairDataset dataset, std::unique_ptr<Loader> loader, size_t batches_per_epoch)
    : dataset_(std::move(dataset)), loader_(std::move(loader)), batches_per_epoch_(batches_per_epoch) {}

void PairDataLoader::drain() {
  while (it_) {
    try {
      if (advance_) ++*it_;
      if (*it_ == loader_->end()) it_.reset();
      advance_ = true;
    } catch (const std::exception&) {
      // A failed batch of an abandoned epoch: keep draining.
    }
  }
}

void PairDataLoader::start_epoch(int64_t epoch) {
  drain();
  dataset_.set_epoch(epoch);  // before begin(): the sampler reads it at reset
  it_.emplace(loader_->begin());
  advance_ = false;
  started_ = true;
}

std::optional<PairBatch> PairDataLoader::next() {
  if (!started_) throw Error("PairDataLoader::next: no epoch started, call start_epoch(epoch) first");
  if (!it_) return std::nullopt;
  try {
    // If a step throws (a failed batch), advance_ is left as it was, so the next
    // call steps past the failed batch instead of returning a stale one.
    if (advance_) ++*it_;
    if (*it_ == loader_->end()) {
      it_.reset();
      return std::nullopt;
    }
    advance_ = true;
    return std::move(**it_);
  } catch (const torch::data::WorkerException& e) {
    std::rethrow_exception(e.original_exception);
  }
}

PairDataLoader make_data_loader(const PairDataset& dataset, size_t batch_size, size_t num_workers,
                                bool shuffle, uint64_t seed, bool drop_last, LoaderShard shard) {
  if (batch_size < 1) throw Error("make_data_loader: batch_size is 0, expected >= 1");
  if (shard.world > 1 && !drop_last)
    throw Error("make_data_loader: a shard of world " + std::to_string(shard.world) + " needs drop_last");
  if (num_workers > 0) cv::setNumThreads(1);
  const size_t n = *dataset.size();
  SeededShuffleSampler sampler(n, shuffle, seed, [ds = dataset] { return ds.epoch(); }, shard);
  auto options = torch::data::DataLoaderOptions().batch_size(batch_size).workers(num_workers).drop_last(drop_last);
  PairDataset copy = dataset;  // map() is non-const; copies share state
  auto loader = std::make_unique<PairDataLoader::Loader>(copy.map(PairCollate()), std::move(sampler),
                                                         std::move(options));
  const size_t global = batch_size * shard.world;
  const size_t batches = drop_last ? n / global : (n + batch_size - 1) / batch_size;
  return PairDataLoader(dataset, std::move(loader), batches);
}

}  // namespace rafare
