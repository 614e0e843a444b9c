#include "jointlimits/synthetic/stereo.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <limits>
#include <numbers>
#include <ostream>
#include <random>

#include <nlohmann/json.hpp>

#include "jointlimits/capture/skeleton_arm.hpp"
#include "jointlimits/capture/skeleton_joints.hpp"
#include "jointlimits/core/error.hpp"
#include "jointlimits/core/random.hpp"
#include "jointlimits/io/atomic_file.hpp"

namespace jointlimits::synthetic {
namespace {

using Eigen::Vector3d;
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kNear = 0.01;  // metres: nearest depth a pixel can see

void require(bool ok, const std::string& what) {
  if (!ok) throw InvalidInputError(what);
}

bool finite(const Vector3d& v) { return v.allFinite(); }

Vector3d unit_or(const Vector3d& v, const Vector3d& fallback) {
  const double n = v.norm();
  return n > 1e-9 ? Vector3d(v / n) : fallback;
}

// ------------------------------------------------------------------------------------------
// Skeleton roles

int joint_index(const io::SkeletonMotion& m, const std::string& name, const std::string& map) {
  const int i = m.find(name);
  require(i >= 0, m.source + ": the skeleton has no joint '" + name + "' (map " + map + ")");
  return i;
}

/// First joint below `wrist`, breadth first in joint order, whose offset is at least 1 cm.
int hand_joint(const io::SkeletonMotion& m, int wrist) {
  std::vector<int> queue{wrist};
  for (std::size_t q = 0; q < queue.size(); ++q) {
    for (std::size_t j = 0; j < m.joints.size(); ++j) {
      if (m.joints[j].parent != queue[q]) continue;
      if (m.joints[j].offset.norm() >= 0.01) return static_cast<int>(j);
      queue.push_back(static_cast<int>(j));
    }
  }
  return -1;
}

BodyJoints::Limbs limbs(const io::SkeletonMotion& m, const capture::SkeletonMap& map, capture::Side side) {
  const capture::SkeletonArmJoints& arm = side == capture::Side::kRight ? map.right : map.left;
  const auto legs = capture::leg_joints(map, side);
  BodyJoints::Limbs l;
  l.shoulder = joint_index(m, arm.humerus, map.name);
  l.elbow = joint_index(m, arm.elbow, map.name);
  l.wrist = joint_index(m, arm.wrist, map.name);
  l.hand = hand_joint(m, l.wrist);
  l.hip = joint_index(m, legs[0].skeleton_joint, map.name);
  l.knee = joint_index(m, legs[1].skeleton_joint, map.name);
  l.ankle = joint_index(m, legs[2].skeleton_joint, map.name);
  return l;
}

BodyPoints::Side side_points(const Eigen::Matrix3Xd& P, const BodyJoints::Limbs& l) {
  BodyPoints::Side s;
  s.shoulder = P.col(l.shoulder);
  s.elbow = P.col(l.elbow);
  s.wrist = P.col(l.wrist);
  const Vector3d forearm = s.wrist - s.elbow;
  const Vector3d dir = l.hand >= 0 ? unit_or(Vector3d(P.col(l.hand) - s.wrist), unit_or(forearm, Vector3d::UnitX()))
                                   : unit_or(forearm, Vector3d::UnitX());
  s.hand_end = s.wrist + 0.4 * forearm.norm() * dir;
  s.hip = P.col(l.hip);
  s.knee = P.col(l.knee);
  s.ankle = P.col(l.ankle);
  return s;
}

// ------------------------------------------------------------------------------------------
// Ray casting

/// Nearest ray parameter t > kNear where the ray t · d from the origin meets the sphere (c, r).
double hit_sphere(const Vector3d& d, double dd, const Vector3d& c, double r) {
  const double b = d.dot(c);
  const double h = b * b - dd * (c.squaredNorm() - r * r);
  if (h < 0.0) return kInf;
  const double t = (b - std::sqrt(h)) / dd;
  return t > kNear ? t : kInf;
}

/// A capsule in camera coordinates, with what every pixel's test reuses.
struct CameraCapsule {
  Vector3d a, b, ba;
  double baba = 0.0, r = 0.0;
};

/// Nearest t > kNear where t · d meets the capsule: the lateral surface if the infinite
/// cylinder's entry lies between the end planes, else the nearer end sphere.
double hit_capsule(const Vector3d& d, double dd, const CameraCapsule& c) {
  if (c.baba > 0.0) {
    const Vector3d oa = -c.a;
    const double bard = c.ba.dot(d), baoa = c.ba.dot(oa);
    const double A = c.baba * dd - bard * bard;
    const double B = c.baba * d.dot(oa) - baoa * bard;
    const double C = c.baba * oa.squaredNorm() - baoa * baoa - c.r * c.r * c.baba;
    if (A > 1e-12 * c.baba * dd) {
      const double h = B * B - A * C;
      if (h < 0.0) return kInf;  // misses the infinite cylinder, so the capsule too
      const double t = (-B - std::sqrt(h)) / A;
      const double y = baoa + t * bard;
      if (y > 0.0 && y < c.baba && t > kNear) return t;
    }
  }
  return std::min(hit_sphere(d, dd, c.a, c.r), hit_sphere(d, dd, c.b, c.r));
}

/// Unit outward normal of capsule `c` at surface point x (camera coordinates).
Vector3d capsule_normal(const CameraCapsule& c, const Vector3d& x) {
  const double s = c.baba > 0.0 ? std::clamp((x - c.a).dot(c.ba) / c.baba, 0.0, 1.0) : 0.0;
  return unit_or(Vector3d(x - (c.a + s * c.ba)), Vector3d::UnitZ());
}

/// Range of X/Z over the box [x ± r] × [z ± r] (z − r > 0).
std::pair<double, double> ratio_range(double x, double z, double r) {
  const double lo = (x - r) / (x - r < 0.0 ? z - r : z + r);
  const double hi = (x + r) / (x + r > 0.0 ? z - r : z + r);
  return {lo, hi};
}

struct PixelBox {
  int u0 = 0, u1 = -1, v0 = 0, v1 = -1;  // inclusive
};

/// Pixels that can see capsule `c`: the union of its end spheres' conservative screen boxes.
PixelBox screen_box(const StereoCamera& cam, const CameraCapsule& c) {
  if (std::min(c.a.z(), c.b.z()) - c.r <= kNear) return {0, cam.width - 1, 0, cam.height - 1};
  double ulo = kInf, uhi = -kInf, vlo = kInf, vhi = -kInf;
  for (const Vector3d* e : {&c.a, &c.b}) {
    const auto [xl, xh] = ratio_range(e->x(), e->z(), c.r);
    const auto [yl, yh] = ratio_range(e->y(), e->z(), c.r);
    ulo = std::min(ulo, cam.cx + cam.focal * xl);
    uhi = std::max(uhi, cam.cx + cam.focal * xh);
    vlo = std::min(vlo, cam.cy + cam.focal * yl);
    vhi = std::max(vhi, cam.cy + cam.focal * yh);
  }
  auto clamp_px = [](double x, int n) { return static_cast<int>(std::clamp(x, -1.0, static_cast<double>(n))); };
  return {std::max(0, clamp_px(std::floor(ulo), cam.width)), std::min(cam.width - 1, clamp_px(std::ceil(uhi), cam.width)),
          std::max(0, clamp_px(std::floor(vlo), cam.height)), std::min(cam.height - 1, clamp_px(std::ceil(vhi), cam.height))};
}

void check_camera(const StereoCamera& c) {
  require(c.width > 0 && c.height > 0 && c.width <= 16384 && c.height <= 16384,
          "stereo camera: image size must be 1 to 16384 pixels each way");
  require(std::isfinite(c.focal) && c.focal > 0.0 && std::isfinite(c.baseline) && c.baseline > 0.0,
          "stereo camera: focal length and baseline must be positive and finite");
  require(std::isfinite(c.cx) && std::isfinite(c.cy) && c.R_WC.allFinite() && finite(c.p_WC),
          "stereo camera: principal point and pose must be finite");
}

std::vector<CameraCapsule> to_camera(const StereoCamera& cam, const std::vector<Capsule>& capsules) {
  std::vector<CameraCapsule> out;
  out.reserve(capsules.size());
  for (const Capsule& c : capsules) {
    require(finite(c.a) && finite(c.b) && std::isfinite(c.radius) && c.radius > 0.0,
            "capsule '" + c.name + "': end points must be finite and the radius positive");
    CameraCapsule k;
    k.a = cam.R_WC.transpose() * (c.a - cam.p_WC);
    k.b = cam.R_WC.transpose() * (c.b - cam.p_WC);
    k.ba = k.b - k.a;
    k.baba = k.ba.squaredNorm();
    k.r = c.radius;
    out.push_back(k);
  }
  return out;
}

/// Nearest capsule per pixel centre; each capsule tested only inside its screen box.
DepthImage render(const StereoCamera& cam, const std::vector<CameraCapsule>& caps) {
  DepthImage img;
  img.width = cam.width;
  img.height = cam.height;
  const auto n = static_cast<std::size_t>(cam.width) * static_cast<std::size_t>(cam.height);
  img.depth.assign(n, 0.0);
  img.capsule.assign(n, -1);
  for (std::size_t k = 0; k < caps.size(); ++k) {
    const PixelBox box = screen_box(cam, caps[k]);
    for (int v = box.v0; v <= box.v1; ++v) {
      for (int u = box.u0; u <= box.u1; ++u) {
        const Vector3d d = cam.ray(u, v);
        const double t = hit_capsule(d, d.squaredNorm(), caps[k]);
        const std::size_t i = static_cast<std::size_t>(v) * static_cast<std::size_t>(cam.width) + static_cast<std::size_t>(u);
        if (t < kInf && (img.capsule[i] < 0 || t < img.depth[i])) {
          img.depth[i] = t;
          img.capsule[i] = static_cast<int>(k);
        }
      }
    }
  }
  return img;
}

// ------------------------------------------------------------------------------------------
// Stereo defects

void check_noise(const StereoNoise& n) {
  auto nonneg = [](double x) { return std::isfinite(x) && x >= 0.0; };
  require(nonneg(n.sigma_disparity), "stereo noise: sigma_disparity must be finite and >= 0");
  require(nonneg(n.outlier_fraction) && n.outlier_fraction <= 1.0, "stereo noise: outlier_fraction must be in [0, 1]");
  require(nonneg(n.outlier_min) && nonneg(n.outlier_max) && n.outlier_min <= n.outlier_max,
          "stereo noise: need 0 <= outlier_min <= outlier_max (finite)");
  require(n.hole_count >= 0 && nonneg(n.hole_radius_min) && nonneg(n.hole_radius_max) && n.hole_radius_min <= n.hole_radius_max,
          "stereo noise: need hole_count >= 0 and 0 <= hole_radius_min <= hole_radius_max (finite)");
  require(n.dropout_cell >= 1 && nonneg(n.dropout_fraction) && n.dropout_fraction <= 1.0,
          "stereo noise: need dropout_cell >= 1 and dropout_fraction in [0, 1]");
  require(nonneg(n.max_incidence), "stereo noise: max_incidence must be finite and >= 0");
  require(n.point_budget >= 0, "stereo noise: point_budget must be >= 0");
}

/// Uniform integer in [0, n), n ≥ 1 (one draw).
std::size_t uniform_index(std::mt19937_64& rng, std::size_t n) {
  return std::min(n - 1, static_cast<std::size_t>(random::uniform01(rng) * static_cast<double>(n)));
}

/// Standard normal by Box–Muller (two draws).
double normal(std::mt19937_64& rng) {
  const double u1 = random::uniform01(rng);
  const double u2 = random::uniform01(rng);
  return std::sqrt(-2.0 * std::log(1.0 - u1)) * std::cos(2.0 * std::numbers::pi * u2);
}

/// The first k entries of `v` become a uniform random k-subset (partial Fisher–Yates).
template <class T>
void choose_first(std::vector<T>& v, std::size_t k, std::mt19937_64& rng) {
  for (std::size_t i = 0; i < k; ++i) std::swap(v[i], v[i + uniform_index(rng, v.size() - i)]);
}

/// Pixels that see the body and survive holes, dropout cells and grazing incidence.
std::vector<int> matched_pixels(const StereoCamera& cam, const DepthImage& img, const std::vector<CameraCapsule>& caps,
                                const StereoNoise& n, std::mt19937_64& rng, int& visible) {
  const int w = img.width, h = img.height;
  std::vector<int> seen;
  for (int i = 0; i < w * h; ++i) if (img.capsule[static_cast<std::size_t>(i)] >= 0) seen.push_back(i);
  visible = static_cast<int>(seen.size());
  std::vector<std::uint8_t> lost(static_cast<std::size_t>(w * h), 0);
  for (int k = 0; k < n.hole_count && !seen.empty(); ++k) {
    const int c = seen[uniform_index(rng, seen.size())];
    const double r = random::uniform(rng, n.hole_radius_min, n.hole_radius_max);
    const int cu = c % w, cv = c / w, ri = static_cast<int>(std::ceil(r));
    for (int v = std::max(0, cv - ri); v <= std::min(h - 1, cv + ri); ++v) {
      for (int u = std::max(0, cu - ri); u <= std::min(w - 1, cu + ri); ++u) {
        if ((u - cu) * (u - cu) + (v - cv) * (v - cv) <= r * r) lost[static_cast<std::size_t>(v * w + u)] = 1;
      }
    }
  }
  const int cw = (w + n.dropout_cell - 1) / n.dropout_cell, ch = (h + n.dropout_cell - 1) / n.dropout_cell;
  std::vector<std::uint8_t> cell_lost(static_cast<std::size_t>(cw * ch));
  for (auto& c : cell_lost) c = random::uniform01(rng) < n.dropout_fraction ? 1 : 0;
  const double min_cos = std::cos(n.max_incidence);
  std::vector<int> out;
  for (const int i : seen) {
    const int u = i % w, v = i / w;
    if (lost[static_cast<std::size_t>(i)] || cell_lost[static_cast<std::size_t>((v / n.dropout_cell) * cw + u / n.dropout_cell)]) continue;
    if (n.max_incidence < std::numbers::pi / 2) {
      const Vector3d d = cam.ray(u, v);
      const CameraCapsule& c = caps[static_cast<std::size_t>(img.capsule[static_cast<std::size_t>(i)])];
      if (-capsule_normal(c, img.depth[static_cast<std::size_t>(i)] * d).dot(d) / d.norm() < min_cos) continue;
    }
    out.push_back(i);
  }
  return out;
}

/// The measured disparity of one point: outlier or Gaussian.
double noisy_disparity(double d, bool outlier, const StereoNoise& n, std::mt19937_64& rng) {
  if (outlier) {
    const double sign = random::uniform01(rng) < 0.5 ? -1.0 : 1.0;
    const double m = random::uniform(rng, n.outlier_min, n.outlier_max);
    return d + sign * m >= 1.0 ? d + sign * m : d + m;
  }
  return std::max(0.5, d + n.sigma_disparity * normal(rng));
}

// ------------------------------------------------------------------------------------------
// Output

std::string number(double v) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  return {buf, r.ptr};
}

nlohmann::json vec_json(const Vector3d& v) { return nlohmann::json::array({v.x(), v.y(), v.z()}); }

nlohmann::json sequence_json(const StereoSequence& s, CloudFiles clouds) {
  const StereoSequenceOptions& o = s.options;
  nlohmann::json camera = {{"width", s.camera.width}, {"height", s.camera.height}, {"focal_px", s.camera.focal},
                           {"cx", s.camera.cx}, {"cy", s.camera.cy}, {"baseline_m", s.camera.baseline},
                           {"p_WC", vec_json(s.camera.p_WC)},
                           {"R_WC_rows", {vec_json(s.camera.R_WC.row(0)), vec_json(s.camera.R_WC.row(1)), vec_json(s.camera.R_WC.row(2))}},
                           {"distance_m", o.camera.distance}, {"azimuth_rad", o.camera.azimuth}, {"height_offset_m", o.camera.height_offset}};
  const StereoNoise& n = o.noise;
  nlohmann::json noise = {{"sigma_disparity_px", n.sigma_disparity}, {"outlier_fraction", n.outlier_fraction},
                          {"outlier_min_px", n.outlier_min}, {"outlier_max_px", n.outlier_max},
                          {"hole_count", n.hole_count}, {"hole_radius_min_px", n.hole_radius_min},
                          {"hole_radius_max_px", n.hole_radius_max}, {"dropout_cell_px", n.dropout_cell},
                          {"dropout_fraction", n.dropout_fraction}, {"max_incidence_rad", n.max_incidence},
                          {"point_budget", n.point_budget}};
  nlohmann::json frames = nlohmann::json::array();
  for (const StereoFrame& f : s.frames) {
    frames.push_back({{"frame", f.frame}, {"source_frame", f.source_frame}, {"points", f.cloud.points.cols()},
                      {"visible_pixels", f.cloud.visible_pixels}, {"matched_pixels", f.cloud.matched_pixels}});
  }
  return {{"format", "jointlimits stereo benchmark"}, {"version", 1}, {"source", s.source},
          {"skeleton_map", s.joints.map}, {"start_index", s.start_index}, {"frame_count", s.frames.size()},
          {"rate_hz", o.rate}, {"source_rate_hz", o.source_rate}, {"seed", o.seed}, {"body_scale", s.scale},
          {"clouds", clouds == CloudFiles::kPlyPerFrame ? "frame_NNNN.ply" : "clouds.jlpc"},
          {"ground_truth", "ground_truth.csv"}, {"camera", camera}, {"noise", noise}, {"frames", frames}};
}

std::string frame_file(std::int64_t frame) {
  std::string digits = std::to_string(frame);
  if (digits.size() < 4) digits.insert(0, 4 - digits.size(), '0');
  return "frame_" + digits + ".ply";
}

void write_text(const std::string& path, const std::string& text) {
  io::write_file_atomically(path, [&](std::ostream& out) { out.write(text.data(), static_cast<std::streamsize>(text.size())); });
}

}  // namespace

// ------------------------------------------------------------------------------------------
// Body

BodyJoints find_body_joints(const io::SkeletonMotion& m) {
  const auto map = capture::SkeletonMap::detect(m);
  require(map.has_value(), m.source + ": no built-in skeleton map (cmu-bvh, bandai-namco-bvh, acclaim-asf) fits this skeleton");
  const bool acclaim = map->name == "acclaim-asf";
  BodyJoints b;
  b.map = map->name;
  b.pelvis = joint_index(m, acclaim ? "root" : "Hips", map->name);
  b.thorax = joint_index(m, map->thorax, map->name);
  b.neck = joint_index(m, map->neck, map->name);
  b.head = joint_index(m, map->head, map->name);
  b.right = limbs(m, *map, capture::Side::kRight);
  b.left = limbs(m, *map, capture::Side::kLeft);
  return b;
}

BodyPoints body_points(const io::SkeletonMotion& m, const BodyJoints& j, std::int64_t frame) {
  const Eigen::Matrix3Xd P = m.joint_positions(frame);
  for (const int i : {j.pelvis, j.thorax, j.neck, j.head, j.right.shoulder, j.right.elbow, j.right.wrist, j.right.hip,
                      j.right.knee, j.right.ankle, j.left.shoulder, j.left.elbow, j.left.wrist, j.left.hip, j.left.knee,
                      j.left.ankle}) {
    require(i >= 0 && i < P.cols(), m.source + ": body joint index " + std::to_string(i) + " is not a joint of the skeleton");
  }
  require(j.right.hand < P.cols() && j.left.hand < P.cols(), m.source + ": hand joint index is not a joint of the skeleton");
  BodyPoints p;
  p.pelvis = P.col(j.pelvis);
  p.thorax = P.col(j.thorax);
  p.neck = P.col(j.neck);
  p.head = P.col(j.head);
  p.right = side_points(P, j.right);
  p.left = side_points(P, j.left);
  return p;
}

double body_scale(const BodyPoints& p, const CapsuleBodyOptions& o) {
  require(std::isfinite(o.reference_upper_arm) && o.reference_upper_arm > 0.0, "capsule body: reference_upper_arm must be positive");
  const double arm = 0.5 * ((p.right.elbow - p.right.shoulder).norm() + (p.left.elbow - p.left.shoulder).norm());
  return std::clamp(arm / o.reference_upper_arm, 0.5, 2.0);
}

std::vector<Capsule> capsule_body(const BodyPoints& p, double scale, const CapsuleBodyOptions& o) {
  require(std::isfinite(scale) && scale > 0.0, "capsule body: scale must be positive and finite");
  for (const double r : {o.pelvis, o.trunk, o.trunk_half_width, o.shoulders, o.neck, o.head, o.upper_arm, o.forearm,
                         o.hand, o.thigh, o.shank}) {
    require(std::isfinite(r) && r > 0.0, "capsule body: every radius and the trunk width must be positive and finite");
  }
  require(std::isfinite(o.thigh_top) && o.thigh_top > 0.0 && o.thigh_top <= 1.0, "capsule body: thigh_top must be in (0, 1]");
  const Vector3d up = unit_or(p.neck - p.pelvis, Vector3d::UnitY());
  const Vector3d l_hips = unit_or(p.right.hip - p.left.hip, Vector3d::UnitZ());
  const Vector3d l_chest = unit_or(p.right.shoulder - p.left.shoulder, l_hips);
  const double w = o.trunk_half_width * (p.right.shoulder - p.left.shoulder).norm();
  const double rt = o.trunk * scale;
  const Vector3d top = p.neck - rt * unit_or(p.neck - p.thorax, up);
  const Vector3d head_dir = unit_or(p.head - p.neck, up);
  std::vector<Capsule> c = {
      {"pelvis", p.left.hip, p.right.hip, o.pelvis * scale},
      {"trunk_lower_right", p.pelvis + w * l_hips, p.thorax + w * l_chest, rt},
      {"trunk_lower_left", p.pelvis - w * l_hips, p.thorax - w * l_chest, rt},
      {"trunk_upper_right", p.thorax + w * l_chest, top + w * l_chest, rt},
      {"trunk_upper_left", p.thorax - w * l_chest, top - w * l_chest, rt},
      {"shoulders", p.left.shoulder, p.right.shoulder, o.shoulders * scale},
      {"neck", p.neck, p.head, o.neck * scale},
      {"head", p.head + 0.05 * scale * head_dir, p.head + 0.12 * scale * head_dir, o.head * scale},
  };
  for (const auto& [name, s] : {std::pair<std::string, const BodyPoints::Side*>{"right_", &p.right}, {"left_", &p.left}}) {
    c.push_back({name + "upper_arm", s->shoulder, s->elbow, o.upper_arm * scale});
    c.push_back({name + "forearm", s->elbow, s->wrist, o.forearm * scale});
    c.push_back({name + "hand", s->wrist, s->hand_end, o.hand * scale});
    if (o.legs) {
      c.push_back({name + "thigh", s->hip, s->knee, o.thigh * scale});
      c.push_back({name + "shank", s->knee, s->ankle, o.shank * scale});
    } else {
      c.push_back({name + "thigh", s->hip, s->hip + o.thigh_top * (s->knee - s->hip), o.thigh * scale});
    }
  }
  return c;
}

// ------------------------------------------------------------------------------------------
// Camera

StereoCamera place_camera(const BodyPoints& p, const CameraOptions& o) {
  require(std::isfinite(o.distance) && o.distance > 0.0 && std::isfinite(o.azimuth) && std::isfinite(o.height_offset),
          "camera: distance must be positive, azimuth and height_offset finite");
  StereoCamera cam;
  cam.width = o.width;
  cam.height = o.height;
  cam.focal = o.focal;
  cam.baseline = o.baseline;
  cam.cx = 0.5 * (o.width - 1);
  cam.cy = 0.5 * (o.height - 1);
  check_camera(cam);
  const Vector3d trunk = p.neck - p.pelvis;
  Eigen::Index axis = 0;
  trunk.cwiseAbs().maxCoeff(&axis);
  require(trunk.norm() > 1e-6, "camera: pelvis and neck coincide, no up direction");
  const Vector3d up = Vector3d::Unit(axis) * (trunk[axis] > 0.0 ? 1.0 : -1.0);
  Vector3d right = p.right.shoulder - p.left.shoulder;
  right -= right.dot(up) * up;
  require(right.norm() > 1e-6, "camera: the shoulders are vertically aligned, no forward direction");
  const Vector3d forward0 = up.cross(right).normalized();
  const Vector3d forward = Eigen::AngleAxisd(o.azimuth, up) * forward0;
  cam.p_WC = p.thorax + o.height_offset * up + o.distance * forward;
  cam.R_WC.col(0) = up.cross(forward);
  cam.R_WC.col(1) = -up;
  cam.R_WC.col(2) = -forward;
  return cam;
}

// ------------------------------------------------------------------------------------------
// Rendering and noise

DepthImage render_depth(const StereoCamera& cam, const std::vector<Capsule>& capsules) {
  check_camera(cam);
  return render(cam, to_camera(cam, capsules));
}

StereoCloud stereo_cloud(const StereoCamera& cam, const std::vector<Capsule>& capsules, const StereoNoise& noise,
                         std::uint64_t seed) {
  check_noise(noise);
  check_camera(cam);
  const std::vector<CameraCapsule> caps = to_camera(cam, capsules);
  const DepthImage img = render(cam, caps);
  std::mt19937_64 rng(seed);
  StereoCloud out;
  std::vector<int> pixels = matched_pixels(cam, img, caps, noise, rng, out.visible_pixels);
  out.matched_pixels = static_cast<int>(pixels.size());
  const std::size_t k = std::min(pixels.size(), static_cast<std::size_t>(noise.point_budget));
  choose_first(pixels, k, rng);
  pixels.resize(k);
  std::sort(pixels.begin(), pixels.end());
  std::vector<std::size_t> order(k);
  for (std::size_t i = 0; i < k; ++i) order[i] = i;
  const auto outliers = static_cast<std::size_t>(std::llround(noise.outlier_fraction * static_cast<double>(k)));
  choose_first(order, outliers, rng);
  out.outlier.assign(k, 0);
  for (std::size_t i = 0; i < outliers; ++i) out.outlier[order[i]] = 1;
  out.points.resize(3, static_cast<Eigen::Index>(k));
  for (std::size_t i = 0; i < k; ++i) {
    const int u = pixels[i] % cam.width, v = pixels[i] / cam.width;
    const double Z = img.depth[static_cast<std::size_t>(pixels[i])];
    const double measured = noisy_disparity(cam.disparity(Z), out.outlier[i] != 0, noise, rng);
    const double Zm = cam.focal * cam.baseline / measured;
    out.points.col(static_cast<Eigen::Index>(i)) = cam.p_WC + cam.R_WC * (Zm * cam.ray(u, v));
    out.pixels.emplace_back(u, v);
    out.true_depth.push_back(Z);
    out.capsule.push_back(img.capsule[static_cast<std::size_t>(pixels[i])]);
  }
  return out;
}

// ------------------------------------------------------------------------------------------
// Sequences

StereoSequence make_stereo_sequence(const io::SkeletonMotion& m, std::int64_t start, std::int64_t count,
                                    const StereoSequenceOptions& o) {
  require(std::isfinite(o.rate) && o.rate > 0.0, "stereo sequence: rate must be positive");
  const double source_rate = m.rate > 0.0 ? m.rate : o.source_rate;
  require(std::isfinite(source_rate) && source_rate > 0.0,
          m.source + ": the motion has no frame rate (AMC): give StereoSequenceOptions::source_rate");
  require(count >= 1 && start >= 0 && start < m.frames(),
          m.source + ": need frame_count >= 1 and a start index in [0, " + std::to_string(m.frames()) + ")");
  auto source_index = [&](std::int64_t k) { return start + std::llround(static_cast<double>(k) * source_rate / o.rate); };
  if (source_index(count - 1) >= m.frames()) {
    std::int64_t fit = 0;
    while (source_index(fit) < m.frames()) ++fit;
    throw InvalidInputError(m.source + ": from index " + std::to_string(start) + " the motion (" + std::to_string(m.frames()) +
                            " frames at " + number(source_rate) + " Hz) holds " + std::to_string(fit) + " frames at " +
                            number(o.rate) + " Hz, not " + std::to_string(count));
  }
  StereoSequence s;
  s.source = m.source;
  s.joints = find_body_joints(m);
  s.start_index = start;
  s.options = o;
  s.options.source_rate = source_rate;
  const BodyPoints first = body_points(m, s.joints, start);
  s.scale = body_scale(first, o.body);
  s.camera = place_camera(first, o.camera);
  for (std::int64_t k = 0; k < count; ++k) {
    StereoFrame f;
    f.frame = k;
    f.time = static_cast<double>(k) / o.rate;
    f.source_index = source_index(k);
    f.source_frame = m.first_frame + f.source_index;
    f.truth = body_points(m, s.joints, f.source_index);
    f.capsules = capsule_body(f.truth, s.scale, o.body);
    f.cloud = stereo_cloud(s.camera, f.capsules, o.noise, o.seed + 0x9E3779B97F4A7C15ull * static_cast<std::uint64_t>(k + 1));
    s.frames.push_back(std::move(f));
  }
  return s;
}

std::vector<std::pair<std::string, Vector3d>> ground_truth_joints(const BodyPoints& p) {
  std::vector<std::pair<std::string, Vector3d>> out = {
      {"pelvis", p.pelvis}, {"thorax", p.thorax}, {"neck", p.neck}, {"head", p.head}};
  for (const auto& [name, s] : {std::pair<std::string, const BodyPoints::Side*>{"right_", &p.right}, {"left_", &p.left}}) {
    out.emplace_back(name + "shoulder", s->shoulder);
    out.emplace_back(name + "elbow", s->elbow);
    out.emplace_back(name + "wrist", s->wrist);
    out.emplace_back(name + "hip", s->hip);
    out.emplace_back(name + "knee", s->knee);
    out.emplace_back(name + "ankle", s->ankle);
  }
  return out;
}

std::string ground_truth_csv(const StereoSequence& s) {
  std::string out = "frame,time,source_frame";
  for (const auto& [name, p] : ground_truth_joints(BodyPoints{})) {
    for (const char* axis : {".x", ".y", ".z"}) out.append(",").append(name).append(axis);
  }
  out += '\n';
  for (const StereoFrame& f : s.frames) {
    out.append(std::to_string(f.frame)).append(",").append(number(f.time)).append(",").append(std::to_string(f.source_frame));
    for (const auto& [name, p] : ground_truth_joints(f.truth)) {
      for (int c = 0; c < 3; ++c) out.append(",").append(number(p[c]));
    }
    out += '\n';
  }
  return out;
}

std::vector<io::CloudFrame> cloud_frames(const StereoSequence& s) {
  std::vector<io::CloudFrame> out;
  out.reserve(s.frames.size());
  for (const StereoFrame& f : s.frames) out.push_back({f.frame, f.time, f.cloud.points});
  return out;
}

void write_stereo_sequence(const StereoSequence& s, const std::string& folder, CloudFiles clouds) {
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::create_directories(folder, ec);
  if (ec || !fs::is_directory(folder)) throw IoError(folder + ": cannot create the folder: " + ec.message());
  const fs::path dir(folder);
  if (clouds == CloudFiles::kPlyPerFrame) {
    for (const StereoFrame& f : s.frames) {
      io::write_ply((dir / frame_file(f.frame)).string(), f.cloud.points,
                    {io::PlyEncoding::kBinaryLittleEndian, io::PlyScalar::kFloat32,
                     {"jointlimits stereo benchmark frame " + std::to_string(f.frame) + " time " + number(f.time) +
                      " s, world frame of " + fs::path(s.source).filename().string() + ", metres"}});
    }
  } else {
    io::write_cloud_sequence((dir / "clouds.jlpc").string(), cloud_frames(s));
  }
  write_text((dir / "ground_truth.csv").string(), ground_truth_csv(s));
  write_text((dir / "sequence.json").string(), sequence_json(s, clouds).dump(2, ' ', false, nlohmann::json::error_handler_t::replace) + "\n");
}

}  // namespace jointlimits::synthetic
