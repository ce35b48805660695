#pragma once
// The declared shape of a configuration: every key a config file may set, with
// its type, default, one-line doc and constraints. Components declare their own
// keys into a shared Schema (`void declare_X(Schema&)`), so one Schema describes
// the whole program and an unknown or mistyped key is caught before any work.
//
// Key paths are dotted ("data.augment.pad"); each segment is [a-z0-9_]+ and starts
// with a letter. A path is either a key (a leaf holding a value) or a section (a
// prefix of other keys), never both.
#include <cstdint>
#include <functional>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <variant>
#include <vector>

namespace rafare {

class Config;

enum class ValueType { kBool, kInt, kFloat, kString, kIntList, kFloatList, kStringList };

// "bool", "int", "float", "string", "list of int", "list of float", "list of string".
std::string type_name(ValueType type);

// One typed value; the alternative matches ValueType in declaration order
// (int is int64_t, float is double).
using Value = std::variant<bool, int64_t, double, std::string, std::vector<int64_t>,
                           std::vector<double>, std::vector<std::string>>;

ValueType type_of(const Value& value);

// The value as it would appear in YAML flow style: true, 3, 0.5, "cpu", [1, 2].
// Floats print the shortest text that reads back to the same double.
std::string value_to_string(const Value& value);

// Allowed interval of a number (or of every element of a number list).
struct Range {
  std::optional<double> min, max;
  bool min_exclusive = false, max_exclusive = false;

  static Range any() { return {}; }
  static Range at_least(double lo) { return {lo, std::nullopt, false, false}; }
  static Range greater_than(double lo) { return {lo, std::nullopt, true, false}; }
  static Range at_most(double hi) { return {std::nullopt, hi, false, false}; }
  static Range between(double lo, double hi) { return {lo, hi, false, false}; }  // closed

  bool unbounded() const { return !min && !max; }
  bool contains(double x) const;
  std::string describe() const;  // "[0, 1]", ">= 16", "> 0", "(0, 1]"
};

// Allowed element count of a list.
struct Length {
  std::optional<size_t> min, max;

  static Length any() { return {}; }
  static Length exactly(size_t n) { return {n, n}; }
  static Length at_least(size_t n) { return {n, std::nullopt}; }
  static Length between(size_t lo, size_t hi) { return {lo, hi}; }

  bool unbounded() const { return !min && !max; }
  bool contains(size_t n) const;
  std::string describe() const;  // "exactly 3", "at least 1", "between 2 and 4"
};

struct KeySpec {
  std::string path;
  ValueType type = ValueType::kInt;
  Value default_value;
  std::string doc;
  Range range;                       // numbers and number lists (per element)
  Length length;                     // lists
  std::vector<std::string> choices;  // strings and string lists (per element); empty = free
  std::string pattern;               // strings: ECMAScript regex the whole value must match
  std::string pattern_doc;           // the pattern in words for messages: "cpu, cuda or cuda:N"

  // The constraints in words ("[0, 1]", "one of: a, b", ...); "" if none.
  std::string constraint_text() const;

  // Throws rafare::Error "<where>: key '<path>' ..." naming the value and the
  // range / choices / form / length it violates. `value` must already have `type`.
  void check(const Value& value, const std::string& where) const;
};

// A rule over several keys (e.g. scale_min <= scale_max), run on the resolved config.
struct ConfigCheck {
  std::string doc;
  // Throws rafare::Error describing the violation (naming keys and values).
  std::function<void(const Config&)> check;
};

class Schema {
 public:
  // Each add_* declares one key and returns *this for chaining. Throws
  // rafare::Error (a programming mistake) on a malformed or duplicate path, a
  // path that collides with a section, or a default that violates its own
  // constraints.
  Schema& add_bool(const std::string& path, bool default_value, const std::string& doc);
  Schema& add_int(const std::string& path, int64_t default_value, const std::string& doc,
                  Range range = {});
  Schema& add_float(const std::string& path, double default_value, const std::string& doc,
                    Range range = {});
  Schema& add_string(const std::string& path, const std::string& default_value,
                     const std::string& doc, std::vector<std::string> choices = {});
  // A free-form string whose whole text must match `pattern` (ECMAScript);
  // `pattern_doc` describes the form in messages.
  Schema& add_string_matching(const std::string& path, const std::string& default_value,
                              const std::string& doc, const std::string& pattern,
                              const std::string& pattern_doc);
  Schema& add_int_list(const std::string& path, std::vector<int64_t> default_value,
                       const std::string& doc, Range element_range = {}, Length length = {});
  Schema& add_float_list(const std::string& path, std::vector<double> default_value,
                         const std::string& doc, Range element_range = {}, Length length = {});
  Schema& add_string_list(const std::string& path, std::vector<std::string> default_value,
                          const std::string& doc, std::vector<std::string> choices = {},
                          Length length = {});
  Schema& add_check(const std::string& doc, std::function<void(const Config&)> check);

  // nullptr if `path` is not a key.
  const KeySpec* find(const std::string& path) const;
  // Throws rafare::Error "unknown key '<path>'; did you mean '<closest>'?".
  const KeySpec& at(const std::string& path) const;
  bool has_key(const std::string& path) const { return find(path) != nullptr; }
  // True if `path` is a proper prefix (whole segments) of some key; "" is the root section.
  bool is_section(const std::string& path) const;

  // Keys in declaration order.
  const std::vector<KeySpec>& keys() const { return keys_; }
  const std::vector<ConfigCheck>& checks() const { return checks_; }

  // The declared key closest to `path` (edit distance on the dotted path, or a
  // key ending in the same segment), or "" if nothing is plausibly meant.
  std::string closest_key(const std::string& path) const;
  // " did you mean 'x'?" or "" — appended to unknown-key messages.
  std::string suggestion_for(const std::string& path) const;

  // Every key as a Markdown table: key | type | default | constraints | doc.
  std::string markdown_table() const;

 private:
  Schema& add(KeySpec spec);

  std::vector<KeySpec> keys_;
  std::map<std::string, size_t> index_;  // path -> position in keys_
  std::set<std::string> sections_;       // every proper prefix of a key, "" included
  std::vector<ConfigCheck> checks_;
};

}  // namespace rafare
