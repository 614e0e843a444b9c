#include "jointlimits/limits/learn.hpp"

#include <algorithm>
#include <cmath>
#include <memory>
#include <numbers>
#include <optional>

#include "jointlimits/core/error.hpp"
#include "jointlimits/core/random.hpp"
#include "jointlimits/limits/check.hpp"
#include "jointlimits/rotation/quaternion.hpp"
#include "frame_tree.hpp"
#include "learn_limit.hpp"

namespace jointlimits::limits {
namespace {

// One joint's poses over the concatenated frames of every table (nullopt = unknown).
struct Pending {
  std::string name;
  int dof = 0;
  std::vector<std::optional<JointPose>> poses;
  std::int64_t missing = 0;
};

// A pose perturbed uniformly within a ball of radius `margin` (docs/hierarchy.md).
JointPose perturb(const JointPose& p, double margin, std::mt19937_64& rng) {
  JointPose out = p;
  if (p.dof == 3) {
    const double r = margin * std::cbrt(random::uniform01(rng));
    out.rotation = rotation::plus(p.rotation, r * random::uniform_unit_vector(rng));
  } else if (p.dof == 2) {
    const double r = margin * std::sqrt(random::uniform01(rng));
    const double phi = random::uniform(rng, 0.0, 2.0 * std::numbers::pi);
    out.angles += r * Eigen::Vector2d(std::cos(phi), std::sin(phi));
  } else {
    out.angles[0] += random::uniform(rng, -margin, margin);
  }
  return out;
}

// The tangent of `to` at `from`: log(from⁻¹ ⊗ to) for 3 DOF (the right perturbation of
// rotation::plus), the angle differences otherwise; appended to `out`.
void append_tangent(const JointPose& from, const JointPose& to, std::vector<double>& out) {
  if (from.dof == 3) {
    const Eigen::Vector3d d = rotation::log(from.rotation.conjugate() * to.rotation);
    out.insert(out.end(), {d[0], d[1], d[2]});
  } else {
    for (int k = 0; k < from.dof; ++k) out.push_back(to.angles[k] - from.angles[k]);
  }
}

// How many of a copy's nearest recorded frames the outward margin averages to find which side
// of the copy the data lie on.
constexpr std::size_t kClosingNeighbours = 32;

// The pose x ⊕ t for the tangent t (3 or dof values), the inverse of append_tangent.
JointPose plus_tangent(const JointPose& x, const double* t) {
  JointPose out = x;
  if (x.dof == 3) {
    out.rotation = rotation::plus(x.rotation, Eigen::Vector3d(t[0], t[1], t[2]));
  } else {
    for (int k = 0; k < x.dof; ++k) out.angles[k] += t[k];
  }
  return out;
}

// The pose a fraction t of the way from `from` to `to` (along the geodesic for 3 DOF).
JointPose toward(const JointPose& from, const JointPose& to, double t) {
  JointPose out = from;
  if (from.dof == 3) {
    out.rotation = rotation::plus(from.rotation, t * rotation::log(from.rotation.conjugate() * to.rotation));
  } else {
    out.angles = from.angles + t * (to.angles - from.angles);
  }
  return out;
}

JointLimit learn_joint(const Pending& p, const std::vector<JointPose>& poses, const LearnOptions& options,
                       std::int64_t recorded) {
  auto seq_for = [&](const rotation::EulerSequence& fallback) {
    auto it = options.sequences.find(p.name);
    return it == options.sequences.end() ? fallback : it->second;
  };
  JointLimit j = detail::learn_limit(p.name, p.dof,
                                     seq_for(p.dof == 2 ? options.default_sequence_2dof : options.default_sequence_1dof),
                                     poses, nullptr, options.voxel, options.field, options.interval_margin);
  if (p.dof == 1) {
    j.learning.samples = recorded;
    j.learning.samples_kept = recorded;
  }
  return j;
}

// Rewrites a library error so that it names the joint once.
[[noreturn]] void rethrow_for(const std::string& joint, const InvalidInputError& e) {
  const std::string what = e.what();
  if (what.rfind("joint '", 0) == 0 || what.rfind("coupling ", 0) == 0) throw e;
  throw InvalidInputError("joint '" + joint + "': " + what);
}

}  // namespace

namespace detail {

JointLimit learn_limit(const std::string& name, int dof, const std::optional<rotation::EulerSequence>& sequence,
                       std::span<const JointPose> poses, const std::vector<std::uint32_t>* subset,
                       const field::VoxelParams& voxel, const field::FieldParams& params, double interval_margin) {
  const std::size_t n = subset != nullptr ? subset->size() : poses.size();
  auto at = [&](std::size_t k) -> const JointPose& { return poses[subset != nullptr ? (*subset)[k] : k]; };
  if (n == 0) throw InvalidInputError("joint '" + name + "': no poses to learn from");
  if (dof < 3 && !sequence) throw InvalidInputError("joint '" + name + "': an Euler sequence is needed");
  field::VoxelReport vr;
  if (dof == 3) {
    std::vector<Eigen::Vector3d> pts(n);
    for (std::size_t k = 0; k < n; ++k) pts[k] = at(k).point();
    JointLimit j = JointLimit::quaternion_field(name, field::Field3::learn(pts, voxel, params, &vr));
    j.learning = vr;
    return j;
  }
  if (dof == 2) {
    std::vector<Eigen::Vector2d> pts(n);
    for (std::size_t k = 0; k < n; ++k) pts[k] = at(k).angles;
    JointLimit j = JointLimit::euler_field(name, *sequence, field::Field2::learn(pts, voxel, params, &vr));
    j.learning = vr;
    return j;
  }
  Interval r{at(0).angles[0], at(0).angles[0]};
  for (std::size_t k = 1; k < n; ++k) {
    r.lower = std::min(r.lower, at(k).angles[0]);
    r.upper = std::max(r.upper, at(k).angles[0]);
  }
  JointLimit j = JointLimit::interval(name, *sequence, {r.lower - interval_margin, r.upper + interval_margin});
  j.learning.samples = static_cast<std::int64_t>(n);
  j.learning.samples_kept = static_cast<std::int64_t>(n);
  return j;
}

}  // namespace detail

JointLimitModel learn_model(const std::vector<io::PoseTable>& tables, const LearnOptions& options,
                            LearnReport* report) {
  if (!std::isfinite(options.interval_margin) || options.interval_margin < 0.0) {
    throw InvalidInputError("learn: interval margin must be finite and ≥ 0");
  }
  if (!std::isfinite(options.margin) || options.margin < 0.0 || options.margin > std::numbers::pi) {
    throw InvalidInputError("learn: generalisation margin must be in [0, π] radians");
  }
  if (!(options.margin_outward >= 0.0 && options.margin_outward <= 1.0)) {
    throw InvalidInputError("learn: the outward margin fraction must be in [0, 1]");
  }
  if (options.margin_copies < 1 || options.margin_copies > 64) {
    throw InvalidInputError("learn: margin copies must be 1 ... 64");
  }
  // Joint order: first appearance across the tables; DOF must agree.
  std::vector<Pending> joints;
  std::int64_t frames = 0;
  for (const io::PoseTable& table : tables) frames += static_cast<std::int64_t>(table.frames());
  std::int64_t offset = 0;
  for (std::size_t t = 0; t < tables.size(); ++t) {
    const io::PoseTable& table = tables[t];
    for (const io::PoseColumn& col : table.joints) {
      if (!options.only.empty() &&
          std::find(options.only.begin(), options.only.end(), col.joint) == options.only.end()) {
        continue;
      }
      auto it = std::find_if(joints.begin(), joints.end(), [&](const Pending& p) { return p.name == col.joint; });
      if (it == joints.end()) {
        joints.push_back({col.joint, col.dof, std::vector<std::optional<JointPose>>(static_cast<std::size_t>(frames)), 0});
        it = joints.end() - 1;
      } else if (it->dof != col.dof) {
        throw InvalidInputError("learn: joint '" + col.joint + "' has " + std::to_string(it->dof) +
                                " DOF in one input and " + std::to_string(col.dof) + " in input " +
                                std::to_string(t + 1));
      }
      for (Eigen::Index f = 0; f < col.values.cols(); ++f) {
        if (col.known(f)) it->poses[static_cast<std::size_t>(offset + f)] = pose_at(col, f);
      }
      it->missing += col.missing;
    }
    offset += static_cast<std::int64_t>(table.frames());
  }
  auto find = [&](const std::string& name) {
    auto it = std::find_if(joints.begin(), joints.end(), [&](const Pending& p) { return p.name == name; });
    return it == joints.end() ? nullptr : &*it;
  };
  for (const std::string& name : options.only) {
    if (find(name) == nullptr) throw InvalidInputError("learn: joint '" + name + "' is not in any input");
  }
  for (const auto& entry : options.sequences) {
    if (find(entry.first) == nullptr) {
      throw InvalidInputError("learn: a sequence is given for joint '" + entry.first + "', which is not in any input");
    }
  }
  for (const auto& [parent, child] : options.couplings) {
    for (const std::string& name : {parent, child}) {
      if (find(name) == nullptr) {
        throw InvalidInputError("learn: coupling " + parent + ":" + child + " names joint '" + name +
                                "', which is not in any input");
      }
    }
  }
  if (joints.empty()) throw InvalidInputError("learn: the inputs hold no joint columns");

  // Generalisation: every frame once as recorded, then margin_copies perturbed copies.
  const int copies = options.margin > 0.0 ? options.margin_copies : 0;
  std::mt19937_64 rng(options.margin_seed);
  auto augmented = [&](std::size_t frame, int copy, const Pending& p) -> std::optional<JointPose> {
    const auto& pose = p.poses[frame];
    if (!pose || copy == 0) return pose;
    return perturb(*pose, options.margin, rng);
  };
  // The perturbed copies of every joint, drawn once in frame order so that each joint's copies
  // and the pairs of a coupling come from the same draws.
  std::vector<std::vector<std::optional<JointPose>>> expanded(joints.size());
  for (std::size_t f = 0; f < static_cast<std::size_t>(frames); ++f) {
    for (int copy = 0; copy <= copies; ++copy) {
      for (std::size_t j = 0; j < joints.size(); ++j) expanded[j].push_back(augmented(f, copy, joints[j]));
    }
  }

  // The outward margin (LearnOptions::margin_outward): a copy that the one-ball test finds
  // outside the recorded data's closing is drawn back towards its recorded pose. Decided per
  // field, over that field's joints (the joint alone for its own limit, parent and child for a
  // coupling), so each field gets its own copies from the same draws. Returns the copies of the
  // joints js, or nothing when every copy is kept (then `expanded` serves as it is).
  const bool outward = copies > 0 && options.margin_outward < 1.0;
  const auto drawn_back = [&](const std::vector<std::size_t>& js) {
    std::vector<std::vector<std::optional<JointPose>>> out;
    if (!outward) return out;
    for (std::size_t j : js) out.push_back(expanded[j]);
    std::vector<int> dof;
    for (std::size_t j : js) dof.push_back(joints[j].dof);
    std::vector<std::size_t> frame_of;  // the recorded frame of each indexed frame
    std::vector<detail::Frame> recorded;
    for (std::size_t f = 0; f < static_cast<std::size_t>(frames); ++f) {
      detail::Frame fr;
      for (std::size_t j : js) fr.push_back(joints[j].poses[f]);
      if (std::all_of(fr.begin(), fr.end(), [](const auto& p) { return p.has_value(); })) {
        recorded.push_back(std::move(fr));
        frame_of.push_back(f);
      }
    }
    const detail::FrameTree tree(dof, recorded);
    const double m2 = options.margin * options.margin;
    std::vector<double> delta, t, mean, centre;
    std::vector<std::size_t> neighbours;
    detail::Frame copy(js.size()), ball(js.size());
    for (std::size_t r = 0; r < recorded.size(); ++r) {
      // The tangent t_y of recorded frame y at this frame's poses.
      const auto tangent_of = [&](std::size_t y) -> const std::vector<double>& {
        t.clear();
        for (std::size_t i = 0; i < js.size(); ++i) append_tangent(*recorded[r][i], *recorded[y][i], t);
        return t;
      };
      const auto dist2 = [](const std::vector<double>& a, const std::vector<double>& b) {
        double d = 0.0;
        for (std::size_t e = 0; e < a.size(); ++e) d += (a[e] - b[e]) * (a[e] - b[e]);
        return d;
      };
      const std::size_t f = frame_of[r];
      for (int c = 1; c <= copies; ++c) {
        const std::size_t k = f * static_cast<std::size_t>(copies + 1) + static_cast<std::size_t>(c);
        delta.clear();
        for (std::size_t i = 0; i < js.size(); ++i) {
          copy[i] = out[i][k];
          append_tangent(*recorded[r][i], *copy[i], delta);
        }
        // The copy δ is inside unless a ball of radius `margin` touching it holds no recorded
        // frame: the ball on the side away from the mean of its nearest recorded frames (of the
        // kClosingNeighbours nearest, those within `margin`), or any ball when none is that
        // near. Feature distances never exceed rotation angles, so the tree's balls hold every
        // candidate.
        mean.assign(delta.size(), 0.0);
        std::size_t near = 0;
        tree.nearest(copy, kClosingNeighbours, neighbours);
        for (const std::size_t y : neighbours) {
          const std::vector<double>& ty = tangent_of(y);
          if (dist2(ty, delta) > m2) continue;
          for (std::size_t e = 0; e < ty.size(); ++e) mean[e] += ty[e] - delta[e];
          ++near;
        }
        bool inside = false;
        if (near > 0) {
          double len = 0.0;
          for (double& e : mean) {
            e /= static_cast<double>(near);
            len += e * e;
          }
          len = std::sqrt(len);
          inside = len < 1e-12;  // the copy is the mean itself
          if (!inside) {
            centre.resize(delta.size());
            for (std::size_t e = 0; e < delta.size(); ++e) centre[e] = delta[e] - options.margin * mean[e] / len;
            std::size_t o = 0;
            for (std::size_t i = 0; i < js.size(); ++i) {
              ball[i] = plus_tangent(*recorded[r][i], centre.data() + o);
              o += static_cast<std::size_t>(recorded[r][i]->dof);
            }
            inside = tree.any_within(ball, options.margin, [&](std::size_t y) { return dist2(tangent_of(y), centre) <= m2; });
          }
        }
        if (inside) continue;
        for (std::size_t i = 0; i < js.size(); ++i) out[i][k] = toward(*recorded[r][i], *copy[i], options.margin_outward);
      }
    }
    return out;
  };

  // With perturbed copies, every recorded frame weighs copies + 1 samples: the voxel grid keeps
  // the resolution it would have without them (the density, its threshold and the noise floor
  // count copies, the samples per finest voxel are scaled alike).
  LearnOptions eff = options;
  if (copies > 0) {
    eff.voxel.points_per_finest_voxel *= copies + 1;
    eff.voxel.min_points *= copies + 1;
    eff.voxel.absolute_density *= copies + 1;
  }
  JointLimitModel model;
  LearnReport rep;
  rep.frames = frames;
  for (std::size_t j = 0; j < joints.size(); ++j) {
    const Pending& p = joints[j];
    std::vector<JointPose> poses;
    const auto own = drawn_back({j});
    for (const auto& pose : own.empty() ? expanded[j] : own.front()) if (pose) poses.push_back(*pose);
    const auto recorded = static_cast<std::int64_t>(poses.size() / static_cast<std::size_t>(copies + 1));
    rep.joints.push_back({p.name, p.dof, recorded, p.missing});
    if (poses.empty()) throw InvalidInputError("learn: joint '" + p.name + "' has no known frame");
    try {
      model.add(learn_joint(p, poses, eff, recorded));
    } catch (const InvalidInputError& e) {
      rethrow_for(p.name, e);
    }
  }
  for (const auto& [parent, child] : options.couplings) {
    const auto pi = static_cast<std::size_t>(find(parent) - joints.data());
    const auto ci = static_cast<std::size_t>(find(child) - joints.data());
    const auto drawn = drawn_back({pi, ci});
    const auto& ps = drawn.empty() ? expanded[pi] : drawn[0];
    const auto& cs = drawn.empty() ? expanded[ci] : drawn[1];
    std::vector<JointPose> parents, children;
    for (std::size_t k = 0; k < ps.size(); ++k) {
      if (ps[k] && cs[k]) {
        parents.push_back(*ps[k]);
        children.push_back(*cs[k]);
      }
    }
    CouplingReport cr;
    // min_samples counts recorded frames: with a margin every frame contributes copies + 1.
    KeyframeParams kp = options.keyframes;
    kp.min_samples *= copies + 1;
    Coupling c = Coupling::learn(model.at(parent), model.at(child), parents, children, kp, eff.voxel,
                                 eff.field, &cr);
    cr.paired /= copies + 1;
    model.add_coupling(std::move(c));
    rep.couplings.push_back({parent, child, cr});
  }
  if (report != nullptr) *report = std::move(rep);
  return model;
}

}  // namespace jointlimits::limits
