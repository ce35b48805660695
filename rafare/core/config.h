#pragma once
// A resolved configuration: every key of a Schema with its final typed value,
// after `_base_` inheritance, deep merging and command-line overrides
// (detectron2 / mmengine style). Everything is validated while loading, so a
// Config that exists is complete and well-typed and the getters only fail on a
// programming mistake (unknown key or wrong getter type).
//
// Config files (YAML):
//   _base_: ../data/embedded.yaml          # or a list, merged in order, later wins;
//                                          # relative to this file, recursively
//   data:
//     resolution: 256                      # deep-merged into the bases
//     augment:
//       _delete_: true                     # drop the bases' data.augment, then set:
//       enabled: false                     # (unset keys fall back to schema defaults)
// Overrides "data.resolution=256", "data.augment.pad=0.2", "x.list=[1,2,3]" are
// parsed as YAML and applied last; their key must exist in the schema.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "rafare/core/config_schema.h"

namespace rafare {

class Config {
 public:
  // Every key of `schema` at its default (after the schema's checks pass).
  static Config defaults(const Schema& schema, const std::string& name = "defaults");

  // True if `path` is a key (not a section) of this config.
  bool has(const std::string& path) const;

  // Typed getters. Throw rafare::Error naming the key on an unknown key (with a
  // suggestion) or a key of another type; there is no conversion between types.
  bool get_bool(const std::string& path) const;
  int64_t get_int(const std::string& path) const;
  double get_float(const std::string& path) const;
  const std::string& get_string(const std::string& path) const;
  const std::vector<int64_t>& get_int_list(const std::string& path) const;
  const std::vector<double>& get_float_list(const std::string& path) const;
  const std::vector<std::string>& get_string_list(const std::string& path) const;
  const Value& get(const std::string& path) const;

  // Where the value of `path` was set: a config file's path, "command-line
  // override 'k=v'", or "default".
  const std::string& origin(const std::string& path) const;

  // Key paths in schema declaration order.
  std::vector<std::string> keys() const;
  const Schema& schema() const { return *schema_; }

  // The loaded file's stem ("base" for configs/base.yaml), e.g. for the default
  // work dir experiments/<name>/; the `name` argument for defaults().
  const std::string& name() const { return name_; }
  // The loaded file's path as given; "" for defaults().
  const std::string& source_path() const { return source_path_; }

  // Every key, defaults included, as nested YAML mappings in schema order;
  // loading it back with the same schema gives an equal Config. With
  // `with_docs`, each key is preceded by its doc as a comment.
  std::string to_yaml(bool with_docs = false) const;
  // Writes to_yaml(true) to `path` atomically.
  void save(const std::string& path) const;

  // Same keys and values (name, source and origins are not compared).
  bool operator==(const Config& other) const;
  bool operator!=(const Config& other) const { return !(*this == other); }

 private:
  friend Config load_config(const std::string&, const std::vector<std::string>&, const Schema&);
  Config() = default;
  size_t index_of(const std::string& path, ValueType wanted) const;
  void run_checks(const std::string& where) const;

  std::shared_ptr<const Schema> schema_;  // a copy: the Config outlives whoever built it
  std::vector<Value> values_;             // parallel to schema_->keys()
  std::vector<std::string> origins_;
  std::string name_, source_path_;
};

// Loads `yaml_path` with its `_base_` chain, applies `overrides` ("key.path=value"),
// fills missing keys from the schema defaults and runs the schema's checks.
// Throws rafare::Error naming the file (or override) and the full key path on: a
// missing or unparsable file (with yaml-cpp's line and column), a `_base_` cycle
// (showing the chain), an unknown key (suggesting the closest valid key), a value
// of the wrong type (naming the value and the expected type), a value out of
// range / not one of the choices / of the wrong form or list length.
Config load_config(const std::string& yaml_path, const std::vector<std::string>& overrides,
                   const Schema& schema);
inline Config load_config(const std::string& yaml_path, const Schema& schema) {
  return load_config(yaml_path, {}, schema);
}

}  // namespace rafare
