// The seed candidates of the projection (docs/solver.md, "Seeds"): a joint's primitive centres
// nearest to a pose. Internal to the library (not installed); tested directly.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <memory>
#include <numbers>
#include <vector>

#include <nanoflann.hpp>

#include "../core/inline_vector.hpp"
#include "../rotation/canonicalize_inline.hpp"
#include "jointlimits/limits/joint_limit.hpp"
#include "jointlimits/rotation/euler.hpp"
#include "jointlimits/rotation/quaternion.hpp"

namespace jointlimits::solver::detail {

/// A k-d tree over one joint's primitive centres: unit quaternions (both signs) for 3 DOF, the
/// angles for 2 DOF. Empty for interval joints. nearest(p, k) gives the k centres nearest to p:
/// in the chordal distance of unit quaternions (q ≡ −q) for 3 DOF; on the torus for angles
/// (each angle periodic, the differences wrapped), the centres as stored (a limit's field is
/// not periodic, so a centre may lie past ±π). Nearest first; centres at equal distances in the
/// order the index stores them, on every path of the search. (Which of several centres tied at
/// the k-th distance is returned depends on the order the search meets them.)
/// tests/solver/centre_index_test.cpp checks the distances against a brute-force search.
class CentreIndex {
 public:
  CentreIndex(const CentreIndex&) = delete;
  CentreIndex& operator=(const CentreIndex&) = delete;
  explicit CentreIndex(const limits::JointLimit& limit) {
    if (const field::Field3* f = limit.as_field3()) {
      cloud_.dims = 4;
      for (const auto& v : f->voxels()) {
        const Eigen::Quaterniond q = rotation::unembed(v.center.cwiseMax(-1.0).cwiseMin(1.0) / std::max(1.0, v.center.norm()));
        const Eigen::Vector4d w = rotation::to_wxyz(q);
        for (double s : {1.0, -1.0}) {
          for (int k = 0; k < 4; ++k) cloud_.data.push_back(s * w[k]);
        }
      }
    } else if (const field::Field2* f = limit.as_field2()) {
      cloud_.dims = 2;
      for (const auto& v : f->voxels()) {
        cloud_.data.push_back(v.center[0]);
        cloud_.data.push_back(v.center[1]);
      }
    }
    if (cloud_.data.empty()) return;
    if (cloud_.dims == 4) tree4_ = make_tree<4>();
    if (cloud_.dims == 2) {
      tree2_ = make_tree<2>();
      for (std::size_t i = 0; i < cloud_.data.size(); i += 2) {
        for (std::size_t a = 0; a < 2; ++a) {
          lo_[a] = std::min(lo_[a], cloud_.data[i + a]);
          hi_[a] = std::max(hi_[a], cloud_.data[i + a]);
        }
      }
    }
  }

  [[nodiscard]] bool empty() const { return tree4_ == nullptr && tree2_ == nullptr; }
  [[nodiscard]] std::size_t size() const { return cloud_.kdtree_get_point_count(); }

  // Up to k nearest centres to a pose, as poses of the joint.
  void nearest(const limits::JointPose& p, std::size_t k, std::vector<limits::JointPose>& out) const { search(p, k, out, nullptr); }
  // The same, and their indices (out[r] is centre(indices[r])).
  void nearest(const limits::JointPose& p, std::size_t k, std::vector<limits::JointPose>& out, std::vector<std::size_t>& indices) const {
    search(p, k, out, &indices);
  }

  [[nodiscard]] limits::JointPose centre(std::size_t i, int dof) const {
    const double* c = cloud_.data.data() + i * static_cast<std::size_t>(cloud_.dims);
    if (cloud_.dims == 4) return limits::JointPose::of_rotation(rotation::from_wxyz(c[0], c[1], c[2], c[3]));
    limits::JointPose p = limits::JointPose::of_angles(c[0], c[1]);
    p.dof = dof;
    return p;
  }

 private:
  void search(const limits::JointPose& p, std::size_t k, std::vector<limits::JointPose>& out, std::vector<std::size_t>* indices) const {
    out.clear();
    if (indices != nullptr) indices->clear();
    if (empty() || k == 0) return;
    k = std::min(k, size());
    double query[4] = {0, 0, 0, 0};
    if (cloud_.dims == 4) {
      const Eigen::Vector4d w = rotation::to_wxyz(rotation::detail::canonicalize_inline(p.rotation));
      for (int i = 0; i < 4; ++i) query[i] = w[i];
    } else {
      // In (−π, π], so that the images one turn away cover the centres (which lie near it).
      query[0] = rotation::wrap_angle(p.angles[0]);
      query[1] = rotation::wrap_angle(p.angles[1]);
    }
    core::InlineVector<std::size_t, 64> idx;
    core::InlineVector<double, 64> d2;
    idx.resize(k);
    d2.resize(k);
    nanoflann::KNNResultSet<double> result(k);
    result.init(idx.data(), d2.data());
    core::InlineVector<Found, 64> found;
    if (tree4_ != nullptr) {
      tree4_->findNeighbors(result, query, nanoflann::SearchParams(32));
      for (std::size_t i = 0; i < result.size(); ++i) found.push_back({d2[i], idx[i]});
      finish(found, p.dof, out, indices);
      return;
    }
    // Angles: the nearest on the torus (each angle periodic). The query's images shifted by ±2π
    // are searched too where the centres' bounding box is nearer to them than the k-th found.
    auto take = [&](std::size_t n) {
      for (std::size_t i = 0; i < n; ++i) {
        bool seen = false;
        for (Found& f : found) {
          if (f.index == idx[i]) {
            f.d2 = std::min(f.d2, d2[i]);
            seen = true;
          }
        }
        if (!seen) found.push_back({d2[i], idx[i]});
      }
      std::sort(found.begin(), found.end());
      if (found.size() > k) found.resize(k);
    };
    if (k == size()) {
      for (std::size_t i = 0; i < k; ++i) {
        const double* c = cloud_.data.data() + 2 * i;
        const double a = rotation::wrap_angle(query[0] - c[0]), b = rotation::wrap_angle(query[1] - c[1]);
        found.push_back({a * a + b * b, i});
      }
    } else {
      tree2_->findNeighbors(result, query, nanoflann::SearchParams(32));
      const std::size_t primary = result.size();
      // The images only matter where the centres' box is nearer to one of them than the k-th.
      constexpr double kTurn = 2.0 * std::numbers::pi;
      const double kth = primary < k ? std::numeric_limits<double>::infinity() : d2[primary - 1];
      const double reach = std::sqrt(kth);  // an image −2π along a is within it iff q_a > lo_a + 2π − reach
      const bool images = query[0] + reach > lo_[0] + kTurn || query[0] - reach < hi_[0] - kTurn ||
                          query[1] + reach > lo_[1] + kTurn || query[1] - reach < hi_[1] - kTurn;
      if (!images) {
        for (std::size_t i = 0; i < primary; ++i) found.push_back({d2[i], idx[i]});
        finish(found, p.dof, out, indices);
        return;
      }
      take(primary);
      for (int sx = -1; sx <= 1; ++sx) {
        for (int sy = -1; sy <= 1; ++sy) {
          if (sx == 0 && sy == 0) continue;
          const double image[2] = {query[0] + kTurn * sx, query[1] + kTurn * sy};
          double box2 = 0.0;
          for (int a = 0; a < 2; ++a) {
            const double over = std::max({lo_[a] - image[a], 0.0, image[a] - hi_[a]});
            box2 += over * over;
          }
          const double worst = found.size() < k ? std::numeric_limits<double>::infinity() : found.back().d2;
          if (!(box2 < worst)) continue;
          nanoflann::KNNResultSet<double> more(k);
          more.init(idx.data(), d2.data());
          tree2_->findNeighbors(more, image, nanoflann::SearchParams(32));
          take(more.size());
        }
      }
    }
    finish(found, p.dof, out, indices);
  }

  struct Found {
    double d2;
    std::size_t index;
    bool operator<(const Found& o) const { return d2 < o.d2 || (d2 == o.d2 && index < o.index); }
  };
  // The found centres nearest first, equal distances by the lower stored index (on every path).
  void finish(core::InlineVector<Found, 64>& found, int dof, std::vector<limits::JointPose>& out, std::vector<std::size_t>* indices) const {
    std::sort(found.begin(), found.end());
    for (const Found& f : found) {
      out.push_back(centre(f.index, dof));
      if (indices != nullptr) indices->push_back(f.index);
    }
  }
  struct Cloud {
    int dims = 0;
    std::vector<double> data;
    [[nodiscard]] std::size_t kdtree_get_point_count() const { return dims == 0 ? 0 : data.size() / static_cast<std::size_t>(dims); }
    [[nodiscard]] double kdtree_get_pt(std::size_t i, std::size_t d) const { return data[i * static_cast<std::size_t>(dims) + d]; }
    template <class Box>
    bool kdtree_get_bbox(Box&) const {
      return false;
    }
  };
  // The dimension fixed at compile time, so that nanoflann unrolls its distance loops (1.7 % fewer
  // instructions per projection than a run-time dimension, measured with callgrind).
  template <int Dims>
  using Tree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<double, Cloud>, Cloud, Dims>;

  // The tree over cloud_ (nanoflann's constructor builds the index), its leaves made contiguous.
  template <int Dims>
  std::unique_ptr<Tree<Dims>> make_tree() {
    auto tree = std::make_unique<Tree<Dims>>(Dims, cloud_, nanoflann::KDTreeSingleIndexAdaptorParams(8));
    leaves_contiguous(*tree);
    return tree;
  }

  // The points stored in the tree's own order (its index array vAcc, which each leaf reads a range
  // of), and that array made the identity: a leaf's points are then next to each other in memory
  // instead of scattered over the cloud. The tree, the distances and the order in which a search
  // meets the points are unchanged, so are the results; a search misses the cache less
  // (docs/solver.md).
  template <class T>
  void leaves_contiguous(T& tree) {
    const auto d = static_cast<std::size_t>(cloud_.dims);
    std::vector<double> ordered(cloud_.data.size());
    for (std::size_t i = 0; i < tree.vAcc.size(); ++i) {
      std::copy_n(cloud_.data.begin() + static_cast<std::ptrdiff_t>(tree.vAcc[i] * d), d, ordered.begin() + static_cast<std::ptrdiff_t>(i * d));
      tree.vAcc[i] = i;
    }
    cloud_.data.swap(ordered);
  }
  Cloud cloud_;
  double lo_[2] = {std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity()};  // 2 DOF: the centres' box
  double hi_[2] = {-std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity()};
  std::unique_ptr<Tree<4>> tree4_;  // 3 DOF
  std::unique_ptr<Tree<2>> tree2_;  // 2 DOF
};

}  // namespace jointlimits::solver::detail
