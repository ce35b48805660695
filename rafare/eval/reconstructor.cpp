#include "rafare/eval/reconstructor.h"

#include <torch/types.h>
#include <c10/core/InferenceMode.h>
#include <torch/nn/module.h>

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <map>
#include <optional>
#include <set>

#include "rafare/core/config.h"
#include "rafare/core/error.h"
#include "rafare/core/labels.h"
#include "rafare/core/rafare_schema.h"
#include "rafare/data/pair_dataset.h"
#include "rafare/engine/model_bundle.h"
#include "rafare/eval/grid_evaluator.h"
#include "rafare/geometry/marching_cubes.h"
#include "rafare/models/column_query.h"
#include "rafare/models/hierarchical_sdf.h"
#include "rafare/models/normal_carving.h"
#include "rafare/models/sdf_nets.h"
#include "rafare/nn/pix2pixhd.h"
#include "rafare/render/image_resize.h"
#include "rafare/render/renderer.h"

namespace fs = std::filesystem;

namespace rafare::eval {
namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

std::string size_text(const cv::Mat& m) { return std::to_string(m.cols) + "x" + std::to_string(m.rows); }

std::string shape_text(at::IntArrayRef s) {
  std::string t = "[";
  for (size_t i = 0; i < s.size(); ++i) t += (i ? ", " : "") + std::to_string(s[i]);
  return t + "]";
}

void check_pair(const cv::Mat& image, const cv::Mat& parsing) {
  if (image.empty() || image.type() != CV_8UC3)
    throw Error("reconstruct: image must be 8-bit 3-channel (BGR), found " +
                (image.empty() ? std::string("an empty image") : "type " + std::to_string(image.type())));
  if (parsing.empty() || parsing.type() != CV_8UC1)
    throw Error("reconstruct: parsing must be 8-bit single-channel labels, found " +
                (parsing.empty() ? std::string("an empty map") : "type " + std::to_string(parsing.type())));
  if (image.size() != parsing.size())
    throw Error("reconstruct: image is " + size_text(image) + " but parsing is " + size_text(parsing) +
                "; expected the same size");
}

// Copies `entries` into `module` when they hold exactly its keys and shapes.
void load_state(torch::nn::Module& module, const std::string& file) {
  const auto entries = read_torch_state_dict(file);
  std::map<std::string, at::Tensor> given(entries.begin(), entries.end());
  std::set<std::string> ours;
  at::NoGradGuard no_grad;
  auto take = [&](const std::string& key, at::Tensor t) {
    ours.insert(key);
    auto it = given.find(key);
    if (it == given.end())
      throw Error("bundle file '" + file + "' has no '" + key + "', which the network of model.yaml has");
    if (it->second.sizes() != t.sizes())
      throw Error("bundle file '" + file + "': '" + key + "' has shape " + shape_text(it->second.sizes()) +
                  ", the network of model.yaml expects " + shape_text(t.sizes()));
    t.copy_(it->second.to(t.device(), t.scalar_type()));
  };
  for (const auto& p : module.named_parameters(true))
    if (p.value().defined()) take(p.key(), p.value());
  for (const auto& b : module.named_buffers(true))
    if (b.value().defined()) take(b.key(), b.value());
  for (const auto& [k, t] : entries)
    if (!ours.count(k)) throw Error("bundle file '" + file + "' has '" + k + "', which the network of model.yaml lacks");
}

cv::Mat to_mat(const at::Tensor& t, int channels, const std::string& what) {
  const bool ok = t.defined() && t.scalar_type() == at::kByte &&
                  ((channels == 3 && t.dim() == 3 && t.size(2) == 3) || (channels == 1 && t.dim() == 2));
  if (!ok)
    throw Error("reconstruct: " + what + " must be uint8 " + (channels == 3 ? "[H, W, 3]" : "[H, W]") + ", found " +
                (t.defined() ? shape_text(t.sizes()) + " " + std::string(c10::toString(t.scalar_type())) : "none"));
  const at::Tensor c = t.to(at::kCPU).contiguous();
  cv::Mat m(int(c.size(0)), int(c.size(1)), channels == 3 ? CV_8UC3 : CV_8UC1, const_cast<uint8_t*>(c.data_ptr<uint8_t>()));
  return m.clone();
}

at::Tensor grid_tensor(const geometry::Grid& g) {
  const int64_t R = g.resolution;
  return at::from_blob(const_cast<float*>(g.values.data()), {R, R, R}, at::TensorOptions().dtype(at::kFloat)).clone();
}

}  // namespace

// --- inputs (the loader's formula, rafare/data/pair_dataset.cpp PairDataset::load) ---

at::Tensor network_input(const cv::Mat& image, const cv::Mat& parsing) {
  check_pair(image, parsing);
  const int h = image.rows, w = image.cols;
  const size_t hw = size_t(h) * w;
  at::Tensor in = at::empty({1, 4, h, w}, at::TensorOptions().dtype(at::kFloat));
  float* p = in.data_ptr<float>();
  for (int r = 0; r < h; ++r) {
    const cv::Vec3b* px = image.ptr<cv::Vec3b>(r);
    const uint8_t* pl = parsing.ptr<uint8_t>(r);
    for (int c = 0; c < w; ++c) {
      const int label = pl[c];
      if (label >= kNumLabels)
        throw Error("reconstruct: parsing label " + std::to_string(label) + " at row " + std::to_string(r) +
                    ", column " + std::to_string(c) + "; expected CelebAMask-HQ ids 0..18");
      const size_t k = size_t(r) * w + c;
      const float on = is_face_label(label) ? 1.0f : 0.0f;
      for (int ch = 0; ch < 3; ++ch) p[ch * hw + k] = on * (px[c][2 - ch] / 127.5f - 1.0f);  // BGR -> RGB
      p[3 * hw + k] = on * static_cast<float>(kLabelGroup[label]) * 20.0f / 255.0f;
    }
  }
  return in;
}

at::Tensor rgb_input(const cv::Mat& image) {
  const int h = image.rows, w = image.cols;
  at::Tensor t = at::from_blob(image.data, {h, w, 3}, {int64_t(image.step[0]), 3, 1}, at::TensorOptions().dtype(at::kByte));
  return (t.flip({2}).permute({2, 0, 1}).to(at::kFloat) / 127.5f - 1.0f).unsqueeze(0).contiguous();
}

at::Tensor face_mask(const cv::Mat& parsing) {
  at::Tensor m = at::empty({1, 1, parsing.rows, parsing.cols}, at::TensorOptions().dtype(at::kFloat));
  float* p = m.data_ptr<float>();
  for (int r = 0; r < parsing.rows; ++r)
    for (int c = 0; c < parsing.cols; ++c) *p++ = is_face_label(parsing.at<uint8_t>(r, c)) ? 1.f : 0.f;
  return m;
}

// --- Reconstructor -----------------------------------------------------------

struct Reconstructor::Impl {
  std::string dir;
  at::Device device{at::kCPU};
  ModelConfig model;
  int input_resolution = 512;
  double truncation = 0;  // train.base.truncation: f_base is a distance only within it
  std::shared_ptr<models::PixelAlignedNetImpl> base, fine;
  std::shared_ptr<nn::LocalEnhancerImpl> normal_front, normal_back;
};

Reconstructor::Reconstructor(const std::string& bundle_dir, const std::string& device)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.dir = bundle_dir;
  if (!fs::is_directory(bundle_dir)) throw Error("model bundle '" + bundle_dir + "' is not a folder");
  try {
    m.device = at::Device(device);
  } catch (const std::exception&) {
    throw Error("--device '" + device + "': expected cpu, cuda or cuda:N");
  }
  const fs::path yaml = fs::path(bundle_dir) / "model.yaml";
  const fs::path base = fs::path(bundle_dir) / "base.pth";
  if (!fs::exists(yaml)) throw Error("model bundle '" + bundle_dir + "' has no model.yaml (made by rafare export?)");
  if (!fs::exists(base)) throw Error("model bundle '" + bundle_dir + "' has no base.pth (made by rafare export?)");
  const Config config = load_config(yaml.string(), {}, rafare_schema());
  m.model = model_config_from(config);
  m.input_resolution = int(config.get_int("data.resolution"));
  m.truncation = config.get_float("train.base.truncation");

  auto build = [&](const std::string& name) -> std::shared_ptr<torch::nn::Module> {
    const fs::path file = fs::path(bundle_dir) / (name + ".pth");
    if (!fs::exists(file)) return nullptr;
    std::shared_ptr<torch::nn::Module> net = default_module_factory(name, config);
    if (!net) return nullptr;
    load_state(*net, file.string());
    net->to(m.device);
    net->eval();
    return net;
  };
  m.base = std::dynamic_pointer_cast<models::PixelAlignedNetImpl>(build("base"));
  if (!m.base) throw Error("model bundle '" + bundle_dir + "': base.pth could not be built into a network");
  if (m.model.type != "occupancy") m.fine = std::dynamic_pointer_cast<models::PixelAlignedNetImpl>(build("fine"));
  if (fs::exists(fs::path(bundle_dir) / "normal_front.pth") && fs::exists(fs::path(bundle_dir) / "normal_back.pth")) {
    m.normal_front = std::dynamic_pointer_cast<nn::LocalEnhancerImpl>(build("normal_front"));
    m.normal_back = std::dynamic_pointer_cast<nn::LocalEnhancerImpl>(build("normal_back"));
  }
}

Reconstructor::~Reconstructor() = default;

int Reconstructor::input_resolution() const { return impl_->input_resolution; }
bool Reconstructor::has_fine() const { return impl_->fine != nullptr; }
bool Reconstructor::has_normals() const { return impl_->normal_front && impl_->normal_back; }
const ModelConfig& Reconstructor::model() const { return impl_->model; }

Reconstruction Reconstructor::reconstruct(const at::Tensor& image_rgb, const at::Tensor& parsing,
                                          const ReconstructOptions& options) {
  cv::Mat rgb = to_mat(image_rgb, 3, "image"), bgr;
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  return reconstruct(bgr, to_mat(parsing, 1, "parsing"), options);
}

Reconstruction Reconstructor::reconstruct(const cv::Mat& image, const cv::Mat& parsing, const ReconstructOptions& o) {
  Impl& m = *impl_;
  check_pair(image, parsing);
  if (image.rows != m.input_resolution || image.cols != m.input_resolution)
    throw Error("reconstruct: image is " + size_text(image) + ", the model takes " +
                std::to_string(m.input_resolution) + "x" + std::to_string(m.input_resolution) +
                " (data.resolution of model.yaml); resize it first");
  const int R = o.resolution;
  if (R < 16 || R % 2 != 0) throw Error("reconstruct: resolution " + std::to_string(R) + ", expected an even number >= 16");
  if (o.border < 0 || 2 * o.border >= R) throw Error("reconstruct: border " + std::to_string(o.border) + " does not fit R = " + std::to_string(R));

  c10::InferenceMode inference;
  const auto t_start = Clock::now();
  Reconstruction out;
  const bool occupancy = m.model.type == "occupancy";
  out.used_fine = o.use_fine && m.fine && !occupancy;
  const bool given_normals = o.normal_front.defined() && o.normal_back.defined();
  if (o.normal_front.defined() != o.normal_back.defined())
    throw Error("reconstruct: give both normal maps (front and back) or neither");
  if (given_normals && (o.normal_front.dim() != 4 || o.normal_front.size(0) != 1 || o.normal_front.size(1) != 3 ||
                        o.normal_front.size(2) != o.normal_front.size(3) || o.normal_front.sizes() != o.normal_back.sizes()))
    throw Error("reconstruct: the given normal maps must both be [1, 3, S, S], found " +
                shape_text(o.normal_front.sizes()) + " and " + shape_text(o.normal_back.sizes()));
  out.used_normals = o.use_normals && (has_normals() || given_normals);
  const int64_t k = m.model.hierarchy.box_size();

  // 1. Encoders.
  auto t = Clock::now();
  const at::Tensor input = network_input(image, parsing).to(m.device);
  // flip_average: the mirrored image's feature maps, mirrored back, so that
  // reading them at (u, v) reads the mirrored image's at (-u, v).
  at::Tensor base_mirror, fine_mirror;
  if (o.flip_average) {
    cv::Mat image_m;
    cv::flip(image, image_m, 1);
    const cv::Mat parsing_m = render::flip_parsing(parsing);
    const at::Tensor input_m = network_input(image_m, parsing_m).to(m.device);
    m.base->filter(input_m);
    base_mirror = m.base->features().back().flip({3}).contiguous();
    if (out.used_fine) {
      m.fine->filter(input_m);
      fine_mirror = m.fine->features().back().flip({3}).contiguous();
    }
  }
  m.base->filter(input);
  if (out.used_fine) m.fine->filter(input);
  at::Tensor normal_front, normal_back, normal_mask;
  models::NormalCarving carving(models::NormalCarvingOptions(m.model.carving).resolution(R));
  if (out.used_normals && given_normals) {
    normal_front = o.normal_front.to(at::kCPU, at::kFloat);
    normal_back = o.normal_back.to(at::kCPU, at::kFloat);
    const int64_t nr = normal_front.size(-1);
    at::Tensor mask = face_mask(parsing);
    if (mask.size(-1) != nr) mask = (at::adaptive_avg_pool2d(mask, {nr, nr}) > 0.5).to(at::kFloat);
    normal_mask = mask;
  } else if (out.used_normals) {
    at::Tensor rgb = rgb_input(image), mask = face_mask(parsing);
    const int64_t nr = m.model.normal_resolution;
    if (rgb.size(-1) != nr) {
      // As the trainer's normal view (rafare_trainer.cpp normal_view): area averages, mask kept where mostly face.
      rgb = at::adaptive_avg_pool2d(rgb, {nr, nr});
      mask = (at::adaptive_avg_pool2d(mask, {nr, nr}) > 0.5).to(at::kFloat);
    }
    normal_front = m.normal_front->forward(rgb.to(m.device)).to(at::kCPU);
    normal_back = m.normal_back->forward(rgb.to(m.device)).to(at::kCPU);
    if (o.flip_average) {
      // The mirrored image's maps mirrored back (n_x negated), averaged, renormalized.
      const at::Tensor rgb_m = rgb.flip({3}).to(m.device);
      const at::Tensor sign = at::tensor({-1.f, 1.f, 1.f}).view({1, 3, 1, 1});
      auto averaged = [&](const at::Tensor& own, const at::Tensor& mirrored) {
        const at::Tensor mean = (own + mirrored.to(at::kCPU).flip({3}) * sign) * 0.5;
        return mean / at::linalg_vector_norm(mean, 2, {1}, true).clamp_min(1e-6);
      };
      normal_front = averaged(normal_front, m.normal_front->forward(rgb_m));
      normal_back = averaged(normal_back, m.normal_back->forward(rgb_m));
    }
    normal_mask = mask;
  }
  out.timing.encoders = since(t);
  if (out.used_normals) out.normal_front = normal_front, out.normal_back = normal_back, out.normal_mask = normal_mask;

  // Clean-up columns: the face mask dilated by 13 px at 512 (scaled), sampled
  // at each grid column's pixel (column (x + 1)/2 (W - 1), row (1 - y)/2 (H - 1)).
  cv::Mat face(parsing.size(), CV_8UC1);
  for (int r = 0; r < parsing.rows; ++r)
    for (int c = 0; c < parsing.cols; ++c) face.at<uint8_t>(r, c) = is_face_label(parsing.at<uint8_t>(r, c)) ? 1 : 0;
  const int rad = int(std::lround(o.background_dilation * parsing.cols / 512.0));
  if (rad > 0) cv::dilate(face, face, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * rad + 1, 2 * rad + 1)));
  std::vector<uint8_t> keep(size_t(R) * R);
  const int W = parsing.cols, H = parsing.rows;
  for (int i = 0; i < R; ++i)
    for (int j = 0; j < R; ++j) {
      const double x = -1 + 2.0 * i / R, y = -1 + 2.0 * j / R;
      const int c = std::clamp(int(std::lround((x + 1) / 2 * (W - 1))), 0, W - 1);
      const int r = std::clamp(int(std::lround((1 - y) / 2 * (H - 1))), 0, H - 1);
      keep[size_t(i) * R + j] = face.at<uint8_t>(r, c);
    }

  // 2. Queries.
  t = Clock::now();
  // Every lattice column (i, j), i, j in 0..R, at the (u, v) = (x, -y) of the
  // plain camera; a query point's column is recovered from its (x, y).
  const int Nl = R + 1;
  at::Tensor column_uv = at::empty({int64_t(Nl) * Nl, 2}, at::TensorOptions().dtype(at::kFloat));
  {
    const double h = 2.0 / R;
    float* puv = column_uv.data_ptr<float>();
    for (int i = 0; i < Nl; ++i)
      for (int j = 0; j < Nl; ++j) {
        puv[2 * (size_t(i) * Nl + j)] = float(-1 + h * double(i));
        puv[2 * (size_t(i) * Nl + j) + 1] = -float(-1 + h * double(j));
      }
  }
  // mirror: the same columns on the mirrored map (flip_average), the two
  // predictions averaged.
  auto net_query = [&, Nl](models::ColumnQuery& cq, bool occ, models::ColumnQuery* mirror = nullptr) {
    return [&cq, occ, Nl, R, mirror](const at::Tensor& p) {
      const int64_t n = p.size(0);
      at::Tensor column = at::empty({n}, at::TensorOptions().dtype(at::kLong));
      const at::Tensor pc = p.contiguous();
      const float* pp = pc.data_ptr<float>();
      int64_t* pcol = column.data_ptr<int64_t>();
      for (int64_t t = 0; t < n; ++t) {
        const long i = std::lround((double(pp[3 * t]) + 1) * R / 2), j = std::lround((double(pp[3 * t + 1]) + 1) * R / 2);
        pcol[t] = int64_t(std::clamp(i, 0L, long(Nl - 1))) * Nl + std::clamp(j, 0L, long(Nl - 1));
      }
      const at::Tensor depth = pc.select(1, 2).contiguous();
      at::Tensor v = cq.query(column, depth);
      if (mirror) v = (v + mirror->query(column, depth)) * 0.5f;
      return occ ? 0.5f - v : v;  // occupancy: inside (> 0.5) negative, as an SDF
    };
  };
  models::ColumnQuery base_columns(*m.base, column_uv);
  std::optional<models::ColumnQuery> base_mirror_columns;
  if (o.flip_average) base_mirror_columns.emplace(*m.base, column_uv, base_mirror);
  models::ColumnQuery* base_m = base_mirror_columns ? &*base_mirror_columns : nullptr;
  GridEvalOptions go;
  go.resolution = R;
  go.chunk = o.chunk;
  go.coarse_step = o.coarse_step;
  const int half_box = out.used_fine && m.model.hierarchy.filters_base() ? int(k / 2) : 0;
  go.dilate = half_box;
  go.band = (o.margin_voxels >= 0 ? o.margin_voxels : out.used_fine ? 1.0 : 0.0) * 2.0 / R;
  go.truncation = m.truncation;
  if (out.used_normals) {
    // The carving moves column (i, j) by its own shift: room for that, column by column.
    const at::Tensor shift = at::maximum(carving->grid_displacement(normal_front, normal_mask).abs(),
                                         carving->grid_displacement(normal_back, normal_mask).abs())
                                 .to(at::kFloat)
                                 .contiguous();
    go.column_band.assign(shift.data_ptr<float>(), shift.data_ptr<float>() + shift.numel());
  }
  // Query columns: the clean-up's, dilated by k/2 so the box filter is exact on them.
  go.columns = keep;
  for (int i = 0; i < R; ++i)
    for (int j = 0; j < R; ++j)
      if (!keep[size_t(i) * R + j])
        for (int a = std::max(0, i - half_box); a <= std::min(R - 1, i + half_box) && !go.columns[size_t(i) * R + j]; ++a)
          for (int b = std::max(0, j - half_box); b <= std::min(R - 1, j + half_box); ++b)
            if (keep[size_t(a) * R + b]) {
              go.columns[size_t(i) * R + j] = 1;
              break;
            }
  GridEvalResult base;
  if (o.coarse_to_fine && !occupancy) {
    base = evaluate_grid_coarse_to_fine(net_query(base_columns, false, base_m), go);
  } else {
    go.columns.clear();  // the released dense evaluation: every node
    base = evaluate_grid_dense(net_query(base_columns, occupancy, base_m), go);
  }
  const int64_t views = o.flip_average ? 2 : 1;
  out.base_queries = base.queries * views;
  out.dense_queries = int64_t(R) * R * R * (out.used_fine ? 2 : 1) * views;
  geometry::Grid fine_grid;
  if (out.used_fine) {
    // The fine residual matters only where the surface can be: the surface set.
    models::ColumnQuery fine_columns(*m.fine, column_uv);
    std::optional<models::ColumnQuery> fine_mirror_columns;
    if (o.flip_average) fine_mirror_columns.emplace(*m.fine, column_uv, fine_mirror);
    fine_grid = evaluate_nodes(net_query(fine_columns, false, fine_mirror_columns ? &*fine_mirror_columns : nullptr), R,
                               base.surface, 0.f, o.chunk, &out.fine_queries);
    out.fine_queries *= views;
  }
  m.base->clear_features();
  if (m.fine) m.fine->clear_features();
  out.timing.queries = since(t);

  // The released clean-ups (background columns outside, the border) on a
  // grid tensor, then marching cubes and the largest component.
  auto cleaned_grid = [&](const at::Tensor& values) {
    const at::Tensor v = values.contiguous();
    geometry::Grid g(R, 0.f);
    std::copy(v.data_ptr<float>(), v.data_ptr<float>() + v.numel(), g.values.begin());
    for (int i = 0; i < R; ++i)
      for (int j = 0; j < R; ++j) {
        const bool column_off = !keep[size_t(i) * R + j];
        const bool edge_ij = i < o.border || j < o.border || i >= R - o.border || j >= R - o.border;
        for (int kk = 0; kk < R; ++kk) {
          float& x = g.at(i, j, kk);
          if (column_off) x = 1.f;
          else if (edge_ij || kk < o.border || kk >= R - o.border) x = o.border_value;
        }
      }
    return g;
  };
  auto mesh_of = [&](const geometry::Grid& g) {
    geometry::TriangleMesh mesh = geometry::marching_cubes(g, 0.f);
    if (o.largest_component && mesh.num_faces() > 0) mesh = geometry::largest_connected_component(mesh);
    return mesh;
  };

  // 3. Composition.
  t = Clock::now();
  at::Tensor sdf = grid_tensor(base.grid);
  if (o.stage_meshes && (out.used_fine || out.used_normals)) out.base_mesh = mesh_of(cleaned_grid(sdf));
  if (out.used_fine) sdf = models::compose(sdf, grid_tensor(fine_grid), m.model.hierarchy);
  if (o.stage_meshes && out.used_fine && out.used_normals) out.base_fine_mesh = mesh_of(cleaned_grid(sdf));
  out.timing.compose = since(t);

  // 4. Carving and clean-up.
  t = Clock::now();
  if (out.used_normals) {
    at::Tensor front = normal_front, back = normal_back;
    if (carving->options.residual()) {
      // The uncarved surface's own maps, rendered as the data's maps are
      // (render/renderer.h: the same camera, so registered to the nets' maps).
      geometry::TriangleMesh rebuilt;
      const geometry::TriangleMesh* surface = &out.base_fine_mesh;
      if (!out.used_fine) surface = &out.base_mesh;
      if (surface->num_faces() == 0) surface = &(rebuilt = mesh_of(cleaned_grid(sdf)));
      if (surface->num_faces() > 0) {  // no surface: nothing of its own to subtract
        const int size = int(front.size(-1));
        const render::RenderOutputs seen = render::render(*surface, render::OrthographicCamera(size, size));
        front = front - decode_normal_map(seen.normal_front).unsqueeze(0).to(front.dtype());
        back = back - decode_normal_map(seen.normal_back).unsqueeze(0).to(back.dtype());
      }
    }
    sdf = carving->forward(sdf, front, back, normal_mask);
  }
  geometry::Grid grid = cleaned_grid(sdf);
  out.timing.carving = since(t);

  // 5. Mesh.
  t = Clock::now();
  out.mesh = mesh_of(grid);
  out.timing.meshing = since(t);
  if (o.keep_grid) out.sdf = std::move(grid);
  out.timing.total = since(t_start);
  return out;
}

}  // namespace rafare::eval
