#pragma once
// Files in torch.save's format (a zip of data.pkl and one record per tensor;
// `torch.load(path)` opens them), streamed both ways so that a file costs
// about its own size in memory, not several copies of its bytes: the records
// are written to the file as they are made and read from it one at a time.
#include <functional>
#include <ostream>
#include <string>

#include <ATen/core/ivalue.h>

namespace rafare {

// Writes `value` (tensors, dicts, lists, strings, numbers) to `out`. Throws
// rafare::Error with strerror of the first failed write (a full disk, a file
// size limit); the stream then holds an incomplete file.
void write_pickle_stream(const c10::IValue& value, std::ostream& out);

// Writes `value` to `path` atomically (write_atomically: the old file stays
// on any failure). Throws rafare::Error "cannot write <what> '<path>': <why>
// (is the disk full?)". `before_rename` runs once the temporary file is
// complete (fault injection for tests); what it throws aborts the write.
void write_pickle_file(const std::string& path, const c10::IValue& value, const std::string& what = "",
                       const std::function<void()>& before_rename = {});

// Reads a file written by write_pickle_* or torch.save (CPU tensors). Throws
// rafare::Error naming the file, its size and LibTorch's first line when it
// is not a readable archive (truncated, not a zip, no data.pkl).
c10::IValue read_pickle_file(const std::string& path);

}  // namespace rafare
