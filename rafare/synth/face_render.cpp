#include "rafare/synth/face_render.h"

#include <algorithm>
#include <array>

#include "rafare/core/error.h"
#include "rafare/core/labels.h"

namespace rafare::synth {

render::RenderOutputs render_textured_face(const face::HeadTemplate& head, geometry::TriangleMesh mesh,
                                           const cv::Mat& texture, const face::TextureParams& hair,
                                           const render::Lighting& lighting, int size) {
  if (mesh.vertices.size() != head.mesh.vertices.size())
    throw Error("render_textured_face: the mesh has " + std::to_string(mesh.vertices.size()) +
                " vertices, expected the model's " + std::to_string(head.mesh.vertices.size()));
  if (texture.empty() || texture.type() != CV_8UC3) throw Error("render_textured_face: the texture must be CV_8UC3");
  mesh.colors = face::bake_vertex_colors(head, texture, hair);
  render::RenderOptions ro;
  ro.lighting = lighting;
  ro.background_rgb = Eigen::Vector3f::Zero();
  return render::render(mesh, render::OrthographicCamera(size, size), ro);
}

cv::Mat blank_eyes_and_mouth(const cv::Mat& rgb, const cv::Mat& labels, cv::Mat* holes) {
  if (rgb.type() != CV_8UC3 || labels.type() != CV_8U || rgb.size() != labels.size())
    throw Error("blank_eyes_and_mouth: expected a CV_8UC3 image and CV_8U labels of one size");
  std::array<std::vector<uint8_t>, 3> skin;
  for (int r = 0; r < rgb.rows; ++r)
    for (int c = 0; c < rgb.cols; ++c)
      if (labels.at<uint8_t>(r, c) == kSkin)
        for (int k = 0; k < 3; ++k) skin[k].push_back(rgb.at<cv::Vec3b>(r, c)[k]);
  cv::Vec3b median(0, 0, 0);
  for (int k = 0; k < 3; ++k)
    if (!skin[k].empty()) {
      std::nth_element(skin[k].begin(), skin[k].begin() + skin[k].size() / 2, skin[k].end());
      median[k] = skin[k][skin[k].size() / 2];
    }
  cv::Mat out = rgb.clone();
  cv::Mat mask = cv::Mat::zeros(rgb.size(), CV_8U);
  for (int r = 0; r < rgb.rows; ++r)
    for (int c = 0; c < rgb.cols; ++c) {
      const int l = labels.at<uint8_t>(r, c);
      if (l == kLeftEye || l == kRightEye || l == kMouth) {
        out.at<cv::Vec3b>(r, c) = median;
        mask.at<uint8_t>(r, c) = 255;
      }
    }
  if (holes) *holes = mask;
  return out;
}

}  // namespace rafare::synth
