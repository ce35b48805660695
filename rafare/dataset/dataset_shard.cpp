#include "rafare/dataset/dataset_shard.h"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <filesystem>
#include <map>

#include "rafare/core/atomic_file.h"
#include "rafare/core/error.h"
#include "rafare/dataset/sample_folders.h"

namespace fs = std::filesystem;

namespace rafare::dataset {

Shard parse_shard(const std::string& text, const std::string& option) {
  const size_t slash = text.find('/');
  auto bad = [&] {
    return Error(option + " = '" + text + "': expected K/N with 0 <= K < N (for example 0/4 .. 3/4)");
  };
  if (slash == std::string::npos) throw bad();
  Shard s;
  try {
    size_t a = 0, b = 0;
    s.index = std::stoi(text.substr(0, slash), &a);
    s.count = std::stoi(text.substr(slash + 1), &b);
    if (a != slash || b != text.size() - slash - 1) throw bad();
  } catch (const std::exception&) {
    throw bad();
  }
  if (s.count < 1 || s.index < 0 || s.index >= s.count) throw bad();
  return s;
}

namespace {

std::string replace_all(std::string s, const std::string& from, const std::string& to) {
  for (size_t p = s.find(from); p != std::string::npos; p = s.find(from, p + to.size())) s.replace(p, from.size(), to);
  return s;
}

// Splits, report and dataset.yaml of the whole set of samples.
void write_whole(const std::string& root, const std::string& yaml_template,
                 const std::vector<std::pair<int, std::string>>& samples, const std::string& report_name,
                 const std::string& report_header, const std::vector<std::pair<int, std::string>>& report_rows,
                 double holdout) {
  std::vector<std::string> ids;
  for (const auto& [i, id] : samples) ids.push_back(id);
  if (!report_name.empty()) {
    std::string csv = report_header;
    for (const auto& [i, line] : report_rows) csv += line;
    write_file_atomically((fs::path(root) / report_name).string(), csv);
  }
  const std::array<int, 3> splits = write_splits(root, ids, holdout);
  std::string yaml = replace_all(yaml_template, "@COUNT@", std::to_string(ids.size()));
  yaml = replace_all(yaml, "@TRAIN@", std::to_string(splits[0]));
  yaml = replace_all(yaml, "@VAL@", std::to_string(splits[1]));
  yaml = replace_all(yaml, "@TEST@", std::to_string(splits[2]));
  write_file_atomically((fs::path(root) / "dataset.yaml").string(), yaml);
}

}  // namespace

void write_dataset_parts(const DatasetParts& p, const Shard& shard) {
  if (shard.whole()) {
    write_whole(p.root, p.yaml_template, p.samples, p.report_name, p.report_header, p.report_rows, p.holdout);
    return;
  }
  YAML::Emitter e;
  e << YAML::BeginMap;
  e << YAML::Key << "shard" << YAML::Value << shard.str();
  e << YAML::Key << "writer" << YAML::Value << p.writer;
  e << YAML::Key << "holdout" << YAML::Value << p.holdout;
  e << YAML::Key << "samples" << YAML::Value << YAML::BeginSeq;
  for (const auto& [i, id] : p.samples)
    e << YAML::Flow << YAML::BeginSeq << i << YAML::DoubleQuoted << id << YAML::EndSeq;
  e << YAML::EndSeq;
  e << YAML::Key << "report_name" << YAML::Value << p.report_name;
  e << YAML::Key << "report_header" << YAML::Value << YAML::DoubleQuoted << p.report_header;
  e << YAML::Key << "report_rows" << YAML::Value << YAML::BeginSeq;
  for (const auto& [i, line] : p.report_rows)
    e << YAML::Flow << YAML::BeginSeq << i << YAML::DoubleQuoted << line << YAML::EndSeq;
  e << YAML::EndSeq;
  e << YAML::Key << "dataset_yaml" << YAML::Value << YAML::Literal << p.yaml_template;
  e << YAML::EndMap;
  write_file_atomically((fs::path(p.root) / "shard.yaml").string(),
                        "# Written by `rafare " + p.writer + " --shard " + shard.str() +
                            "`: one part of a dataset; `rafare merge-datasets OUT PART...` joins the parts.\n" +
                            e.c_str() + "\n");
}

namespace {

struct Part {
  std::string dir;
  Shard shard;
  std::string writer, yaml_template, report_name, report_header;
  std::vector<std::pair<int, std::string>> samples, report_rows;
  double holdout = kDefaultHoldout;
};

Part read_part(const std::string& dir) {
  const fs::path file = fs::path(dir) / "shard.yaml";
  if (!fs::exists(file)) {
    if (fs::exists(fs::path(dir) / "dataset.yaml"))
      throw Error("merge-datasets: '" + dir + "' is a whole dataset (dataset.yaml), not a part made with --shard K/N");
    throw Error("merge-datasets: '" + file.string() + "' does not exist: '" + dir +
                "' is not a part made with --shard K/N (or it did not finish)");
  }
  Part p;
  p.dir = dir;
  try {
    const YAML::Node n = YAML::LoadFile(file.string());
    p.shard = parse_shard(n["shard"].as<std::string>(), file.string() + ": shard");
    p.writer = n["writer"].as<std::string>();
    // (parts written before the option have none: the default split)
    if (n["holdout"]) p.holdout = n["holdout"].as<double>();
    if (const std::string e = holdout_error(p.holdout, file.string() + ": holdout"); !e.empty()) throw Error(e);
    p.yaml_template = n["dataset_yaml"].as<std::string>();
    p.report_name = n["report_name"].as<std::string>();
    p.report_header = n["report_header"].as<std::string>();
    for (const auto& s : n["samples"]) p.samples.emplace_back(s[0].as<int>(), s[1].as<std::string>());
    for (const auto& s : n["report_rows"]) p.report_rows.emplace_back(s[0].as<int>(), s[1].as<std::string>());
  } catch (const YAML::Exception& e) {
    throw Error("merge-datasets: '" + file.string() + "' is not a valid shard file: " + e.what());
  }
  return p;
}

}  // namespace

MergeSummary merge_datasets(const std::string& out, const std::vector<std::string>& dirs, bool move) {
  if (dirs.empty()) throw Error("merge-datasets: no parts given, expected the N folders made with --shard K/N");
  if (fs::exists(fs::path(out) / "dataset.yaml"))
    throw Error("merge-datasets: '" + (fs::path(out) / "dataset.yaml").string() + "' exists: the folder already holds a dataset");
  std::vector<Part> parts;
  for (const auto& d : dirs) parts.push_back(read_part(d));
  const int n = parts[0].shard.count;
  std::map<int, const Part*> by_index;
  for (const Part& p : parts) {
    if (p.shard.count != n)
      throw Error("merge-datasets: '" + p.dir + "' is shard " + p.shard.str() + " but '" + parts[0].dir + "' is " +
                  parts[0].shard.str() + ": parts of one dataset share N");
    if (!by_index.emplace(p.shard.index, &p).second)
      throw Error("merge-datasets: shard " + p.shard.str() + " is given twice ('" + by_index[p.shard.index]->dir +
                  "' and '" + p.dir + "')");
    if (p.yaml_template != parts[0].yaml_template || p.writer != parts[0].writer || p.holdout != parts[0].holdout ||
        p.report_header != parts[0].report_header || p.report_name != parts[0].report_name)
      throw Error("merge-datasets: '" + p.dir + "' was made with other settings than '" + parts[0].dir +
                  "' (their shard.yaml dataset_yaml or holdout differ): parts of one dataset need the same command but --shard");
    for (const auto& [i, id] : p.samples) {
      if (!p.shard.has(i))
        throw Error("merge-datasets: '" + p.dir + "' lists sample " + std::to_string(i) + ", which is not in shard " +
                    p.shard.str());
      if (!fs::is_directory(fs::path(p.dir) / "samples" / id))
        throw Error("merge-datasets: '" + (fs::path(p.dir) / "samples" / id).string() +
                    "' is missing (listed in its shard.yaml)");
    }
  }
  for (int k = 0; k < n; ++k)
    if (!by_index.count(k))
      throw Error("merge-datasets: shard " + std::to_string(k) + "/" + std::to_string(n) + " is missing (given: " +
                  std::to_string(parts.size()) + " of " + std::to_string(n) + " parts)");

  std::vector<std::pair<int, std::string>> samples, rows;
  for (const Part& p : parts) {
    samples.insert(samples.end(), p.samples.begin(), p.samples.end());
    rows.insert(rows.end(), p.report_rows.begin(), p.report_rows.end());
  }
  std::sort(samples.begin(), samples.end());
  std::sort(rows.begin(), rows.end());
  fs::create_directories(fs::path(out) / "samples");
  for (const Part& p : parts)
    for (const auto& [i, id] : p.samples) {
      const fs::path from = fs::path(p.dir) / "samples" / id, to = fs::path(out) / "samples" / id;
      const fs::path tmp = fs::path(out) / "samples" / ("." + id + ".merge.tmp");
      fs::remove_all(tmp);
      if (move)
        fs::rename(from, tmp);
      else
        fs::copy(from, tmp, fs::copy_options::recursive);
      fs::remove_all(to);
      fs::rename(tmp, to);
    }
  write_whole(out, parts[0].yaml_template, samples, parts[0].report_name, parts[0].report_header, rows,
              parts[0].holdout);
  return {static_cast<int>(parts.size()), static_cast<int>(samples.size())};
}

}  // namespace rafare::dataset
