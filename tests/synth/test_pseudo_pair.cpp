#include "rafare/synth/pseudo_pair.h"

#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "rafare/core/error.h"
#include "rafare/core/labels.h"
#include "rafare/render/renderer.h"
#include "rafare/synth/host_set.h"
#include "rafare/synth/ibug68.h"
#include "rafare/synth/landmark_io.h"
#include "../temp_dir.h"

namespace rafare::synth {
namespace {

struct Hosts {
  rafare::testing::TempDir dir{"rafare_pseudo_pair"};
  std::vector<HostImage> hosts;
  std::vector<cv::Mat> textures;
  Hosts(int count, int occluders) {
    HostSetOptions o;
    o.out = dir.path("hosts");
    o.count = count;
    o.resolution = 192;
    o.textures = 2;
    o.max_occluders = occluders;
    o.seed = 11;
    make_host_set(o);
    for (const HostEntry& h : list_hosts(dir.path("hosts/images"), dir.path("hosts/landmarks"), dir.path("hosts/parsing"))) {
      HostImage host;
      host.id = h.id;
      host.image = cv::imread(h.image, cv::IMREAD_COLOR);
      host.landmarks = read_landmarks(h.landmarks);
      host.parsing = cv::imread(h.parsing, cv::IMREAD_UNCHANGED);
      hosts.push_back(host);
    }
    for (const std::string& t : list_textures(dir.path("hosts/textures"))) textures.push_back(cv::imread(t));
  }
};

cv::Mat face_of(const cv::Mat& labels) {
  cv::Mat m(labels.size(), CV_8U);
  for (int r = 0; r < labels.rows; ++r)
    for (int c = 0; c < labels.cols; ++c) m.at<uint8_t>(r, c) = is_face_label(labels.at<uint8_t>(r, c)) ? 255 : 0;
  return m;
}

double iou(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat i, u;
  cv::bitwise_and(a, b, i);
  cv::bitwise_or(a, b, u);
  return static_cast<double>(cv::countNonZero(i)) / cv::countNonZero(u);
}

const face::MorphableModel& model() {
  static const face::MorphableModel m(2);
  return m;
}

// The pair's mesh, rendered through the cube frame's camera, covers exactly
// the face of the pair's parsing, and its landmark vertices land on the
// host's landmarks: image and shape are aligned by construction.
TEST(PseudoPair, TheMeshProjectsOntoTheBlendedFace) {
  Hosts h(3, 0);
  SynthesisOptions o;
  o.resolution = 192;
  for (const HostImage& host : h.hosts) {
    Random rng(5);
    const PseudoPair p = synthesize_pair(model(), host, h.textures, {}, o, rng);
    ASSERT_TRUE(p.ok) << host.id << ": " << p.reason;
    const render::RenderOutputs r = render::render(p.mesh, render::OrthographicCamera(192, 192));
    EXPECT_GT(iou(face_of(p.parsing), r.mask), 0.98) << host.id;
    EXPECT_LT(p.fit_rms, 1.0);
    for (int k = 0; k < 68; ++k) {
      const Eigen::Vector3d& v = p.mesh.vertices[ibug68_vertices()[k]];
      EXPECT_NEAR((v.x() + 1) / 2 * 191, host.landmarks(k, 0), 1.5) << k;
      EXPECT_NEAR((1 - v.y()) / 2 * 191, host.landmarks(k, 1), 1.5) << k;
    }
    EXPECT_EQ(p.meta["synthesis"]["parsing"], "file");
  }
}

// Away from the face (beyond the warp's reach) the pair's image is the host's
// bit for bit; the network stages are called with the documented arguments.
TEST(PseudoPair, KeepsTheHostAwayFromTheFaceAndCallsTheStages) {
  Hosts h(1, 1);
  SynthesisOptions o;
  o.resolution = 192;
  int parsed = 0, complemented = 0, inpainted = 0;
  SynthesisStages stages;
  stages.parse = [&](const cv::Mat& img) {
    ++parsed;
    EXPECT_EQ(img.size(), cv::Size(192, 192));
    return h.hosts[0].parsing.clone();
  };
  stages.complement = [&](const cv::Mat& face, const cv::Mat& holes) {
    ++complemented;
    EXPECT_GT(cv::countNonZero(holes), 0);  // eyes and mouth were blanked
    return face.clone();
  };
  stages.inpaint = [&](const cv::Mat& face, const cv::Mat& region) {
    ++inpainted;
    EXPECT_GT(cv::countNonZero(region), 1000);
    return face.clone();
  };
  Random rng(2);
  const PseudoPair p = synthesize_pair(model(), h.hosts[0], h.textures, stages, o, rng, nullptr, true);
  ASSERT_TRUE(p.ok) << p.reason;
  EXPECT_EQ(parsed + complemented + inpainted, 3);
  EXPECT_TRUE(p.debug.count("3_scan") && p.debug.count("6_blended"));
  cv::Mat face_region = face_of(h.hosts[0].parsing), far;
  cv::dilate(face_region, far, cv::getStructuringElement(cv::MORPH_ELLIPSE, {121, 121}));
  far = far == 0;
  ASSERT_GT(cv::countNonZero(far), 1000);
  cv::Mat diff, gray;
  cv::absdiff(p.image, h.hosts[0].image, diff);
  cv::cvtColor(diff, gray, cv::COLOR_BGR2GRAY);
  EXPECT_EQ(cv::countNonZero(gray & far), 0);
  EXPECT_EQ(p.meta["synthesis"]["complement"], "network");
}

// Unusable hosts are skipped with a reason, not thrown.
TEST(PseudoPair, SkipsUnusableHostsWithAReason) {
  Hosts h(1, 0);
  SynthesisOptions o;
  o.resolution = 192;
  Random rng(1);
  HostImage few = h.hosts[0];
  few.landmarks.conservativeResize(10, 2);
  EXPECT_NE(synthesize_pair(model(), few, h.textures, {}, o, rng).reason.find("expected 68"), std::string::npos);
  HostImage outside = h.hosts[0];
  outside.landmarks(3, 0) = 500;
  EXPECT_NE(synthesize_pair(model(), outside, h.textures, {}, o, rng).reason.find("outside"), std::string::npos);
  HostImage scrambled = h.hosts[0];
  for (int k = 0; k < 68; ++k) scrambled.landmarks.row(k) = h.hosts[0].landmarks.row((k * 37) % 68);
  const PseudoPair bad = synthesize_pair(model(), scrambled, h.textures, {}, o, rng);
  EXPECT_FALSE(bad.ok);
  EXPECT_NE(bad.reason.find("converge"), std::string::npos) << bad.reason;
  HostImage no_face = h.hosts[0];
  no_face.parsing = cv::Mat(no_face.image.size(), CV_8U, cv::Scalar(0));  // a new buffer: the host keeps its parsing
  EXPECT_NE(synthesize_pair(model(), no_face, h.textures, {}, o, rng).reason.find("empty"), std::string::npos);
  SynthesisOptions strict = o;  // demands more agreement of parsing and fit than any real pair has
  strict.min_region_coverage = 1.01;
  const PseudoPair mismatch = synthesize_pair(model(), h.hosts[0], h.textures, {}, strict, rng);
  EXPECT_FALSE(mismatch.ok);
  EXPECT_NE(mismatch.reason.find("covers"), std::string::npos) << "reason: " << mismatch.reason;
  HostImage no_parsing = h.hosts[0];
  no_parsing.parsing = cv::Mat();
  EXPECT_NE(synthesize_pair(model(), no_parsing, h.textures, {}, o, rng).reason.find("parsing"), std::string::npos);
  EXPECT_THROW(synthesize_pair(model(), h.hosts[0], {}, {}, o, rng), Error);
}

}  // namespace
}  // namespace rafare::synth
