#pragma once
// The networks of the synthesis pipeline (synthesis stages 3-5, rafare/synth
// pseudo_pair.h), their training (`rafare train-synth`) and their use as the
// chain's stages (`rafare synthesize --parser/--complement/--inpaint`):
//
//   parsing     BiSeNet (rafare/nn/bisenet.h): image -> 19 CelebAMask-HQ labels;
//               loss: cross-entropy on its three outputs (the reference's
//               OHEM is not used), Adam.
//   complement  pix2pixHD GlobalGenerator: [the render with eyes and mouth
//               blanked (blank_eyes_and_mouth), the holes mask] -> the render;
//               loss: L1 on the image plus L1 on the holes, Adam (0.5, 0.999).
//   inpaint     pix2pixHD GlobalGenerator: [region mask M, the render with
//               scan-like defects (a ragged border, holes)] -> the complete
//               face on M; M is the face mask intersected with a randomly
//               scaled and shifted copy (a host's mask); loss: L1 on M.
// The generators are trained with L1 only (no discriminator or VGG loss):
// our renders are exact targets, so the adversarial term of pix2pixHD is not
// needed for the embedded data.
//
// Training data: a dataset (dataset.yaml: samples/<id>/image.png and
// parsing.png of its train split) or a host set (hosts.yaml: images/ and
// parsing/), read at `resolution` (cube-frame resizing), flipped
// horizontally at random (labels swap sides).
//
// Checkpoints are the engine's (train_loop.h) with the options as their
// config_yaml; SynthNet::load rebuilds the network from that text.
#include <cstdint>
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "rafare/engine/train_loop.h"
#include "rafare/synth/pseudo_pair.h"

namespace rafare {

enum class SynthTask { kParsing, kComplement, kInpaint };
// "parsing", "complement", "inpaint"; parse throws naming the text and the choices.
std::string to_string(SynthTask task);
SynthTask parse_synth_task(const std::string& text);

struct SynthNetOptions {
  SynthTask task = SynthTask::kParsing;
  std::string data;             // dataset or host-set folder
  std::string work_dir;
  std::string device = "cpu";   // "cpu", "cuda", "cuda:N"
  int resolution = 128;         // training and inference size (multiple of 32)
  int batch = 4;
  int iters = 500;
  double lr = 1e-3;             // Adam; the generators use betas (0.5, 0.999)
  int ngf = 32, n_downsampling = 3, n_blocks = 3;  // generators
  uint64_t seed = 0;
  int checkpoint_period = 0;    // 0: at the end only
  int log_period = 20;
};

// Throws rafare::Error naming the option and the valid range.
void validate(const SynthNetOptions& options);
std::string to_yaml(const SynthNetOptions& options);
// Throws rafare::Error naming `what` and the key at fault.
SynthNetOptions synth_net_options_from_yaml(const std::string& yaml, const std::string& what);

// The untrained network of the task: BiSeNet or GlobalGenerator (4 -> 3 channels).
std::shared_ptr<torch::nn::Module> make_synth_net(const SynthNetOptions& options);

class SynthNetTrainer : public TrainerBase {
 public:
  // Reads the training images; throws rafare::Error naming the folder when it
  // is neither a dataset nor a host set, or holds no image.
  explicit SynthNetTrainer(const SynthNetOptions& options, bool progress = true);
  ~SynthNetTrainer() override;
  std::map<std::string, double> run_step() override;
  std::map<std::string, torch::nn::Module*> checkpoint_modules() override;
  void save_extra_state(CheckpointState& state) override;
  void load_extra_state(const CheckpointState& state) override;
  int64_t num_images() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// A trained network for the chain. Each method takes and returns 8-bit
// images at any square size: the network runs at its training resolution and
// its result is applied at full size as a low-resolution correction
// (input + up(net(down(input)) - down(input))) inside the region it may change
// (complement: the holes; inpaint: the border band of M, 1/32 of the width,
// and M's pixels near holes of the render), so full-resolution detail the
// render has is kept.
class SynthNet {
 public:
  // `checkpoint`: a file, a run folder (its checkpoints/last) or a `last`
  // file. Throws rafare::Error naming the file: missing, not a train-synth
  // checkpoint.
  static SynthNet load(const std::string& checkpoint, const std::string& device = "cpu");
  SynthTask task() const;
  const SynthNetOptions& options() const;
  cv::Mat parse(const cv::Mat& image) const;                                 // CV_8UC3 -> CV_8U labels
  cv::Mat complement(const cv::Mat& face, const cv::Mat& holes) const;       // CV_8UC3, CV_8U -> CV_8UC3
  cv::Mat inpaint(const cv::Mat& face, const cv::Mat& region) const;         // CV_8UC3, CV_8U -> CV_8UC3
  ~SynthNet();
  SynthNet(SynthNet&&) noexcept;

 private:
  SynthNet();
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// `rafare import --map bisenet`: face-parsing.PyTorch's state dict (e.g.
// 79999_iter.pth, a torch.save'd {key: tensor}; read by
// read_torch_state_dict, model_bundle.h) as a parsing checkpoint at
// `resolution` (512, the reference's input size) that --parser takes.
// Strict: a missing, unexpected or differently shaped key is an error naming
// the file and the key; nothing is written then. Returns the keys loaded.
std::vector<std::string> import_bisenet_state_dict(const std::string& pth, const std::string& out_checkpoint, int resolution = 512);

// The chain's stages from checkpoints ("" = the stage is not run). Each
// checkpoint must be of the stage's task (an error names the file and its task).
synth::SynthesisStages synthesis_stages(const std::string& parser, const std::string& complement,
                                        const std::string& inpaint, const std::string& device = "cpu");

}  // namespace rafare
