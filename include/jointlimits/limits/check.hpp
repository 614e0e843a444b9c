#pragma once
/// @file
/// Checking the frames of a pose table against a joint-limit model.

#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "jointlimits/io/pose_table.hpp"
#include "jointlimits/limits/model.hpp"

namespace jointlimits::limits {

/// The pose of a column at frame f (the column must be known there).
[[nodiscard]] JointPose pose_at(const io::PoseColumn& column, Eigen::Index f);

/// The model's limit of a pose-table column; nullptr when the model does not know the joint.
/// @throws InvalidInputError if the joint has another DOF in the model (the message names both).
[[nodiscard]] const JointLimit* limit_for(const JointLimitModel& model, const io::PoseColumn& column);

/// Per-frame results of one table.
struct TableCheck {
  /// Joints present in both the table and the model, in table order.
  std::vector<std::string> joints;
  std::vector<double> iso;  ///< per joint
  /// Per joint: the parent its value is conditioned on ("" if none). In the frames where the
  /// table knows the parent's pose, a coupled joint's value is the smaller of its own limit's and
  /// its conditioned limit's (both must hold, limits/model.hpp); elsewhere its own.
  std::vector<std::string> parent;
  /// joints × frames joint values (JointEvaluation::value); NaN where the joint is unknown.
  Eigen::MatrixXd value;
  /// Table joints that the model does not know (not evaluated).
  std::vector<std::string> ignored;

  [[nodiscard]] std::size_t frames() const { return static_cast<std::size_t>(value.cols()); }
  [[nodiscard]] bool known(std::size_t j, std::size_t f) const {
    return !std::isnan(value(static_cast<Eigen::Index>(j), static_cast<Eigen::Index>(f)));
  }
  [[nodiscard]] bool valid(std::size_t j, std::size_t f) const {
    return known(j, f) && value(static_cast<Eigen::Index>(j), static_cast<Eigen::Index>(f)) >= iso[j];
  }
  /// A frame is evaluated when at least one joint is known, and valid when every known joint is.
  [[nodiscard]] bool evaluated(std::size_t f) const;
  [[nodiscard]] bool frame_valid(std::size_t f) const;
};

/// Evaluates every frame, on every hardware thread for long tables (core/parallel.hpp).
/// @throws InvalidInputError if a table joint has a different DOF in the model (names both).
[[nodiscard]] TableCheck check_table(const JointLimitModel& model, const io::PoseTable& table);

struct JointCheckStats {
  std::string joint;
  std::int64_t evaluated = 0;
  std::int64_t valid = 0;
  std::int64_t missing = 0;  ///< frames where the joint was unknown
  /// Smallest value − iso over evaluated frames (most negative = worst violation).
  double min_margin = std::numeric_limits<double>::infinity();
};

struct CheckSummary {
  std::int64_t frames = 0;
  std::int64_t evaluated = 0;
  std::int64_t valid = 0;
  std::vector<JointCheckStats> joints;  ///< in order of first appearance
};

/// Adds one table's results to a summary.
void accumulate(CheckSummary& summary, const TableCheck& check);

}  // namespace jointlimits::limits
