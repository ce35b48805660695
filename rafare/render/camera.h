#pragma once
// Cameras of the renderer. Both map a world point to (col, row, depth) in pixels,
// pixel centres at integer (col, row), row 0 at the top of the image.
//
// OrthographicCamera (the paper's camera, FACTS.md): looks along -z of the cube
// frame (x right, y up, z toward the camera). With the default scale 1 and
// offset 0 the cube [-1,1]^2 spans the image exactly:
//   col = (x' + 1) / 2 * (W - 1),  row = (1 - y') / 2 * (H - 1),  depth = z,
//   where x' = scale * x + offset.x(), y' = scale * y + offset.y().
// Pixel (0,0) sees x = -1, y = +1; this is grid_sample's align_corners=True.
// Depth is the cube z (larger = nearer), in world units, unscaled.
//
// PinholeCamera (FaceScape-lab, MICC): X_c = R X + t in the OpenCV camera frame
// (x right, y down, z forward); col = fx X_c.x / X_c.z + cx, row = fy X_c.y / X_c.z + cy,
// depth = X_c.z (distance along the optical axis, smaller = nearer).
//
// View frame: the frame the normal maps and lighting are expressed in, x right,
// y up, z toward the camera. For the orthographic camera it is the cube frame;
// for the pinhole camera it is the OpenCV camera frame with y and z negated.
#include <Eigen/Core>
#include <variant>

namespace rafare::render {

struct OrthographicCamera {
  int width = 0;   // W, pixels
  int height = 0;  // H, pixels
  double scale = 1.0;                           // s > 0, zoom about the cube origin
  Eigen::Vector2d offset = Eigen::Vector2d::Zero();  // shift in scaled cube units (x', y')

  OrthographicCamera() = default;
  OrthographicCamera(int width, int height, double scale = 1.0,
                     const Eigen::Vector2d& offset = Eigen::Vector2d::Zero());

  // (col, row, depth = z).
  Eigen::Vector3d project(const Eigen::Vector3d& world) const;
  // World-frame unit direction from `world` toward the camera: always +z.
  Eigen::Vector3d view_direction(const Eigen::Vector3d& world) const;
  // World-frame vector -> view frame (identity for this camera).
  Eigen::Vector3d to_view(const Eigen::Vector3d& world_vector) const { return world_vector; }
};

struct PinholeCamera {
  int width = 0;   // W, pixels
  int height = 0;  // H, pixels
  double fx = 0, fy = 0, cx = 0, cy = 0;  // intrinsics, pixels
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  // world -> camera rotation
  Eigen::Vector3d t = Eigen::Vector3d::Zero();      // world -> camera translation
  // Triangles with a vertex at camera z <= near are not drawn (no near-plane
  // clipping; face captures keep the head well in front of the camera).
  double near = 1e-6;

  PinholeCamera() = default;
  PinholeCamera(int width, int height, double fx, double fy, double cx, double cy,
                const Eigen::Matrix3d& R = Eigen::Matrix3d::Identity(),
                const Eigen::Vector3d& t = Eigen::Vector3d::Zero());

  Eigen::Vector3d to_camera(const Eigen::Vector3d& world) const { return R * world + t; }
  // (col, row, depth = X_c.z); col/row are meaningless when depth <= 0.
  Eigen::Vector3d project(const Eigen::Vector3d& world) const;
  // World-frame unit direction from `world` toward the camera centre -R^T t.
  Eigen::Vector3d view_direction(const Eigen::Vector3d& world) const;
  Eigen::Vector3d center() const { return -R.transpose() * t; }
  // World-frame vector -> view frame: R v with y and z negated.
  Eigen::Vector3d to_view(const Eigen::Vector3d& world_vector) const;
};

// Either camera; what the rasteriser and renderer take.
class Camera {
 public:
  Camera(const OrthographicCamera& c) : cam_(c) {}  // NOLINT: implicit on purpose
  Camera(const PinholeCamera& c) : cam_(c) {}       // NOLINT

  int width() const;
  int height() const;
  bool is_perspective() const { return std::holds_alternative<PinholeCamera>(cam_); }
  // (col, row, depth) as the held camera defines them.
  Eigen::Vector3d project(const Eigen::Vector3d& world) const;
  Eigen::Vector3d view_direction(const Eigen::Vector3d& world) const;
  Eigen::Vector3d to_view(const Eigen::Vector3d& world_vector) const;
  // Throws rafare::Error unless the size is positive, the ortho scale > 0 and the
  // pinhole focal lengths > 0.
  void validate() const;

  const std::variant<OrthographicCamera, PinholeCamera>& variant() const { return cam_; }

 private:
  std::variant<OrthographicCamera, PinholeCamera> cam_;
};

}  // namespace rafare::render
