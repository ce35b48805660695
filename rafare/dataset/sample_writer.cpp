#include "rafare/dataset/sample_writer.h"

#include <algorithm>
#include <chrono>
#include <filesystem>

#include "rafare/core/atomic_file.h"
#include "rafare/core/error.h"
#include "rafare/core/npy.h"
#include "rafare/geometry/box_filter.h"
#include "rafare/geometry/mesh_io.h"
#include "rafare/geometry/signed_distance.h"
#include "rafare/render/image_io.h"

namespace fs = std::filesystem;

namespace rafare::dataset {

namespace {

double lap(std::chrono::steady_clock::time_point* last) {
  const auto now = std::chrono::steady_clock::now();
  const double s = std::chrono::duration<double>(now - *last).count();
  *last = now;
  return s;
}

void check_image(const cv::Mat& m, int type, const cv::Size& size, const std::string& what, const char* name) {
  if (m.empty() || m.type() != type || m.size() != size)
    throw Error(what + ": " + name + " is " + std::to_string(m.cols) + "x" + std::to_string(m.rows) +
                " of type " + std::to_string(m.type()) + ", expected " + std::to_string(size.width) + "x" +
                std::to_string(size.height) + " of type " + std::to_string(type));
}

}  // namespace

void write_pair_sample(const std::string& dir_name, const std::string& what, const PairImages& images,
                       const geometry::TriangleMesh& mesh, const SdfSampling& o, Random& rng, nlohmann::json meta,
                       SampleWriteTimes* times) {
  SampleWriteTimes local;
  SampleWriteTimes* t = times ? times : &local;
  auto last = std::chrono::steady_clock::now();
  const fs::path dir(dir_name);
  if (images.image.empty() || images.image.type() != CV_8UC3 || images.image.rows != images.image.cols)
    throw Error(what + ": image must be a square CV_8UC3 image");
  const cv::Size size = images.image.size();
  check_image(images.parsing, CV_8U, size, what, "parsing");
  check_image(images.normal_front, CV_8UC3, size, what, "normal_front");
  check_image(images.normal_back, CV_8UC3, size, what, "normal_back");
  if (!geometry::is_watertight_and_oriented(mesh)) throw Error(what + ": the mesh is not watertight and oriented");
  for (const auto& v : mesh.vertices)
    if (!v.allFinite() || v.cwiseAbs().maxCoeff() >= 1.0)
      throw Error(what + ": the mesh has a vertex outside the cube (-1, 1)^3 or not finite");

  render::write_png((dir / "image.png").string(), images.image);
  render::write_png((dir / "parsing.png").string(), images.parsing);
  render::write_png((dir / "normal_front.png").string(), images.normal_front);
  render::write_png((dir / "normal_back.png").string(), images.normal_back);
  t->write_images += lap(&last);

  geometry::write_obj((dir / "mesh.obj").string(), mesh);
  if (!mesh.face_labels.empty())
    write_npy<uint8_t>((dir / "mesh_labels.npy").string(), mesh.face_labels,
                       {static_cast<int64_t>(mesh.face_labels.size())});
  t->write_mesh += lap(&last);

  const geometry::SignedDistance sdf(mesh);
  const geometry::BandSamples band = sdf.narrow_band(o.grid, o.band);
  t->band += lap(&last);
  // A uniform subset of the band: partial Fisher-Yates, then node order.
  std::vector<size_t> pick(band.index.size());
  for (size_t i = 0; i < pick.size(); ++i) pick[i] = i;
  const size_t n = std::min(pick.size(), static_cast<size_t>(o.points));
  for (size_t i = 0; i < n; ++i) {
    const size_t j = i + static_cast<size_t>(rng.uniform() * static_cast<double>(pick.size() - i));
    std::swap(pick[i], pick[std::min(j, pick.size() - 1)]);
  }
  pick.resize(n);
  std::sort(pick.begin(), pick.end());
  t->band += lap(&last);
  // The box mean at the picked nodes only: the same values as filtering the
  // whole band (bit for bit), without summing the nodes not written.
  const std::vector<float> box = geometry::box_filter_band(sdf, band, 5, pick);
  t->box_filter += lap(&last);
  const int64_t Rg = o.grid;
  const double h = 2.0 / o.grid;
  std::vector<float> rows(n * 5);
  for (size_t s = 0; s < n; ++s) {
    const int64_t idx = band.index[pick[s]];
    rows[5 * s + 0] = static_cast<float>(-1 + h * static_cast<double>(idx / (Rg * Rg)));
    rows[5 * s + 1] = static_cast<float>(-1 + h * static_cast<double>((idx / Rg) % Rg));
    rows[5 * s + 2] = static_cast<float>(-1 + h * static_cast<double>(idx % Rg));
    rows[5 * s + 3] = band.d[pick[s]];
    rows[5 * s + 4] = box[s];
  }
  write_npy<float>((dir / "sdf_samples.npy").string(), rows, {static_cast<int64_t>(n), 5});
  meta["band_nodes"] = band.index.size();
  write_file_atomically((dir / "meta.json").string(), meta.dump(2) + "\n");
  t->write_samples += lap(&last);
}

}  // namespace rafare::dataset
