#include "rafare/engine/synth_nets.h"

#include <ATen/ATen.h>
#include <torch/nn/module.h>
#include <torch/optim/adam.h>
#include <yaml-cpp/yaml.h>

#include <cmath>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <set>
#include <sstream>

#include "rafare/core/error.h"
#include "rafare/core/random.h"
#include "rafare/dataset/split_file.h"
#include "rafare/engine/checkpoint.h"
#include "rafare/engine/hooks.h"
#include "rafare/engine/model_bundle.h"
#include "rafare/nn/bisenet.h"
#include "rafare/nn/pix2pixhd.h"
#include "rafare/render/image_io.h"
#include "rafare/render/image_resize.h"
#include "rafare/render/renderer.h"
#include "rafare/synth/face_render.h"

namespace fs = std::filesystem;

namespace rafare {

namespace {

constexpr const char* kModule = "net";

at::Device device_of(const std::string& d) {
  try {
    return at::Device(d);
  } catch (const std::exception&) {
    throw Error("device is '" + d + "', expected cpu, cuda or cuda:N");
  }
}


// BGR uint8 -> [3, H, W] float in [-1, 1].
at::Tensor image_tensor(const cv::Mat& bgr) {
  const cv::Mat c = bgr.isContinuous() ? bgr : bgr.clone();
  return at::from_blob(c.data, {c.rows, c.cols, 3}, at::kByte).permute({2, 0, 1}).to(at::kFloat).div(127.5).sub(1.0);
}

at::Tensor mask_tensor(const cv::Mat& m) {
  const cv::Mat c = m.isContinuous() ? m : m.clone();
  return at::from_blob(c.data, {1, c.rows, c.cols}, at::kByte).to(at::kFloat).div(255.0).round();
}

// [3, H, W] in [-1, 1] -> CV_32FC3 in pixel units (0..255).
cv::Mat float_image(const at::Tensor& t) {
  const at::Tensor hwc = t.detach().to(at::kCPU).add(1.0).mul(127.5).permute({1, 2, 0}).contiguous();
  return cv::Mat(static_cast<int>(hwc.size(0)), static_cast<int>(hwc.size(1)), CV_32FC3, hwc.data_ptr<float>()).clone();
}

struct Example {
  cv::Mat image, labels;  // CV_8UC3, CV_8U at the training resolution
};

std::vector<Example> read_examples(const std::string& data, int resolution) {
  const fs::path root(data);
  std::vector<std::pair<std::string, std::string>> files;
  if (fs::is_regular_file(root / "dataset.yaml")) {
    for (const std::string& id : dataset::read_split_file((root / "splits" / "train.txt").string()))
      files.emplace_back((root / "samples" / id / "image.png").string(), (root / "samples" / id / "parsing.png").string());
  } else if (fs::is_regular_file(root / "hosts.yaml")) {
    for (const auto& e : fs::directory_iterator(root / "images"))
      if (e.path().extension() == ".png")
        files.emplace_back(e.path().string(), (root / "parsing" / e.path().filename()).string());
    std::sort(files.begin(), files.end());
  } else {
    throw Error("train-synth: --data '" + data + "' holds neither a dataset.yaml (a dataset) nor a hosts.yaml (a host set)");
  }
  if (files.empty()) throw Error("train-synth: --data '" + data + "' has no training image");
  std::vector<Example> out;
  for (const auto& [img, lab] : files) {
    const cv::Mat i = rafare::render::read_image(img, cv::IMREAD_COLOR), l = rafare::render::read_image(lab, cv::IMREAD_UNCHANGED);
    if (i.empty()) throw Error(img + ": cannot read the image");
    if (l.empty() || l.type() != CV_8U || l.size() != i.size())
      throw Error(lab + ": missing, or not an 8-bit label map of its image's size");
    out.push_back({render::resize_square(i, resolution, render::ResizeMode::kImage),
                   render::resize_square(l, resolution, render::ResizeMode::kLabels)});
  }
  return out;
}

// The head as a render shows it: pixels with any label, black elsewhere.
cv::Mat render_like(const Example& e) {
  cv::Mat out = cv::Mat::zeros(e.image.size(), CV_8UC3);
  e.image.copyTo(out, e.labels > 0);
  return out;
}

// The inpainting example: region M, the defective face, the target.
void inpaint_example(const Example& e, std::mt19937_64& rng, cv::Mat* region, cv::Mat* defective) {
  const cv::Mat F = render::face_mask(e.labels);
  const cv::Moments m = cv::moments(F, true);
  const double cx = m.m00 > 0 ? m.m10 / m.m00 : F.cols / 2.0, cy = m.m00 > 0 ? m.m01 / m.m00 : F.rows / 2.0;
  const double s = uniform(rng, 0.9, 1.1), n = F.cols;
  cv::Mat A = cv::getRotationMatrix2D(cv::Point2f(static_cast<float>(cx), static_cast<float>(cy)), 0, s);
  A.at<double>(0, 2) += uniform(rng, -0.04, 0.04) * n;
  A.at<double>(1, 2) += uniform(rng, -0.04, 0.04) * n;
  cv::Mat host;
  cv::warpAffine(F, host, A, F.size(), cv::INTER_NEAREST);
  cv::bitwise_and(F, host, *region);
  // Scan-like defects: a ragged border and a few holes.
  const int k = 1 + 2 * static_cast<int>(uniform(rng, 0, 0.03) * n);
  cv::Mat eroded;
  cv::erode(F, eroded, cv::getStructuringElement(cv::MORPH_ELLIPSE, {k, k}));
  const int holes = static_cast<int>(uniform_index(rng, 4));
  for (int h = 0; h < holes; ++h)
    cv::circle(eroded, cv::Point(static_cast<int>(cx + uniform(rng, -0.15, 0.15) * n), static_cast<int>(cy + uniform(rng, -0.15, 0.15) * n)),
               static_cast<int>(uniform(rng, 0.01, 0.04) * n), cv::Scalar(0), cv::FILLED);
  const cv::Mat face = render_like(e);
  *defective = cv::Mat::zeros(face.size(), CV_8UC3);
  face.copyTo(*defective, eroded | ((e.labels > 0) & (F == 0)));
}

}  // namespace

std::string to_string(SynthTask t) {
  switch (t) {
    case SynthTask::kParsing: return "parsing";
    case SynthTask::kComplement: return "complement";
    case SynthTask::kInpaint: return "inpaint";
  }
  return "?";
}

SynthTask parse_synth_task(const std::string& s) {
  if (s == "parsing") return SynthTask::kParsing;
  if (s == "complement") return SynthTask::kComplement;
  if (s == "inpaint") return SynthTask::kInpaint;
  throw Error("task is '" + s + "', expected one of parsing, complement, inpaint");
}

void validate(const SynthNetOptions& o) {
  auto bad = [](const std::string& m) { throw Error("train-synth: " + m); };
  if (o.resolution < 32 || o.resolution % 32) bad("--resolution is " + std::to_string(o.resolution) + ", expected a multiple of 32");
  if (o.batch < 1) bad("--batch is " + std::to_string(o.batch) + ", expected >= 1");
  // BiSeNet's BatchNorms after global pooling see one value per image.
  if (o.task == SynthTask::kParsing && o.batch < 2)
    bad("--batch is " + std::to_string(o.batch) + ", expected >= 2 for --task parsing (BiSeNet's pooled BatchNorms)");
  if (o.iters < 1) bad("--iters is " + std::to_string(o.iters) + ", expected >= 1");
  if (!(o.lr > 0)) bad("--lr must be > 0");
  if (o.ngf < 1 || o.n_blocks < 0 || o.n_downsampling < 1 || (o.resolution >> o.n_downsampling) < 2)
    bad("--ngf / --n-blocks / --n-downsampling are " + std::to_string(o.ngf) + " / " + std::to_string(o.n_blocks) + " / " +
        std::to_string(o.n_downsampling) + ": expected ngf >= 1, n_blocks >= 0, and resolution / 2^n_downsampling >= 2");
  device_of(o.device);
}

std::string to_yaml(const SynthNetOptions& o) {
  YAML::Emitter e;
  e << YAML::BeginMap << YAML::Key << "format" << YAML::Value << "rafare.synth_net" << YAML::Key << "task" << YAML::Value
    << to_string(o.task) << YAML::Key << "data" << YAML::Value << o.data << YAML::Key << "work_dir" << YAML::Value
    << o.work_dir << YAML::Key << "device" << YAML::Value << o.device << YAML::Key << "resolution" << YAML::Value
    << o.resolution << YAML::Key << "batch" << YAML::Value << o.batch << YAML::Key << "iters" << YAML::Value << o.iters
    << YAML::Key << "lr" << YAML::Value << o.lr << YAML::Key << "ngf" << YAML::Value << o.ngf << YAML::Key
    << "n_downsampling" << YAML::Value << o.n_downsampling << YAML::Key << "n_blocks" << YAML::Value << o.n_blocks
    << YAML::Key << "seed" << YAML::Value << o.seed << YAML::Key << "checkpoint_period" << YAML::Value
    << o.checkpoint_period << YAML::Key << "log_period" << YAML::Value << o.log_period << YAML::EndMap;
  return std::string(e.c_str()) + "\n";
}

SynthNetOptions synth_net_options_from_yaml(const std::string& yaml, const std::string& what) {
  YAML::Node n;
  try {
    n = YAML::Load(yaml);
  } catch (const YAML::Exception& e) {
    throw Error(what + ": the recorded options are not valid YAML: " + e.what());
  }
  if (!n.IsMap() || !n["format"] || n["format"].as<std::string>("") != "rafare.synth_net")
    throw Error(what + ": not a `rafare train-synth` checkpoint (its config has no format: rafare.synth_net)");
  SynthNetOptions o;
  try {
    o.task = parse_synth_task(n["task"].as<std::string>());
    o.data = n["data"].as<std::string>("");
    o.work_dir = n["work_dir"].as<std::string>("");
    o.device = n["device"].as<std::string>("cpu");
    o.resolution = n["resolution"].as<int>();
    o.batch = n["batch"].as<int>();
    o.iters = n["iters"].as<int>();
    o.lr = n["lr"].as<double>();
    o.ngf = n["ngf"].as<int>();
    o.n_downsampling = n["n_downsampling"].as<int>();
    o.n_blocks = n["n_blocks"].as<int>();
    o.seed = n["seed"].as<uint64_t>();
    o.checkpoint_period = n["checkpoint_period"].as<int>(0);
    o.log_period = n["log_period"].as<int>(20);
  } catch (const YAML::Exception& e) {
    throw Error(what + ": a recorded option is missing or malformed: " + e.what());
  }
  return o;
}

std::shared_ptr<torch::nn::Module> make_synth_net(const SynthNetOptions& o) {
  if (o.task == SynthTask::kParsing) return nn::BiSeNet(nn::BiSeNetOptions().seed(o.seed)).ptr();
  nn::GlobalGeneratorOptions g;
  g.in_channels(4).out_channels(3).ngf(o.ngf).n_downsampling(o.n_downsampling).n_blocks(o.n_blocks).seed(o.seed);
  return nn::GlobalGenerator(g).ptr();
}

// --- training ---------------------------------------------------------------

struct SynthNetTrainer::Impl {
  SynthNetOptions o;
  std::vector<Example> examples;
  std::shared_ptr<torch::nn::Module> net;
  at::Device device{at::kCPU};
  std::mt19937_64 rng;

  at::Tensor forward_generator(const at::Tensor& x) {
    return std::dynamic_pointer_cast<nn::GlobalGeneratorImpl>(net)->forward(x);
  }
};

SynthNetTrainer::SynthNetTrainer(const SynthNetOptions& o, bool progress)
    : TrainerBase(TrainerOptions{o.work_dir, o.seed, to_yaml(o), 3, false}), impl_(std::make_unique<Impl>()) {
  rafare::validate(o);
  Impl& m = *impl_;
  m.o = o;
  m.device = device_of(o.device);
  m.examples = read_examples(o.data, o.resolution);
  m.rng = make_rng({o.seed, 0x5917});
  m.net = make_synth_net(o);
  m.net->to(m.device);
  Stage s;
  s.name = to_string(o.task);
  s.iters_per_epoch = std::max<int64_t>(1, (static_cast<int64_t>(m.examples.size()) + o.batch - 1) / o.batch);
  s.max_iters = o.iters;
  LrScheduleOptions lr;
  lr.kind = LrScheduleKind::kConstant;
  lr.lr = o.lr;
  auto adam = torch::optim::AdamOptions(o.lr);
  if (o.task != SynthTask::kParsing) adam.betas({0.5, 0.999});
  s.optimizers.push_back({"adam", std::make_unique<torch::optim::Adam>(m.net->parameters(), adam), LrSchedule(lr)});
  add_stage(std::move(s));
  register_hook(std::make_shared<LRHook>());
  register_hook(std::make_shared<LoggingHook>(o.log_period));
  register_hook(std::make_shared<CheckpointHook>(o.checkpoint_period));
  if (progress) register_hook(std::make_shared<ProgressBarHook>(o.log_period));
}

SynthNetTrainer::~SynthNetTrainer() = default;

int64_t SynthNetTrainer::num_images() const { return static_cast<int64_t>(impl_->examples.size()); }

std::map<std::string, torch::nn::Module*> SynthNetTrainer::checkpoint_modules() { return {{kModule, impl_->net.get()}}; }

void SynthNetTrainer::save_extra_state(CheckpointState& s) {
  std::ostringstream os;
  os << impl_->rng;
  s.rng.mt19937_64 = os.str();
}

void SynthNetTrainer::load_extra_state(const CheckpointState& s) {
  std::istringstream is(s.rng.mt19937_64);
  is >> impl_->rng;
}

std::map<std::string, double> SynthNetTrainer::run_step() {
  Impl& m = *impl_;
  m.net->train();
  std::vector<at::Tensor> inputs, targets, weights;
  for (int b = 0; b < m.o.batch; ++b) {
    Example e = m.examples[uniform_index(m.rng, m.examples.size())];
    if (uniform01(m.rng) < 0.5) {
      cv::Mat f;
      cv::flip(e.image, f, 1);
      e.image = f;
      e.labels = render::flip_parsing(e.labels);
    }
    if (m.o.task == SynthTask::kParsing) {
      const cv::Mat c = e.image.clone();
      inputs.push_back(nn::bisenet_input_from_bgr(at::from_blob(c.data, {1, c.rows, c.cols, 3}, at::kByte))[0]);
      targets.push_back(at::from_blob(e.labels.clone().data, {e.labels.rows, e.labels.cols}, at::kByte).to(at::kLong));
    } else if (m.o.task == SynthTask::kComplement) {
      const cv::Mat face = render_like(e);
      cv::Mat holes;
      const cv::Mat scan = synth::blank_eyes_and_mouth(face, e.labels, &holes);
      inputs.push_back(at::cat({image_tensor(scan), mask_tensor(holes)}, 0));
      targets.push_back(image_tensor(face));
      weights.push_back(mask_tensor(holes));
    } else {
      cv::Mat region, defective;
      inpaint_example(e, m.rng, &region, &defective);
      inputs.push_back(at::cat({mask_tensor(region), image_tensor(defective)}, 0));
      targets.push_back(image_tensor(e.image));
      weights.push_back(mask_tensor(region));
    }
  }
  const at::Tensor x = at::stack(inputs).to(m.device), y = at::stack(targets).to(m.device);
  torch::optim::Optimizer& opt = *stage().optimizers[0].optimizer;
  opt.zero_grad();
  std::map<std::string, double> losses;
  at::Tensor loss;
  if (m.o.task == SynthTask::kParsing) {
    const std::vector<at::Tensor> out = std::dynamic_pointer_cast<nn::BiSeNetImpl>(m.net)->forward(x);
    const at::Tensor main = at::nll_loss2d(at::log_softmax(out[0], 1), y);
    loss = main + at::nll_loss2d(at::log_softmax(out[1], 1), y) + at::nll_loss2d(at::log_softmax(out[2], 1), y);
    losses["ce"] = main.item<double>();
    losses["pixel_acc"] = out[0].argmax(1).eq(y).to(at::kFloat).mean().item<double>();
  } else {
    const at::Tensor w = at::stack(weights).to(m.device);
    const at::Tensor out = m.forward_generator(x), err = (out - y).abs();
    const at::Tensor region_l1 = (err * w).sum() / (w.sum() * 3).clamp_min(1.0);
    if (m.o.task == SynthTask::kComplement) {
      loss = err.mean() + region_l1;
      losses["l1"] = err.mean().item<double>();
      losses["holes_l1"] = region_l1.item<double>();
    } else {
      loss = region_l1;
      losses["region_l1"] = region_l1.item<double>();
    }
  }
  loss.backward();
  opt.step();
  losses["loss"] = loss.item<double>();
  return losses;
}

// --- inference --------------------------------------------------------------

struct SynthNet::Impl {
  SynthNetOptions o;
  std::shared_ptr<torch::nn::Module> net;
  at::Device device{at::kCPU};

  // The generator's output for a 4-channel input at the net's resolution.
  // `mask` is the network's input mask (default: `apply`); the result is
  // applied where `apply` is set.
  cv::Mat correct(const cv::Mat& image, const cv::Mat& apply, bool mask_first, cv::Mat mask = cv::Mat()) const {
    if (mask.empty()) mask = apply;
    const int R = o.resolution;
    const cv::Mat img = render::resize_square(image, R, render::ResizeMode::kImage);
    const cv::Mat msk = render::resize_square(mask, R, render::ResizeMode::kLabels);
    const at::Tensor x = mask_first ? at::cat({mask_tensor(msk), image_tensor(img)}, 0)
                                    : at::cat({image_tensor(img), mask_tensor(msk)}, 0);
    at::NoGradGuard no_grad;
    net->eval();
    const at::Tensor y = std::dynamic_pointer_cast<nn::GlobalGeneratorImpl>(net)->forward(x.unsqueeze(0).to(device))[0];
    cv::Mat low = float_image(y), base;
    img.convertTo(base, CV_32FC3);
    const cv::Mat up = render::resize_square(cv::Mat(low - base), image.rows, render::ResizeMode::kImage);
    cv::Mat full;
    image.convertTo(full, CV_32FC3);
    full += up;
    cv::Mat out8;
    full.convertTo(out8, CV_8UC3);  // saturates
    cv::Mat result = image.clone();
    out8.copyTo(result, apply);
    return result;
  }
};

SynthNet::SynthNet() : impl_(std::make_unique<Impl>()) {}
SynthNet::~SynthNet() = default;
SynthNet::SynthNet(SynthNet&&) noexcept = default;

SynthNet SynthNet::load(const std::string& given, const std::string& device) {
  // A run folder, its checkpoints folder or their `last` file name the newest checkpoint.
  std::string path;
  try {
    path = resolve_checkpoint_path(given);
  } catch (const Error&) {
    throw Error(given + ": checkpoint not found");
  }
  if (!fs::is_regular_file(path)) throw Error(path + ": checkpoint not found");
  const CheckpointFile file(path);  // read once for the config and the weights
  const CheckpointState state = file.state();
  SynthNet s;
  s.impl_->o = synth_net_options_from_yaml(state.config_yaml, path);
  s.impl_->device = device_of(device);
  s.impl_->net = make_synth_net(s.impl_->o);
  const WeightsLoadReport r = file.load_weights_only({{kModule, s.impl_->net.get()}});
  if (!r.missing.empty()) throw Error(path + ": the checkpoint lacks " + std::to_string(r.missing.size()) + " weights of the " +
                                      to_string(s.impl_->o.task) + " network, e.g. " + r.missing.front());
  s.impl_->net->to(s.impl_->device);
  s.impl_->net->eval();
  return s;
}

SynthTask SynthNet::task() const { return impl_->o.task; }
const SynthNetOptions& SynthNet::options() const { return impl_->o; }

cv::Mat SynthNet::parse(const cv::Mat& image) const {
  if (impl_->o.task != SynthTask::kParsing) throw Error("SynthNet::parse: the network is a " + to_string(impl_->o.task) + " network");
  if (image.type() != CV_8UC3 || image.rows != image.cols) throw Error("SynthNet::parse: expected a square CV_8UC3 image");
  const cv::Mat img = render::resize_square(image, impl_->o.resolution, render::ResizeMode::kImage).clone();
  at::NoGradGuard no_grad;
  const at::Tensor x = nn::bisenet_input_from_bgr(at::from_blob(img.data, {1, img.rows, img.cols, 3}, at::kByte));
  const at::Tensor logits = std::dynamic_pointer_cast<nn::BiSeNetImpl>(impl_->net)->forward(x.to(impl_->device))[0];
  const at::Tensor labels = logits.argmax(1)[0].to(at::kByte).to(at::kCPU).contiguous();
  const cv::Mat low(img.rows, img.cols, CV_8U, labels.data_ptr<uint8_t>());
  return render::resize_square(low.clone(), image.rows, render::ResizeMode::kLabels);
}

cv::Mat SynthNet::complement(const cv::Mat& face, const cv::Mat& holes) const {
  if (impl_->o.task != SynthTask::kComplement)
    throw Error("SynthNet::complement: the network is a " + to_string(impl_->o.task) + " network");
  return impl_->correct(face, holes, false);
}

cv::Mat SynthNet::inpaint(const cv::Mat& face, const cv::Mat& region) const {
  if (impl_->o.task != SynthTask::kInpaint)
    throw Error("SynthNet::inpaint: the network is a " + to_string(impl_->o.task) + " network");
  if (face.type() != CV_8UC3 || region.type() != CV_8U || face.size() != region.size())
    throw Error("SynthNet::inpaint: expected a CV_8UC3 face and a CV_8U region of one size");
  // Where the face may change: M's border band and M's pixels near holes of
  // the render (black); elsewhere on M the render is complete and is kept.
  const int band = std::max(3, face.cols / 32);
  cv::Mat inner, empty, near_empty, changeable;
  cv::erode(region, inner, cv::getStructuringElement(cv::MORPH_ELLIPSE, {2 * band + 1, 2 * band + 1}));
  cv::Mat gray;
  cv::cvtColor(face, gray, cv::COLOR_BGR2GRAY);
  empty = (gray == 0) & region;
  cv::dilate(empty, near_empty, cv::getStructuringElement(cv::MORPH_ELLIPSE, {2 * band + 1, 2 * band + 1}));
  changeable = ((region & ~inner) | near_empty) & region;
  return impl_->correct(face, changeable, true, region);
}

std::vector<std::string> import_bisenet_state_dict(const std::string& pth, const std::string& out_checkpoint, int resolution) {
  const auto given = read_torch_state_dict(pth);
  SynthNetOptions o;
  o.task = SynthTask::kParsing;
  o.resolution = resolution;
  o.data = "imported from " + pth;
  rafare::validate(o);
  auto net = make_synth_net(o);
  std::map<std::string, at::Tensor> ours;
  for (const auto& p : net->named_parameters()) ours.emplace(p.key(), p.value());
  for (const auto& b : net->named_buffers()) ours.emplace(b.key(), b.value());
  std::set<std::string> seen;
  std::vector<std::string> loaded;
  {
    at::NoGradGuard no_grad;
    for (const auto& [k, t] : given) {
      auto it = ours.find(k);
      if (it == ours.end()) throw Error(pth + ": key '" + k + "' is not a BiSeNet key (expected face-parsing.PyTorch's names)");
      if (it->second.sizes() != t.sizes())
        throw Error(pth + ": '" + k + "' has shape " + c10::str(t.sizes()) + ", BiSeNet's is " + c10::str(it->second.sizes()));
      it->second.copy_(t.to(it->second.scalar_type()));
      seen.insert(k);
      loaded.push_back(k);
    }
  }
  for (const auto& [k, t] : ours)
    if (!seen.count(k)) throw Error(pth + ": BiSeNet's key '" + k + "' is missing from the file");
  const fs::path out(out_checkpoint);
  const fs::path scratch = (out.parent_path().empty() ? fs::path(".") : out.parent_path()) / ("." + out.filename().string() + ".import.tmp");
  std::error_code ec;
  fs::remove_all(scratch, ec);
  Checkpoint ck;
  ck.state.stage = "import";
  ck.state.config_yaml = to_yaml(o);
  ck.state.metadata["imported_from"] = fs::absolute(pth).lexically_normal().string();
  ck.state.metadata["import_map"] = std::string("bisenet");
  ck.modules[kModule] = net.get();
  try {
    const std::string written = CheckpointManager(scratch.string(), 0).save(ck);
    fs::rename(written, out);
  } catch (...) {
    fs::remove_all(scratch, ec);
    throw;
  }
  fs::remove_all(scratch, ec);
  return loaded;
}

synth::SynthesisStages synthesis_stages(const std::string& parser, const std::string& complement,
                                        const std::string& inpaint, const std::string& device) {
  synth::SynthesisStages s;
  auto load = [&](const std::string& path, SynthTask want, const char* flag) {
    auto net = std::make_shared<SynthNet>(SynthNet::load(path, device));
    if (net->task() != want)
      throw Error(std::string(flag) + ": '" + path + "' is a " + to_string(net->task()) + " network, expected a " +
                  to_string(want) + " network");
    return net;
  };
  if (!parser.empty()) {
    auto n = load(parser, SynthTask::kParsing, "--parser");
    s.parse = [n](const cv::Mat& image) { return n->parse(image); };
  }
  if (!complement.empty()) {
    auto n = load(complement, SynthTask::kComplement, "--complement");
    s.complement = [n](const cv::Mat& f, const cv::Mat& h) { return n->complement(f, h); };
  }
  if (!inpaint.empty()) {
    auto n = load(inpaint, SynthTask::kInpaint, "--inpaint");
    s.inpaint = [n](const cv::Mat& f, const cv::Mat& r) { return n->inpaint(f, r); };
  }
  return s;
}

}  // namespace rafare
