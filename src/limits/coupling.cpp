#include "jointlimits/limits/coupling.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <type_traits>
#include <unordered_map>

#include "jointlimits/core/error.hpp"
#include "jointlimits/rotation/quaternion.hpp"
#include "learn_limit.hpp"
#include "../rotation/canonicalize_inline.hpp"

namespace jointlimits::limits {
namespace {

constexpr std::int64_t kMaxNodes = std::int64_t{1} << 24;
// Fraction of the distance between neighbouring keyframe centres, on each side of a centre,
// where that keyframe alone holds (docs/hierarchy.md): transitions take the middle half.
constexpr double kPlateau = 1.0 / 3.0;

// Integer cell of a point at one depth, packed into one 64-bit key (21 bits per axis, offset so
// that the one ring of cells below the data's minimum is non-negative).
using Cell = Eigen::Vector3i;

std::uint64_t pack(const Cell& c) {
  constexpr std::int64_t kOffset = 1 << 20;
  std::uint64_t key = 0;
  for (int a = 0; a < 3; ++a) key = (key << 21) | static_cast<std::uint64_t>(c[a] + kOffset);
  return key;
}

struct Grid {
  Eigen::Vector3d lo = Eigen::Vector3d::Zero();
  double width = 1.0;
  int dims_used = 3;
  [[nodiscard]] Cell cell(const Eigen::Vector3d& x) const {
    Cell c = Cell::Zero();
    for (int a = 0; a < dims_used; ++a) c[a] = static_cast<int>(std::floor((x[a] - lo[a]) / width));
    return c;
  }
  [[nodiscard]] Eigen::Vector3d center(const Cell& c) const {
    Eigen::Vector3d x = Eigen::Vector3d::Zero();
    for (int a = 0; a < dims_used; ++a) x[a] = lo[a] + (c[a] + 0.5) * width;
    return x;
  }
};

// Samples of every occupied cell at one depth.
struct Level {
  Grid grid;
  std::unordered_map<std::uint64_t, std::vector<std::uint32_t>> cells;
};

Level bin(const std::vector<Eigen::Vector3d>& points, const Grid& grid) {
  Level level{grid, {}};
  for (std::size_t i = 0; i < points.size(); ++i) {
    level.cells[pack(grid.cell(points[i]))].push_back(static_cast<std::uint32_t>(i));
  }
  return level;
}

// The samples within gather·width (per axis) of a cell's centre.
std::vector<std::uint32_t> gather(const Level& level, const Cell& c, double gather_radius,
                                  const std::vector<Eigen::Vector3d>& points) {
  if (gather_radius <= 0.5) {
    auto it = level.cells.find(pack(c));
    return it == level.cells.end() ? std::vector<std::uint32_t>{} : it->second;
  }
  const int ring = static_cast<int>(std::ceil(gather_radius - 0.5));
  const Eigen::Vector3d centre = level.grid.center(c);
  const double reach = gather_radius * level.grid.width;
  std::vector<std::uint32_t> out;
  Cell lo = Cell::Zero(), hi = Cell::Zero();
  for (int a = 0; a < level.grid.dims_used; ++a) {
    lo[a] = -ring;
    hi[a] = ring;
  }
  for (int i = lo[0]; i <= hi[0]; ++i) {
    for (int j = lo[1]; j <= hi[1]; ++j) {
      for (int k = lo[2]; k <= hi[2]; ++k) {
        auto it = level.cells.find(pack(c + Cell(i, j, k)));
        if (it == level.cells.end()) continue;
        for (std::uint32_t s : it->second) {
          if (((points[s] - centre).cwiseAbs().array() <= reach).all()) out.push_back(s);
        }
      }
    }
  }
  return out;
}

// A child limit learned from a subset of child poses, like the child's own limit; nullopt when
// it cannot be learned (e.g. every sample isolated noise: the voxel borrows instead).
std::optional<JointLimit> learn_child(const JointLimit& like, std::span<const JointPose> children,
                                      const std::vector<std::uint32_t>& subset,
                                      const field::VoxelParams& voxel, const field::FieldParams& params) {
  try {
    return detail::learn_limit(like.name(), like.dof(), like.sequence(), children, &subset, voxel, params, 0.0);
  } catch (const InvalidInputError&) {
    return std::nullopt;
  }
}

void check_pose(const JointPose& p, int dof, const std::string& joint) {
  if (p.dof != dof) {
    throw InvalidInputError("coupling: joint '" + joint + "' has " + std::to_string(dof) + " DOF; got a pose with " +
                            std::to_string(p.dof));
  }
}

}  // namespace

Coupling Coupling::learn(const JointLimit& parent, const JointLimit& child, std::span<const JointPose> parents,
                         std::span<const JointPose> children, const KeyframeParams& params,
                         const field::VoxelParams& voxel, const field::FieldParams& field_params,
                         CouplingReport* report) {
  const std::string what = "coupling " + parent.name() + " -> " + child.name() + ": ";
  if (parents.size() != children.size()) throw InvalidInputError(what + "parent and child poses differ in number");
  if (parents.empty()) throw InvalidInputError(what + "no frame where both joints are known");
  if (parents.size() > (std::size_t{1} << 31)) throw InvalidInputError(what + "more than 2^31 paired frames");
  if (params.depth < -1 || params.depth > 16) throw InvalidInputError(what + "keyframe depth must be -1 (automatic) or 0 ... 16");
  if (params.max_depth < 0 || params.max_depth > 16) throw InvalidInputError(what + "keyframe max depth must be 0 ... 16");
  if (params.min_samples < 1) throw InvalidInputError(what + "keyframe min samples must be ≥ 1");
  if (!std::isfinite(params.gather) || params.gather < 0.5 || params.gather > 4.0) {
    throw InvalidInputError(what + "keyframe gather must be in [0.5, 4]");
  }
  const int dp = parent.dof();
  std::vector<Eigen::Vector3d> x(parents.size());
  for (std::size_t i = 0; i < parents.size(); ++i) {
    check_pose(parents[i], dp, parent.name());
    check_pose(children[i], child.dof(), child.name());
    x[i] = parents[i].point();
    if (!x[i].allFinite()) throw InvalidInputError(what + "non-finite parent pose at paired frame " + std::to_string(i));
    if (!children[i].point().allFinite()) {
      throw InvalidInputError(what + "non-finite child pose at paired frame " + std::to_string(i));
    }
  }
  Eigen::Vector3d lo = x.front(), hi = x.front();
  for (const auto& p : x) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  // The parent's coarse voxel width when it has one, so that keyframe voxels are parent voxels.
  double w0 = parent.learning.coarse_width;
  if (!(w0 > 0.0) || !std::isfinite(w0)) {
    // The widest used axis (a plain loop: a dynamic-size head() of a fixed 3-vector trips GCC 12's
    // -Warray-bounds).
    double span = 1e-6;
    for (int a = 0; a < dp; ++a) span = std::max(span, hi[a] - lo[a]);
    w0 = span / 4.0;
  }

  auto grid_at = [&](int depth) { return Grid{lo, w0 / std::ldexp(1.0, depth), dp}; };
  auto nodes_at = [&](int depth) {
    const Grid g = grid_at(depth);
    std::int64_t n = 1;
    for (int a = 0; a < dp; ++a) n *= static_cast<std::int64_t>(std::floor((hi[a] - lo[a]) / g.width)) + 3;
    return n;
  };

  int depth = params.depth;
  if (depth < 0) {
    // Deepest depth at which the sample-weighted median keyframe count reaches min_samples.
    depth = 0;
    for (int d = params.max_depth; d >= 0; --d) {
      if (nodes_at(d) > kMaxNodes) continue;
      const Level level = bin(x, grid_at(d));
      std::vector<std::int64_t> count(x.size());
      for (const auto& [key, members] : level.cells) {
        for (std::uint32_t s : members) count[s] = static_cast<std::int64_t>(members.size());
      }
      std::nth_element(count.begin(), count.begin() + static_cast<std::ptrdiff_t>(count.size() / 2), count.end());
      if (count[count.size() / 2] >= params.min_samples) {
        depth = d;
        break;
      }
    }
  }
  if (nodes_at(depth) > kMaxNodes) throw InvalidInputError(what + "keyframe depth " + std::to_string(depth) + " gives too many keyframe voxels");

  Coupling c;
  c.parent_ = parent.name();
  c.parent_dof_ = dp;
  c.params_ = params;
  c.params_.depth = depth;
  std::vector<std::uint32_t> all(children.size());
  for (std::size_t i = 0; i < all.size(); ++i) all[i] = static_cast<std::uint32_t>(i);
  std::optional<JointLimit> root = learn_child(child, children, all, voxel, field_params);
  if (!root) throw InvalidInputError(what + "the child's limit could not be learned from the paired frames");
  c.keyframes_.push_back({-1, Eigen::Vector3d::Zero(), 0.0, static_cast<std::int64_t>(children.size()), std::move(*root)});

  std::vector<Level> levels;
  for (int d = 0; d <= depth; ++d) levels.push_back(bin(x, grid_at(d)));
  // Keyframe index per (depth, cell) once decided; −1 = not enough frames.
  std::vector<std::unordered_map<std::uint64_t, std::int32_t>> decided(static_cast<std::size_t>(depth + 1));
  CouplingReport rep;
  rep.paired = static_cast<std::int64_t>(children.size());
  rep.depth = depth;
  auto own = [&](int d, const Cell& cell) -> std::int32_t {
    auto& memo = decided[static_cast<std::size_t>(d)];
    const std::uint64_t key = pack(cell);
    if (auto it = memo.find(key); it != memo.end()) return it->second;
    std::int32_t index = -1;
    const Level& level = levels[static_cast<std::size_t>(d)];
    if (params.gather > 0.5 || level.cells.count(key) != 0) {
      const std::vector<std::uint32_t> subset = gather(level, cell, params.gather, x);
      if (static_cast<std::int64_t>(subset.size()) >= params.min_samples) {
        if (auto lim = learn_child(child, children, subset, voxel, field_params)) {
          index = static_cast<std::int32_t>(c.keyframes_.size());
          c.keyframes_.push_back({d, level.grid.center(cell), level.grid.width,
                                  static_cast<std::int64_t>(subset.size()), std::move(*lim)});
        }
      }
    }
    memo.emplace(key, index);
    return index;
  };

  const Grid fine = grid_at(depth);
  c.lattice_.width = fine.width;
  c.lattice_.origin = Eigen::Vector3d::Zero();
  c.lattice_.dims = Eigen::Vector3i::Ones();
  for (int a = 0; a < dp; ++a) {
    c.lattice_.dims[a] = static_cast<int>(std::floor((hi[a] - lo[a]) / fine.width)) + 3;
    c.lattice_.origin[a] = lo[a] - 0.5 * fine.width;  // centre of cell −1
  }
  c.nodes_.assign(static_cast<std::size_t>(c.lattice_.nodes()), 0);
  const Level& finest = levels.back();
  for (int k = 0; k < c.lattice_.dims[2]; ++k) {
    for (int j = 0; j < c.lattice_.dims[1]; ++j) {
      for (int i = 0; i < c.lattice_.dims[0]; ++i) {
        Cell cell(i - 1, j - 1, k - 1);
        for (int a = dp; a < 3; ++a) cell[a] = 0;
        const bool seen = finest.cells.count(pack(cell)) != 0;
        std::int32_t index = -1;
        Cell up = cell;
        for (int d = depth; d >= 0 && index < 0; --d) {
          index = own(d, up);
          if (d == depth && seen) index >= 0 ? ++rep.own : ++rep.borrowed;
          for (int a = 0; a < dp; ++a) up[a] = static_cast<int>(std::floor(up[a] / 2.0));
        }
        if (seen) ++rep.keyframe_voxels;
        c.nodes_[static_cast<std::size_t>(i + c.lattice_.dims[0] * (j + static_cast<std::int64_t>(c.lattice_.dims[1]) * k))] =
            std::max(index, 0);
      }
    }
  }
  rep.width = fine.width;
  rep.keyframes = static_cast<std::int64_t>(c.keyframes_.size());
  if (report != nullptr) *report = rep;
  return c;
}

Coupling Coupling::from_parts(std::string parent, int parent_dof, KeyframeLattice lattice, std::vector<std::int32_t> nodes,
                              std::vector<Keyframe> keyframes, KeyframeParams params) {
  const std::string what = "coupling " + parent + ": ";
  if (parent.empty()) throw InvalidInputError("coupling: empty parent name");
  if (parent_dof < 1 || parent_dof > 3) throw InvalidInputError(what + "parent DOF must be 1, 2 or 3");
  if (!(lattice.width > 0.0) || !std::isfinite(lattice.width)) throw InvalidInputError(what + "lattice width must be positive and finite");
  if (!lattice.origin.allFinite()) throw InvalidInputError(what + "lattice origin must be finite");
  for (int a = 0; a < 3; ++a) {
    if (lattice.dims[a] < 1) throw InvalidInputError(what + "lattice dims must be ≥ 1");
    if (a >= parent_dof && lattice.dims[a] != 1) throw InvalidInputError(what + "lattice dims beyond the parent's DOF must be 1");
  }
  if (static_cast<double>(lattice.dims[0]) * lattice.dims[1] * lattice.dims[2] > static_cast<double>(kMaxNodes)) {
    throw InvalidInputError(what + "more than 2^24 lattice nodes");
  }
  if (static_cast<std::int64_t>(nodes.size()) != lattice.nodes()) {
    throw InvalidInputError(what + "lattice has " + std::to_string(lattice.nodes()) + " nodes but " +
                            std::to_string(nodes.size()) + " node entries are given");
  }
  if (keyframes.empty() || keyframes.front().depth != -1) throw InvalidInputError(what + "the first keyframe must be the root (depth -1)");
  const JointLimit& root = keyframes.front().limit;
  for (std::size_t k = 0; k < keyframes.size(); ++k) {
    const JointLimit& l = keyframes[k].limit;
    if (l.name() != root.name() || l.kind() != root.kind() || l.sequence() != root.sequence() || l.iso() != root.iso()) {
      throw InvalidInputError(what + "keyframe " + std::to_string(k) + " is not a limit of the same joint, kind, sequence and iso as the root");
    }
    if (k > 0 && keyframes[k].depth < 0) throw InvalidInputError(what + "keyframe " + std::to_string(k) + " has a negative depth");
  }
  for (std::size_t n = 0; n < nodes.size(); ++n) {
    if (nodes[n] < 0 || static_cast<std::size_t>(nodes[n]) >= keyframes.size()) {
      throw InvalidInputError(what + "node " + std::to_string(n) + " refers to keyframe " + std::to_string(nodes[n]) +
                              " of " + std::to_string(keyframes.size()));
    }
  }
  Coupling c;
  c.parent_ = std::move(parent);
  c.parent_dof_ = parent_dof;
  c.lattice_ = lattice;
  c.nodes_ = std::move(nodes);
  c.keyframes_ = std::move(keyframes);
  c.params_ = params;
  return c;
}

const Keyframe& Coupling::keyframe_at(const JointPose& parent) const {
  check_pose(parent, parent_dof_, parent_);
  const Eigen::Vector3d x = parent.point();
  std::int64_t index = 0, stride = 1;
  for (int a = 0; a < parent_dof_; ++a) {
    const double u = std::clamp((x[a] - lattice_.origin[a]) / lattice_.width, 0.0, lattice_.dims[a] - 1.0);
    index += stride * static_cast<std::int64_t>(std::lround(u));
    stride *= lattice_.dims[a];
  }
  return keyframes_[static_cast<std::size_t>(nodes_[static_cast<std::size_t>(index)])];
}

template <bool kGradient>
Coupling::Corners Coupling::corners(const Eigen::Vector3d& x) const {
  // Per used axis, the one or two lattice offsets with a non-zero plateau-smoothstep weight
  // (constant within kPlateau of a centre, C¹ transition between), their weights and the
  // weights' derivatives.
  struct Side {
    std::int64_t offset[2];
    double w[2];
    double dw[2];
    int n;
  };
  std::array<Side, 3> side{};
  for (int a = parent_dof_; a < 3; ++a) side[static_cast<std::size_t>(a)] = {{0, 0}, {1.0, 0.0}, {0.0, 0.0}, 1};
  const double inv_width = 1.0 / lattice_.width;
  constexpr double kInvBand = 1.0 / (1.0 - 2.0 * kPlateau);
  std::int64_t stride = 1;
  for (int a = 0; a < parent_dof_; ++a) {
    Side& sd = side[static_cast<std::size_t>(a)];
    const int n = lattice_.dims[a];
    const double u_raw = (x[a] - lattice_.origin[a]) * inv_width;
    const double u = std::clamp(u_raw, 0.0, n - 1.0);
    const bool inside = u_raw > 0.0 && u_raw < n - 1.0;
    const std::int64_t i = n >= 2 ? std::min<std::int64_t>(static_cast<std::int64_t>(u), n - 2) : 0;
    const double t = u - static_cast<double>(i);
    const double r = std::clamp((t - kPlateau) * kInvBand, 0.0, 1.0);
    if (r <= 0.0 || n < 2) {
      sd = {{i * stride, 0}, {1.0, 0.0}, {0.0, 0.0}, 1};
    } else if (r >= 1.0) {
      sd = {{(i + 1) * stride, 0}, {1.0, 0.0}, {0.0, 0.0}, 1};
    } else {
      const double sa = r * r * (3.0 - 2.0 * r);
      const double da = inside ? 6.0 * r * (1.0 - r) * kInvBand * inv_width : 0.0;
      sd = {{i * stride, (i + 1) * stride}, {1.0 - sa, sa}, {-da, da}, 2};
    }
    stride *= n;
  }
  // Distinct keyframes among the active corners, with summed weights and weight gradients.
  Corners out;
  auto& kf = out.keyframe;
  auto& w = out.weight;
  auto& dw = out.weight_gradient;
  int& distinct = out.count;
  const Side &s0 = side[0], &s1 = side[1], &s2 = side[2];
  for (int i0 = 0; i0 < s0.n; ++i0) {
    for (int i1 = 0; i1 < s1.n; ++i1) {
      for (int i2 = 0; i2 < s2.n; ++i2) {
        const std::int64_t node = s0.offset[i0] + s1.offset[i1] + s2.offset[i2];
        const std::int32_t k = nodes_[static_cast<std::size_t>(node)];
        int slot = 0;
        while (slot < distinct && kf[static_cast<std::size_t>(slot)] != k) ++slot;
        if (slot == distinct) {
          kf[static_cast<std::size_t>(slot)] = k;
          w[static_cast<std::size_t>(slot)] = 0.0;
          if constexpr (kGradient) dw[static_cast<std::size_t>(slot)].setZero();
          ++distinct;
        }
        w[static_cast<std::size_t>(slot)] += s0.w[i0] * s1.w[i1] * s2.w[i2];
        if constexpr (kGradient) {
          dw[static_cast<std::size_t>(slot)] += Eigen::Vector3d(s0.dw[i0] * s1.w[i1] * s2.w[i2], s0.w[i0] * s1.dw[i1] * s2.w[i2],
                                                                s0.w[i0] * s1.w[i1] * s2.dw[i2]);
        }
      }
    }
  }
  return out;
}

template <bool kGradient>
void Coupling::blend(const JointPose& parent, const JointPose& child, const JointLimit* own, const JointLimit* parent_limit,
                     CoupledEvaluation& out) const {
  check_pose(parent, parent_dof_, parent_);
  check_pose(child, child_dof(), this->child());
  // The lattice point is parent.point() (for 3 DOF the vector part of the canonical quaternion,
  // normalised once, as at() and keyframe_at() take it); the quaternion itself is kept for the
  // gradients, so that it is canonicalised once.
  const Eigen::Quaterniond qc =
      parent_dof_ == 3 ? rotation::detail::canonicalize_inline(parent.rotation) : Eigen::Quaterniond::Identity();
  const Eigen::Vector3d x = parent_dof_ == 3 ? Eigen::Vector3d(qc.vec()) : parent.point();
  if (!x.allFinite()) throw InvalidInputError("coupling: non-finite pose of joint '" + parent_ + "'");
  // The parent's own field lookup starts first: its cache misses then overlap the weights'
  // arithmetic and the keyframes' lookups.
  const field::Field3* parent_f3 = parent_limit != nullptr ? parent_limit->as_field3() : nullptr;
  const field::Field2* parent_f2 = parent_limit != nullptr ? parent_limit->as_field2() : nullptr;
  field::Field3::Lookup parent_q3;
  field::Field2::Lookup parent_q2;
  if (parent_f3 != nullptr) parent_q3 = field::Field3::Lookup(*parent_f3, x);
  if (parent_f2 != nullptr) parent_q2 = field::Field2::Lookup(*parent_f2, x.head<2>());
  const Corners c = corners<kGradient>(x);
  const auto& kf = c.keyframe;
  const auto& w = c.weight;
  const auto& dw = c.weight_gradient;
  const int distinct = c.count;
  const JointLimit& root = keyframes_.front().limit;
  out.child.iso = root.iso();
  out.child.value = 0.0;
  out.child.gradient.setZero();
  Eigen::Vector3d gx = Eigen::Vector3d::Zero();
  const int used = distinct;
  // The keyframe fields are evaluated together (their lookups interleaved, field::ImplicitField::Lookup).
  auto blend_fields = [&](auto tag, const auto& point, auto& own_sample) {
    using Field = typename decltype(tag)::type;
    constexpr int D = Field::Point::RowsAtCompileTime;
    std::array<const Field*, 9> fields{};
    std::array<field::FieldSample<D>, 9> samples;
    for (int slot = 0; slot < distinct; ++slot) {
      const JointLimit& lim = keyframes_[static_cast<std::size_t>(kf[static_cast<std::size_t>(slot)])].limit;
      if constexpr (D == 2) {
        fields[static_cast<std::size_t>(slot)] = lim.as_field2();
      } else {
        fields[static_cast<std::size_t>(slot)] = lim.as_field3();
      }
    }
    // The child's own limit joins the batch when it is a field of the same kind.
    const Field* own_field = nullptr;
    if (own != nullptr) {
      if constexpr (D == 2) {
        own_field = own->as_field2();
      } else {
        own_field = own->as_field3();
      }
    }
    const std::size_t batch = static_cast<std::size_t>(distinct) + (own_field != nullptr ? 1 : 0);
    if (own_field != nullptr) fields[static_cast<std::size_t>(distinct)] = own_field;
    // The stages of every lookup, the parent's among them (field::ImplicitField::Lookup).
    std::array<typename Field::Lookup, 9> lookups;
    for (std::size_t f = 0; f < batch; ++f) lookups[f] = typename Field::Lookup(*fields[f], point);
    parent_q3.range();
    parent_q2.range();
    for (std::size_t f = 0; f < batch; ++f) lookups[f].range();
    parent_q3.gather();
    parent_q2.gather();
    for (std::size_t f = 0; f < batch; ++f) lookups[f].gather();
    for (std::size_t f = 0; f < batch; ++f) samples[f] = lookups[f].template sum<kGradient>();
    if (own_field != nullptr) own_sample = samples[static_cast<std::size_t>(distinct)];
    Eigen::Matrix<double, D, 1> g = Eigen::Matrix<double, D, 1>::Zero();
    for (int slot = 0; slot < distinct; ++slot) {
      const auto& smp = samples[static_cast<std::size_t>(slot)];
      out.child.value += w[static_cast<std::size_t>(slot)] * smp.value;
      if constexpr (kGradient) {
        g += w[static_cast<std::size_t>(slot)] * smp.gradient;
        gx += dw[static_cast<std::size_t>(slot)] * smp.value;
      }
    }
    return g;
  };
  if (root.kind() == JointKind::kEulerField) {
    field::FieldSample<2> own_sample;
    const Eigen::Vector2d g = blend_fields(std::type_identity<field::Field2>{}, child.angles, own_sample);
    if constexpr (kGradient) out.child.gradient.head<2>() = g;
    if (own != nullptr && own->as_field2() != nullptr) out.own = own->from_sample(own_sample);
  } else if (root.kind() == JointKind::kQuaternionField) {
    const Eigen::Quaterniond qch = rotation::detail::canonicalize_inline(child.rotation);
    field::FieldSample<3> own_sample;
    const Eigen::Vector3d g = blend_fields(std::type_identity<field::Field3>{}, Eigen::Vector3d(qch.vec()), own_sample);
    const Eigen::Matrix3d jt = rotation::embed_jacobian(qch).transpose();
    if constexpr (kGradient) out.child.gradient = jt * g;
    if (own != nullptr && own->as_field3() != nullptr) out.own = own->from_sample(own_sample, qch);
  } else {
    for (int slot = 0; slot < distinct; ++slot) {
      const double weight = w[static_cast<std::size_t>(slot)];
      const JointLimit& lim = keyframes_[static_cast<std::size_t>(kf[static_cast<std::size_t>(slot)])].limit;
      if constexpr (kGradient) {
        const JointEvaluation e = lim.evaluate(child);
        out.child.value += weight * e.value;
        out.child.gradient += weight * e.gradient;
        gx += dw[static_cast<std::size_t>(slot)] * e.value;
      } else {
        out.child.value += weight * lim.value(child);
      }
    }
  }
  if (own != nullptr && !out.own) out.own = own->evaluate(child);
  if (parent_f3 != nullptr) {
    out.parent = parent_limit->from_sample(parent_q3.template sum<kGradient>(), qc);
  } else if (parent_f2 != nullptr) {
    out.parent = parent_limit->from_sample(parent_q2.template sum<kGradient>());
  } else if (parent_limit != nullptr) {
    out.parent = parent_limit->evaluate(parent);
  }
  out.keyframes = used;
  out.child.valid = out.child.value >= out.child.iso;
  if constexpr (kGradient) {
    out.parent_gradient = parent_dof_ == 3 ? Eigen::Vector3d(rotation::embed_jacobian(qc).transpose() * gx) : gx;
  }
}

CoupledEvaluation Coupling::evaluate(const JointPose& parent, const JointPose& child, const JointLimit* own,
                                     const JointLimit* parent_limit) const {
  check_limits(own, parent_limit);
  CoupledEvaluation out;
  blend<true>(parent, child, own, parent_limit, out);
  return out;
}

void Coupling::check_limits(const JointLimit* own, const JointLimit* parent_limit) const {
  if (own != nullptr && (own->dof() != child_dof() || own->name() != child())) {
    throw InvalidInputError("coupling " + parent_ + " -> " + child() + ": the own limit given is joint '" + own->name() + "'");
  }
  if (parent_limit != nullptr && (parent_limit->dof() != parent_dof_ || parent_limit->name() != parent_)) {
    throw InvalidInputError("coupling " + parent_ + " -> " + child() + ": the parent limit given is joint '" +
                            parent_limit->name() + "'");
  }
}

ConditionedLimit Coupling::at(const JointPose& parent) const {
  check_pose(parent, parent_dof_, parent_);
  const Eigen::Vector3d x = parent.point();
  if (!x.allFinite()) throw InvalidInputError("coupling: non-finite pose of joint '" + parent_ + "'");
  const Corners c = corners<false>(x);
  ConditionedLimit out;
  out.coupling_ = this;
  out.count_ = c.count;
  for (int slot = 0; slot < c.count; ++slot) {
    const auto s = static_cast<std::size_t>(slot);
    out.limits_[s] = &keyframes_[static_cast<std::size_t>(c.keyframe[s])].limit;
    out.weights_[s] = c.weight[s];
  }
  return out;
}

double ConditionedLimit::value(const JointPose& child) const {
  if (coupling_ == nullptr) throw InvalidInputError("conditioned limit: not made by Coupling::at");
  check_pose(child, coupling_->child_dof(), coupling_->child());
  // The terms in blend's order: the same sum, bit for bit. Fields' lookups are staged together
  // (field::ImplicitField::Lookup) so that their cache misses overlap.
  double v = 0.0;
  auto staged = [&](auto tag, const auto& point) {
    using Field = typename decltype(tag)::type;
    std::array<typename Field::Lookup, 8> lookups;
    for (int slot = 0; slot < count_; ++slot) {
      const Field* f = nullptr;
      if constexpr (std::is_same_v<Field, field::Field2>) {
        f = limits_[static_cast<std::size_t>(slot)]->as_field2();
      } else {
        f = limits_[static_cast<std::size_t>(slot)]->as_field3();
      }
      lookups[static_cast<std::size_t>(slot)] = typename Field::Lookup(*f, point);
    }
    for (int slot = 0; slot < count_; ++slot) lookups[static_cast<std::size_t>(slot)].range();
    for (int slot = 0; slot < count_; ++slot) lookups[static_cast<std::size_t>(slot)].gather();
    for (int slot = 0; slot < count_; ++slot) {
      v += weights_[static_cast<std::size_t>(slot)] * lookups[static_cast<std::size_t>(slot)].template sum<false>().value;
    }
  };
  const JointKind kind = coupling_->keyframes().front().limit.kind();
  if (kind == JointKind::kEulerField) {
    staged(std::type_identity<field::Field2>{}, child.angles);
  } else if (kind == JointKind::kQuaternionField) {
    staged(std::type_identity<field::Field3>{}, Eigen::Vector3d(rotation::detail::canonicalize_inline(child.rotation).vec()));
  } else {
    for (int slot = 0; slot < count_; ++slot) v += weights_[static_cast<std::size_t>(slot)] * limits_[static_cast<std::size_t>(slot)]->value(child);
  }
  return v;
}

double Coupling::value(const JointPose& parent, const JointPose& child, const JointLimit* own, double* own_value) const {
  check_limits(own, nullptr);
  CoupledEvaluation out;
  blend<false>(parent, child, own, nullptr, out);
  if (own_value != nullptr && out.own) *own_value = out.own->value;
  return out.child.value;
}

}  // namespace jointlimits::limits
