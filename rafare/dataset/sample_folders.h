#pragma once
// The parts every dataset writer shares: samples made in parallel, each in a
// hidden temporary folder renamed into place when complete, and the split
// files. So an interrupted or failed run never leaves a half-written sample.
#include <array>
#include <functional>
#include <string>
#include <vector>

namespace rafare::dataset {

// Calls make(i, tmp_dir) for i in [0, count) on `jobs` threads (0: all
// cores), one sample per thread. make writes sample i into tmp_dir (created
// empty) and returns its id, or "" to skip the sample (its folder is then
// removed). A returned id's folder is renamed to samples_dir/<id>. The first
// exception stops the run (the other threads finish their sample) and is
// rethrown; that sample's temporary folder is removed. progress(done, count)
// (may be empty) is called after each sample under a lock. Returns the ids
// made, in index order.
// With `shard_index` / `shard_count` only the i with i % shard_count ==
// shard_index are made (and counted by progress).
std::vector<std::string> make_samples_in_parallel(const std::string& samples_dir, int count, int jobs,
                                                  const std::function<std::string(int, const std::string&)>& make,
                                                  const std::function<void(int, int)>& progress = {},
                                                  int shard_index = 0, int shard_count = 1);

// The split rule of every rafare writer: the last `holdout` of the ids
// (rounded; at least one when there are three or more, at most (count - 1)
// / 2 so that one is left to train on) is test, as many before it val, the
// rest train. holdout in (0, 0.4]; 0.1 is 80 / 10 / 10. Returns the sizes
// {train, val, test}. Throws rafare::Error for a holdout out of range.
constexpr double kDefaultHoldout = 0.1;
std::array<int, 3> split_sizes(int count, double holdout = kDefaultHoldout);
// The error for a holdout outside (0, 0.4], naming `option` and the value, or
// none (an empty string) when it is in range.
std::string holdout_error(double holdout, const std::string& option);

// Writes root/splits/{train,val,test}.txt atomically by that rule.
std::array<int, 3> write_splits(const std::string& root, const std::vector<std::string>& ids,
                                double holdout = kDefaultHoldout);

}  // namespace rafare::dataset
