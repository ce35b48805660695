#pragma once
// An independent decoder of TensorBoard event files for the tests (shares no
// code with rafare::TensorBoardWriter): TFRecord framing, both CRCs, and the
// Event fields the writer uses.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "rafare/core/atomic_file.h"

namespace rafare::testing::tb {

inline uint32_t ref_crc32c(const unsigned char* p, size_t n) {  // bitwise, no table
  uint32_t crc = 0xFFFFFFFFu;
  for (size_t i = 0; i < n; ++i) {
    crc ^= p[i];
    for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0x82F63B78u & (0u - (crc & 1u)));
  }
  return ~crc;
}
inline uint32_t ref_mask(uint32_t c) { return ((c >> 15) | (c << 17)) + 0xa282ead8u; }

inline uint64_t le64(const unsigned char* p) {
  uint64_t v = 0;
  for (int i = 7; i >= 0; --i) v = (v << 8) | p[i];
  return v;
}
inline uint32_t le32(const unsigned char* p) { return p[0] | (p[1] << 8) | (p[2] << 16) | (uint32_t(p[3]) << 24); }

struct Decoded {
  double wall_time = 0;
  int64_t step = 0;
  std::string file_version;
  std::vector<std::pair<std::string, float>> values;
  int session_status = 0;  // SessionLog.status (1 = START); 0 = no session_log
};

struct Pb {
  const unsigned char* p;
  const unsigned char* end;
  uint64_t varint() {
    uint64_t v = 0;
    for (int shift = 0;; shift += 7) {
      if (p >= end || shift > 63) throw std::runtime_error("bad varint");
      const unsigned char b = *p++;
      v |= uint64_t(b & 0x7f) << shift;
      if (!(b & 0x80)) return v;
    }
  }
  std::string bytes() {
    const uint64_t n = varint();
    if (uint64_t(end - p) < n) throw std::runtime_error("bad length");
    std::string s(reinterpret_cast<const char*>(p), n);
    p += n;
    return s;
  }
};

inline Decoded decode_event(const std::string& payload) {
  Decoded d;
  Pb pb{reinterpret_cast<const unsigned char*>(payload.data()),
        reinterpret_cast<const unsigned char*>(payload.data()) + payload.size()};
  while (pb.p < pb.end) {
    const uint64_t key = pb.varint();
    const int field = int(key >> 3), wire = int(key & 7);
    if (field == 1 && wire == 1) {
      std::memcpy(&d.wall_time, pb.p, 8);
      pb.p += 8;
    } else if (field == 2 && wire == 0) {
      d.step = int64_t(pb.varint());
    } else if (field == 3 && wire == 2) {
      d.file_version = pb.bytes();
    } else if (field == 5 && wire == 2) {
      const std::string summary = pb.bytes();
      Pb s{reinterpret_cast<const unsigned char*>(summary.data()),
           reinterpret_cast<const unsigned char*>(summary.data()) + summary.size()};
      while (s.p < s.end) {
        EXPECT_EQ(s.varint(), (1u << 3) | 2u);  // Summary.value
        const std::string value = s.bytes();
        Pb v{reinterpret_cast<const unsigned char*>(value.data()),
             reinterpret_cast<const unsigned char*>(value.data()) + value.size()};
        std::string tag;
        float simple = NAN;
        while (v.p < v.end) {
          const uint64_t k = v.varint();
          if (k == ((1u << 3) | 2u)) tag = v.bytes();
          else if (k == ((2u << 3) | 5u)) {
            std::memcpy(&simple, v.p, 4);
            v.p += 4;
          } else throw std::runtime_error("unexpected Value field " + std::to_string(k));
        }
        d.values.emplace_back(tag, simple);
      }
    } else if (field == 6 && wire == 2) {
      const std::string log = pb.bytes();
      Pb l{reinterpret_cast<const unsigned char*>(log.data()),
           reinterpret_cast<const unsigned char*>(log.data()) + log.size()};
      while (l.p < l.end) {
        const uint64_t k = l.varint();
        if (k == ((1u << 3) | 0u)) d.session_status = int(l.varint());
        else throw std::runtime_error("unexpected SessionLog field " + std::to_string(k));
      }
    } else {
      throw std::runtime_error("unexpected Event field " + std::to_string(field));
    }
  }
  return d;
}

// Every record, checking framing and both CRCs.
inline std::vector<Decoded> read_events(const std::string& path) {
  const std::string bytes = rafare::read_file(path);
  const auto* p = reinterpret_cast<const unsigned char*>(bytes.data());
  size_t at = 0;
  std::vector<Decoded> out;
  while (at < bytes.size()) {
    EXPECT_GE(bytes.size() - at, 12u) << "truncated header at " << at;
    const uint64_t len = le64(p + at);
    EXPECT_EQ(le32(p + at + 8), ref_mask(ref_crc32c(p + at, 8))) << "length CRC at " << at;
    EXPECT_GE(bytes.size() - at - 12, len + 4) << "truncated record at " << at;
    const std::string payload(bytes.data() + at + 12, len);
    EXPECT_EQ(le32(p + at + 12 + len), ref_mask(ref_crc32c(p + at + 12, len))) << "payload CRC at " << at;
    out.push_back(decode_event(payload));
    at += 12 + len + 4;
  }
  return out;
}


struct Scalar {
  std::string tag;
  int64_t step;
  float value;
};

// The scalars TensorBoard shows for the event files of one run folder: files
// in name order (as its directory loader reads them), each SessionLog START
// at step s dropping every scalar read before it with step >= s (its purge
// of orphaned data).
inline std::vector<Scalar> shown_scalars(const std::string& dir) {
  std::vector<std::string> files;
  for (const auto& e : std::filesystem::directory_iterator(dir)) files.push_back(e.path().string());
  std::sort(files.begin(), files.end());
  std::vector<Scalar> shown;
  for (const auto& f : files)
    for (const auto& e : read_events(f)) {
      if (e.session_status == 1)
        shown.erase(std::remove_if(shown.begin(), shown.end(), [&](const Scalar& s) { return s.step >= e.step; }),
                    shown.end());
      for (const auto& [tag, value] : e.values) shown.push_back({tag, e.step, value});
    }
  return shown;
}

}  // namespace rafare::testing::tb
