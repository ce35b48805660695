// rafare make-hosts: the embedded host images of the synthesis pipeline.
#include <CLI/CLI.hpp>

#include <chrono>
#include <cstdio>

#include "rafare/cli/command.h"
#include "rafare/synth/host_set.h"

namespace {

int run_make_hosts(int argc, char** argv) {
  rafare::synth::HostSetOptions o;
  CLI::App app{"Generate embedded host images with iBUG-68 landmarks, parsing maps and a UV texture set "
               "(the inputs of `rafare synthesize`; layout: datasets/README.md)",
               argv[0]};
  app.add_option("--out", o.out, "host set folder")->required();
  app.add_option("--count", o.count, "host images")->capture_default_str();
  app.add_option("--resolution", o.resolution, "image size in pixels")->capture_default_str();
  app.add_option("--textures", o.textures, "UV textures of the texture set")->capture_default_str();
  app.add_option("--max-occluders", o.max_occluders, "occluders per image, uniform in [0, max]")->capture_default_str();
  app.add_option("--seed", o.seed, "random seed")->capture_default_str();
  app.add_option("--jobs", o.jobs, "images made in parallel (0 = all cores)")->capture_default_str();
  app.add_option("--max-yaw", o.pose.max_yaw, "yaw range in degrees")->capture_default_str();
  app.add_option("--max-pitch", o.pose.max_pitch, "pitch range in degrees")->capture_default_str();
  app.add_option("--max-roll", o.pose.max_roll, "roll range in degrees")->capture_default_str();
  app.add_flag("--overwrite", o.overwrite, "replace an existing host set in --out");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  const auto t0 = std::chrono::steady_clock::now();
  rafare::synth::make_host_set(o, [](int done, int count) {
    std::fprintf(stderr, "\rmake-hosts: %d/%d images", done, count);
    if (done == count) std::fprintf(stderr, "\n");
  });
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("wrote %d hosts and %d textures to %s in %.1f s\n", o.count, o.textures, o.out.c_str(), s);
  return 0;
}

}  // namespace

RAFARE_COMMAND_NAMED(make_hosts, "make-hosts", "generate embedded host images for `synthesize`", run_make_hosts);
