// rafare synthesize: pseudo 2D&3D pairs from host images (the paper's Figure 3).
#include <CLI/CLI.hpp>

#include <cstdio>
#include <optional>

#include "rafare/cli/command.h"
#include "rafare/core/progress.h"
#include "rafare/core/error.h"
#include "rafare/synth/synthesize.h"
#ifdef RAFARE_WITH_TORCH
#include "rafare/engine/synth_nets.h"
#endif

namespace {

int run_synthesize(int argc, char** argv) {
  rafare::synth::SynthesizeOptions o;
  CLI::App app{"Synthesize pseudo 2D&3D pairs: fit the face model to each host's landmarks, render the fit with a "
               "texture, blend it into the host; writes a dataset (datasets/README.md) and synthesis_report.csv",
               argv[0]};
  app.add_option("--hosts", o.hosts, "folder of square host images (.png, .jpg)")->required();
  app.add_option("--landmarks", o.landmarks, "folder of <image stem>.pts / .txt / .npy (68 iBUG or 468 MediaPipe points)")
      ->required();
  app.add_option("--textures", o.textures, "folder of UV textures (.png, MediaPipe texture space)")->required();
  app.add_option("--out", o.out, "dataset folder to write")->required();
  app.add_option("--model", o.model,
                 "the face model of the pairs' meshes: embedded (closed procedural heads) or a FaceScape bilinear "
                 "model .npz (closed at the neck, labelled and textured from the embedded template)")
      ->capture_default_str();
  app.add_option("--host-parsing", o.host_parsing, "folder of <image stem>.png parsing maps (CelebAMask-HQ labels)");
  app.add_option("--count", o.count, "pairs to attempt (0: one per host; more cycle through the hosts)")
      ->capture_default_str();
  app.add_option("--resolution", o.pair.resolution, "pair image size in pixels")->capture_default_str();
  app.add_option("--grid", o.sampling.grid, "SDF grid resolution")->capture_default_str();
  app.add_option("--band", o.sampling.band, "narrow band |d| < band (cube units)")->capture_default_str();
  app.add_option("--points", o.sampling.points, "SDF samples per mesh")->capture_default_str();
  app.add_option("--seed", o.seed, "random seed")->capture_default_str();
  app.add_option("--jobs", o.jobs, "pairs made in parallel (0 = all cores)")->capture_default_str();
  app.add_option("--max-fit-rms", o.pair.fit.max_rms, "landmark RMS (pixels) above which a fit has failed")
      ->capture_default_str();
  app.add_option("--debug-dir", o.debug_dir, "write every stage's intermediate image here");
  app.add_flag("--overwrite", o.overwrite, "replace an existing dataset in --out");
  std::string shard = "0/1";
  app.add_option("--shard", shard,
                 "make part K of N (pairs i % N == K) and shard.yaml; `rafare merge-datasets` joins the N parts")
      ->capture_default_str();
  std::string parser, complement, inpaint, device = "cpu";
#ifdef RAFARE_WITH_TORCH
  app.add_option("--parser", parser, "parsing network checkpoint (train-synth --task parsing) instead of --host-parsing");
  app.add_option("--complement", complement, "complementing network checkpoint (fills eyes and mouth)");
  app.add_option("--inpaint", inpaint, "inpainting network checkpoint (the complete face on the blend region)");
  app.add_option("--device", device, "device of the networks: cpu, cuda or cuda:N")->capture_default_str();
#endif
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  o.shard = rafare::dataset::parse_shard(shard);
  rafare::synth::SynthesisStages stages;
#ifdef RAFARE_WITH_TORCH
  stages = rafare::synthesis_stages(parser, complement, inpaint, device);
#endif
  rafare::Progress progress("synthesize: pairs", 0);
  const auto s = rafare::synth::synthesize_dataset(o, stages, [&](int done, int count) {
    progress.set_total(count);
    progress.advance(done - progress.done());
  });
  const auto& t = s.stage_seconds;
  const auto& w = s.write_seconds;
  std::printf("made %d of %d pairs in %s in %.1f s (%.3f pairs/s); skipped ones and why: %s/%s\n", s.made,
              s.attempted, o.out.c_str(), s.wall_seconds, s.made / s.wall_seconds, o.out.c_str(),
              o.shard.whole() ? "synthesis_report.csv" : "shard.yaml (part; join with `rafare merge-datasets`)");
  std::printf("stage seconds (summed over pairs): fit %.2f, render %.2f, parse %.2f, complement %.2f, inpaint %.2f, "
              "warp %.2f, blend %.2f, write images %.2f, mesh %.2f, sdf band %.2f, box filter %.2f, samples %.2f\n",
              t.fit, t.render, t.parse, t.complement, t.inpaint, t.warp, t.blend, w.write_images, w.write_mesh, w.band,
              w.box_filter, w.write_samples);
  return s.made > 0 ? 0 : 1;
}

}  // namespace

RAFARE_COMMAND(synthesize, "synthesize pseudo 2D&3D pairs from host images", run_synthesize);
