#include "rafare/engine/pickle_file.h"

#include <caffe2/serialize/inline_container.h>
#include <torch/csrc/jit/serialization/export.h>
#include <torch/csrc/jit/serialization/import_read.h>
#include <torch/csrc/jit/serialization/pickler.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <vector>

#include "rafare/core/atomic_file.h"
#include "rafare/core/error.h"

namespace rafare {
namespace {

std::string first_line(const std::string& s) { return s.substr(0, s.find('\n')); }

}  // namespace

// torch::pickle_save would hold the whole file in a growing vector (up to
// twice its size while it reallocates) beside the tensors, which for the
// paper-size normals checkpoint (4.6 GB) exhausts a 24 GB machine.
void write_pickle_stream(const c10::IValue& value, std::ostream& out) {
  std::vector<char> pickle_bytes;  // the object graph only; tensor data goes in records
  torch::jit::Pickler pickler([&](const char* p, size_t n) { pickle_bytes.insert(pickle_bytes.end(), p, p + n); });
  pickler.protocol();
  pickler.pushIValue(value);
  pickler.stop();
  // After a failed write the writer is told every byte went out: reporting
  // the shortfall makes PyTorchStreamWriter throw from its destructor, which
  // ends the program (std::terminate) instead of raising an error.
  int write_errno = 0;
  caffe2::serialize::PyTorchStreamWriter writer([&out, &write_errno](const void* data, size_t n) -> size_t {
    if (write_errno == 0) {
      errno = 0;
      out.write(static_cast<const char*>(data), static_cast<std::streamsize>(n));
      if (!out) write_errno = errno != 0 ? errno : EIO;
    }
    return n;
  });
  torch::jit::writeArchiveAndTensors("data", pickle_bytes.data(), pickle_bytes.size(), pickler.tensorData(), writer);
  writer.writeEndOfFile();
  if (write_errno == 0) {
    errno = 0;
    out.flush();
    if (!out) write_errno = errno != 0 ? errno : EIO;
  }
  if (write_errno != 0) throw Error(std::strerror(write_errno));
}

void write_pickle_file(const std::string& path, const c10::IValue& value, const std::string& what,
                       const std::function<void()>& before_rename) {
  write_atomically(path, [&](const std::string& tmp) {
    std::ofstream out(tmp, std::ios::binary);
    if (!out) throw Error("cannot open '" + tmp + "' for writing: " + std::strerror(errno));
    std::string failure;
    try {
      write_pickle_stream(value, out);
      out.close();
      if (!out) failure = std::strerror(errno != 0 ? errno : EIO);
    } catch (const Error& e) {
      failure = e.what();
    } catch (const c10::Error& e) {
      failure = first_line(e.what_without_backtrace());
    }
    if (!failure.empty())
      throw Error("cannot write " + (what.empty() ? "" : what + " ") + "'" + path + "': " + failure +
                  " (is the disk full?)");
    if (before_rename) before_rename();
  });
}

c10::IValue read_pickle_file(const std::string& path) {
  try {
    caffe2::serialize::PyTorchStreamReader reader(path);
    return torch::jit::readArchiveAndTensors("data", /*pickle_prefix=*/"", /*tensor_prefix=*/"", c10::nullopt,
                                             c10::nullopt, c10::nullopt, reader);
  } catch (const c10::Error& e) {
    std::error_code ec;
    const auto size = std::filesystem::file_size(path, ec);
    throw Error("'" + path + "' is corrupt or truncated (" + (ec ? std::string("unreadable") : std::to_string(size)) +
                " bytes): " + first_line(e.what_without_backtrace()));
  }
}

}  // namespace rafare
