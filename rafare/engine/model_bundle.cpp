#include "rafare/engine/model_bundle.h"
#include "rafare/nn/vgg19.h"
#include "rafare/engine/synth_nets.h"

#include <stdlib.h>

#include <ATen/core/Dict.h>
#include <caffe2/serialize/inline_container.h>
#include <torch/csrc/jit/serialization/pickle.h>
#include <torch/nn/module.h>
#include <torch/types.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <map>
#include <optional>
#include <set>
#include <sstream>

#include "rafare/core/atomic_file.h"
#include "rafare/engine/pickle_file.h"
#include "rafare/core/config.h"
#include "rafare/core/error.h"
#include "rafare/core/rafare_schema.h"
#include "rafare/engine/checkpoint.h"
#include "rafare/engine/model_config.h"
#include "rafare/models/released_keys.h"
#include "rafare/models/sdf_nets.h"
#include "rafare/nn/pix2pixhd.h"

namespace fs = std::filesystem;

namespace rafare {
namespace {

using Entries = std::vector<std::pair<std::string, at::Tensor>>;

std::string shape_text(at::IntArrayRef s) {
  std::string t = "[";
  for (size_t i = 0; i < s.size(); ++i) t += (i ? ", " : "") + std::to_string(s[i]);
  return t + "]";
}

std::string first_line(const std::string& s) { return s.substr(0, s.find('\n')); }

bool starts_with(const std::string& s, const std::string& p) { return s.compare(0, p.size(), p) == 0; }

// Parameters then buffers, recursively (the checkpoint's order).
Entries state_entries(const torch::nn::Module& m) {
  Entries out;
  for (const auto& p : m.named_parameters(true))
    if (p.value().defined()) out.emplace_back(p.key(), p.value());
  for (const auto& b : m.named_buffers(true))
    if (b.value().defined()) out.emplace_back(b.key(), b.value());
  return out;
}

// A torch.save-compatible {key: tensor} dict, written atomically.
void write_state_dict(const std::string& path, const Entries& entries) {
  c10::Dict<std::string, at::Tensor> d;
  for (const auto& [k, t] : entries) d.insert(k, t.detach().to(at::kCPU).contiguous());
  write_pickle_file(path, c10::IValue(d));  // streamed: no copy of the file's bytes in memory
}

const std::set<std::string> kSdfModules{"base", "fine"};
const std::set<std::string> kNormalModules{"normal_front", "normal_back"};

// A global code (model.base.global_code) widens the head and adds keys the
// released PIFUNet does not have, so no released file is written for it.
bool has_global_code(const torch::nn::Module& net) {
  for (const auto& p : net.named_parameters())
    if (p.key().rfind("global_code.", 0) == 0) return true;
  return false;
}

// Copies `saved` into `module` if it holds exactly the module's keys with the
// same shapes; otherwise returns the first difference (nothing copied).
std::string load_exact(const Entries& saved, torch::nn::Module& module) {
  std::map<std::string, at::Tensor> given(saved.begin(), saved.end());
  const Entries ours = state_entries(module);
  std::set<std::string> our_keys;
  for (const auto& [k, t] : ours) {
    our_keys.insert(k);
    auto it = given.find(k);
    if (it == given.end()) return "the network has '" + k + "', the checkpoint does not";
    if (it->second.sizes() != t.sizes())
      return "'" + k + "' has shape " + shape_text(it->second.sizes()) + " in the checkpoint and " +
             shape_text(t.sizes()) + " in the network";
  }
  for (const auto& [k, t] : saved)
    if (!our_keys.count(k)) return "the checkpoint has '" + k + "', the network does not";
  torch::NoGradGuard no_grad;
  for (const auto& [k, t] : ours) t.copy_(given.at(k).to(t.device(), t.scalar_type()));
  return "";
}

}  // namespace

std::shared_ptr<torch::nn::Module> default_module_factory(const std::string& name, const Config& c) {
  if (!kSdfModules.count(name) && !kNormalModules.count(name)) return nullptr;
  const ModelConfig m = model_config_from(c);  // the trainer's own seam
  if (name == "base") {
    if (m.type == "occupancy") return models::OccupancyNet(m.occupancy).ptr();
    return models::BaseSdfNet(m.base).ptr();
  }
  if (name == "fine") return models::FineSdfNet(m.fine).ptr();
  return nn::LocalEnhancer(m.normal_net).ptr();
}

Config config_from_yaml_text(const std::string& yaml, const std::string& what) {
  ScratchDir dir((fs::temp_directory_path() / "config").string());
  const std::string file = (fs::path(dir.path()) / "config.yaml").string();
  write_file_atomically(file, yaml);
  try {
    return load_config(file, {}, rafare_schema());
  } catch (const Error& e) {
    throw Error(what + ": " + e.what());
  }
}

// --- export ------------------------------------------------------------------

ExportReport export_bundle(const std::string& checkpoint, const std::string& out_dir, const ExportOptions& options) {
  const CheckpointFile file(checkpoint);  // read once; checks the file, naming it
  const CheckpointState state = file.state();
  const std::vector<std::string> module_names = file.module_names();

  const ModuleFactory factory = options.factory ? options.factory : ModuleFactory(default_module_factory);
  std::optional<Config> config;
  std::string config_problem;
  if (state.config_yaml.empty()) {
    config_problem = "the checkpoint holds no resolved config to build the network from";
  } else {
    try {
      config = config_from_yaml_text(state.config_yaml, "the config of checkpoint '" + checkpoint + "'");
    } catch (const Error& e) {
      config_problem = e.what();
    }
  }

  // The bundle is written whole into a scratch folder and then put in place:
  // a failure (a full disk) leaves an earlier bundle at out_dir as it was.
  // An existing out_dir is replaced only when it is a bundle or empty.
  if (fs::exists(out_dir)) {
    if (!fs::is_directory(out_dir)) throw Error("bundle folder '" + out_dir + "' exists and is not a folder");
    if (!fs::exists(fs::path(out_dir) / "bundle.json") && !fs::is_empty(out_dir))
      throw Error("bundle folder '" + out_dir +
                  "' holds other files and no bundle (no bundle.json); export replaces a "
                  "bundle folder whole: give a new or empty folder");
  }
  const bool had_bundle = fs::exists(fs::path(out_dir) / "bundle.json");
  ScratchDir scratch(out_dir);
  const fs::path tmp(scratch.path());

  ExportReport report;
  try {
    nlohmann::json jmodules = nlohmann::json::array();
    for (const std::string& name : module_names) {
      if (starts_with(name, "disc_")) {
        report.skipped.push_back(name);
        continue;
      }
      const Entries saved = file.module_state(name);
      ExportedModule m;
      m.name = name;
      m.file = (fs::path(out_dir) / (name + ".pth")).string();
      m.tensors = static_cast<int64_t>(saved.size());
      for (const auto& kv : saved) m.elements += kv.second.numel();
      write_state_dict((tmp / (name + ".pth")).string(), saved);

      if (kSdfModules.count(name)) {
        std::shared_ptr<torch::nn::Module> net;
        if (config) {
          try {
            net = factory(name, *config);
            if (!net) m.released_note = "no network builder for '" + name + "'";
          } catch (const std::exception& ex) {
            m.released_note = "the network cannot be built from the checkpoint's config: " + first_line(ex.what());
          }
        } else {
          m.released_note = config_problem;
        }
        if (net) {
          const std::string diff = load_exact(saved, *net);
          if (!diff.empty()) {
            m.released_note = "the network built from the config does not match the checkpoint (" + diff + ")";
          } else if (has_global_code(*net)) {
            m.released_note = "model.base.global_code has no counterpart in the released code";
          } else {
            const models::NamedTensors released = models::to_released_state_dict(*net, models::ReleasedCode::kRafare);
            m.released_file = (fs::path(out_dir) / (name + ".released.pth")).string();
            m.released_tensors = static_cast<int64_t>(released.size());
            write_state_dict((tmp / (name + ".released.pth")).string(), Entries(released.begin(), released.end()));
            m.released_note = "RAFaRe PIFUNet model_state_dict keys (released_keys.h)";
          }
        }
        if (m.released_file.empty()) m.released_note = "no released file: " + m.released_note;
      } else if (kNormalModules.count(name)) {
        m.released_note = "pix2pixHD's keys are ours: " + name + ".pth is a latest_net_G.pth state dict";
      }
      nlohmann::json j{
          {"name", m.name},
          {"file", fs::path(m.file).filename().string()},
          {"tensors", m.tensors},
          {"elements", m.elements},
          {"released_file", m.released_file.empty() ? nlohmann::json(nullptr)
                                                    : nlohmann::json(fs::path(m.released_file).filename().string())},
          {"released_tensors", m.released_tensors},
          {"released_note", m.released_note}};
      jmodules.push_back(j);
      report.modules.push_back(std::move(m));
    }
    if (report.modules.empty())
      throw Error("checkpoint '" + checkpoint + "' has no module to export (only discriminators, or none)");

    write_file_atomically(
        (tmp / "model.yaml").string(),
        state.config_yaml.empty() ? std::string("# the checkpoint holds no resolved config\n") : state.config_yaml);
    nlohmann::json bundle{{"format", "rafare.bundle"},
                          {"version", 1},
                          {"source_checkpoint", fs::absolute(checkpoint).lexically_normal().string()},
                          {"stage", state.stage},
                          {"stage_index", state.stage_index},
                          {"epoch", state.epoch},
                          {"iteration", state.iteration},
                          {"config", "model.yaml"},
                          {"modules", jmodules},
                          {"skipped", report.skipped}};
    report.bundle_json = (fs::path(out_dir) / "bundle.json").string();
    write_file_atomically((tmp / "bundle.json").string(), bundle.dump(2) + "\n");
  } catch (const Error& e) {
    throw Error("writing bundle '" + out_dir + "' failed" +
                (had_bundle ? " (the bundle there is unchanged)" : " (nothing was left there)") + ": " + e.what());
  }
  scratch.commit();
  return report;
}

// --- import ------------------------------------------------------------------

const std::vector<std::string>& import_maps() {
  static const std::vector<std::string> maps{"rafare", "pix2pixhd", "bisenet", "vgg19"};
  return maps;
}

namespace {
// --- reading torch.save files ------------------------------------------------
// LibTorch's pickle_load turns every collections.OrderedDict into None (it
// expects one only as a tensor's backward hooks), so the OrderedDict that
// module.state_dict() returns cannot be read by it. This is a small unpickler
// of the subset torch.save writes (protocol 2, tensors as persistent ids to
// the zip's data/<key> records): dicts, OrderedDicts, lists, tuples, strings,
// numbers, tensors and parameters; any other object becomes an opaque value
// (so an optimizer state next to model_state_dict does not stop the read).

struct PyValue;
using Py = std::shared_ptr<PyValue>;
struct PyValue {
  enum Kind { kNone, kBool, kInt, kFloat, kStr, kTuple, kList, kDict, kTensor, kGlobal, kStorage, kMark, kOpaque };
  Kind kind = kNone;
  int64_t i = 0;
  double f = 0;
  std::string s;                      // str, or "module name" of a global
  std::vector<Py> items;              // tuple, list
  std::vector<std::pair<Py, Py>> dict;
  at::Tensor tensor;                  // tensor, or a storage's flat tensor
};

Py make(PyValue::Kind k) {
  auto v = std::make_shared<PyValue>();
  v->kind = k;
  return v;
}

at::ScalarType storage_dtype(const std::string& global) {
  static const std::map<std::string, at::ScalarType> types{
      {"FloatStorage", at::kFloat},   {"DoubleStorage", at::kDouble}, {"HalfStorage", at::kHalf},
      {"BFloat16Storage", at::kBFloat16}, {"LongStorage", at::kLong}, {"IntStorage", at::kInt},
      {"ShortStorage", at::kShort},   {"CharStorage", at::kChar},     {"ByteStorage", at::kByte},
      {"BoolStorage", at::kBool}};
  const std::string cls = global.substr(global.find(' ') + 1);
  auto it = types.find(cls);
  if (it == types.end()) throw Error("unsupported storage type '" + global + "'");
  return it->second;
}

class TorchFileReader {
 public:
  explicit TorchFileReader(const std::string& path) : reader_(path) {
    auto [ptr, size] = reader_.getRecord("data.pkl");
    const char* p = static_cast<const char*>(ptr.get());
    data_.assign(p, p + size);
  }

  Py load() {
    while (true) {
      const uint8_t op = byte();
      switch (op) {
        case 0x80: byte(); break;                          // PROTO
        case 0x95: skip(8); break;                         // FRAME
        case '.': return pop();                            // STOP
        case '(': stack_.push_back(make(PyValue::kMark)); break;
        case 'N': stack_.push_back(make(PyValue::kNone)); break;
        case 0x88: case 0x89: { auto v = make(PyValue::kBool); v->i = op == 0x88; stack_.push_back(v); break; }
        case 'K': push_int(byte()); break;
        case 'M': push_int(static_cast<int64_t>(le(2))); break;
        case 'J': push_int(static_cast<int32_t>(le(4))); break;
        case 0x8a: {                                       // LONG1
          const size_t n = byte();
          uint64_t u = le(n);
          int64_t x = static_cast<int64_t>(u);
          if (n > 0 && n < 8 && (u >> (8 * n - 1)) & 1) x -= int64_t{1} << (8 * n);
          push_int(x);
          break;
        }
        case 'G': {                                        // BINFLOAT, big endian
          uint64_t u = 0;
          for (int k = 0; k < 8; ++k) u = (u << 8) | byte();
          auto v = make(PyValue::kFloat);
          std::memcpy(&v->f, &u, 8);
          stack_.push_back(v);
          break;
        }
        case 'X': push_str(le(4)); break;                  // BINUNICODE
        case 0x8c: push_str(byte()); break;                // SHORT_BINUNICODE
        case 'T': push_str(le(4)); break;                  // BINSTRING
        case 'U': push_str(byte()); break;                 // SHORT_BINSTRING
        case 'B': push_str(le(4)); break;                  // BINBYTES (opaque enough)
        case 'C': push_str(byte()); break;                 // SHORT_BINBYTES
        case 'c': {                                        // GLOBAL
          auto v = make(PyValue::kGlobal);
          const std::string module = line();  // two statements: operand order is unspecified
          v->s = module + " " + line();
          stack_.push_back(v);
          break;
        }
        case 'q': memo_[byte()] = top(); break;
        case 'r': memo_[le(4)] = top(); break;
        case 0x94: memo_[memo_.size()] = top(); break;     // MEMOIZE
        case 'h': stack_.push_back(memo(byte())); break;
        case 'j': stack_.push_back(memo(le(4))); break;
        case ')': stack_.push_back(make(PyValue::kTuple)); break;
        case 0x85: case 0x86: case 0x87: {
          const size_t n = op - 0x84;
          auto v = make(PyValue::kTuple);
          v->items.assign(stack_.end() - static_cast<std::ptrdiff_t>(n), stack_.end());
          stack_.resize(stack_.size() - n);
          stack_.push_back(v);
          break;
        }
        case 't': { auto v = make(PyValue::kTuple); v->items = pop_mark(); stack_.push_back(v); break; }
        case ']': stack_.push_back(make(PyValue::kList)); break;
        case 'l': { auto v = make(PyValue::kList); v->items = pop_mark(); stack_.push_back(v); break; }
        case '}': stack_.push_back(make(PyValue::kDict)); break;
        case 'd': { auto v = make(PyValue::kDict); set_items(v, pop_mark()); stack_.push_back(v); break; }
        case 'a': { Py x = pop(); top()->items.push_back(x); break; }
        case 'e': { auto xs = pop_mark(); auto& l = top()->items; l.insert(l.end(), xs.begin(), xs.end()); break; }
        case 's': { Py v = pop(); Py k = pop(); top()->dict.emplace_back(k, v); break; }
        case 'u': { auto xs = pop_mark(); set_items(top(), xs); break; }
        case 'Q': stack_.push_back(persistent(pop())); break;
        case 'R': { Py args = pop(); Py fn = pop(); stack_.push_back(reduce(fn, args)); break; }
        case 0x81: { pop(); pop(); stack_.push_back(make(PyValue::kOpaque)); break; }  // NEWOBJ
        case 'b': pop(); break;                            // BUILD: state ignored (OrderedDict._metadata)
        case '0': pop(); break;
        case '2': stack_.push_back(top()); break;
        case '1': pop_mark(); break;
        default: {
          char hex[8];
          std::snprintf(hex, sizeof hex, "0x%02x", op);
          throw Error(std::string("unsupported pickle opcode ") + hex + " at byte " + std::to_string(pos_ - 1));
        }
      }
    }
  }

 private:
  uint8_t byte() {
    if (pos_ >= data_.size()) throw Error("data.pkl ends early");
    return static_cast<uint8_t>(data_[pos_++]);
  }
  void skip(size_t n) {
    for (size_t k = 0; k < n; ++k) byte();
  }
  uint64_t le(size_t n) {
    uint64_t u = 0;
    for (size_t k = 0; k < n; ++k) u |= static_cast<uint64_t>(byte()) << (8 * k);
    return u;
  }
  std::string line() {
    std::string s;
    for (char c; (c = static_cast<char>(byte())) != '\n';) s += c;
    return s;
  }
  void push_int(int64_t x) {
    auto v = make(PyValue::kInt);
    v->i = x;
    stack_.push_back(v);
  }
  void push_str(uint64_t n) {
    if (pos_ + n > data_.size()) throw Error("data.pkl ends early");
    auto v = make(PyValue::kStr);
    v->s.assign(data_.data() + pos_, n);
    pos_ += n;
    stack_.push_back(v);
  }
  Py top() {
    if (stack_.empty()) throw Error("malformed pickle (empty stack)");
    return stack_.back();
  }
  Py pop() {
    Py v = top();
    stack_.pop_back();
    return v;
  }
  Py memo(uint64_t k) {
    auto it = memo_.find(k);
    if (it == memo_.end()) throw Error("malformed pickle (memo " + std::to_string(k) + ")");
    return it->second;
  }
  std::vector<Py> pop_mark() {
    size_t m = stack_.size();
    while (m > 0 && stack_[m - 1]->kind != PyValue::kMark) --m;
    if (m == 0) throw Error("malformed pickle (no mark)");
    std::vector<Py> xs(stack_.begin() + static_cast<std::ptrdiff_t>(m), stack_.end());
    stack_.resize(m - 1);
    return xs;
  }
  static void set_items(const Py& d, const std::vector<Py>& xs) {
    for (size_t k = 0; k + 1 < xs.size(); k += 2) d->dict.emplace_back(xs[k], xs[k + 1]);
  }
  Py persistent(const Py& pid) {
    // ('storage', storage type, key, location, numel)
    if (pid->kind != PyValue::kTuple || pid->items.size() < 5 || pid->items[0]->s != "storage")
      throw Error("unsupported persistent id in data.pkl");
    const std::string& key = pid->items[2]->s;
    auto cached = storages_.find(key);
    if (cached != storages_.end()) return cached->second;
    const at::ScalarType dtype = storage_dtype(pid->items[1]->s);
    const int64_t numel = pid->items[4]->i;
    auto [ptr, size] = reader_.getRecord("data/" + key);
    at::Tensor t = at::empty({numel}, at::TensorOptions().dtype(dtype));
    if (static_cast<size_t>(t.nbytes()) != size)
      throw Error("storage data/" + key + " holds " + std::to_string(size) + " bytes, expected " +
                  std::to_string(t.nbytes()));
    if (size) std::memcpy(t.data_ptr(), ptr.get(), size);
    auto v = make(PyValue::kStorage);
    v->tensor = t;
    storages_[key] = v;
    return v;
  }
  static std::vector<int64_t> ints(const Py& tuple) {
    std::vector<int64_t> out;
    for (const Py& x : tuple->items) out.push_back(x->i);
    return out;
  }
  Py reduce(const Py& fn, const Py& args) {
    const std::string name = fn->kind == PyValue::kGlobal ? fn->s : "";
    if (name == "collections OrderedDict" || name == "builtins dict") return make(PyValue::kDict);
    if (name == "torch._utils _rebuild_tensor_v2" || name == "torch._utils _rebuild_tensor") {
      const auto& a = args->items;
      if (a.size() < 4 || a[0]->kind != PyValue::kStorage) throw Error("malformed " + name + " in data.pkl");
      auto v = make(PyValue::kTensor);
      v->tensor = a[0]->tensor.as_strided(ints(a[2]), ints(a[3]), a[1]->i);
      return v;
    }
    // LibTorch's own pickler (torch::pickle_save) tags typed containers.
    if ((name == "torch.jit._pickle restore_type_tag" || starts_with(name, "torch.jit._pickle build_")) &&
        !args->items.empty())
      return args->items[0];
    if (name == "torch._utils _rebuild_parameter") {
      if (args->items.empty() || args->items[0]->kind != PyValue::kTensor) throw Error("malformed " + name);
      return args->items[0];
    }
    return make(PyValue::kOpaque);
  }

  caffe2::serialize::PyTorchStreamReader reader_;
  std::string data_;
  size_t pos_ = 0;
  std::vector<Py> stack_;
  std::map<uint64_t, Py> memo_;
  std::map<std::string, Py> storages_;
};

const char* kind_name(PyValue::Kind k) {
  switch (k) {
    case PyValue::kNone: return "None";
    case PyValue::kBool: return "bool";
    case PyValue::kInt: return "int";
    case PyValue::kFloat: return "float";
    case PyValue::kStr: return "str";
    case PyValue::kTuple: return "tuple";
    case PyValue::kList: return "list";
    case PyValue::kDict: return "dict";
    case PyValue::kTensor: return "tensor";
    default: return "object";
  }
}

}  // namespace

std::vector<std::pair<std::string, at::Tensor>> read_torch_state_dict(const std::string& pth, std::string* source) {
  if (!fs::is_regular_file(pth)) throw Error("state dict '" + pth + "' does not exist or is not a file");
  Py root;
  try {
    TorchFileReader reader(pth);
    root = reader.load();
  } catch (const Error& e) {
    throw Error("'" + pth + "' is not a readable torch.save file: " + e.what());
  } catch (const c10::Error& e) {
    throw Error("'" + pth +
                "' is not a readable torch.save file (the zip format, torch.save's default since torch 1.6, is "
                "read; re-save a legacy file in Python with torch.save(torch.load(f), f, "
                "_use_new_zipfile_serialization=True)): " + first_line(e.what()));
  }
  if (root->kind != PyValue::kDict) throw Error("'" + pth + "' holds a " + kind_name(root->kind) + ", not a state dict");
  std::string where = "bare state dict";
  for (const char* key : {"model_state_dict", "state_dict"}) {
    for (const auto& [k, v] : root->dict)
      if (k->kind == PyValue::kStr && k->s == key && v->kind == PyValue::kDict) {
        root = v;
        where = std::string(key) + " of a checkpoint dict";
        break;
      }
    if (where != "bare state dict") break;
  }
  Entries entries;
  std::string keys;
  for (const auto& [k, v] : root->dict) keys += (keys.empty() ? "" : ", ") + (k->kind == PyValue::kStr ? k->s : "?");
  for (const auto& [k, v] : root->dict) {
    if (k->kind != PyValue::kStr || v->kind != PyValue::kTensor)
      throw Error("'" + pth + "' is neither a state dict nor a dict with 'model_state_dict' (" +
                  (k->kind == PyValue::kStr ? "'" + k->s + "'" : std::string("a key")) + " is a " +
                  kind_name(v->kind) + "; keys: " + keys.substr(0, 300) + ")");
    entries.emplace_back(k->s, v->tensor);
  }
  const bool wrapped = !entries.empty() && std::all_of(entries.begin(), entries.end(), [](const auto& kv) {
    return starts_with(kv.first, "module.");
  });
  if (wrapped) {
    for (auto& kv : entries) kv.first = kv.first.substr(7);
    where += " (DataParallel 'module.' prefix stripped)";
  }
  if (source) *source = where;
  return entries;
}

namespace {

std::string join_names(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& x : v) s += (s.empty() ? "" : ", ") + x;
  return s;
}

}  // namespace

ImportReport import_state_dict(const std::string& pth, const std::string& map, const std::string& module_name,
                               const std::string& out_checkpoint, const ImportOptions& options) {
  const auto& maps = import_maps();
  if (std::find(maps.begin(), maps.end(), map) == maps.end())
    throw Error("unknown --map '" + map + "'; valid maps: " + join_names(maps));
  if (map == "bisenet") {
    if (!module_name.empty() && module_name != "parsing")
      throw Error("--module '" + module_name + "' does not fit --map bisenet; valid modules: parsing");
    ImportReport report;
    report.module = "parsing";
    report.source = "bare state dict";
    report.checkpoint = out_checkpoint;
    report.mapped = import_bisenet_state_dict(pth, out_checkpoint);
    return report;
  }
  if (map == "vgg19") {
    if (!module_name.empty() && module_name != "vgg19")
      throw Error("--module '" + module_name + "' does not fit --map vgg19; valid modules: vgg19");
    ImportReport report;
    report.module = "vgg19";
    const Entries given = read_torch_state_dict(pth, &report.source);
    nn::VGGLoss vgg(nn::VGGLossOptions().enabled(true));
    try {
      vgg->load_torchvision_state_dict(std::map<std::string, at::Tensor>(given.begin(), given.end()));
    } catch (const Error& e) {
      throw Error("'" + pth + "' is not a torchvision vgg19 state dict: " + e.what());
    }
    const std::vector<std::string> keys = nn::VGGLossImpl::required_keys();
    const std::set<std::string> used(keys.begin(), keys.end());
    for (const auto& [k, t] : given)
      if (!used.count(k)) report.ignored.push_back(k);  // conv5_2 on and the classifier: not in the loss
    report.mapped = keys;
    write_state_dict(out_checkpoint, state_entries(*vgg));
    report.checkpoint = out_checkpoint;
    return report;
  }
  const bool rafare_map = map == "rafare";
  const std::string name = !module_name.empty() ? module_name : rafare_map ? "base" : "normal_front";
  const std::set<std::string>& allowed = rafare_map ? kSdfModules : kNormalModules;
  if (!allowed.count(name))
    throw Error("--module '" + name + "' does not fit --map " + map + "; valid modules: " +
                join_names(std::vector<std::string>(allowed.begin(), allowed.end())));

  ImportReport report;
  report.module = name;
  const Entries released = read_torch_state_dict(pth, &report.source);

  std::optional<Config> config;
  if (options.config_path.empty() && options.overrides.empty()) {
    config = Config::defaults(rafare_schema());
  } else if (options.config_path.empty()) {
    ScratchDir dir((fs::temp_directory_path() / "config").string());
    const std::string file = (fs::path(dir.path()) / "defaults.yaml").string();
    write_file_atomically(file, "{}\n");
    config = load_config(file, options.overrides, rafare_schema());
  } else {
    config = load_config(options.config_path, options.overrides, rafare_schema());
  }
  const ModuleFactory factory = options.factory ? options.factory : ModuleFactory(default_module_factory);
  std::shared_ptr<torch::nn::Module> net = factory(name, *config);
  if (!net) throw Error("no network builder for module '" + name + "'");

  if (rafare_map) {
    models::ReleasedImport r;
    try {
      r = models::load_released_state_dict(*net, released, models::ReleasedCode::kRafare);
    } catch (const Error& e) {
      throw Error("'" + pth + "' does not fit module '" + name + "': " + e.what());
    }
    report.missing = r.missing;
    report.unexpected = r.unexpected;
    report.ignored = r.ignored;
    const std::set<std::string> missing(r.missing.begin(), r.missing.end());
    for (const auto& [k, t] : state_entries(*net))
      if (!missing.count(k)) report.mapped.push_back(k);
  } else {
    std::map<std::string, at::Tensor> given(released.begin(), released.end());
    const Entries ours = state_entries(*net);
    std::set<std::string> our_keys;
    for (const auto& [k, t] : ours) {  // check everything before copying
      our_keys.insert(k);
      auto it = given.find(k);
      if (it != given.end() && it->second.sizes() != t.sizes())
        throw Error("'" + pth + "' does not fit module '" + name + "': '" + k + "' has shape " +
                    shape_text(it->second.sizes()) + " in the file but " + shape_text(t.sizes()) + " in ours");
    }
    torch::NoGradGuard no_grad;
    for (const auto& [k, t] : ours) {
      auto it = given.find(k);
      if (it == given.end()) {
        report.missing.push_back(k);
        continue;
      }
      t.copy_(it->second.to(t.device(), t.scalar_type()));
      report.mapped.push_back(k);
    }
    for (const auto& [k, t] : released)
      if (!our_keys.count(k)) report.unexpected.push_back(k);
  }

  if (report.mapped.empty()) {
    const auto firsts = [](const std::vector<std::string>& v) {
      std::vector<std::string> f(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(std::min<size_t>(v.size(), 3)));
      return join_names(f) + (v.size() > 3 ? ", ..." : "");
    };
    throw Error("no tensor of '" + pth + "' maps onto module '" + name + "' with --map " + map + " (the file has " +
                firsts(report.unexpected) + "; ours are " + firsts(report.missing) + ")");
  }

  // Written by CheckpointManager (the one format), then moved into place.
  const fs::path out(out_checkpoint);
  std::error_code ec;
  if (!out.parent_path().empty()) fs::create_directories(out.parent_path(), ec);
  ScratchDir scratch(out.string());
  Checkpoint ck;
  ck.state.stage = "import";
  ck.state.config_yaml = config->to_yaml();
  ck.state.metadata["imported_from"] = fs::absolute(pth).lexically_normal().string();
  ck.state.metadata["import_map"] = map;
  ck.state.metadata["import_source"] = report.source;
  ck.modules[name] = net.get();
  CheckpointManager manager(scratch.path(), 0);
  const std::string written = manager.save(ck);
  fs::rename(written, out, ec);
  if (ec) throw Error("cannot move the checkpoint to '" + out_checkpoint + "': " + ec.message());
  report.checkpoint = out_checkpoint;
  return report;
}

}  // namespace rafare
