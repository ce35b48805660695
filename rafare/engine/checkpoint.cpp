#include "rafare/engine/checkpoint.h"

#include <ATen/CPUGeneratorImpl.h>
#include <ATen/Context.h>
#include <ATen/ops/from_blob.h>
#include <torch/nn/module.h>
#include <torch/optim/optimizer.h>
#include <torch/serialize.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <mutex>
#include <regex>
#include <set>
#include <sstream>

#include "rafare/core/atomic_file.h"
#include "rafare/engine/pickle_file.h"
#include "rafare/core/error.h"

namespace fs = std::filesystem;

namespace rafare {
namespace {

constexpr const char* kFormat = "rafare.checkpoint";
constexpr int64_t kVersion = 1;
const std::regex kFileRegex("ckpt_[0-9]{10}_[A-Za-z0-9_]*\\.pt");

using GenericDict = c10::impl::GenericDict;

GenericDict new_dict() { return GenericDict(c10::StringType::get(), c10::AnyType::get()); }

std::string shape_text(at::IntArrayRef s) {
  std::string t = "[";
  for (size_t i = 0; i < s.size(); ++i) t += (i ? ", " : "") + std::to_string(s[i]);
  return t + "]";
}

std::string first_line(const std::string& s) { return s.substr(0, s.find('\n')); }

// Parameters then buffers, recursively, with their dotted state-dict keys.
std::vector<std::pair<std::string, at::Tensor>> state_entries(const torch::nn::Module& m) {
  std::vector<std::pair<std::string, at::Tensor>> out;
  for (const auto& p : m.named_parameters(true))
    if (p.value().defined()) out.emplace_back(p.key(), p.value());
  for (const auto& b : m.named_buffers(true))
    if (b.value().defined()) out.emplace_back(b.key(), b.value());
  return out;
}



// --- reading ---------------------------------------------------------------

std::atomic<int64_t> files_read_count{0};

struct FileReader {
  std::string path;
  GenericDict root = new_dict();

  explicit FileReader(const std::string& p) : path(p) {
    if (!fs::is_regular_file(path)) throw Error("checkpoint '" + path + "' does not exist or is not a file");
    // Streamed (pickle_file.h): a 4.6 GB checkpoint costs its tensors, not
    // three copies of its bytes.
    c10::IValue v;
    files_read_count.fetch_add(1, std::memory_order_relaxed);
    try {
      v = read_pickle_file(path);
    } catch (const Error& e) {
      throw Error("checkpoint " + std::string(e.what()));
    }
    if (!v.isGenericDict()) throw Error("'" + path + "' is not a rafare checkpoint (its top level is not a dict)");
    root = v.toGenericDict();
    auto f = root.find("format");
    if (f == root.end() || !f->value().isString() || f->value().toStringRef() != kFormat)
      throw Error("'" + path + "' is not a rafare checkpoint (no format '" + kFormat + "')");
    const int64_t version = get("version").toInt();
    if (version != kVersion)
      throw Error("checkpoint '" + path + "' has format version " + std::to_string(version) + "; this build reads " +
                  std::to_string(kVersion));
  }

  c10::IValue get(const std::string& key) const { return get(root, key, key); }
  c10::IValue get(const GenericDict& d, const std::string& key, const std::string& where) const {
    auto it = d.find(key);
    if (it == d.end()) throw Error("checkpoint '" + path + "' lacks '" + where + "' (corrupt or from another program)");
    return it->value();
  }
  GenericDict dict(const std::string& key) const {
    c10::IValue v = get(key);
    if (!v.isGenericDict()) throw Error("checkpoint '" + path + "': '" + key + "' is not a dict");
    return v.toGenericDict();
  }

  CheckpointState state() const {
    CheckpointState s;
    try {
      s.stage = get("stage").toStringRef();
      s.stage_index = get("stage_index").toInt();
      s.epoch = get("epoch").toInt();
      s.iteration = get("iteration").toInt();
      s.stage_iteration = get("stage_iteration").toInt();
      s.seed = static_cast<uint64_t>(get("seed").toInt());
      s.config_yaml = get("config_yaml").toStringRef();
      const GenericDict rng = dict("rng");
      s.rng.torch_cpu = get(rng, "torch_cpu", "rng.torch_cpu").toTensor();
      for (const c10::IValue& t : get(rng, "cuda", "rng.cuda").toListRef()) s.rng.cuda.push_back(t.toTensor());
      s.rng.mt19937_64 = get(rng, "mt19937_64", "rng.mt19937_64").toStringRef();
      const GenericDict data = dict("data");
      s.data.epoch = get(data, "epoch", "data.epoch").toInt();
      s.data.position = get(data, "position", "data.position").toInt();
      for (const auto& e : dict("schedules")) {
        auto& m = s.schedules[e.key().toStringRef()];
        for (const auto& kv : e.value().toGenericDict()) m[kv.key().toStringRef()] = kv.value().toDouble();
      }
      for (const auto& e : dict("metadata")) {
        const c10::IValue& v = e.value();
        MetadataValue mv;
        if (v.isBool()) mv = v.toBool();
        else if (v.isInt()) mv = v.toInt();
        else if (v.isDouble()) mv = v.toDouble();
        else mv = v.toStringRef();
        s.metadata[e.key().toStringRef()] = mv;
      }
    } catch (const c10::Error& e) {  // a value of the wrong type
      throw Error("checkpoint '" + path + "' has a malformed state: " + first_line(e.what()));
    }
    return s;
  }
};

// Checks `saved` against the module's tensors and, with `copy`, copies it in.
// Strict: missing/unexpected keys are errors; non-strict: they are reported.
// Shape mismatches are always errors.
void load_module(const std::string& path, const std::string& name, const GenericDict& saved,
                 torch::nn::Module& module, bool strict, bool copy, WeightsLoadReport& report) {
  std::set<std::string> seen;
  torch::NoGradGuard no_grad;
  for (auto& [key, tensor] : state_entries(module)) {
    const std::string full = name + "." + key;
    auto it = saved.find(key);
    if (it == saved.end()) {
      if (strict) throw Error("checkpoint '" + path + "' lacks '" + full + "' of module '" + name + "'");
      report.missing.push_back(full);
      continue;
    }
    seen.insert(key);
    const at::Tensor src = it->value().toTensor();
    if (src.sizes() != tensor.sizes())
      throw Error("checkpoint '" + path + "' does not fit the model: '" + full + "' has shape " +
                  shape_text(src.sizes()) + " in the checkpoint and " + shape_text(tensor.sizes()) +
                  " in the model (a checkpoint of another architecture?)");
    if (copy) tensor.copy_(src);
    report.loaded.push_back(full);
  }
  for (const auto& e : saved) {
    const std::string& key = e.key().toStringRef();
    if (seen.count(key)) continue;
    if (strict)
      throw Error("checkpoint '" + path + "' has '" + name + "." + key + "', which module '" + name + "' lacks");
    report.unexpected.push_back(name + "." + key);
  }
}

std::string sanitize(const std::string& stage) {
  std::string s;
  for (char c : stage) s += (std::isalnum(static_cast<unsigned char>(c)) || c == '_') ? c : '_';
  return s;
}

}  // namespace

RngState capture_torch_rng() {
  RngState s;
  {
    auto gen = at::detail::getDefaultCPUGenerator();
    std::lock_guard<std::mutex> lock(gen.mutex());
    s.torch_cpu = gen.get_state();
  }
  if (at::hasCUDA()) {
    for (int64_t i = 0; i < static_cast<int64_t>(at::getNumGPUs()); ++i) {
      auto gen = at::globalContext().defaultGenerator(c10::Device(c10::kCUDA, static_cast<c10::DeviceIndex>(i)));
      std::lock_guard<std::mutex> lock(gen.mutex());
      s.cuda.push_back(gen.get_state());
    }
  }
  return s;
}

void restore_torch_rng(const RngState& s) {
  if (s.torch_cpu.defined()) {
    auto gen = at::detail::getDefaultCPUGenerator();
    std::lock_guard<std::mutex> lock(gen.mutex());
    gen.set_state(s.torch_cpu);
  }
  if (s.cuda.empty()) return;
  const size_t have = at::hasCUDA() ? at::getNumGPUs() : 0;
  if (s.cuda.size() > have)
    throw Error("the checkpoint holds RNG states of " + std::to_string(s.cuda.size()) +
                " CUDA devices; this machine has " + std::to_string(have));
  for (size_t i = 0; i < s.cuda.size(); ++i) {
    auto gen = at::globalContext().defaultGenerator(c10::Device(c10::kCUDA, static_cast<c10::DeviceIndex>(i)));
    std::lock_guard<std::mutex> lock(gen.mutex());
    gen.set_state(s.cuda[i]);
  }
}

CheckpointManager::CheckpointManager(std::string dir, int64_t keep_last)
    : dir_(std::move(dir)), keep_last_(keep_last) {
  if (keep_last_ < 0) throw Error("keep_last = " + std::to_string(keep_last_) + ", expected >= 0 (0 keeps all)");
}

std::string CheckpointManager::save(const Checkpoint& ck) {
  const CheckpointState& s = ck.state;
  GenericDict root = new_dict();
  root.insert("format", std::string(kFormat));
  root.insert("version", kVersion);
  root.insert("stage", s.stage);
  root.insert("stage_index", s.stage_index);
  root.insert("epoch", s.epoch);
  root.insert("iteration", s.iteration);
  root.insert("stage_iteration", s.stage_iteration);
  root.insert("seed", static_cast<int64_t>(s.seed));
  root.insert("config_yaml", s.config_yaml);

  GenericDict rng = new_dict();
  rng.insert("torch_cpu", s.rng.torch_cpu.defined() ? s.rng.torch_cpu : at::empty({0}, at::kByte));
  c10::List<at::Tensor> cuda;
  for (const auto& t : s.rng.cuda) cuda.push_back(t.to(at::kCPU));
  rng.insert("cuda", cuda);
  rng.insert("mt19937_64", s.rng.mt19937_64);
  root.insert("rng", rng);

  GenericDict data = new_dict();
  data.insert("epoch", s.data.epoch);
  data.insert("position", s.data.position);
  root.insert("data", data);

  GenericDict modules = new_dict();
  for (const auto& [name, m] : ck.modules) {
    c10::Dict<std::string, at::Tensor> sd;
    // pickle_save below copies the values into the file's bytes at once, so
    // the live tensors serve (no clone: that would hold every weight twice);
    // contiguous() keeps a view from dragging its whole storage along.
    for (const auto& [key, t] : state_entries(*m)) sd.insert(key, t.detach().to(at::kCPU).contiguous());
    modules.insert(name, sd);
  }
  root.insert("modules", modules);

  GenericDict optimizers = new_dict();
  for (const auto& [name, opt] : ck.optimizers) {
    torch::serialize::OutputArchive archive;
    opt->save(archive);
    // Straight into a growing byte tensor: a stringstream, its str() copy and
    // the tensor would hold the optimizer state three times (Adam's is twice
    // the parameters: gigabytes for the pix2pixHD nets).
    auto buffer = std::make_shared<std::vector<uint8_t>>();
    // Reserved up front (3x the parameters: Adam with amsgrad's state, which
    // covers RMSprop's): a growing vector would hold its old and new blocks
    // at each reallocation. Pages never written are never resident.
    size_t param_bytes = 0;
    for (const auto& g : opt->param_groups())
      for (const auto& p : g.params()) param_bytes += p.numel() * p.element_size();
    buffer->reserve(3 * param_bytes + (1u << 20));
    archive.save_to([&](const void* data, size_t n) -> size_t {
      const auto* p = static_cast<const uint8_t*>(data);
      buffer->insert(buffer->end(), p, p + n);
      return n;
    });
    std::vector<uint8_t>* raw = buffer.get();
    optimizers.insert(name, at::from_blob(raw->data(), {static_cast<int64_t>(raw->size())},
                                          [buffer](void*) mutable { buffer.reset(); }, at::kByte));
  }
  root.insert("optimizers", optimizers);

  GenericDict schedules = new_dict();
  for (const auto& [name, kv] : s.schedules) {
    c10::Dict<std::string, double> d;
    for (const auto& [k, v] : kv) d.insert(k, v);
    schedules.insert(name, d);
  }
  root.insert("schedules", schedules);

  GenericDict metadata = new_dict();
  for (const auto& [k, v] : s.metadata) std::visit([&](const auto& x) { metadata.insert(k, x); }, v);
  root.insert("metadata", metadata);


  std::error_code ec;
  fs::create_directories(dir_, ec);
  if (!fs::is_directory(dir_)) throw Error("cannot create checkpoint folder '" + dir_ + "': " + ec.message());
  char name_buf[32];
  std::snprintf(name_buf, sizeof(name_buf), "ckpt_%010lld_", static_cast<long long>(s.iteration));
  const std::string file = name_buf + sanitize(s.stage) + ".pt";
  const std::string path = (fs::path(dir_) / file).string();

  try {
    write_pickle_file(path, root, "checkpoint", [&] {
      if (fault_) fault_("temp_written");
    });
  } catch (const Error& e) {
    throw Error(std::string(e.what()) + "; the previous checkpoints and 'last' are unchanged");
  }
  if (fault_) fault_("renamed");
  write_file_atomically((fs::path(dir_) / "last").string(), file + "\n");

  if (keep_last_ > 0) {
    std::vector<std::string> files = list();
    files.erase(std::remove(files.begin(), files.end(), path), files.end());
    // The new file counts as the newest whatever its name sorts as (a run
    // resumed from an older checkpoint starts a new newest).
    const size_t keep_others = static_cast<size_t>(keep_last_ - 1);
    if (files.size() > keep_others)
      for (size_t i = 0; i + keep_others < files.size(); ++i) fs::remove(files[i], ec);
  }
  return path;
}

std::vector<std::string> CheckpointManager::list() const {
  std::vector<std::string> files;
  std::error_code ec;
  if (!fs::is_directory(dir_)) return files;
  for (const auto& e : fs::directory_iterator(dir_, ec))
    if (e.is_regular_file() && std::regex_match(e.path().filename().string(), kFileRegex))
      files.push_back(e.path().string());
  std::sort(files.begin(), files.end());
  return files;
}

std::optional<std::string> CheckpointManager::last() const {
  const fs::path pointer = fs::path(dir_) / "last";
  if (!fs::exists(pointer)) return std::nullopt;
  std::string name = read_file(pointer.string());
  while (!name.empty() && (name.back() == '\n' || name.back() == '\r' || name.back() == ' ')) name.pop_back();
  const std::string path = (fs::path(dir_) / name).string();
  if (name.empty() || !fs::is_regular_file(path))
    throw Error("'" + pointer.string() + "' names '" + name + "', which is not a file in '" + dir_ + "'");
  return path;
}

std::string resolve_checkpoint_path(const std::string& given) {
  const fs::path p(given);
  if (fs::is_directory(p)) {
    const fs::path dir = fs::is_directory(p / "checkpoints") ? p / "checkpoints" : p;
    auto l = CheckpointManager(dir.string()).last();
    if (!l)
      throw Error("'" + given + "' is a folder without a checkpoint: '" + (dir / "last").string() +
                  "' does not exist (expected a checkpoint file, a `last` pointer, a checkpoints/ folder or a run "
                  "folder)");
    return *l;
  }
  if (p.filename() == "last" && fs::is_regular_file(p)) {
    auto l = CheckpointManager(p.parent_path().string()).last();
    return *l;
  }
  if (!fs::exists(p)) throw Error("checkpoint '" + given + "' does not exist");
  return given;
}

std::string CheckpointManager::resolve(const std::string& path) const {
  if (!path.empty() && path != "last") return path;
  auto l = last();
  if (!l) throw Error("no checkpoint to resume from: '" + (fs::path(dir_) / "last").string() + "' does not exist");
  return *l;
}

struct CheckpointFile::Impl {
  explicit Impl(const std::string& path) : reader(path) {}
  FileReader reader;
};

CheckpointFile::CheckpointFile(const std::string& path) : impl_(std::make_unique<Impl>(path)) {}
CheckpointFile::~CheckpointFile() = default;
CheckpointFile::CheckpointFile(CheckpointFile&&) noexcept = default;
CheckpointFile& CheckpointFile::operator=(CheckpointFile&&) noexcept = default;

const std::string& CheckpointFile::path() const { return impl_->reader.path; }
CheckpointState CheckpointFile::state() const { return impl_->reader.state(); }
int64_t CheckpointFile::files_read() { return files_read_count.load(std::memory_order_relaxed); }

std::vector<std::string> CheckpointFile::module_names() const {
  std::vector<std::string> names;
  for (const auto& e : impl_->reader.dict("modules")) names.push_back(e.key().toStringRef());
  return names;
}

std::vector<std::pair<std::string, at::Tensor>> CheckpointFile::module_state(const std::string& name) const {
  const std::string& path = impl_->reader.path;
  const GenericDict modules = impl_->reader.dict("modules");
  auto it = modules.find(name);
  if (it == modules.end()) throw Error("checkpoint '" + path + "' has no module '" + name + "'");
  if (!it->value().isGenericDict()) throw Error("checkpoint '" + path + "': module '" + name + "' is not a dict");
  std::vector<std::pair<std::string, at::Tensor>> out;
  for (const auto& e : it->value().toGenericDict()) {
    if (!e.key().isString()) throw Error("checkpoint '" + path + "': module '" + name + "' has a key that is not a string");
    if (!e.value().isTensor())
      throw Error("checkpoint '" + path + "': '" + name + "." + e.key().toStringRef() + "' is not a tensor (" +
                  e.value().tagKind() + ")");
    out.emplace_back(e.key().toStringRef(), e.value().toTensor());
  }
  return out;
}

std::string CheckpointManager::load(const std::string& path_or_last, Checkpoint& target) const {
  CheckpointFile file(resolve(path_or_last));
  load(file, target);
  return file.path();
}

void CheckpointManager::load(CheckpointFile& file, Checkpoint& target) const {
  const FileReader& r = file.impl_->reader;
  const std::string& path = r.path;
  CheckpointState state = r.state();

  GenericDict modules = r.dict("modules");
  for (const auto& e : modules)
    if (!target.modules.count(e.key().toStringRef()))
      throw Error("checkpoint '" + path + "' has module '" + e.key().toStringRef() + "', which the trainer lacks");
  // Everything is checked before anything is copied, so a checkpoint that
  // does not fit leaves the modules as they were.
  for (bool copy : {false, true})
    for (const auto& [name, m] : target.modules) {
      auto it = modules.find(name);
      if (it == modules.end()) throw Error("checkpoint '" + path + "' has no module '" + name + "'");
      WeightsLoadReport unused;
      load_module(path, name, it->value().toGenericDict(), *m, /*strict=*/true, copy, unused);
    }
  // Each part is dropped from the file's dict once it is in place, so that
  // the peak stays near the checkpoint's size on top of the model.
  modules.clear();

  GenericDict optimizers = r.dict("optimizers");
  for (const auto& e : optimizers)
    if (!target.optimizers.count(e.key().toStringRef()))
      throw Error("checkpoint '" + path + "' has optimizer '" + e.key().toStringRef() + "', which the trainer lacks");
  for (const auto& [name, opt] : target.optimizers) {
    auto it = optimizers.find(name);
    if (it == optimizers.end()) throw Error("checkpoint '" + path + "' has no optimizer '" + name + "'");
    // The archive is read in place from the file's uint8 tensor (no copy);
    // the optimizer's state then holds the tensors the archive made.
    const at::Tensor bytes = it->value().toTensor().contiguous();
    c10::optional<c10::Device> device;
    for (const auto& g : opt->param_groups())
      if (!g.params().empty()) {
        device = g.params().front().device();
        break;
      }
    try {
      torch::serialize::InputArchive archive;
      archive.load_from(static_cast<const char*>(bytes.data_ptr()), static_cast<size_t>(bytes.numel()), device);
      opt->load(archive);
    } catch (const c10::Error& e) {
      throw Error("checkpoint '" + path + "': optimizer '" + name +
                  "' does not fit (different parameters or optimizer type?): " + first_line(e.what()));
    }
    (void)optimizers.erase(name);
  }
  target.state = std::move(state);
}

CheckpointState read_checkpoint_state(const std::string& path) { return CheckpointFile(path).state(); }

std::vector<std::string> checkpoint_module_names(const std::string& path) {
  std::vector<std::string> names = CheckpointFile(resolve_checkpoint_path(path)).module_names();
  std::sort(names.begin(), names.end());
  return names;
}

WeightsLoadReport load_weights_only(const std::string& path,
                                    const std::map<std::string, torch::nn::Module*>& targets) {
  return CheckpointFile(resolve_checkpoint_path(path)).load_weights_only(targets);
}

WeightsLoadReport CheckpointFile::load_weights_only(const std::map<std::string, torch::nn::Module*>& targets) const {
  const std::string& path = impl_->reader.path;
  const GenericDict modules = impl_->reader.dict("modules");
  WeightsLoadReport report;
  for (bool copy : {false, true}) {  // check every shape before changing anything
    report = {};
    for (const auto& [name, m] : targets) {
      auto it = modules.find(name);
      if (it == modules.end()) {
        for (const auto& [key, t] : state_entries(*m)) report.missing.push_back(name + "." + key);
        continue;
      }
      load_module(path, name, it->value().toGenericDict(), *m, /*strict=*/false, copy, report);
    }
  }
  for (const auto& e : modules) {
    const std::string& name = e.key().toStringRef();
    if (targets.count(name)) continue;
    for (const auto& kv : e.value().toGenericDict()) report.unexpected.push_back(name + "." + kv.key().toStringRef());
  }
  return report;
}

}  // namespace rafare
