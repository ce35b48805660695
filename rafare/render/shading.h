#pragma once
// Surface colour and lighting. Colours here are RGB floats in [0,1]; images are
// converted to/from OpenCV's BGR only at the cv::Mat boundary. Normals and light
// directions are in the camera's view frame (camera.h: x right, y up, z toward
// the camera), so a light at (0,0,1) shines from the camera whatever its pose.
#include <Eigen/Core>
#include <array>
#include <opencv2/core.hpp>

namespace rafare::render {

// Bilinear lookup of an 8-bit BGR texture (CV_8UC3) at uv, (0,0) the bottom-left
// corner of the image as in OBJ, (1,1) the top-right; texel centres at
// ((i + 0.5) / W, 1 - (j + 0.5) / H); lookups beyond the edge texels clamp.
// Returns RGB in [0,1]. Throws rafare::Error on an empty or non-CV_8UC3 texture.
Eigen::Vector3f sample_texture(const cv::Mat& texture_bgr, const Eigen::Vector2f& uv);

// Real spherical harmonics up to band 2 at a unit direction n, in the order
// Y00, Y1-1 (y), Y10 (z), Y11 (x), Y2-2 (xy), Y2-1 (yz), Y20 (3z^2-1), Y21 (xz),
// Y22 (x^2-y^2), orthonormal on the sphere (Y00 = 0.282095).
std::array<float, 9> sh_basis(const Eigen::Vector3f& n);

struct Lighting {
  enum class Model {
    kUnlit,              // colour = albedo
    kLambert,            // albedo * (ambient + light_color * max(0, n . light_direction))
    kSphericalHarmonics  // albedo * sum_k sh[k] * Y_k(n), per channel
  };
  Model model = Model::kLambert;
  Eigen::Vector3f ambient = Eigen::Vector3f::Constant(0.35f);            // RGB
  Eigen::Vector3f light_direction = Eigen::Vector3f(0.3f, 0.4f, 1.0f);  // toward the light; normalised on use
  Eigen::Vector3f light_color = Eigen::Vector3f::Constant(0.65f);        // RGB
  // Irradiance coefficients (already convolved with the clamped cosine), RGB
  // per basis function in sh_basis order. The default is a uniform white light
  // of irradiance 1.
  std::array<Eigen::Vector3f, 9> sh = {Eigen::Vector3f::Constant(1.0f / 0.2820948f), Eigen::Vector3f::Zero(),
                                       Eigen::Vector3f::Zero(), Eigen::Vector3f::Zero(),
                                       Eigen::Vector3f::Zero(), Eigen::Vector3f::Zero(),
                                       Eigen::Vector3f::Zero(), Eigen::Vector3f::Zero(),
                                       Eigen::Vector3f::Zero()};
};

// Lit colour of a surface point: RGB clamped to [0,1]. `normal_view` is a unit
// normal in the view frame.
Eigen::Vector3f shade(const Eigen::Vector3f& albedo_rgb, const Eigen::Vector3f& normal_view,
                      const Lighting& lighting);

// RGB in [0,1] -> 8-bit BGR pixel, rounding.
cv::Vec3b to_bgr8(const Eigen::Vector3f& rgb);

}  // namespace rafare::render
