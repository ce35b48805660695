#include "rafare/face/morphable_model.h"

#include <Eigen/Geometry>
#include <cmath>

#include "rafare/core/error.h"

namespace rafare::face {
namespace {

using Eigen::Vector3d;

double smoothstep(double e0, double e1, double x) {
  const double t = std::clamp((x - e0) / (e1 - e0), 0.0, 1.0);
  return t * t * (3 - 2 * t);
}

double gauss(const Vector3d& p, const Vector3d& c, double sigma) {
  return std::exp(-(p - c).squaredNorm() / (2 * sigma * sigma));
}

// Groove profile: 1 at the fold line, 0 a `width` away.
double groove(double distance, double width) { return std::exp(-(distance * distance) / (2 * width * width)); }

double segment_distance_2d(const Eigen::Vector2d& p, const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  const Eigen::Vector2d ab = b - a;
  const double t = std::clamp((p - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
  return (p - (a + t * ab)).norm();
}

}  // namespace

MorphableModel::MorphableModel(int levels) : head_(&head_template(levels)) {
  const auto& H = *head_;
  const int nv = static_cast<int>(H.mesh.vertices.size());
  mean_.resize(nv, 3);
  for (int v = 0; v < nv; ++v) mean_.row(v) = H.mesh.vertices[v].transpose();
  const auto normals = geometry::vertex_normals(H.mesh);
  auto L = [&](int id) -> Vector3d { return H.mesh.vertices[id]; };
  const Vector3d c = H.center;
  const Vector3d mouth = 0.5 * (L(MediapipeContours::kUpperLipInner) + L(MediapipeContours::kLowerLipInner));
  const Vector3d nose = L(MediapipeContours::kNoseTip), bridge = L(MediapipeContours::kNoseBridge);
  const Vector3d chin = L(MediapipeContours::kChin);
  const Vector3d lcorner = L(MediapipeContours::kMouthLeftCorner), rcorner = L(MediapipeContours::kMouthRightCorner);
  const Vector3d lbrow = L(334), rbrow = L(105), lbrow_in = L(336), rbrow_in = L(107);
  const Vector3d leye_up = L(386), reye_up = L(159), leye_lo = L(374), reye_lo = L(145);
  const Vector3d lcheek = L(425), rcheek = L(205);

  // Each basis lambda returns a Vector3d by value (-> Vector3d): an Eigen
  // expression returned from a lambda would reference its dead temporaries.
  auto field = [&](auto&& f) {
    Eigen::MatrixXd B(nv, 3);
    for (int v = 0; v < nv; ++v) B.row(v) = f(H.mesh.vertices[v], normals[v], H.face_weight[v]).transpose();
    return B;
  };
  auto add_id = [&](const std::string& name, auto&& f) {
    identity_names_.push_back(name);
    identity_.push_back(field(f));
  };
  auto add_exp = [&](const std::string& name, auto&& f) {
    expression_names_.push_back(name);
    expression_.push_back(field(f));
  };
  auto sgn = [](double x) { return x >= 0 ? 1.0 : -1.0; };

  // Identity: global proportions, then local features.
  add_id("head_width", [&](const Vector3d& p, const Vector3d&, double) -> Vector3d { return Vector3d(0.05 * (p.x() - c.x()), 0, 0); });
  add_id("face_length", [&](const Vector3d& p, const Vector3d&, double) -> Vector3d { return Vector3d(0, 0.05 * (p.y() - c.y()), 0); });
  add_id("head_depth", [&](const Vector3d& p, const Vector3d&, double) -> Vector3d { return Vector3d(0, 0, 0.05 * (p.z() - c.z())); });
  add_id("nose_protrusion", [&](const Vector3d& p, const Vector3d&, double) -> Vector3d { return Vector3d(0, -0.05, 0.35) * gauss(p, nose, 1.6); });
  add_id("nose_width", [&](const Vector3d& p, const Vector3d&, double) -> Vector3d { return Vector3d(0.15 * p.x(), 0, 0) * gauss(p, nose, 1.8); });
  add_id("nose_bridge", [&](const Vector3d& p, const Vector3d&, double) -> Vector3d { return Vector3d(0, 0, 0.25) * gauss(p, bridge, 1.3); });
  add_id("jaw_width", [&](const Vector3d& p, const Vector3d&, double w) -> Vector3d {
    return Vector3d(0.07 * p.x() * smoothstep(mouth.y() + 1.0, chin.y() + 2.0, p.y()) * w, 0, 0);
  });
  add_id("chin", [&](const Vector3d& p, const Vector3d&, double) -> Vector3d { return Vector3d(0, -0.25, 0.3) * gauss(p, chin, 2.2); });
  add_id("cheeks", [&](const Vector3d& p, const Vector3d& n, double w) -> Vector3d {
    return Vector3d(0.3 * n * (gauss(p, lcheek, 2.0) + gauss(p, rcheek, 2.0)) * w);
  });
  add_id("brow_ridge", [&](const Vector3d& p, const Vector3d&, double) -> Vector3d {
    return Vector3d(0, 0, 0.25) * (gauss(p, lbrow, 1.6) + gauss(p, rbrow, 1.6));
  });
  add_id("eye_spacing", [&](const Vector3d& p, const Vector3d&, double) -> Vector3d {
    return Vector3d(0.2 * sgn(p.x()), 0, 0) * (gauss(p, leye_up, 1.6) + gauss(p, reye_up, 1.6));
  });
  add_id("forehead_slope", [&](const Vector3d& p, const Vector3d&, double w) -> Vector3d {
    return Vector3d(0, 0, -0.3 * smoothstep(4.0, 8.5, p.y()) * w);
  });
  add_id("lip_fullness", [&](const Vector3d& p, const Vector3d& n, double) -> Vector3d { return Vector3d(0.15 * n * gauss(p, mouth, 1.0)); });
  add_id("mouth_width", [&](const Vector3d& p, const Vector3d&, double) -> Vector3d { return Vector3d(0.1 * p.x(), 0, 0) * gauss(p, mouth, 1.8); });
  add_id("asymmetry", [&](const Vector3d& p, const Vector3d&, double w) -> Vector3d { return Vector3d(0, 0, 0.12 * p.x() / 7.0 * w); });

  // Expression. jaw_open rotates the lower face about a horizontal axis near
  // the ears, linearised: 0.18 rad per unit opens the chin about 2.3 cm.
  const Vector3d pivot(0.0, 1.0, -3.0);
  add_exp("jaw_open", [&](const Vector3d& p, const Vector3d&, double) -> Vector3d {
    const double j = smoothstep(mouth.y() + 0.15, mouth.y() - 0.6, p.y()) * smoothstep(pivot.z() - 7.0, pivot.z() + 1.0, p.z());
    return Vector3d(0, -(p.z() - pivot.z()), p.y() - pivot.y()) * 0.18 * j;
  });
  add_exp("smile", [&](const Vector3d& p, const Vector3d&, double) -> Vector3d {
    return Vector3d(Vector3d(0.35, 0.35, -0.25) * gauss(p, lcorner, 1.2) + Vector3d(-0.35, 0.35, -0.25) * gauss(p, rcorner, 1.2) +
                    Vector3d(0, 0.2, 0.1) * (gauss(p, lcheek, 1.8) + gauss(p, rcheek, 1.8)));
  });
  add_exp("brow_raise", [&](const Vector3d& p, const Vector3d&, double) -> Vector3d {
    return Vector3d(0, 0.35, 0) * (gauss(p, lbrow, 1.8) + gauss(p, rbrow, 1.8));
  });
  add_exp("frown", [&](const Vector3d& p, const Vector3d&, double) -> Vector3d {
    return Vector3d(Vector3d(-0.2, -0.2, 0) * gauss(p, lbrow_in, 1.0) + Vector3d(0.2, -0.2, 0) * gauss(p, rbrow_in, 1.0));
  });
  add_exp("pucker", [&](const Vector3d& p, const Vector3d&, double) -> Vector3d {
    return Vector3d(-0.15 * p.x(), 0, 0.3) * gauss(p, mouth, 1.2);
  });
  add_exp("squint", [&](const Vector3d& p, const Vector3d&, double) -> Vector3d {
    return Vector3d(Vector3d(0, -0.15, 0) * (gauss(p, leye_up, 0.7) + gauss(p, reye_up, 0.7)) +
                    Vector3d(0, 0.1, 0) * (gauss(p, leye_lo, 0.7) + gauss(p, reye_lo, 0.7)));
  });
  add_exp("cheek_puff", [&](const Vector3d& p, const Vector3d& n, double w) -> Vector3d {
    return Vector3d(0.35 * n * (gauss(p, lcheek, 1.8) + gauss(p, rcheek, 1.8)) * w);
  });
  add_exp("mouth_shift", [&](const Vector3d& p, const Vector3d&, double) -> Vector3d { return Vector3d(0.3, 0, 0) * gauss(p, mouth, 1.5); });
}

Eigen::MatrixXd MorphableModel::shape(const FaceCoefficients& c) const {
  if (c.identity.size() != identity_.size())
    throw Error("identity coefficients: " + std::to_string(c.identity.size()) + " given, the model has " +
                std::to_string(identity_.size()));
  if (c.expression.size() != expression_.size())
    throw Error("expression coefficients: " + std::to_string(c.expression.size()) + " given, the model has " +
                std::to_string(expression_.size()));
  Eigen::MatrixXd s = mean_;
  for (size_t k = 0; k < identity_.size(); ++k)
    if (c.identity[k] != 0) s += c.identity[k] * identity_[k];
  for (size_t k = 0; k < expression_.size(); ++k)
    if (c.expression[k] != 0) s += c.expression[k] * expression_[k];
  return s;
}

Eigen::VectorXd MorphableModel::detail(const Eigen::MatrixXd& shape, const DetailParams& d) const {
  const auto& H = *head_;
  const int nv = static_cast<int>(shape.rows());
  Eigen::VectorXd out(nv);
  // Fold geometry is placed on the neutral template so wrinkles move with the skin.
  auto T = [&](int id) -> Vector3d { return H.mesh.vertices[id]; };
  const double brow_top = std::max(T(334).y(), T(105).y()) + 0.8;
  const Eigen::Vector2d l_ala(T(MediapipeContours::kNoseTip).x() + 1.9, T(MediapipeContours::kNoseTip).y() - 0.6);
  const Eigen::Vector2d r_ala(-l_ala.x(), l_ala.y());
  const Vector3d lc = T(MediapipeContours::kMouthLeftCorner), rc = T(MediapipeContours::kMouthRightCorner);
  const Eigen::Vector2d l_mouth(lc.x() + 0.5, lc.y() - 0.4), r_mouth(rc.x() - 0.5, rc.y() - 0.4);
  const Vector3d l_eye_corner = T(263), r_eye_corner = T(33);
  // Eye centres and half widths (template x-y plane), for the lid and trough arcs.
  struct Eye { Eigen::Vector2d c; double a, up, lo; };
  auto eye = [&](int outer, int inner, int upper, int lower) {
    const Vector3d o = T(outer), i = T(inner);
    Eye e;
    e.c = Eigen::Vector2d(0.5 * (o.x() + i.x()), 0.5 * (T(upper).y() + T(lower).y()));
    e.a = 0.5 * std::abs(o.x() - i.x());
    e.up = T(upper).y() - e.c.y();
    e.lo = e.c.y() - T(lower).y();
    return e;
  };
  const Eye eyes[2] = {eye(263, 362, 386, 374), eye(33, 133, 159, 145)};
  const double lip_bottom = T(17).y(), chin_y = T(MediapipeContours::kChin).y();
  const double sulcus_y = lip_bottom - 0.4 * (lip_bottom - chin_y);
  const double brow_in_y = 0.5 * (T(336).y() + T(107).y());
  // Distance from q to the ellipse arc (centre c, semi-axes a, b), approximately
  // (radial, in units of b); upper: only the half above the centre, else below.
  auto arc_distance = [](const Eigen::Vector2d& q, const Eigen::Vector2d& c, double a, double b, bool upper) {
    const Eigen::Vector2d r((q.x() - c.x()) / a, (q.y() - c.y()) / b);
    if (upper ? r.y() < 0 : r.y() > 0) return 1e9;
    return std::abs(r.norm() - 1.0) * b;
  };
  for (int v = 0; v < nv; ++v) {
    const double w = H.face_weight[v];
    if (w <= 1e-3) {
      out[v] = 0;
      continue;
    }
    const Vector3d p = H.mesh.vertices[v];
    double h = d.bumps * fractal_noise(p.x() / 1.5, p.y() / 1.5, p.z() / 1.5, d.seed, 3);
    // Forehead folds: grooves along x, their phase wobbling with x.
    const double fore = smoothstep(brow_top, brow_top + 0.8, p.y()) * (1 - smoothstep(7.0, 8.0, p.y())) *
                        (1 - smoothstep(3.5, 5.0, std::abs(p.x())));
    if (fore > 0 && d.forehead_wrinkles > 0) {
      const double t = (p.y() - brow_top) / d.wrinkle_spacing + 0.25 * value_noise(p.x() / 2.0, 0, 0, d.seed + 7);
      const double frac = t - std::floor(t);
      h -= d.forehead_wrinkles * fore * groove(frac - 0.5, 0.11);
    }
    const Eigen::Vector2d q(p.x(), p.y());
    if (d.nasolabial > 0 && p.z() > 0) {
      const double dist = std::min(segment_distance_2d(q, l_ala, l_mouth), segment_distance_2d(q, r_ala, r_mouth));
      h -= d.nasolabial * groove(dist, d.nasolabial_width);
    }
    if (d.mentolabial > 0 && p.z() > 0 && std::abs(p.x()) < 2.2) {
      // A shallow upward arc between the lower lip and the chin, fading at its ends.
      const double dist = std::abs(p.y() - (sulcus_y + 0.06 * p.x() * p.x()));
      h -= d.mentolabial * groove(dist, 0.22) * (1 - smoothstep(1.4, 2.2, std::abs(p.x())));
    }
    if (p.z() > 0 && (d.eyelid > 0 || d.tear_trough > 0)) {
      for (const Eye& e : eyes) {
        if (d.eyelid > 0)
          h -= d.eyelid * groove(arc_distance(q, e.c, e.a + 0.15, e.up + 0.35, true), 0.1);
        if (d.tear_trough > 0)
          h -= d.tear_trough * groove(arc_distance(q, e.c, e.a + 0.3, e.lo + 0.6, false), 0.18);
      }
    }
    if (d.glabella > 0 && p.z() > 0 && std::abs(p.y() - brow_in_y) < 1.0) {
      const double dist = std::abs(std::abs(p.x()) - 0.45);
      h -= d.glabella * groove(dist, 0.1) * (1 - smoothstep(0.5, 1.0, std::abs(p.y() - brow_in_y)));
    }
    if (d.crows_feet > 0) {
      for (const Vector3d& e : {l_eye_corner, r_eye_corner}) {
        const Eigen::Vector2d r(std::abs(p.x()) - std::abs(e.x()), p.y() - e.y());
        const double radius = r.norm();
        if (r.x() > 0.2 && radius < 2.5) {
          const double angle = std::atan2(r.y(), r.x());
          h -= d.crows_feet * groove(std::sin(5.0 * angle), 0.3) * smoothstep(0.3, 0.8, radius) *
               (1 - smoothstep(1.5, 2.5, radius));
        }
      }
    }
    out[v] = w * h;
  }
  return out;
}

geometry::TriangleMesh MorphableModel::instance(const FaceCoefficients& c) const {
  const Eigen::MatrixXd s = shape(c);
  geometry::TriangleMesh m;
  m.faces = head_->mesh.faces;
  m.face_labels = head_->mesh.face_labels;
  m.vertices.resize(s.rows());
  for (long v = 0; v < s.rows(); ++v) m.vertices[v] = s.row(v).transpose();
  const Eigen::VectorXd h = detail(s, c.detail);
  const auto n = geometry::vertex_normals(m);
  for (long v = 0; v < s.rows(); ++v) m.vertices[v] += h[v] * n[v];
  return m;
}

FaceCoefficients MorphableModel::sample(Random& rng) const {
  FaceCoefficients c;
  for (int k = 0; k < num_identity(); ++k) c.identity.push_back(std::clamp(rng.normal(), -2.5, 2.5));
  c.expression.assign(num_expression(), 0.0);
  for (int k = 0; k < num_expression(); ++k) {
    const std::string& name = expression_names_[k];
    if (!rng.chance(0.45)) continue;
    if (name == "jaw_open") c.expression[k] = 1.2 * std::pow(rng.uniform(), 1.5);
    else if (name == "smile") c.expression[k] = rng.uniform(-0.4, 1.2);
    else c.expression[k] = std::clamp(rng.normal(0.0, 0.7), -1.5, 1.5);
  }
  c.detail.seed = rng.bits();
  c.detail.bumps = rng.uniform(0.02, 0.08);
  c.detail.forehead_wrinkles = rng.chance(0.7) ? rng.uniform(0.03, 0.15) : 0.0;
  c.detail.wrinkle_spacing = rng.uniform(0.9, 1.5);
  c.detail.nasolabial = rng.chance(0.8) ? rng.uniform(0.05, 0.3) : 0.0;
  c.detail.crows_feet = rng.chance(0.5) ? rng.uniform(0.03, 0.1) : 0.0;
  // The creases added in generator version 3 come from their own stream, so
  // that rng advances as it did before them: hosts, poses and lighting drawn
  // after a face stay what they were.
  Random more(c.detail.seed ^ 0x9e3779b97f4a7c15ull);
  c.detail.nasolabial_width = more.uniform(0.2, 0.35);
  c.detail.mentolabial = more.chance(0.7) ? more.uniform(0.05, 0.25) : 0.0;
  c.detail.eyelid = more.chance(0.6) ? more.uniform(0.03, 0.15) : 0.0;
  c.detail.tear_trough = more.chance(0.5) ? more.uniform(0.03, 0.15) : 0.0;
  c.detail.glabella = more.chance(0.4) ? more.uniform(0.03, 0.15) : 0.0;
  return c;
}

}  // namespace rafare::face
