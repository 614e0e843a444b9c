#include "jointlimits/capture/skeleton_arm.hpp"

#include <algorithm>
#include <cmath>

#include <Eigen/Eigenvalues>
#include <limits>

#include "jointlimits/core/error.hpp"
#include "jointlimits/rotation/euler.hpp"
#include "jointlimits/rotation/frame.hpp"
#include "jointlimits/rotation/quaternion.hpp"

namespace jointlimits::capture {
namespace {

using Eigen::Matrix3d;
using Eigen::Quaterniond;
using Eigen::Vector3d;
constexpr double kPi = 3.14159265358979323846;

const std::vector<SkeletonMap>& builtin_maps() {
  static const std::vector<SkeletonMap> maps = {
      {"cmu-bvh", "Chest2", "Neck", "Head",
       {"RightShoulder", "RightElbow", "RightElbow", "RightWrist"},
       {"LeftShoulder", "LeftElbow", "LeftElbow", "LeftWrist"}},
      {"bandai-namco-bvh", "Chest", "Neck", "Head",
       {"UpperArm_R", "LowerArm_R", "LowerArm_R", "Hand_R"},
       {"UpperArm_L", "LowerArm_L", "LowerArm_L", "Hand_L"}},
      {"acclaim-asf", "thorax", "lowerneck", "head",
       {"rhumerus", "rradius", "rwrist", "rwrist"},
       {"lhumerus", "lradius", "lwrist", "lwrist"}},
  };
  return maps;
}

// The minimal rotation taking unit vector a to unit vector b.
Matrix3d swing_between(const Vector3d& a, const Vector3d& b) {
  return Quaterniond::FromTwoVectors(a, b).toRotationMatrix();
}

}  // namespace

std::optional<SkeletonMap> SkeletonMap::detect(const io::SkeletonMotion& s) {
  for (const SkeletonMap& m : builtin_maps()) {
    bool all = s.find(m.thorax) >= 0 && s.find(m.neck) >= 0;
    for (const SkeletonArmJoints* a : {&m.right, &m.left}) {
      for (const std::string* n : {&a->humerus, &a->elbow, &a->forearm, &a->wrist}) all = all && s.find(*n) >= 0;
    }
    if (all) return m;
  }
  return std::nullopt;
}

SkeletonRest rest_pose(const io::SkeletonMotion& s) {
  const std::size_t nj = s.joints.size();
  SkeletonRest rest{std::vector<Matrix3d>(nj), std::vector<Vector3d>(nj)};
  for (std::size_t j = 0; j < nj; ++j) {
    const int p = s.joints[j].parent;
    if (p >= static_cast<int>(j)) throw InvalidInputError(s.source + ": joints are not in parent-first order");
    rest.orientation[j] = s.joints[j].axis.normalized().toRotationMatrix();
    rest.position[j] = p < 0 ? Vector3d::Zero()
                             : Vector3d(rest.position[static_cast<std::size_t>(p)] +
                                        rest.orientation[static_cast<std::size_t>(p)] * s.joints[j].offset);
  }
  return rest;
}

std::size_t SkeletonMap::index(const io::SkeletonMotion& s, const std::string& joint) const {
  const int i = s.find(joint);
  if (i < 0) throw InvalidInputError(s.source + ": skeleton has no joint '" + joint + "' (map " + name + ")");
  return static_cast<std::size_t>(i);
}

ThoraxCalibration thorax_calibration(const io::SkeletonMotion& s, const SkeletonMap& map, const SkeletonRest& rest) {
  auto idx = [&](const std::string& name) { return map.index(s, name); };
  const std::size_t th = idx(map.thorax), neck = idx(map.neck), right = idx(map.right.humerus), left = idx(map.left.humerus);
  const Vector3d up = rest.position[neck] - rest.position[th];
  const auto T0 = rotation::frame_from_directions(up, rest.position[right] - rest.position[left],
                                                  {rotation::Axis::Y, rotation::Axis::Z}, 0.1);
  if (!T0) throw InvalidInputError(s.source + ": rest pose too degenerate to define the thorax (neck above thorax, shoulders apart)");
  return {*T0, rest.orientation[th].transpose() * *T0};
}

ArmExtraction extract_arm(const io::SkeletonMotion& s, Side side, const SkeletonMap& map) {
  const SkeletonArmJoints& arm = side == Side::kRight ? map.right : map.left;
    auto idx = [&](const std::string& name) { return map.index(s, name); };
  const std::size_t th = idx(map.thorax), hum = idx(arm.humerus), elb = idx(arm.elbow), fore = idx(arm.forearm),
                    wri = idx(arm.wrist);
  const SkeletonRest rest = rest_pose(s);
  const std::vector<Matrix3d>& G0 = rest.orientation;
  const std::vector<Vector3d>& P0 = rest.position;
  const ThoraxCalibration thorax = thorax_calibration(s, map, rest);
  const Matrix3d& T0 = thorax.rest;
  Matrix3d M = Matrix3d::Identity();
  if (side == Side::kLeft) M(2, 2) = -1.0;
  // Rest directions in the (mirrored) anatomical thorax.
  const Vector3d u0 = M * (T0.transpose() * (P0[elb] - P0[hum]));
  const Vector3d v0 = M * (T0.transpose() * (P0[wri] - P0[elb]));
  if (u0.norm() < 1e-9 || v0.norm() < 1e-9) throw InvalidInputError(s.source + ": rest pose has coincident shoulder, elbow or wrist joints");
  // Calibrations: anatomical = file · A.
  const Matrix3d& A_T = thorax.calibration;
  auto in_thorax = [&](const Matrix3d& G_th, const Matrix3d& G_seg) {
    return Matrix3d(M * (A_T.transpose() * G_th.transpose() * G_seg) * M);
  };
  // Functional elbow hinge, z_H at rest, from the motion (the header says why the plane first);
  // without one the rest pose is taken to have zero humeral twist.
  std::optional<Vector3d> hinge_T;  // in the (mirrored) anatomical thorax at rest
  if (s.frames() > 0) {
    // The plane the forearm sweeps: the normal of the best plane through the elbow → wrist
    // directions, in the humerus joint's frame (the smallest eigenvector of their scatter). It
    // needs a fan of directions (the middle eigenvalue, about the squared spread in radians,
    // above 10⁻³) lying in a plane (the smallest below a tenth of it).
    Matrix3d S = Matrix3d::Zero();
    for (std::int64_t f = 0; f < s.frames(); ++f) {
      const Eigen::Matrix3Xd P = s.joint_positions(f);
      const Vector3d w = s.global(f, hum).toRotationMatrix().transpose() *
                         (P.col(static_cast<Eigen::Index>(wri)) - P.col(static_cast<Eigen::Index>(elb)));
      if (w.norm() > 1e-9) S += w.normalized() * w.normalized().transpose();
    }
    const Eigen::SelfAdjointEigenSolver<Matrix3d> eig(S / static_cast<double>(s.frames()));
    const Vector3d l = eig.eigenvalues();
    if (l[1] > 1e-3 && l[0] < 0.1 * l[1]) hinge_T = M * (T0.transpose() * (G0[hum] * eig.eigenvectors().col(0)));
  }
  if (!hinge_T && s.frames() > 0) {
    // Otherwise the principal axis of the elbow joint's rotation away from rest.
    const Matrix3d R_elbow_rest = G0[hum].transpose() * G0[elb];
    Matrix3d S = Matrix3d::Zero();
    for (std::int64_t f = 0; f < s.frames(); ++f) {
      const Matrix3d R = s.global(f, hum).toRotationMatrix().transpose() * s.global(f, elb).toRotationMatrix();
      const Vector3d r = rotation::log(Quaterniond(R * R_elbow_rest.transpose()));
      S += r * r.transpose();
    }
    const Eigen::SelfAdjointEigenSolver<Matrix3d> eig(S / static_cast<double>(s.frames()));
    const double l1 = eig.eigenvalues()[2], l2 = eig.eigenvalues()[1];
    if (l1 > 4.0 * l2 && std::sqrt(l1) > 10.0 * kPi / 180.0) {
      hinge_T = M * (T0.transpose() * (G0[hum] * eig.eigenvectors().col(2)));
    }
  }
  auto calibrate = [&](double sign, Matrix3d& A_H, Matrix3d& A_F) {
    std::optional<Matrix3d> H0;
    if (hinge_T) H0 = rotation::frame_from_directions(-u0, sign * *hinge_T, {rotation::Axis::Y, rotation::Axis::Z}, 0.2);
    if (!H0) {
      // Without a hinge axis the humerus's twist at rest is assumed: none, or (sign < 0) a half
      // turn about y_H, whichever makes the elbow flex forward (the sign rule below).
      H0 = swing_between(-Vector3d::UnitY(), u0.normalized());
      if (sign < 0.0) *H0 = *H0 * Eigen::AngleAxisd(kPi, Vector3d::UnitY()).toRotationMatrix();
    }
    const Matrix3d F0 = *H0 * swing_between(-Vector3d::UnitY(), (H0->transpose() * v0).normalized());
    A_H = in_thorax(G0[th], G0[hum]).transpose() * *H0;
    A_F = in_thorax(G0[th], G0[fore]).transpose() * F0;
  };

  ArmExtraction out;
  ArmReport& rep = out.report;
  auto run = [&](const Matrix3d& A_H, const Matrix3d& A_F) {
    out = ArmExtraction{};
    rep.side = side;
    rep.frames = s.frames();
    rep.has_elbow = true;
    io::PoseTable& t = out.table;
    t.has_frame_column = true;
    const auto n = static_cast<Eigen::Index>(s.frames());
    io::PoseColumn shoulder{"shoulder", 3, Eigen::MatrixXd(4, n), 0};
    io::PoseColumn elbow{"elbow", 2, Eigen::MatrixXd(2, n), 0};
    double res2 = 0.0;
    for (std::int64_t f = 0; f < s.frames(); ++f) {
      t.frame.push_back(s.first_frame + f);
      const Matrix3d G_th = s.global(f, th).toRotationMatrix();
      const Matrix3d R_TH = in_thorax(G_th, s.global(f, hum).toRotationMatrix()) * A_H;
      const Matrix3d R_TF = in_thorax(G_th, s.global(f, fore).toRotationMatrix()) * A_F;
      const Quaterniond q_TH = rotation::canonicalize(Quaterniond(R_TH));
      shoulder.values.col(static_cast<Eigen::Index>(f)) = rotation::to_wxyz(q_TH);
      rep.min_w = std::min(rep.min_w, q_TH.w());
      const ElbowAngles e = elbow_angles(Quaterniond(R_TH.transpose() * R_TF));
      elbow.values.col(static_cast<Eigen::Index>(f)) = Eigen::Vector2d(e.flexion, e.twist);
      res2 += e.carrying * e.carrying;
      rep.elbow_residual_max_deg = std::max(rep.elbow_residual_max_deg, std::abs(e.carrying) * 180.0 / kPi);
    }
    rep.shoulder_frames = rep.elbow_frames = s.frames();
    if (s.frames() > 0) rep.elbow_residual_rms_deg = std::sqrt(res2 / static_cast<double>(s.frames())) * 180.0 / kPi;
    t.joints.push_back(std::move(shoulder));
    t.joints.push_back(std::move(elbow));
  };
  Matrix3d A_H, A_F;
  calibrate(1.0, A_H, A_F);
  run(A_H, A_F);
  if (s.frames() > 0) {
    // The hinge's sign (or, without a hinge, the half turn of the rest twist): elbows flex
    // forward, so the median flexion must be positive.
    // The flexion row (the 2 × n values are column-major: a row is strided, copy it).
    const Eigen::VectorXd row = out.table.joints[1].values.row(0).transpose();
    std::vector<double> flex(row.data(), row.data() + row.size());
    std::nth_element(flex.begin(), flex.begin() + static_cast<std::ptrdiff_t>(flex.size() / 2), flex.end());
    if (flex[flex.size() / 2] < 0.0) {
      calibrate(-1.0, A_H, A_F);
      run(A_H, A_F);
    }
  }
  rep.hinge_calibrated = hinge_T.has_value();
  return out;
}

}  // namespace jointlimits::capture
