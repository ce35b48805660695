#include "rafare/core/config_schema.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <regex>

#include "rafare/core/error.h"

namespace rafare {
namespace {

// Shortest text that reads back to the same double ("0.1", "16", "1e-07").
std::string number_text(double x) {
  char buf[64];
  auto res = std::to_chars(buf, buf + sizeof buf, x);
  return std::string(buf, res.ptr);
}

std::string quoted(const std::string& s) {
  std::string out = "\"";
  // YAML double-quoted escapes, so any string reads back unchanged.
  static const char hex[] = "0123456789abcdef";
  for (char c : s) {
    const auto u = static_cast<unsigned char>(c);
    if (c == '"' || c == '\\') {
      out.push_back('\\');
      out.push_back(c);
    } else if (c == '\n') {
      out += "\\n";
    } else if (c == '\t') {
      out += "\\t";
    } else if (u < 0x20 || u == 0x7f) {
      out += "\\x";
      out.push_back(hex[u >> 4]);
      out.push_back(hex[u & 15]);
    } else {
      out.push_back(c);
    }
  }
  return out + "\"";
}

std::string float_text(double x) {
  std::string s = number_text(x);
  // A float must read back as a float, so "1" is written "1.0".
  if (s.find_first_of(".eEn") == std::string::npos) s += ".0";
  return s;
}

template <class T, class F>
std::string list_text(const std::vector<T>& v, F item) {
  std::string s = "[";
  for (size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + item(v[i]);
  return s + "]";
}

std::string join(const std::vector<std::string>& v, const std::string& sep) {
  std::string s;
  for (size_t i = 0; i < v.size(); ++i) s += (i ? sep : "") + v[i];
  return s;
}

// Optimal-string-alignment distance: a swapped pair of letters costs 1, the
// commonest typo in key names.
size_t edit_distance(const std::string& a, const std::string& b) {
  const size_t n = a.size(), m = b.size();
  std::vector<std::vector<size_t>> d(n + 1, std::vector<size_t>(m + 1));
  for (size_t i = 0; i <= n; ++i) d[i][0] = i;
  for (size_t j = 0; j <= m; ++j) d[0][j] = j;
  for (size_t i = 1; i <= n; ++i)
    for (size_t j = 1; j <= m; ++j) {
      const size_t cost = a[i - 1] == b[j - 1] ? 0 : 1;
      d[i][j] = std::min({d[i - 1][j] + 1, d[i][j - 1] + 1, d[i - 1][j - 1] + cost});
      if (i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1])
        d[i][j] = std::min(d[i][j], d[i - 2][j - 2] + 1);
    }
  return d[n][m];
}

std::string last_segment(const std::string& path) {
  const size_t dot = path.rfind('.');
  return dot == std::string::npos ? path : path.substr(dot + 1);
}

std::string closest_of(const std::string& word, const std::vector<std::string>& candidates) {
  std::string best;
  size_t best_d = std::max<size_t>(2, word.size() / 3) + 1;
  for (const auto& c : candidates) {
    const size_t d = edit_distance(word, c);
    if (d < best_d) best_d = d, best = c;
  }
  return best;
}

}  // namespace

std::string type_name(ValueType type) {
  switch (type) {
    case ValueType::kBool: return "bool";
    case ValueType::kInt: return "int";
    case ValueType::kFloat: return "float";
    case ValueType::kString: return "string";
    case ValueType::kIntList: return "list of int";
    case ValueType::kFloatList: return "list of float";
    case ValueType::kStringList: return "list of string";
  }
  return "?";
}

ValueType type_of(const Value& value) { return static_cast<ValueType>(value.index()); }

std::string value_to_string(const Value& value) {
  switch (type_of(value)) {
    case ValueType::kBool: return std::get<bool>(value) ? "true" : "false";
    case ValueType::kInt: return std::to_string(std::get<int64_t>(value));
    case ValueType::kFloat: return float_text(std::get<double>(value));
    case ValueType::kString: return quoted(std::get<std::string>(value));
    case ValueType::kIntList:
      return list_text(std::get<std::vector<int64_t>>(value), [](int64_t x) { return std::to_string(x); });
    case ValueType::kFloatList: return list_text(std::get<std::vector<double>>(value), float_text);
    case ValueType::kStringList: return list_text(std::get<std::vector<std::string>>(value), quoted);
  }
  return "?";
}

bool Range::contains(double x) const {
  if (min && (min_exclusive ? !(x > *min) : !(x >= *min))) return false;
  if (max && (max_exclusive ? !(x < *max) : !(x <= *max))) return false;
  return true;
}

std::string Range::describe() const {
  if (min && max)
    return std::string(min_exclusive ? "(" : "[") + number_text(*min) + ", " + number_text(*max) +
           (max_exclusive ? ")" : "]");
  if (min) return std::string(min_exclusive ? "> " : ">= ") + number_text(*min);
  if (max) return std::string(max_exclusive ? "< " : "<= ") + number_text(*max);
  return "";
}

bool Length::contains(size_t n) const { return (!min || n >= *min) && (!max || n <= *max); }

std::string Length::describe() const {
  if (min && max && *min == *max) return "exactly " + std::to_string(*min);
  if (min && max) return "between " + std::to_string(*min) + " and " + std::to_string(*max);
  if (min) return "at least " + std::to_string(*min);
  if (max) return "at most " + std::to_string(*max);
  return "";
}

std::string KeySpec::constraint_text() const {
  std::vector<std::string> parts;
  const bool is_list = type == ValueType::kIntList || type == ValueType::kFloatList ||
                       type == ValueType::kStringList;
  if (!length.unbounded()) parts.push_back(length.describe() + " elements");
  if (!range.unbounded()) parts.push_back((is_list ? "each " : "") + range.describe());
  if (!choices.empty()) parts.push_back((is_list ? "each one of: " : "one of: ") + join(choices, ", "));
  if (!pattern_doc.empty()) parts.push_back("form: " + pattern_doc);
  return join(parts, "; ");
}

void KeySpec::check(const Value& value, const std::string& where) const {
  const std::string head = where + ": key '" + path + "' = " + value_to_string(value);
  auto check_number = [&](double x, const std::string& element) {
    if (!range.contains(x))
      throw Error(head + element + " is out of range; expected " + range.describe());
  };
  auto check_string = [&](const std::string& s, const std::string& element) {
    if (!choices.empty() && std::find(choices.begin(), choices.end(), s) == choices.end()) {
      const std::string near = closest_of(s, choices);
      throw Error(head + element + " is not one of: " + join(choices, ", ") +
                  (near.empty() ? "" : "; did you mean '" + near + "'?"));
    }
    if (!pattern.empty() && !std::regex_match(s, std::regex(pattern)))
      throw Error(head + element + " does not have the expected form: " + pattern_doc);
  };
  auto check_length = [&](size_t n) {
    if (!length.contains(n))
      throw Error(head + " has " + std::to_string(n) + " elements; expected " + length.describe());
  };
  auto element = [](size_t i, const std::string& v) {
    return " (element " + std::to_string(i) + ", " + v + ")";
  };
  switch (type_of(value)) {
    case ValueType::kBool: break;
    case ValueType::kInt: check_number(static_cast<double>(std::get<int64_t>(value)), ""); break;
    case ValueType::kFloat: check_number(std::get<double>(value), ""); break;
    case ValueType::kString: check_string(std::get<std::string>(value), ""); break;
    case ValueType::kIntList: {
      const auto& v = std::get<std::vector<int64_t>>(value);
      check_length(v.size());
      for (size_t i = 0; i < v.size(); ++i) check_number(static_cast<double>(v[i]), element(i, std::to_string(v[i])));
      break;
    }
    case ValueType::kFloatList: {
      const auto& v = std::get<std::vector<double>>(value);
      check_length(v.size());
      for (size_t i = 0; i < v.size(); ++i) check_number(v[i], element(i, float_text(v[i])));
      break;
    }
    case ValueType::kStringList: {
      const auto& v = std::get<std::vector<std::string>>(value);
      check_length(v.size());
      for (size_t i = 0; i < v.size(); ++i) check_string(v[i], element(i, quoted(v[i])));
      break;
    }
  }
}

Schema& Schema::add(KeySpec spec) {
  static const std::regex valid_path("[a-z][a-z0-9_]*(\\.[a-z][a-z0-9_]*)*");
  const std::string& p = spec.path;
  if (!std::regex_match(p, valid_path))
    throw Error("schema: key path '" + p + "' is malformed (dotted segments of [a-z0-9_], each starting with a letter)");
  if (index_.count(p)) throw Error("schema: key '" + p + "' is declared twice");
  if (sections_.count(p)) throw Error("schema: key '" + p + "' is already a section of other keys");
  for (size_t dot = p.find('.'); dot != std::string::npos; dot = p.find('.', dot + 1))
    if (index_.count(p.substr(0, dot)))
      throw Error("schema: key '" + p + "' lies under '" + p.substr(0, dot) + "', which is a key, not a section");
  if (type_of(spec.default_value) != spec.type)
    throw Error("schema: default of '" + p + "' is not a " + type_name(spec.type));
  if (spec.type == ValueType::kFloat && !std::isfinite(std::get<double>(spec.default_value)))
    throw Error("schema: default of '" + p + "' is not finite");
  spec.check(spec.default_value, "schema default");

  sections_.insert("");
  for (size_t dot = p.find('.'); dot != std::string::npos; dot = p.find('.', dot + 1))
    sections_.insert(p.substr(0, dot));
  index_[p] = keys_.size();
  keys_.push_back(std::move(spec));
  return *this;
}

Schema& Schema::add_bool(const std::string& path, bool default_value, const std::string& doc) {
  KeySpec s;
  s.path = path, s.type = ValueType::kBool, s.default_value = default_value, s.doc = doc;
  return add(std::move(s));
}

Schema& Schema::add_int(const std::string& path, int64_t default_value, const std::string& doc,
                        Range range) {
  KeySpec s;
  s.path = path, s.type = ValueType::kInt, s.default_value = default_value, s.doc = doc, s.range = range;
  return add(std::move(s));
}

Schema& Schema::add_float(const std::string& path, double default_value, const std::string& doc,
                          Range range) {
  KeySpec s;
  s.path = path, s.type = ValueType::kFloat, s.default_value = default_value, s.doc = doc, s.range = range;
  return add(std::move(s));
}

Schema& Schema::add_string(const std::string& path, const std::string& default_value,
                           const std::string& doc, std::vector<std::string> choices) {
  KeySpec s;
  s.path = path, s.type = ValueType::kString, s.default_value = default_value, s.doc = doc;
  s.choices = std::move(choices);
  return add(std::move(s));
}

Schema& Schema::add_string_matching(const std::string& path, const std::string& default_value,
                                    const std::string& doc, const std::string& pattern,
                                    const std::string& pattern_doc) {
  KeySpec s;
  s.path = path, s.type = ValueType::kString, s.default_value = default_value, s.doc = doc;
  s.pattern = pattern, s.pattern_doc = pattern_doc;
  return add(std::move(s));
}

Schema& Schema::add_int_list(const std::string& path, std::vector<int64_t> default_value,
                             const std::string& doc, Range element_range, Length length) {
  KeySpec s;
  s.path = path, s.type = ValueType::kIntList, s.default_value = std::move(default_value), s.doc = doc;
  s.range = element_range, s.length = length;
  return add(std::move(s));
}

Schema& Schema::add_float_list(const std::string& path, std::vector<double> default_value,
                               const std::string& doc, Range element_range, Length length) {
  KeySpec s;
  s.path = path, s.type = ValueType::kFloatList, s.default_value = std::move(default_value), s.doc = doc;
  s.range = element_range, s.length = length;
  return add(std::move(s));
}

Schema& Schema::add_string_list(const std::string& path, std::vector<std::string> default_value,
                                const std::string& doc, std::vector<std::string> choices,
                                Length length) {
  KeySpec s;
  s.path = path, s.type = ValueType::kStringList, s.default_value = std::move(default_value), s.doc = doc;
  s.choices = std::move(choices), s.length = length;
  return add(std::move(s));
}

Schema& Schema::add_check(const std::string& doc, std::function<void(const Config&)> check) {
  checks_.push_back(ConfigCheck{doc, std::move(check)});
  return *this;
}

const KeySpec* Schema::find(const std::string& path) const {
  auto it = index_.find(path);
  return it == index_.end() ? nullptr : &keys_[it->second];
}

const KeySpec& Schema::at(const std::string& path) const {
  if (const KeySpec* k = find(path)) return *k;
  throw Error("unknown key '" + path + "';" + suggestion_for(path));
}

bool Schema::is_section(const std::string& path) const { return sections_.count(path) > 0; }

std::string Schema::closest_key(const std::string& path) const {
  std::string best;
  size_t best_d = std::max<size_t>(2, path.size() / 4) + 1;
  for (const auto& k : keys_) {
    const size_t d = edit_distance(path, k.path);
    if (d < best_d) best_d = d, best = k.path;
  }
  if (!best.empty()) return best;
  // A right key name in the wrong section ("pad" for "data.augment.pad"): the
  // key whose trailing segments match, nearest overall.
  best_d = static_cast<size_t>(-1);
  for (const auto& k : keys_) {
    const bool suffix = k.path.size() > path.size() &&
                        k.path.compare(k.path.size() - path.size(), path.size(), path) == 0 &&
                        k.path[k.path.size() - path.size() - 1] == '.';
    if (!suffix && last_segment(k.path) != last_segment(path)) continue;
    const size_t d = edit_distance(path, k.path);
    if (d < best_d) best_d = d, best = k.path;
  }
  return best;
}

std::string Schema::suggestion_for(const std::string& path) const {
  const std::string c = closest_key(path);
  return c.empty() ? "" : " did you mean '" + c + "'?";
}

std::string Schema::markdown_table() const {
  auto cell = [](std::string s) {
    std::string out;
    for (char c : s) out += c == '|' ? std::string("\\|") : std::string(1, c);
    return out;
  };
  std::string t = "| key | type | default | constraints | doc |\n|---|---|---|---|---|\n";
  for (const auto& k : keys_)
    t += "| `" + k.path + "` | " + type_name(k.type) + " | `" + cell(value_to_string(k.default_value)) +
         "` | " + cell(k.constraint_text()) + " | " + cell(k.doc) + " |\n";
  return t;
}

}  // namespace rafare
