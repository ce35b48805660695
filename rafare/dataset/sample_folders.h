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

// The split rule of every rafare writer: the last 10% of `ids` (at least one
// when there are three or more) is test, the 10% before it val, the rest
// train. Returns the sizes {train, val, test}.
std::array<int, 3> split_sizes(int count);

// Writes root/splits/{train,val,test}.txt atomically by that rule.
std::array<int, 3> write_splits(const std::string& root, const std::vector<std::string>& ids);

}  // namespace rafare::dataset
