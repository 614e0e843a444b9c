#pragma once
/// @file
/// Evaluating joint limits against held-out frames and probes, side by side with baselines
/// fitted to the same training frames (docs/evaluation.md), and choosing the generalisation
/// margin by cross-validation across sessions or subjects (docs/hierarchy.md).
///
/// A frame is a pose of every joint of the training tables. Probe classes:
///   - uniform: every 3-DOF joint a Haar-uniform rotation, every 1- or 2-DOF joint uniform
///     in its training range widened by 40° on each side;
///   - extreme: a training frame with one Euler angle of one joint (in the box baseline's
///     sequence) set `extreme_margin` beyond that angle's training extreme (Keyvanian et al.
///     2023, 3°);
///   - near(m): a training frame moved by m in a random direction of the joints' tangent spaces
///     together, kept if no training frame is closer than 0.9·m (poses just outside the data);
///   - recombined: the first joint from one training frame and every other joint from another,
///     kept if no training frame is within `recombined_distance` (combinations the subject was
///     never seen in, which only a coupled model can reject).
/// Distances between frames: sqrt(Σ_j d_j²) over the joints, with d_j = 2·min|q_a ∓ q_b| for
/// 3 DOF (4 sin(θ/4), within 0.3 % of the rotation angle θ below 20°, and q ≡ −q) and the
/// Euclidean distance of the angles for 1 and 2 DOF.

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "jointlimits/io/pose_table.hpp"
#include "jointlimits/limits/baselines.hpp"
#include "jointlimits/limits/learn.hpp"
#include "jointlimits/limits/model.hpp"

namespace jointlimits::limits {

/// A learned model as FrameLimits (couplings used where the parent is known).
class ModelLimits final : public FrameLimits {
 public:
  ModelLimits(std::string name, JointLimitModel model) : name_(std::move(name)), model_(std::move(model)) {}
  [[nodiscard]] std::string name() const override { return name_; }
  [[nodiscard]] bool valid(std::span<const std::string> names,
                           std::span<const std::optional<JointPose>> poses) const override;
  [[nodiscard]] const JointLimitModel& model() const { return model_; }

 private:
  std::string name_;
  JointLimitModel model_;
};

struct EvaluationOptions {
  std::size_t uniform_probes = 100000;
  std::size_t extreme_probes = 10000;
  double extreme_margin = 3.0 * 3.14159265358979323846 / 180.0;  ///< radians
  std::size_t near_probes = 10000;  ///< per margin
  std::vector<double> near_margins{5.0 * 3.14159265358979323846 / 180.0, 10.0 * 3.14159265358979323846 / 180.0};
  std::size_t recombined_probes = 10000;
  double recombined_distance = 10.0 * 3.14159265358979323846 / 180.0;  ///< radians
  std::uint64_t seed = 12345;
  /// Attempts per requested probe before a class is reported with fewer probes.
  int max_attempts = 50;
};

/// A set of frames: joint names and per frame one optional pose per joint.
struct FrameSet {
  std::vector<std::string> joints;
  std::vector<int> dof;
  std::vector<std::vector<std::optional<JointPose>>> frames;
  /// Frames of the tables with every listed joint known (others are skipped).
  /// @throws InvalidInputError if a joint is absent from a table or its DOF differs.
  [[nodiscard]] static FrameSet from_tables(const std::vector<io::PoseTable>& tables,
                                            const std::vector<std::string>& joints);
  /// The joints of the first table, in order.
  [[nodiscard]] static std::vector<std::string> joints_of(const std::vector<io::PoseTable>& tables);
};

struct ProbeSet {
  std::string name;  ///< "uniform", "extreme 3°", "near 5°", "near 10°", "recombined"
  FrameSet frames;
  std::size_t requested = 0;
};

/// Builds the probe classes from the training frames (the extreme probes use `box`). At most
/// four 3-DOF joints (the nearest-frame index holds every sign combination of their rotations).
/// @throws InvalidInputError on empty training frames, no joints, more than four 3-DOF joints,
///         or a margin or distance outside (0, π].
[[nodiscard]] std::vector<ProbeSet> make_probes(const FrameSet& train, const EulerBoxLimits& box,
                                                const EvaluationOptions& options = {});

struct ProbeScore {
  std::string probe;
  std::size_t count = 0;
  double rejected = 0.0;  ///< fraction of the probes the limits reject
  /// With a ground truth: how many probes are truly invalid and the fraction of those rejected
  /// (nullopt when none is).
  std::optional<std::size_t> truly_invalid;
  std::optional<double> truly_invalid_rejected;
};

struct TruthScore {
  std::size_t valid = 0, invalid = 0;  ///< uniform probes by ground truth
  double true_positive_rate = 0.0;     ///< truly valid uniform probes accepted
  double true_negative_rate = 0.0;     ///< truly invalid uniform probes rejected
  double balanced_accuracy = 0.0;
  double iou = 0.0;                    ///< |limits ∩ truth| / |limits ∪ truth| on the uniform probes
};

struct LimitsScore {
  std::string name;
  std::size_t held_out = 0;       ///< test frames
  double held_out_accepted = 0.0;  ///< fraction accepted (true positive rate on real frames)
  std::vector<ProbeScore> probes;
  std::optional<TruthScore> truth;
};

/// Scores every limits object on the same test frames and probes. With `truth`, probes are
/// labelled by it and the uniform probes give balanced accuracy and IoU.
[[nodiscard]] std::vector<LimitsScore> score_limits(const std::vector<const FrameLimits*>& limits,
                                                    const FrameSet& test, const std::vector<ProbeSet>& probes,
                                                    const FrameLimits* truth = nullptr);

/// One point of the generalisation curve.
struct MarginCandidate {
  double margin = 0.0;              ///< radians
  double outward = 1.0;             ///< LearnOptions::margin_outward
  double cv_accepted = 0.0;         ///< held-out acceptance pooled over the folds
  std::size_t cv_frames = 0;
};

struct MarginChoice {
  double margin = 0.0;  ///< chosen, radians
  double outward = 1.0;  ///< chosen LearnOptions::margin_outward
  double target = 0.0;
  std::vector<MarginCandidate> curve;
  std::size_t groups = 0;
};

/// Leave-one-group-out cross-validation of the generalisation margin: for every candidate
/// margin, learn on all groups but one and measure acceptance of the frames of the left-out
/// group; pick the smallest margin whose pooled acceptance reaches `target` (the largest
/// candidate when none does). `groups[i]` is the group of `tables[i]`; at least two groups.
/// @throws InvalidInputError on fewer than two groups or sizes that differ.
[[nodiscard]] MarginChoice choose_margin(const std::vector<io::PoseTable>& tables, const std::vector<std::string>& groups,
                                         const LearnOptions& options, const std::vector<double>& candidates,
                                         double target);

/// The margin and the outward fraction (LearnOptions::margin_outward) together, "generalise as
/// far as the held-out groups need, outwards as little as possible": choose_margin for every
/// fraction in increasing order; the first fraction for which some margin reaches `target` is
/// chosen, with the smallest such margin. When none does, the largest fraction, with its
/// choice (its largest margin). Repeated fractions count once. The curve holds every
/// (fraction, margin) cross-validated, in that order; fractions beyond the chosen one are not
/// tried.
/// @throws InvalidInputError as choose_margin, or on no fraction or one outside [0, 1].
[[nodiscard]] MarginChoice choose_margin_and_outward(const std::vector<io::PoseTable>& tables,
                                                     const std::vector<std::string>& groups, const LearnOptions& options,
                                                     const std::vector<double>& margins,
                                                     const std::vector<double>& outwards, double target);

}  // namespace jointlimits::limits
