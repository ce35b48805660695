#pragma once
// TensorBoard event files without TensorFlow or a protobuf library: the
// format is small enough to write by hand, and this keeps the project free of
// a protobuf dependency.
//
// File: <dir>/events.out.tfevents.<unix seconds>.<hostname>[<suffix>], a
// sequence of TFRecords:
//   uint64 length (little-endian) | uint32 masked_crc32c(length bytes)
//   | payload (length bytes)      | uint32 masked_crc32c(payload)
// Each payload is a tensorflow.Event protobuf:
//   double wall_time = 1; int64 step = 2; string file_version = 3 (first event
//   only, "brain.Event:2"); Summary summary = 5 with
//   Summary { repeated Value value = 1 { string tag = 1; float simple_value = 2; } };
//   SessionLog session_log = 6 { SessionStatus status = 1 (START = 1) }.
// A SessionLog START at step s tells TensorBoard to drop every event of the
// run with step >= s read before it (its purge of orphaned data, what
// PyTorch's SummaryWriter(purge_step=s) writes): a resumed run writes one at
// its first new step, so the steps a killed process logged after its last
// checkpoint show once, not twice.
// TensorBoard reads such files as they grow, so records are appended (not
// written atomically); a torn final record is skipped by its reader.
#include <cstdint>
#include <cstdio>
#include <string>

namespace rafare {

// CRC-32C (Castagnoli, reflected polynomial 0x82F63B78), as TFRecord uses.
uint32_t crc32c(const void* data, size_t size);
// TFRecord's masking: ((crc >> 15) | (crc << 17)) + 0xa282ead8.
uint32_t masked_crc32c(const void* data, size_t size);

class TensorBoardWriter {
 public:
  // Creates `dir` if needed and a new event file in it, starting with the
  // file_version event. Throws rafare::Error naming the file if it cannot be
  // created.
  explicit TensorBoardWriter(const std::string& dir, const std::string& filename_suffix = "");
  ~TensorBoardWriter();  // flushes and closes
  TensorBoardWriter(const TensorBoardWriter&) = delete;
  TensorBoardWriter& operator=(const TensorBoardWriter&) = delete;

  // Appends one scalar event (stored as float32, as TensorBoard does).
  // `wall_time` < 0 means now. Throws rafare::Error on a write failure.
  void add_scalar(const std::string& tag, double value, int64_t step, double wall_time = -1);
  // Appends a SessionLog START event at `step` (see the file comment).
  void add_session_start(int64_t step, double wall_time = -1);
  // Pushes buffered records to the OS so a running TensorBoard sees them.
  void flush();

  const std::string& path() const { return path_; }

 private:
  void write_record(const std::string& payload);

  std::string path_;
  std::FILE* file_ = nullptr;
};

}  // namespace rafare
