#include "rafare/render/renderer.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <vector>

#include "rafare/core/atomic_file.h"
#include "rafare/core/error.h"
#include "rafare/core/npy.h"
#include "rafare/render/image_io.h"
#include "rafare/render/rasterizer.h"

namespace rafare::render {

cv::Vec3b encode_normal(const Eigen::Vector3d& n) {
  // Round half up of a non-negative value (cheaper than lround, same result here).
  auto q = [](double v) { return static_cast<uchar>(std::clamp((v + 1.0) * 127.5, 0.0, 255.0) + 0.5); };
  return cv::Vec3b(q(n.z()), q(n.y()), q(n.x()));
}

Eigen::Vector3d decode_normal(const cv::Vec3b& bgr) {
  return Eigen::Vector3d(bgr[2] / 127.5 - 1.0, bgr[1] / 127.5 - 1.0, bgr[0] / 127.5 - 1.0);
}

RenderOutputs render(const geometry::TriangleMesh& mesh, const Camera& camera, const RenderOptions& opt) {
  mesh.validate("render: mesh");
  camera.validate();
  const int W = camera.width(), H = camera.height();
  const bool use_texture = opt.texture.has_value();
  if (use_texture) {
    if (opt.texture->empty() || opt.texture->type() != CV_8UC3)
      throw Error("render: texture must be a non-empty CV_8UC3 BGR image");
    if (mesh.uvs.empty()) throw Error("render: a texture was given but the mesh has no per-vertex uvs");
  }
  if (opt.background_image) {
    const cv::Mat& b = *opt.background_image;
    if (b.type() != CV_8UC3 || b.cols != W || b.rows != H)
      throw Error("render: background image is " + std::to_string(b.cols) + "x" + std::to_string(b.rows) +
                  " type " + std::to_string(b.type()) + " (expected CV_8UC3 " + std::to_string(W) + "x" +
                  std::to_string(H) + ")");
  }

  const Fragments fr = rasterize(mesh.vertices, mesh.faces, camera);
  const std::vector<Eigen::Vector3d> fn = geometry::face_normals(mesh);
  std::vector<Eigen::Vector3d> vn;
  if (opt.normals == RenderOptions::Normals::kSmooth)
    vn = mesh.normals.empty() ? geometry::vertex_normals(mesh) : mesh.normals;

  // World-frame outward unit normal of face f at barycentrics b.
  auto normal_at = [&](int f, const Eigen::Vector3f& b) -> Eigen::Vector3d {
    if (!vn.empty()) {
      const Eigen::Vector3i& t = mesh.faces[f];
      Eigen::Vector3d n = b[0] * vn[t[0]] + b[1] * vn[t[1]] + b[2] * vn[t[2]];
      const double len = n.norm();
      if (len > 1e-12) return n / len;
    }
    return fn[f];
  };

  RenderOutputs out;
  out.rgb.create(H, W, CV_8UC3);
  out.depth.create(H, W, CV_32F);
  out.depth_back.create(H, W, CV_32F);
  out.normal_front = cv::Mat::zeros(H, W, CV_8UC3);
  out.normal_back = cv::Mat::zeros(H, W, CV_8UC3);
  out.labels = cv::Mat::zeros(H, W, CV_8U);
  out.mask = cv::Mat::zeros(H, W, CV_8U);
  out.coverage = cv::Mat::zeros(H, W, CV_8U);
  const cv::Vec3b bg = to_bgr8(opt.background_rgb);

#pragma omp parallel for schedule(static)
  for (int r = 0; r < H; ++r) {
    cv::Vec3b* rgb = out.rgb.ptr<cv::Vec3b>(r);
    float* depth = out.depth.ptr<float>(r);
    float* depth_back = out.depth_back.ptr<float>(r);
    cv::Vec3b* nfront = out.normal_front.ptr<cv::Vec3b>(r);
    cv::Vec3b* nback = out.normal_back.ptr<cv::Vec3b>(r);
    uchar* labels = out.labels.ptr<uchar>(r);
    uchar* mask = out.mask.ptr<uchar>(r);
    uchar* coverage = out.coverage.ptr<uchar>(r);
    const cv::Vec3b* bg_row = opt.background_image ? opt.background_image->ptr<cv::Vec3b>(r) : nullptr;
    for (int c = 0; c < W; ++c) {
      const size_t k = size_t(r) * W + c;
      depth[c] = fr.front_depth[k];
      depth_back[c] = fr.back_depth[k];
      const int f = fr.front_face[k];
      if (f < 0) {
        rgb[c] = bg_row ? bg_row[c] : bg;
        continue;
      }
      const Eigen::Vector3f& b = fr.front_bary[k];
      const Eigen::Vector3i& t = mesh.faces[f];
      const Eigen::Vector3d n_front = camera.to_view(normal_at(f, b)).normalized();
      const Eigen::Vector3d n_back = camera.to_view(normal_at(fr.back_face[k], fr.back_bary[k])).normalized();
      nfront[c] = encode_normal(n_front);
      nback[c] = encode_normal(n_back);
      const int label = mesh.face_labels.empty() ? 1 : mesh.face_labels[f];
      labels[c] = static_cast<uchar>(label);
      mask[c] = is_face_label(label) ? 255 : 0;
      coverage[c] = 255;

      Eigen::Vector3f albedo;
      if (use_texture) {
        const Eigen::Vector2f uv = b[0] * mesh.uvs[t[0]] + b[1] * mesh.uvs[t[1]] + b[2] * mesh.uvs[t[2]];
        albedo = sample_texture(*opt.texture, uv);
      } else if (!mesh.colors.empty()) {
        albedo = b[0] * mesh.colors[t[0]] + b[1] * mesh.colors[t[1]] + b[2] * mesh.colors[t[2]];
      } else {
        albedo = opt.default_albedo;
      }
      rgb[c] = to_bgr8(shade(albedo, n_front.cast<float>(), opt.lighting));
    }
  }
  return out;
}

void write_render_outputs(const RenderOutputs& o, const std::string& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) throw Error("cannot create output directory '" + dir + "': " + ec.message());
  if (o.depth.type() != CV_32F || !o.depth.isContinuous())
    throw Error("write_render_outputs: depth must be a continuous CV_32F matrix");
  const std::filesystem::path d(dir);
  write_png((d / "image.png").string(), o.rgb);
  write_npy<float>((d / "depth.npy").string(), o.depth.ptr<float>(), {o.depth.rows, o.depth.cols});
  write_png((d / "normal_front.png").string(), o.normal_front);
  write_png((d / "normal_back.png").string(), o.normal_back);
  write_png((d / "parsing.png").string(), o.labels);
  write_png((d / "mask.png").string(), o.mask);
}

cv::Mat face_mask(const cv::Mat& labels) {
  if (labels.type() != CV_8U) throw Error("face_mask: expected a CV_8U label map");
  cv::Mat m(labels.size(), CV_8U);
  for (int r = 0; r < labels.rows; ++r)
    for (int c = 0; c < labels.cols; ++c) m.at<uint8_t>(r, c) = is_face_label(labels.at<uint8_t>(r, c)) ? 255 : 0;
  return m;
}

}  // namespace rafare::render
