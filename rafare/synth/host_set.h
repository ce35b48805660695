#pragma once
// Host images for the synthesis pipeline. The paper takes them from CelebA,
// FFHQ and IMDB-WIKI; the embedded host set (`rafare make-hosts`) stands in
// for those offline: faces of the embedded model with other identities,
// textures, lighting, backgrounds and occluders, with their iBUG-68
// landmarks (the projected model vertices, ibug68.h) and ground-truth
// parsing, plus a UV texture set for stage 2.
//
// Layout (every file written atomically; hosts.yaml last):
//   DIR/hosts.yaml               generator, count, resolution, seed, textures
//   DIR/images/<id>.png          the host image, resolution x resolution
//   DIR/landmarks/<id>.pts       iBUG 68 points, pixels (column, row)
//   DIR/parsing/<id>.png         CelebAMask-HQ labels (occluders are bg)
//   DIR/textures/texture_<k>.png UV textures in MediaPipe's texture space
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "rafare/dataset/random_face.h"

namespace rafare::synth {

struct HostSetOptions {
  std::string out;
  int count = 16;
  int resolution = 512;
  int textures = 8;         // UV textures of the texture set
  int max_occluders = 2;    // per image, uniform in [0, max]
  uint64_t seed = 1000;     // differs from make-dataset's default, so identities differ
  int jobs = 0;             // 0: all cores
  dataset::PoseRange pose{75, 25, 15};
  bool overwrite = false;
};

void validate(const HostSetOptions& options);

// Writes the host set. Throws rafare::Error on invalid options or when `out`
// already holds a hosts.yaml and overwrite is false.
void make_host_set(const HostSetOptions& options, const std::function<void(int, int)>& progress = {});

// One host of a folder of images: the image path, its landmark file (the
// first of <stem>.pts, <stem>.txt, <stem>.npy in the landmark folder; "" if
// none) and its parsing (<stem>.png in the parsing folder; "" if none or no
// folder given).
struct HostEntry {
  std::string id;  // the image's file stem
  std::string image, landmarks, parsing;
};

// The .png / .jpg / .jpeg images of `images_dir`, sorted by name. Throws
// rafare::Error naming the folder when it does not exist or holds no image.
std::vector<HostEntry> list_hosts(const std::string& images_dir, const std::string& landmarks_dir,
                                  const std::string& parsing_dir = "");

// The .png files of a texture folder, sorted. Throws rafare::Error naming the
// folder when it does not exist or holds none.
std::vector<std::string> list_textures(const std::string& textures_dir);

}  // namespace rafare::synth
