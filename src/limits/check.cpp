#include "jointlimits/limits/check.hpp"

#include <algorithm>
#include <limits>

#include "jointlimits/core/error.hpp"
#include "jointlimits/core/parallel.hpp"

namespace jointlimits::limits {

bool TableCheck::evaluated(std::size_t f) const {
  for (std::size_t j = 0; j < joints.size(); ++j) if (known(j, f)) return true;
  return false;
}

bool TableCheck::frame_valid(std::size_t f) const {
  bool any = false;
  for (std::size_t j = 0; j < joints.size(); ++j) {
    if (!known(j, f)) continue;
    any = true;
    if (!valid(j, f)) return false;
  }
  return any;
}

JointPose pose_at(const io::PoseColumn& col, Eigen::Index f) {
  if (col.dof == 3) return JointPose::of_rotation(col.quaternion(f));
  if (col.dof == 2) return JointPose::of_angles(col.values(0, f), col.values(1, f));
  return JointPose::of_angle(col.values(0, f));
}

const JointLimit* limit_for(const JointLimitModel& model, const io::PoseColumn& col) {
  const JointLimit* j = model.find(col.joint);
  if (j != nullptr && j->dof() != col.dof) {
    throw InvalidInputError("joint '" + col.joint + "' has " + std::to_string(col.dof) + " DOF in the pose table but " +
                            std::to_string(j->dof()) + " in the model");
  }
  return j;
}

TableCheck check_table(const JointLimitModel& model, const io::PoseTable& table) {
  TableCheck out;
  std::vector<const io::PoseColumn*> cols;
  std::vector<const JointLimit*> limits;
  for (const io::PoseColumn& col : table.joints) {
    const JointLimit* j = limit_for(model, col);
    if (j == nullptr) {
      out.ignored.push_back(col.joint);
      continue;
    }
    cols.push_back(&col);
    limits.push_back(j);
    out.joints.push_back(col.joint);
  }
  // The parent column of every coupled joint, when the table has it.
  std::vector<const io::PoseColumn*> parent_cols(cols.size(), nullptr);
  std::vector<const Coupling*> couplings(cols.size(), nullptr);
  for (std::size_t j = 0; j < cols.size(); ++j) {
    out.iso.push_back(limits[j]->iso());
    out.parent.emplace_back();
    const Coupling* c = model.coupling_of(cols[j]->joint);
    if (c == nullptr) continue;
    for (const io::PoseColumn& col : table.joints) {
      if (col.joint == c->parent() && col.dof == c->parent_dof()) parent_cols[j] = &col;
    }
    if (parent_cols[j] != nullptr) {
      couplings[j] = c;
      out.parent.back() = c->parent();
    }
  }
  const auto frames = static_cast<Eigen::Index>(table.frames());
  out.value.setConstant(static_cast<Eigen::Index>(cols.size()), frames, std::numeric_limits<double>::quiet_NaN());
  parallel::parallel_for(static_cast<std::size_t>(frames), [&](std::size_t begin, std::size_t end) {
    for (std::size_t j = 0; j < cols.size(); ++j) {
      const io::PoseColumn& col = *cols[j];
      for (auto f = static_cast<Eigen::Index>(begin); f < static_cast<Eigen::Index>(end); ++f) {
        if (!col.known(f)) continue;
        const JointPose pose = pose_at(col, f);
        double v = 0.0;
        if (couplings[j] != nullptr && parent_cols[j]->known(f)) {
          // Both the joint's own limit and the conditioned one (same iso): the smaller value.
          double own = 0.0;
          v = std::min(couplings[j]->value(pose_at(*parent_cols[j], f), pose, limits[j], &own), own);
        } else {
          v = limits[j]->value(pose);
        }
        out.value(static_cast<Eigen::Index>(j), f) = v;
      }
    }
  });
  return out;
}

void accumulate(CheckSummary& s, const TableCheck& c) {
  const std::size_t frames = c.frames();
  s.frames += static_cast<std::int64_t>(frames);
  for (std::size_t f = 0; f < frames; ++f) {
    if (!c.evaluated(f)) continue;
    ++s.evaluated;
    s.valid += c.frame_valid(f) ? 1 : 0;
  }
  for (std::size_t j = 0; j < c.joints.size(); ++j) {
    auto it = std::find_if(s.joints.begin(), s.joints.end(), [&](const JointCheckStats& x) { return x.joint == c.joints[j]; });
    if (it == s.joints.end()) {
      s.joints.push_back({c.joints[j]});
      it = s.joints.end() - 1;
    }
    for (std::size_t f = 0; f < frames; ++f) {
      if (!c.known(j, f)) {
        ++it->missing;
        continue;
      }
      ++it->evaluated;
      it->valid += c.valid(j, f) ? 1 : 0;
      it->min_margin = std::min(it->min_margin, c.value(static_cast<Eigen::Index>(j), static_cast<Eigen::Index>(f)) - c.iso[j]);
    }
  }
}

}  // namespace jointlimits::limits
