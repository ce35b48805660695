#include "rafare/synth/landmark_io.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <functional>
#include <fstream>

#include "rafare/core/error.h"
#include "rafare/core/npy.h"

namespace fs = std::filesystem;

namespace rafare::synth {
namespace {

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(LandmarkIo, ReadsPtsTextAndNpy) {
  const fs::path d = fs::temp_directory_path() / ("rafare_lm_" + std::to_string(::getpid()));
  fs::create_directories(d);
  std::ofstream(d / "a.pts") << "version: 1\nn_points:  3\n{\n10 20\n30.5 40\n50 60.25\n}\n";
  std::ofstream(d / "a.txt") << "# x y\n10 20\n30.5 40  # second\n\n50 60.25\n";
  write_npy<double>((d / "a.npy").string(), std::vector<double>{10, 20, 30.5, 40, 50, 60.25}, {3, 2});
  write_npy<float>((d / "b.npy").string(), std::vector<float>{10, 20, 30.5f, 40, 50, 60.25f}, {3, 2});
  Eigen::MatrixXd want(3, 2);
  want << 10, 20, 30.5, 40, 50, 60.25;
  for (const char* f : {"a.pts", "a.txt", "a.npy", "b.npy"}) EXPECT_EQ(read_landmarks((d / f).string()), want) << f;

  std::ofstream(d / "c.pts") << "version: 1\nn_points: 4\n{\n10 20\n30 40\n}\n";
  EXPECT_NE(error_of([&] { read_landmarks((d / "c.pts").string()); }).find("n_points is 4 but 2 points follow"),
            std::string::npos);
  std::ofstream(d / "d.txt") << "10 20\n30 forty\n";
  EXPECT_NE(error_of([&] { read_landmarks((d / "d.txt").string()); }).find("d.txt: line 2: expected two numbers"),
            std::string::npos);
  write_npy<double>((d / "e.npy").string(), std::vector<double>(6, 0.0), {2, 3});
  EXPECT_NE(error_of([&] { read_landmarks((d / "e.npy").string()); }).find("expected [N, 2]"), std::string::npos);
  EXPECT_NE(error_of([&] { read_landmarks((d / "none.pts").string()); }).find("missing landmark file"),
            std::string::npos);
  EXPECT_NE(error_of([&] { check_landmarks_in_image(want, 40, 100, "host.pts"); })
                .find("host.pts: landmark 2 at (50.0, 60.2) lies outside the 40x100 image"),
            std::string::npos);
  EXPECT_NO_THROW(check_landmarks_in_image(want, 64, 64, "host.pts"));
  fs::remove_all(d);
}

}  // namespace
}  // namespace rafare::synth
