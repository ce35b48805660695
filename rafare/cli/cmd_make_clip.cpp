// rafare make-clip: a synthetic talking-head clip with per-frame ground truth
// (rafare/dataset/synthetic_clip.h), for `rafare reconstruct --video`.
#include <CLI/CLI.hpp>

#include <cstdio>
#include <filesystem>
#include <fstream>

#include "rafare/cli/command.h"
#include "rafare/core/atomic_file.h"
#include "rafare/core/error.h"
#include "rafare/dataset/generator.h"
#include "rafare/dataset/synthetic_clip.h"
#include "rafare/geometry/mesh_io.h"
#include "rafare/render/image_io.h"
#include "rafare/video/video_file.h"

namespace {

namespace fs = std::filesystem;
using rafare::Error;

int run_make_clip(int argc, char** argv) {
  rafare::dataset::ClipOptions o;
  std::string out;
  double fps = 25;
  bool overwrite = false, lossless = false;
  CLI::App app{"Make a synthetic clip of an embedded head turning in yaw and opening its mouth, with its ground truth:\n"
               "OUT/clip.mp4 (OUT/clip.mkv with --lossless), OUT/crops/NNNNN.png (each frame's true crop, as `reconstruct --image` takes it),\n"
               "OUT/gt/NNNNN.obj (each frame's mesh in its crop's cube frame) and OUT/clip.csv (per frame: the true\n"
               "crop's centre and side in frame pixels, yaw, jaw_open, mm per cube unit).\n"
               "  rafare make-clip --out clip/ --frames 48 --seed 3\n"
               "  rafare make-clip --out still/ --still --noise 4",
               argv[0]};
  app.add_option("--out", out, "output folder (created; must be empty or a clip with --overwrite)")->required();
  app.add_option("--frames", o.frames, "frames")->capture_default_str();
  app.add_option("--width", o.width, "frame width, pixels")->capture_default_str();
  app.add_option("--height", o.height, "frame height, pixels")->capture_default_str();
  app.add_option("--head-pixels", o.head_pixels, "side of the true crop (the cube's image), pixels")->capture_default_str();
  app.add_option("--yaw-from", o.yaw_from, "yaw of the first frame, degrees")->capture_default_str();
  app.add_option("--yaw-to", o.yaw_to, "yaw of the last frame, degrees")->capture_default_str();
  app.add_option("--jaw-open", o.jaw_open, "peak jaw_open coefficient (mid-clip; 0 to 1.2 as the embedded faces)")->capture_default_str();
  app.add_option("--drift", o.drift, "pixels the head moves right over the clip (and up a quarter of it)")->capture_default_str();
  app.add_flag("--still", o.still, "hold the first pose (yaw-from, half the jaw opening): frames differ only by --noise");
  app.add_option("--noise", o.noise, "Gaussian pixel noise per frame, 8-bit levels")->capture_default_str();
  app.add_option("--mm-per-unit", o.mm_per_unit,
                 "head scale, centred (at least what keeps it in the cube); 0: drawn as the embedded data")->capture_default_str();
  app.add_option("--fps", fps, "frame rate of the clip")->capture_default_str();
  app.add_flag("--lossless", lossless,
               "write clip.mkv (FFV1: decoded, its frames are the generated ones bit for bit) instead of clip.mp4\n"
               "(H.264, whose bytes, and so a noisy clip's figures, can vary from run to run)");
  app.add_option("--seed", o.seed, "random seed (the face, its texture, lighting and background)")->capture_default_str();
  app.add_flag("--overwrite", overwrite, "replace a clip already in --out");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  if (!(fps > 0 && fps <= 240)) throw Error("--fps " + std::to_string(fps) + ": expected a rate in (0, 240]");
  if (fs::exists(out) && !fs::is_empty(out) && !(overwrite && fs::exists(fs::path(out) / "clip.csv")))
    throw Error("--out '" + out + "' exists and is not empty" +
                (fs::exists(fs::path(out) / "clip.csv") ? std::string(": give --overwrite to replace the clip") : std::string(": expected a new or empty folder")));
  const rafare::face::MorphableModel model(o.subdivision);
  const std::vector<rafare::dataset::ClipFrame> clip = rafare::dataset::make_clip(model, o);
  rafare::ScratchDir scratch(out);
  const fs::path dir = scratch.path();
  fs::create_directories(dir / "crops");
  fs::create_directories(dir / "gt");
  rafare::video::VideoWriter writer((dir / (lossless ? "clip.mkv" : "clip.mp4")).string(), clip[0].image.size(), fps,
                                    lossless);
  std::ofstream csv(dir / "clip.csv");
  csv << "frame,cx,cy,size,yaw,jaw_open,mm_per_unit\n";
  for (size_t i = 0; i < clip.size(); ++i) {
    const auto& f = clip[i];
    const std::string id = rafare::dataset::sample_id(static_cast<int>(i)).substr(1);  // five digits
    writer.write(f.image);
    const cv::Rect box(static_cast<int>(f.cx - (f.size - 1) / 2), static_cast<int>(f.cy - (f.size - 1) / 2),
                       static_cast<int>(f.size), static_cast<int>(f.size));
    rafare::render::write_png((dir / "crops" / (id + ".png")).string(), f.image(box));
    rafare::geometry::write_mesh((dir / "gt" / (id + ".obj")).string(), f.mesh);
    char line[256];
    std::snprintf(line, sizeof line, "%zu,%.3f,%.3f,%.3f,%.4f,%.4f,%.6f\n", i, f.cx, f.cy, f.size, f.yaw, f.jaw_open,
                  f.mm_per_unit);
    csv << line;
  }
  writer.close();
  csv.close();
  if (!csv) throw Error("cannot write '" + (dir / "clip.csv").string() + "'");
  scratch.commit();
  std::printf("wrote %zu frames (%dx%d, %.3g fps, codec %s) to %s\n", clip.size(), o.width, o.height, fps,
              writer.codec().c_str(), out.c_str());
  return 0;
}

}  // namespace

RAFARE_COMMAND_NAMED(make_clip, "make-clip", "a synthetic talking-head clip with per-frame ground truth (for reconstruct --video)", run_make_clip);
