#pragma once
/// @file
/// Implicit joint-limit field F = Σ f_i over soft spherical primitives placed at the centres of
/// adaptively refined voxels (Herda et al. 2004, §4.1). One implementation serves the 2-D
/// (two Euler angles) and 3-D (quaternion vector part) cases.
///
/// Evaluation goes through a uniform grid: each cell lists the primitives whose support ball
/// meets it, so a query touches only the primitives that can contribute. The naive sum over all
/// voxels, Eq. 2 term by term through field/kernel.hpp, is kept as an independent reference
/// (tests, benchmark baseline).
///
/// Thread-safety: an ImplicitField is immutable after construction; const methods may run
/// concurrently.

#include <cstdint>
#include <span>
#include <vector>

#include <Eigen/Core>

#include "jointlimits/field/kernel.hpp"
#include "jointlimits/field/params.hpp"
#include "jointlimits/field/voxelizer.hpp"

namespace jointlimits::field {

/// Value and gradient of F at one point.
template <int D>
struct FieldSample {
  double value = 0.0;
  Eigen::Matrix<double, D, 1> gradient = Eigen::Matrix<double, D, 1>::Zero();  ///< ∂F/∂p
};

template <int D>
class ImplicitField {
 public:
  using Point = Eigen::Matrix<double, D, 1>;

  ImplicitField() = default;

  /// Builds the field of the given voxels.
  /// @throws InvalidInputError if `voxels` is empty, a voxel has a non-finite centre or a
  ///         non-positive width, or `params` is inconsistent (see FieldParams).
  ImplicitField(std::vector<Voxel<D>> voxels, FieldParams params);

  /// Learns a field from samples by adaptive voxelisation.
  /// @throws InvalidInputError if there are fewer samples than voxel.min_points, a sample is
  ///         non-finite, or a parameter is out of range (the message names it).
  static ImplicitField learn(std::span<const Point> samples, const VoxelParams& voxel = {},
                             const FieldParams& params = {}, VoxelReport* report = nullptr);

  /// F(p), through the grid index.
  [[nodiscard]] double value(const Point& p) const;
  /// F(p) and ∂F/∂p, through the grid index.
  [[nodiscard]] FieldSample<D> evaluate(const Point& p) const;

  /// One lookup split into stages, so that several lookups, of fields of any dimension, can run
  /// interleaved and overlap their cache misses (limits::Coupling blends its keyframe fields so):
  /// construct every lookup (it finds the grid cell and prefetches the cell's entry range), then
  /// call range() on each (it reads the range and prefetches the entries), then gather() on each
  /// (it prefetches the primitives), then sum(). Skipping range() or gather() only loses the overlap; sum() reads what it needs.
  /// The field must outlive the lookup.
  class Lookup {
   public:
    Lookup() = default;
    Lookup(const ImplicitField& field, const Point& p);
    void range();
    void gather() const;
    /// The value (and with kWithGradient the gradient, else zero) at the point.
    template <bool kWithGradient>
    [[nodiscard]] FieldSample<D> sum();

   private:
    const ImplicitField* field_ = nullptr;
    Point p_ = Point::Zero();
    std::int64_t cell_ = -1;  // −1: outside the grid (F = 0)
    std::uint32_t begin_ = 0, end_ = 0;
    bool ranged_ = false;
  };

  /// The same sums over every voxel, computed with kernel_value / kernel_derivative from the
  /// voxels and parameters alone (reference implementation).
  [[nodiscard]] double value_naive(const Point& p) const;
  [[nodiscard]] FieldSample<D> evaluate_naive(const Point& p) const;

  [[nodiscard]] bool contains(const Point& p) const { return value(p) >= params_.iso; }
  [[nodiscard]] const FieldParams& params() const { return params_; }
  [[nodiscard]] const std::vector<Voxel<D>>& voxels() const { return voxels_; }
  [[nodiscard]] bool empty() const { return voxels_.empty(); }
  /// Lower and upper corners of the union of the primitives' support (F = 0 outside).
  [[nodiscard]] const Point& support_lower() const { return lo_; }
  [[nodiscard]] const Point& support_upper() const { return hi_; }
  /// Grid index statistics (for benchmarks and inspect).
  [[nodiscard]] double cell_size() const { return h_; }
  [[nodiscard]] std::size_t index_entries() const { return entries_.size(); }

 private:
  struct Primitive {
    double c[D];
    double r2;  // R²
    double e;
    double k;
  };
  // Adds Σ f and Σ ∇f over the n primitives get(0) … get(n − 1).
  template <bool kWithGradient, class Get>
  void accumulate(std::size_t n, Get get, const Point& p, double& value, Point& grad) const;
  void build_index();
  // value_naive / evaluate_naive.
  template <bool kWithGradient>
  FieldSample<D> sum_naive(const Point& p) const;

  std::vector<Voxel<D>> voxels_;
  FieldParams params_;
  std::vector<Primitive> primitives_;
  // Dense grid over [lo_, hi_]: cell n lists entries_[offsets_[n] .. offsets_[n+1]).
  Point lo_ = Point::Zero();
  Point hi_ = Point::Zero();
  double h_ = 1.0;
  double inv_h_ = 1.0;
  Eigen::Matrix<std::int64_t, D, 1> dims_ = Eigen::Matrix<std::int64_t, D, 1>::Zero();
  std::vector<std::uint32_t> offsets_;
  std::vector<std::uint32_t> entries_;  // primitive indices
};

extern template class ImplicitField<2>;
extern template class ImplicitField<3>;

using Field2 = ImplicitField<2>;
using Field3 = ImplicitField<3>;

}  // namespace jointlimits::field
