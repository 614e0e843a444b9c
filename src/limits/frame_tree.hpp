#pragma once
// A k-d tree over whole frames (one pose per joint), shared by the evaluation's probes (the
// nearest training frame) and the learner's outward margin (the recorded frames near a
// perturbed copy). Internal to the library: not installed.
//
// Features: 2·(w, x, y, z) of the canonical rotation of every 3-DOF joint, stored in every sign
// combination (so distances respect q ≡ −q; for small angles the feature distance of one joint
// is its rotation angle, and it never exceeds it), the angles of 1- and 2-DOF joints.

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <memory>
#include <optional>
#include <utility>
#include <vector>

#include <nanoflann.hpp>

#include "jointlimits/core/error.hpp"
#include "jointlimits/limits/joint_limit.hpp"
#include "jointlimits/rotation/quaternion.hpp"

namespace jointlimits::limits::detail {

using Frame = std::vector<std::optional<JointPose>>;

class FrameTree {
 public:
  /// Indexes `frames`, whose every pose must be known and of the DOF in `dof`.
  /// @throws InvalidInputError for more than four 3-DOF joints (16 sign combinations).
  FrameTree(std::vector<int> dof, const std::vector<Frame>& frames) : dof_(std::move(dof)) {
    int rotations = 0;
    for (int d : dof_) {
      dims_ += d == 3 ? 4 : d;
      rotations += d == 3 ? 1 : 0;
    }
    if (rotations > 4) throw InvalidInputError("frame index: frames with more than four 3-DOF joints are not supported");
    const int signs = 1 << rotations;
    cloud_.dims = dims_;
    cloud_.data.reserve(frames.size() * static_cast<std::size_t>(signs * dims_));
    for (std::size_t i = 0; i < frames.size(); ++i) {
      const std::vector<double> base = features(frames[i]);
      for (int s = 0; s < signs; ++s) {
        int r = 0;
        std::size_t o = 0;
        for (int d : dof_) {
          const double sign = d == 3 && ((s >> r++) & 1) ? -1.0 : 1.0;
          const std::size_t n = static_cast<std::size_t>(d == 3 ? 4 : d);
          for (std::size_t k = 0; k < n; ++k) cloud_.data.push_back(sign * base[o + k]);
          o += n;
        }
        cloud_.frame.push_back(i);
      }
    }
    tree_ = std::make_unique<Tree>(dims_, cloud_, nanoflann::KDTreeSingleIndexAdaptorParams(16));  // builds the index
  }
  // The tree refers to cloud_: neither copied nor moved.
  FrameTree(const FrameTree&) = delete;
  FrameTree& operator=(const FrameTree&) = delete;

  /// Feature distance from f to the nearest indexed frame.
  [[nodiscard]] double nearest(const Frame& f) const {
    const std::vector<double> q = features(f);
    std::size_t idx = 0;
    double d2 = 0.0;
    nanoflann::KNNResultSet<double> result(1);
    result.init(&idx, &d2);
    tree_->findNeighbors(result, q.data(), nanoflann::SearchParams(32));
    return std::sqrt(std::max(0.0, d2));
  }

  /// The indexed frames of the (at most) k points nearest to f, nearest first (a frame may
  /// come once per sign combination), into `out`.
  void nearest(const Frame& f, std::size_t k, std::vector<std::size_t>& out) const {
    const std::vector<double> q = features(f);
    out.resize(k);
    std::vector<double> d2(k);
    nanoflann::KNNResultSet<double> result(k);
    result.init(out.data(), d2.data());
    tree_->findNeighbors(result, q.data(), nanoflann::SearchParams(32));
    out.resize(result.size());
    for (std::size_t& i : out) i = cloud_.frame[i];
  }

  /// Calls visit(i) for indexed frames i within feature distance `radius` of f (a frame may
  /// come once per sign combination), until visit returns true; returns whether one did.
  template <class Visit>
  bool any_within(const Frame& f, double radius, Visit&& visit) const {
    const std::vector<double> q = features(f);
    Visitor<Visit> v{&cloud_.frame, &visit, radius * radius, false};
    tree_->findNeighbors(v, q.data(), nanoflann::SearchParams(32));
    return v.found;
  }

 private:
  struct Cloud {
    int dims = 0;
    std::vector<double> data;
    std::vector<std::size_t> frame;  // the indexed frame of each point
    [[nodiscard]] std::size_t kdtree_get_point_count() const { return frame.size(); }
    [[nodiscard]] double kdtree_get_pt(std::size_t i, std::size_t d) const { return data[i * static_cast<std::size_t>(dims) + d]; }
    template <class Box>
    bool kdtree_get_bbox(Box&) const { return false; }
  };
  using Tree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<double, Cloud>, Cloud, -1>;

  // A nanoflann result set that hands every point of the ball to `visit` and stops the search
  // at the first one it accepts.
  template <class Visit>
  struct Visitor {
    using DistanceType = double;
    using IndexType = std::size_t;
    const std::vector<std::size_t>* frame;
    Visit* visit;
    double radius2;
    bool found;
    [[nodiscard]] bool full() const { return true; }
    [[nodiscard]] double worstDist() const { return radius2; }
    bool addPoint(double, std::size_t i) {
      found = (*visit)((*frame)[i]);
      return !found;
    }
  };

  [[nodiscard]] std::vector<double> features(const Frame& f) const {
    std::vector<double> v;
    v.reserve(static_cast<std::size_t>(dims_));
    for (std::size_t j = 0; j < dof_.size(); ++j) {
      const JointPose& p = *f[j];
      if (dof_[j] == 3) {
        const Eigen::Vector4d w = 2.0 * rotation::to_wxyz(rotation::canonicalize(p.rotation));
        v.insert(v.end(), {w[0], w[1], w[2], w[3]});
      } else {
        for (int d = 0; d < dof_[j]; ++d) v.push_back(p.angles[d]);
      }
    }
    return v;
  }

  std::vector<int> dof_;
  int dims_ = 0;
  Cloud cloud_;
  std::unique_ptr<Tree> tree_;
};

}  // namespace jointlimits::limits::detail
