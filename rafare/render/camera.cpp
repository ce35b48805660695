#include "rafare/render/camera.h"

#include <Eigen/Geometry>
#include <string>

#include "rafare/core/error.h"

namespace rafare::render {

OrthographicCamera::OrthographicCamera(int w, int h, double s, const Eigen::Vector2d& off)
    : width(w), height(h), scale(s), offset(off) {}

Eigen::Vector3d OrthographicCamera::project(const Eigen::Vector3d& p) const {
  const double x = scale * p.x() + offset.x();
  const double y = scale * p.y() + offset.y();
  return {(x + 1.0) * 0.5 * (width - 1), (1.0 - y) * 0.5 * (height - 1), p.z()};
}

Eigen::Vector3d OrthographicCamera::view_direction(const Eigen::Vector3d&) const {
  return Eigen::Vector3d::UnitZ();
}

PinholeCamera::PinholeCamera(int w, int h, double fx_, double fy_, double cx_, double cy_,
                             const Eigen::Matrix3d& R_, const Eigen::Vector3d& t_)
    : width(w), height(h), fx(fx_), fy(fy_), cx(cx_), cy(cy_), R(R_), t(t_) {}

Eigen::Vector3d PinholeCamera::project(const Eigen::Vector3d& p) const {
  const Eigen::Vector3d c = to_camera(p);
  return {fx * c.x() / c.z() + cx, fy * c.y() / c.z() + cy, c.z()};
}

Eigen::Vector3d PinholeCamera::view_direction(const Eigen::Vector3d& p) const {
  return (center() - p).normalized();
}

Eigen::Vector3d PinholeCamera::to_view(const Eigen::Vector3d& v) const {
  const Eigen::Vector3d c = R * v;
  return {c.x(), -c.y(), -c.z()};
}

int Camera::width() const {
  return std::visit([](const auto& c) { return c.width; }, cam_);
}
int Camera::height() const {
  return std::visit([](const auto& c) { return c.height; }, cam_);
}
Eigen::Vector3d Camera::project(const Eigen::Vector3d& p) const {
  return std::visit([&](const auto& c) { return c.project(p); }, cam_);
}
Eigen::Vector3d Camera::view_direction(const Eigen::Vector3d& p) const {
  return std::visit([&](const auto& c) { return c.view_direction(p); }, cam_);
}
Eigen::Vector3d Camera::to_view(const Eigen::Vector3d& v) const {
  return std::visit([&](const auto& c) { return c.to_view(v); }, cam_);
}

void Camera::validate() const {
  const int w = width(), h = height();
  if (w < 2 || h < 2 || w > 32768 || h > 32768)
    throw Error("camera: image size " + std::to_string(w) + "x" + std::to_string(h) +
                " (expected 2..32768 pixels per side)");
  if (auto* o = std::get_if<OrthographicCamera>(&cam_)) {
    if (!(o->scale > 0)) throw Error("orthographic camera: scale " + std::to_string(o->scale) + " (expected > 0)");
  } else {
    const auto& p = std::get<PinholeCamera>(cam_);
    if (!(p.fx > 0) || !(p.fy > 0))
      throw Error("pinhole camera: focal lengths fx=" + std::to_string(p.fx) + " fy=" + std::to_string(p.fy) +
                  " (expected > 0 pixels)");
    if (!(p.near > 0)) throw Error("pinhole camera: near " + std::to_string(p.near) + " (expected > 0)");
  }
}

}  // namespace rafare::render
