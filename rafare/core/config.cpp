#include "rafare/core/config.h"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <map>
#include <regex>
#include <set>

#include "rafare/core/atomic_file.h"
#include "rafare/core/error.h"

namespace fs = std::filesystem;

namespace rafare {
namespace {

// A value set by some file or override, before defaults are filled in.
struct Leaf {
  Value value;
  std::string origin;
};
using Flat = std::map<std::string, Leaf>;

// YAML 1.2 core-schema scalars; YAML 1.1's yes/no/on/off are strings on purpose
// (a config key "country: no" should not become false).
const std::regex& bool_re() {
  static const std::regex r("true|True|TRUE|false|False|FALSE");
  return r;
}
const std::regex& int_re() {
  static const std::regex r("[-+]?[0-9]+");
  return r;
}
const std::regex& float_re() {
  static const std::regex r("[-+]?([0-9]+\\.?[0-9]*|\\.[0-9]+)([eE][-+]?[0-9]+)?");
  return r;
}

// Quoted scalars carry yaml-cpp's non-specific tag "!": "512" is a string, never an int.
bool is_plain(const YAML::Node& n) { return n.Tag() != "!"; }

std::string flow_text(const YAML::Node& n) {
  YAML::Emitter e;
  e << YAML::Flow << n;
  return e.c_str();
}

// The value as the user wrote it plus what YAML makes of it, for type errors.
std::string describe(const YAML::Node& n) {
  if (!n.IsDefined() || n.IsNull()) return "no value (null)";
  if (n.IsMap()) return "a mapping " + flow_text(n);
  if (n.IsSequence()) return "a list " + flow_text(n);
  const std::string& s = n.Scalar();
  std::string kind = "string";
  if (is_plain(n)) {
    if (std::regex_match(s, bool_re())) kind = "bool";
    else if (std::regex_match(s, int_re())) kind = "int";
    else if (std::regex_match(s, float_re())) kind = "float";
  }
  return "value '" + s + "' (" + kind + ")";
}

ValueType element_type(ValueType list) {
  switch (list) {
    case ValueType::kIntList: return ValueType::kInt;
    case ValueType::kFloatList: return ValueType::kFloat;
    case ValueType::kStringList: return ValueType::kString;
    default: return list;
  }
}

// Converts one scalar to `type`; returns false (leaving `out`) if it is not one.
// Integer overflow and non-finite floats throw with `context`.
bool scalar_to(const YAML::Node& n, ValueType type, Value& out, const std::string& context) {
  if (!n.IsScalar()) return false;
  const std::string& s = n.Scalar();
  switch (type) {
    case ValueType::kBool:
      if (!is_plain(n) || !std::regex_match(s, bool_re())) return false;
      out = s[0] == 't' || s[0] == 'T';
      return true;
    case ValueType::kInt: {
      if (!is_plain(n) || !std::regex_match(s, int_re())) return false;
      const char* begin = s.data() + (s[0] == '+' ? 1 : 0);
      int64_t v = 0;
      auto res = std::from_chars(begin, s.data() + s.size(), v);
      if (res.ec != std::errc()) throw Error(context + " value '" + s + "' does not fit in a 64-bit int");
      out = v;
      return true;
    }
    case ValueType::kFloat: {
      if (!is_plain(n) || !std::regex_match(s, float_re())) return false;
      const double v = std::strtod(s.c_str(), nullptr);
      if (!std::isfinite(v)) throw Error(context + " value '" + s + "' is not a finite float");
      out = v;
      return true;
    }
    case ValueType::kString:
      out = s;
      return true;
    default:
      return false;
  }
}

// Converts and checks the value of key `spec` found in `where`.
Value to_value(const YAML::Node& n, const KeySpec& spec, const std::string& where) {
  const std::string context = where + ": key '" + spec.path + "'";
  auto type_error = [&](const YAML::Node& bad, const std::string& element) {
    return Error(context + element + " has " + describe(bad) + "; expected " + type_name(spec.type));
  };
  Value v;
  const ValueType elem = element_type(spec.type);
  if (elem == spec.type) {
    if (!scalar_to(n, spec.type, v, context)) throw type_error(n, "");
  } else {
    if (!n.IsSequence()) throw type_error(n, "");
    std::vector<Value> items;
    for (size_t i = 0; i < n.size(); ++i) {
      Value item;
      if (!scalar_to(n[i], elem, item, context + " element " + std::to_string(i)))
        throw type_error(n[i], " element " + std::to_string(i));
      items.push_back(std::move(item));
    }
    auto collect = [&](auto proto) {
      decltype(proto) list;
      for (auto& item : items) list.push_back(std::get<typename decltype(proto)::value_type>(item));
      v = std::move(list);
    };
    if (spec.type == ValueType::kIntList) collect(std::vector<int64_t>{});
    else if (spec.type == ValueType::kFloatList) collect(std::vector<double>{});
    else collect(std::vector<std::string>{});
  }
  spec.check(v, where);
  return v;
}

// The dotted path of the first leaf under an unknown key, so the message and
// the suggestion name a full key ("data.augmnt.pad", not "data.augmnt").
std::string first_leaf_path(const YAML::Node& n, std::string path) {
  YAML::Node cur = n;
  while (cur.IsMap() && cur.size() > 0) {
    auto it = cur.begin();
    path += "." + it->first.as<std::string>("?");
    cur = it->second;
  }
  return path;
}

std::string join_path(const std::string& prefix, const std::string& key) {
  return prefix.empty() ? key : prefix + "." + key;
}

// Merges the mapping `n` (found at section `prefix` of `where`) into `out`:
// keys overwrite, sections merge, `_delete_: true` first drops what the bases
// set under `prefix`.
void merge_section(const YAML::Node& n, const std::string& prefix, const std::string& where,
                   const Schema& schema, Flat& out) {
  if (!n.IsDefined() || n.IsNull()) return;  // "data:" with every child commented out
  if (!n.IsMap()) {
    if (prefix.empty()) throw Error(where + ": the top level must be a mapping of keys, got " + describe(n));
    throw Error(where + ": '" + prefix + "' is a section, expected a mapping of its keys, got " + describe(n));
  }
  std::set<std::string> seen;
  for (auto it = n.begin(); it != n.end(); ++it) {
    if (!it->first.IsScalar()) throw Error(where + ": under '" + prefix + "': a key must be a plain name, got " + describe(it->first));
    const std::string key = it->first.Scalar();
    if (!seen.insert(key).second) throw Error(where + ": key '" + join_path(prefix, key) + "' appears twice");
    if (key != "_delete_") continue;
    Value del;
    if (!scalar_to(it->second, ValueType::kBool, del, where))
      throw Error(where + ": '" + join_path(prefix, "_delete_") + "' has " + describe(it->second) + "; expected bool");
    if (std::get<bool>(del)) {
      for (auto f = out.begin(); f != out.end();)
        f = (prefix.empty() || f->first.rfind(prefix + ".", 0) == 0) ? out.erase(f) : std::next(f);
    }
  }
  for (auto it = n.begin(); it != n.end(); ++it) {
    const std::string key = it->first.Scalar();
    if (key == "_delete_") continue;
    if (key == "_base_") {
      if (prefix.empty()) continue;  // handled by the caller
      throw Error(where + ": '_base_' is only allowed at the top level, found under '" + prefix + "'");
    }
    const std::string path = join_path(prefix, key);
    if (const KeySpec* spec = schema.find(path)) {
      out[path] = Leaf{to_value(it->second, *spec, where), where};
    } else if (schema.is_section(path)) {
      merge_section(it->second, path, where, schema, out);
    } else {
      const std::string full = first_leaf_path(it->second, path);
      throw Error(where + ": unknown key '" + full + "';" + schema.suggestion_for(full));
    }
  }
}

YAML::Node parse_yaml_file(const std::string& display, const std::string& included_from) {
  const std::string via = included_from.empty() ? "" : " (a _base_ of '" + included_from + "')";
  std::error_code ec;
  if (!fs::exists(display, ec)) throw Error("config file '" + display + "' does not exist" + via);
  if (!fs::is_regular_file(display, ec)) throw Error("config file '" + display + "' is not a regular file" + via);
  const std::string text = read_file(display);
  try {
    return YAML::Load(text);
  } catch (const YAML::Exception& e) {
    std::string at;
    if (!e.mark.is_null())
      at = " at line " + std::to_string(e.mark.line + 1) + ", column " + std::to_string(e.mark.column + 1);
    throw Error("cannot parse config file '" + display + "'" + via + at + ": " + e.msg);
  }
}

// Merges `path` with its _base_ chain into `out`. `stack` holds the canonical
// paths (and display names) of the files that include this one, for cycles.
void resolve_file(const fs::path& path, const std::string& included_from,
                  std::vector<std::pair<fs::path, std::string>>& stack, const Schema& schema, Flat& out) {
  const std::string display = path.lexically_normal().string();
  std::error_code ec;
  const fs::path canon = fs::weakly_canonical(path, ec);
  for (size_t i = 0; i < stack.size(); ++i) {
    if (stack[i].first != canon) continue;
    std::string chain;
    for (size_t j = i; j < stack.size(); ++j) chain += stack[j].second + " -> ";
    throw Error("cycle in _base_ chain: " + chain + display);
  }
  const YAML::Node root = parse_yaml_file(display, included_from);
  stack.emplace_back(canon, display);
  if (root.IsMap() && root["_base_"]) {
    const YAML::Node base = root["_base_"];
    std::vector<std::string> bases;
    if (base.IsScalar() && !base.Scalar().empty()) {
      bases.push_back(base.Scalar());
    } else if (base.IsSequence()) {
      for (const auto& b : base) {
        if (!b.IsScalar() || b.Scalar().empty())
          throw Error(display + ": _base_ entries must be file paths, got " + describe(b));
        bases.push_back(b.Scalar());
      }
    } else {
      throw Error(display + ": _base_ must be a file path or a list of them, got " + describe(base));
    }
    for (const auto& b : bases) {
      const fs::path bp(b);
      resolve_file(bp.is_absolute() ? bp : path.parent_path() / bp, display, stack, schema, out);
    }
  }
  merge_section(root, "", display, schema, out);
  stack.pop_back();
}

void apply_override(const std::string& text, const Schema& schema, Flat& out) {
  const std::string where = "command-line override '" + text + "'";
  const size_t eq = text.find('=');
  auto trim = [](std::string s) {
    const size_t b = s.find_first_not_of(" \t"), e = s.find_last_not_of(" \t");
    return b == std::string::npos ? std::string() : s.substr(b, e - b + 1);
  };
  const std::string key = eq == std::string::npos ? "" : trim(text.substr(0, eq));
  if (key.empty()) throw Error(where + ": expected key.path=value (e.g. data.resolution=256)");
  YAML::Node value;
  try {
    value = YAML::Load(text.substr(eq + 1));
  } catch (const YAML::Exception& e) {
    throw Error(where + ": cannot parse the value as YAML: " + e.msg);
  }
  if (const KeySpec* spec = schema.find(key)) {
    out[key] = Leaf{to_value(value, *spec, where), where};
  } else if (schema.is_section(key)) {
    merge_section(value, key, where, schema, out);
  } else {
    throw Error(where + ": unknown key '" + key + "';" + schema.suggestion_for(key));
  }
}

}  // namespace

Config Config::defaults(const Schema& schema, const std::string& name) {
  Config c;
  c.schema_ = std::make_shared<const Schema>(schema);
  for (const auto& k : schema.keys()) {
    c.values_.push_back(k.default_value);
    c.origins_.push_back("default");
  }
  c.name_ = name;
  c.run_checks("schema defaults");
  return c;
}

Config load_config(const std::string& yaml_path, const std::vector<std::string>& overrides,
                   const Schema& schema) {
  Flat flat;
  std::vector<std::pair<fs::path, std::string>> stack;
  resolve_file(fs::path(yaml_path), "", stack, schema, flat);
  for (const auto& o : overrides) apply_override(o, schema, flat);

  Config c;
  c.schema_ = std::make_shared<const Schema>(schema);
  for (const auto& k : schema.keys()) {
    auto it = flat.find(k.path);
    c.values_.push_back(it == flat.end() ? k.default_value : it->second.value);
    c.origins_.push_back(it == flat.end() ? "default" : it->second.origin);
  }
  c.name_ = fs::path(yaml_path).stem().string();
  c.source_path_ = yaml_path;
  c.run_checks(fs::path(yaml_path).lexically_normal().string() +
               (overrides.empty() ? "" : " with its overrides"));
  return c;
}

void Config::run_checks(const std::string& where) const {
  for (const auto& check : schema_->checks()) {
    try {
      check.check(*this);
    } catch (const Error& e) {
      throw Error(where + ": " + e.what() + " (rule: " + check.doc + ")");
    }
  }
}

size_t Config::index_of(const std::string& path, ValueType wanted) const {
  const KeySpec& spec = schema_->at(path);
  if (spec.type != wanted)
    throw Error("config key '" + path + "' is a " + type_name(spec.type) + ", not a " + type_name(wanted));
  return static_cast<size_t>(&spec - schema_->keys().data());
}

bool Config::has(const std::string& path) const { return schema_->has_key(path); }

bool Config::get_bool(const std::string& path) const {
  return std::get<bool>(values_[index_of(path, ValueType::kBool)]);
}
int64_t Config::get_int(const std::string& path) const {
  return std::get<int64_t>(values_[index_of(path, ValueType::kInt)]);
}
double Config::get_float(const std::string& path) const {
  return std::get<double>(values_[index_of(path, ValueType::kFloat)]);
}
const std::string& Config::get_string(const std::string& path) const {
  return std::get<std::string>(values_[index_of(path, ValueType::kString)]);
}
const std::vector<int64_t>& Config::get_int_list(const std::string& path) const {
  return std::get<std::vector<int64_t>>(values_[index_of(path, ValueType::kIntList)]);
}
const std::vector<double>& Config::get_float_list(const std::string& path) const {
  return std::get<std::vector<double>>(values_[index_of(path, ValueType::kFloatList)]);
}
const std::vector<std::string>& Config::get_string_list(const std::string& path) const {
  return std::get<std::vector<std::string>>(values_[index_of(path, ValueType::kStringList)]);
}
const Value& Config::get(const std::string& path) const {
  const KeySpec& spec = schema_->at(path);
  return values_[static_cast<size_t>(&spec - schema_->keys().data())];
}
const std::string& Config::origin(const std::string& path) const {
  const KeySpec& spec = schema_->at(path);
  return origins_[static_cast<size_t>(&spec - schema_->keys().data())];
}

std::vector<std::string> Config::keys() const {
  std::vector<std::string> k;
  for (const auto& s : schema_->keys()) k.push_back(s.path);
  return k;
}

std::string Config::to_yaml(bool with_docs) const {
  // Sections in first-declaration order, so keys declared apart under one
  // section still print together.
  struct Section {
    std::vector<std::string> order;  // child names
    std::map<std::string, Section> sections;
    std::map<std::string, size_t> keys;  // child name -> key index
  };
  Section root;
  const auto& specs = schema_->keys();
  for (size_t i = 0; i < specs.size(); ++i) {
    Section* s = &root;
    const std::string& p = specs[i].path;
    size_t start = 0;
    for (size_t dot = p.find('.'); dot != std::string::npos; start = dot + 1, dot = p.find('.', start)) {
      const std::string name = p.substr(start, dot - start);
      if (!s->sections.count(name)) s->order.push_back(name);
      s = &s->sections[name];
    }
    const std::string leaf = p.substr(start);
    s->order.push_back(leaf);
    s->keys[leaf] = i;
  }
  std::string out;
  std::function<void(const Section&, const std::string&)> emit = [&](const Section& s, const std::string& indent) {
    for (const auto& name : s.order) {
      if (auto k = s.keys.find(name); k != s.keys.end()) {
        if (with_docs && !specs[k->second].doc.empty()) {
          std::string doc = specs[k->second].doc;
          std::replace(doc.begin(), doc.end(), '\n', ' ');  // a newline would end the comment
          out += indent + "# " + doc + "\n";
        }
        out += indent + name + ": " + value_to_string(values_[k->second]) + "\n";
      } else {
        if (indent.empty() && !out.empty()) out += "\n";
        out += indent + name + ":\n";
        emit(s.sections.at(name), indent + "  ");
      }
    }
  };
  emit(root, "");
  return out;
}

void Config::save(const std::string& path) const { write_file_atomically(path, to_yaml(true)); }

bool Config::operator==(const Config& other) const {
  if (values_ != other.values_) return false;
  const auto& a = schema_->keys();
  const auto& b = other.schema_->keys();
  if (a.size() != b.size()) return false;
  for (size_t i = 0; i < a.size(); ++i)
    if (a[i].path != b[i].path) return false;
  return true;
}

}  // namespace rafare
