#include "rafare/dataset/sample_pose.h"

#include <Eigen/LU>
#include <cmath>
#include <nlohmann/json.hpp>

#include "rafare/core/atomic_file.h"
#include "rafare/core/error.h"
#include "rafare/render/pose.h"

namespace rafare::dataset {

namespace {

double number(const nlohmann::json& meta, const char* key, const std::string& path) {
  const auto it = meta.find(key);
  if (it == meta.end()) throw Error(path + ": key \"" + key + "\" is missing (see datasets/README.md, meta.json)");
  if (!it->is_number() || !std::isfinite(it->get<double>()))
    throw Error(path + ": \"" + key + "\" is " + it->dump() + ", expected a finite number");
  return it->get<double>();
}

}  // namespace

SamplePose read_sample_pose(const std::string& path) {
  nlohmann::json meta;
  try {
    meta = nlohmann::json::parse(read_file(path));
  } catch (const nlohmann::json::exception& e) {
    throw Error(path + ": not valid JSON: " + e.what());
  }
  if (!meta.is_object()) throw Error(path + ": expected a JSON object");
  SamplePose p;
  p.yaw = number(meta, "yaw", path);
  p.pitch = number(meta, "pitch", path);
  p.roll = number(meta, "roll", path);
  p.mm_per_unit = number(meta, "mm_per_unit", path);
  if (!(p.mm_per_unit > 0)) throw Error(path + ": \"mm_per_unit\" is " + std::to_string(p.mm_per_unit) + ", expected > 0");
  const auto c = meta.find("head_center");
  if (c == meta.end()) throw Error(path + ": key \"head_center\" is missing (see datasets/README.md, meta.json)");
  if (!c->is_array() || c->size() != 3)
    throw Error(path + ": \"head_center\" is " + c->dump() + ", expected [x, y, z]");
  for (int k = 0; k < 3; ++k) {
    if (!(*c)[k].is_number()) throw Error(path + ": \"head_center\" is " + c->dump() + ", expected 3 numbers");
    p.head_center[k] = (*c)[k].get<double>();
  }
  p.rotation = render::head_rotation(p.yaw, p.pitch, p.roll);
  if (const auto r = meta.find("rotation"); r != meta.end()) {
    auto bad = [&] { return Error(path + ": \"rotation\" is " + r->dump() + ", expected a 3x3 rotation matrix"); };
    if (!r->is_array() || r->size() != 3) throw bad();
    for (int i = 0; i < 3; ++i) {
      if (!(*r)[i].is_array() || (*r)[i].size() != 3) throw bad();
      for (int j = 0; j < 3; ++j) {
        if (!(*r)[i][j].is_number()) throw bad();
        p.rotation(i, j) = (*r)[i][j].get<double>();
      }
    }
    if (!(p.rotation.transpose() * p.rotation).isApprox(Eigen::Matrix3d::Identity(), 1e-6) ||
        p.rotation.determinant() < 0)
      throw bad();
  }
  return p;
}

void place_head(geometry::TriangleMesh* mesh, const SamplePose& pose) {
  Eigen::Vector3d lo, hi;
  geometry::bounds(*mesh, &lo, &hi);
  const Eigen::Vector3d centre = 0.5 * (lo + hi);
  for (auto& v : mesh->vertices) v = pose.rotation * (v - centre) * (10.0 / pose.mm_per_unit) + pose.head_center;
}

}  // namespace rafare::dataset
