#pragma once
/// @file
/// Learning joint limits from pose tables.

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "jointlimits/field/params.hpp"
#include "jointlimits/io/pose_table.hpp"
#include "jointlimits/limits/model.hpp"
#include "jointlimits/rotation/euler.hpp"

namespace jointlimits::limits {

struct LearnOptions {
  field::VoxelParams voxel;  ///< same for every field joint
  field::FieldParams field;
  /// Euler sequence per 1- or 2-DOF joint name; joints not listed use the defaults below.
  std::map<std::string, rotation::EulerSequence> sequences;
  rotation::EulerSequence default_sequence_2dof = rotation::EulerSequence::parse("zy");
  rotation::EulerSequence default_sequence_1dof = rotation::EulerSequence::parse("z");
  /// An interval joint's range is [min − margin, max + margin] of its samples (radians).
  double interval_margin = 0.0;
  /// Learn only these joints (all when empty).
  std::vector<std::string> only;
  /// Parent → child couplings to learn (docs/hierarchy.md); both joints must be learned.
  std::vector<std::pair<std::string, std::string>> couplings;
  KeyframeParams keyframes;
  /// Generalisation margin (radians, docs/hierarchy.md): every frame is also learned as
  /// `margin_copies` copies whose joints are each perturbed uniformly within a ball of this
  /// radius (a right perturbation q ⊗ exp(δ), |δ| ≤ margin, for 3 DOF; the angles for 1 and 2
  /// DOF), so that the valid set reaches about `margin` beyond the recorded poses. 0 = off.
  double margin = 0.0;
  int margin_copies = 8;
  /// How far a copy may leave the recorded data, as a fraction of its perturbation
  /// (docs/hierarchy.md, "The outward margin"). A copy q' = q ⊕ δ of frame q is drawn back to
  /// q ⊕ margin_outward·δ when one ball test finds it outside the data's closing: no recorded
  /// frame within `margin` of it, or none in the ball of radius `margin` that touches it on the
  /// side away from the mean of its nearest recorded frames. Otherwise it is kept as drawn. The
  /// test runs in the tangent space at q, over the joints of each field together (the joint
  /// alone for its own limit, parent and child for a coupling), with radius `margin` for all of
  /// them together. 1 keeps every copy (a ball about every pose, the default). 0 fills the gaps
  /// between recorded poses and does not grow the set beyond a convex boundary or away from an
  /// isolated trajectory: an approximate morphological closing, since only one ball is tried.
  /// The number of samples is unchanged, so the voxels' density thresholds are too. Meant for
  /// margins up to about 45°: the test ball reaches 3 margins from q, and tangents wrap at π.
  /// Must be in [0, 1].
  double margin_outward = 1.0;
  std::uint64_t margin_seed = 1;
};

/// Per-joint counts of a learning run.
struct JointLearnStats {
  std::string name;
  int dof = 0;
  std::int64_t samples = 0;  ///< frames where the joint was known
  std::int64_t missing = 0;  ///< frames where it was unknown
};

struct CouplingLearnStats {
  std::string parent;
  std::string child;
  CouplingReport report;
};

struct LearnReport {
  std::int64_t frames = 0;
  std::vector<JointLearnStats> joints;
  std::vector<CouplingLearnStats> couplings;
};

/// Learns one limit per joint from the concatenated frames of `tables`.
/// Couplings are learned from the frames where both joints are known (in the same table).
/// @throws InvalidInputError if the tables disagree on a joint's DOF, a joint named in
///         options.only, options.sequences or options.couplings is absent, the margin options
///         are out of range, a sequence has the wrong number of
///         axes, or a joint has too few samples (the message names the joint).
[[nodiscard]] JointLimitModel learn_model(const std::vector<io::PoseTable>& tables,
                                          const LearnOptions& options = {},
                                          LearnReport* report = nullptr);

}  // namespace jointlimits::limits
