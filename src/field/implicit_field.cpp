#include "jointlimits/field/implicit_field.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <sstream>
#include <string>

#include "jointlimits/core/error.hpp"

namespace jointlimits::field {
namespace {

void check_params(const FieldParams& p) {
  auto bad = [](const std::string& what) { throw InvalidInputError("field parameters: " + what); };
  if (!std::isfinite(p.iso) || p.iso <= 0.0) bad("iso must be finite and > 0");
  if (!std::isfinite(p.stiffness) || p.stiffness <= 0.0) bad("stiffness must be finite and > 0");
  if (!std::isfinite(p.support) || p.support <= 2.0 / p.stiffness) {
    bad("support must exceed 2 / stiffness so that the linear core e = R − 2/k is positive");
  }
  if (p.stiffness * p.support - 1.0 < p.iso) {
    // A lone primitive's peak k e + 1 = stiffness·support − 1 must reach iso, otherwise a single
    // voxel can never be valid and isolated regions vanish.
    bad("stiffness·support − 1 (the peak of one primitive) must be ≥ iso");
  }
}

}  // namespace

template <int D>
ImplicitField<D>::ImplicitField(std::vector<Voxel<D>> voxels, FieldParams params)
    : voxels_(std::move(voxels)), params_(params) {
  check_params(params_);
  if (voxels_.empty()) throw InvalidInputError("implicit field: no voxels");
  if (voxels_.size() > (1u << 26)) throw InvalidInputError("implicit field: too many voxels");
  primitives_.reserve(voxels_.size());
  for (std::size_t i = 0; i < voxels_.size(); ++i) {
    const Voxel<D>& v = voxels_[i];
    if (!v.center.allFinite() || !std::isfinite(v.width) || v.width <= 0.0) {
      std::ostringstream s;
      s << "implicit field: voxel " << i << " has a non-finite centre or a non-positive width";
      throw InvalidInputError(s.str());
    }
    Primitive p{};
    for (int a = 0; a < D; ++a) p.c[a] = v.center[a];
    const double R = params_.support * v.width;
    p.k = params_.stiffness / v.width;
    p.e = R - 2.0 / p.k;
    p.r2 = R * R;
    primitives_.push_back(p);
  }
  build_index();
}

template <int D>
void ImplicitField<D>::build_index() {
  lo_ = Point::Constant(std::numeric_limits<double>::infinity());
  hi_ = Point::Constant(-std::numeric_limits<double>::infinity());
  double rmin = std::numeric_limits<double>::infinity();
  for (const Primitive& p : primitives_) {
    const double R = std::sqrt(p.r2);
    rmin = std::min(rmin, R);
    for (int a = 0; a < D; ++a) {
      lo_[a] = std::min(lo_[a], p.c[a] - R);
      hi_[a] = std::max(hi_[a], p.c[a] + R);
    }
  }
  // Cell size: half the smallest support radius, grown until the grid and its entry lists fit a
  // memory budget (a few large primitives would otherwise cover very many small cells).
  constexpr double kMaxCells = 1 << 23;
  constexpr double kMaxEntries = 1 << 24;
  // The cell is at least large enough that the grid has about kCellsPerPrimitive cells per
  // primitive: small fields (keyframe fields of a hierarchy, thousands of them) then stay a few
  // kilobytes and their queries stay in cache.
  constexpr double kCellsPerPrimitive = 64.0;
  double volume = 1.0;
  for (int a = 0; a < D; ++a) volume *= std::max(hi_[a] - lo_[a], 1e-300);
  const double h_budget = std::pow(volume / (kCellsPerPrimitive * static_cast<double>(primitives_.size())), 1.0 / D);
  double h = std::max(0.5 * rmin, h_budget);
  bool fits = false;
  for (int iter = 0; iter < 64 && !fits; ++iter) {
    double cells = 1.0;
    for (int a = 0; a < D; ++a) cells *= std::ceil((hi_[a] - lo_[a]) / h) + 1.0;
    double entries = 0.0;
    for (const Primitive& p : primitives_) {
      entries += std::pow(2.0 * std::sqrt(p.r2) / h + 2.0, D);
    }
    fits = cells <= kMaxCells && entries <= kMaxEntries;
    if (!fits) h *= 1.25;
  }
  // Unmet after 64 growths (h × 1.25⁶⁴ ≈ 1.6 · 10⁶): voxels spread over a range far wider than
  // their sizes (a centre far outside the others, from a damaged file), or too many primitives
  // for the entry budget. Refused here, before the grid's size is cast or allocated.
  if (!fits) {
    std::ostringstream m;
    m << "implicit field: its " << primitives_.size() << " voxels span";
    for (int a = 0; a < D; ++a) m << (a == 0 ? " [" : ", [") << lo_[a] << ", " << hi_[a] << "]";
    m << ", too wide a range for their sizes (smallest support radius " << rmin << ") or too many for the grid index";
    throw InvalidInputError(m.str());
  }
  h_ = h;
  inv_h_ = 1.0 / h;
  for (int a = 0; a < D; ++a) {
    dims_[a] = std::max<std::int64_t>(1, static_cast<std::int64_t>(std::ceil((hi_[a] - lo_[a]) * inv_h_)));
  }
  std::int64_t ncells = 1;
  for (int a = 0; a < D; ++a) ncells *= dims_[a];
  std::vector<std::uint32_t> counts(static_cast<std::size_t>(ncells) + 1, 0);

  // Visits every cell whose box meets the support ball of primitive p.
  auto for_cells = [&](const Primitive& p, auto&& fn) {
    Eigen::Matrix<std::int64_t, D, 1> c0;
    Eigen::Matrix<std::int64_t, D, 1> c1;
    const double R = std::sqrt(p.r2);
    for (int a = 0; a < D; ++a) {
      c0[a] = std::clamp<std::int64_t>(static_cast<std::int64_t>(std::floor((p.c[a] - R - lo_[a]) * inv_h_)), 0, dims_[a] - 1);
      c1[a] = std::clamp<std::int64_t>(static_cast<std::int64_t>(std::floor((p.c[a] + R - lo_[a]) * inv_h_)), 0, dims_[a] - 1);
    }
    Eigen::Matrix<std::int64_t, D, 1> c = c0;
    while (true) {
      // Squared distance from the centre to the cell box.
      double d2 = 0.0;
      std::int64_t lin = 0;
      for (int a = D - 1; a >= 0; --a) {
        const double blo = lo_[a] + static_cast<double>(c[a]) * h_;
        const double bhi = blo + h_;
        const double q = std::clamp(p.c[a], blo, bhi) - p.c[a];
        d2 += q * q;
        lin = lin * dims_[a] + c[a];
      }
      if (d2 < p.r2) fn(lin);
      int a = 0;
      for (; a < D; ++a) {
        if (++c[a] <= c1[a]) break;
        c[a] = c0[a];
      }
      if (a == D) break;
    }
  };
  for (const Primitive& p : primitives_) for_cells(p, [&](std::int64_t lin) { ++counts[static_cast<std::size_t>(lin) + 1]; });
  for (std::size_t i = 1; i < counts.size(); ++i) counts[i] += counts[i - 1];
  offsets_ = counts;
  entries_.assign(offsets_.back(), 0);
  std::vector<std::uint32_t> fill(offsets_.begin(), offsets_.end() - 1);
  for (std::size_t i = 0; i < primitives_.size(); ++i) {
    for_cells(primitives_[i], [&](std::int64_t lin) {
      entries_[fill[static_cast<std::size_t>(lin)]++] = static_cast<std::uint32_t>(i);
    });
  }
}

template <int D>
template <bool kWithGradient, class Get>
inline void ImplicitField<D>::accumulate(std::size_t n, Get get, const Point& p, double& value, Point& grad) const {
  // Local sums (kept in registers: accumulating through the output references would chain
  // every primitive's store to the next one's load).
  double v = 0.0;
  Point g = Point::Zero();
  for (std::size_t i = 0; i < n; ++i) {
    const Primitive& prim = get(i);
    Point diff;
    double d2 = 0.0;
    for (int a = 0; a < D; ++a) {
      diff[a] = p[a] - prim.c[a];
      d2 += diff[a] * diff[a];
    }
    if (d2 >= prim.r2) continue;
    const double d = std::sqrt(d2);
    double df = 0.0;
    if (d <= prim.e) {
      v += prim.k * (prim.e - d) + 1.0;
      df = -prim.k;
    } else {
      const double t = prim.k * (d - prim.e) - 2.0;
      v += 0.25 * t * t;
      df = 0.5 * prim.k * t;
    }
    if constexpr (kWithGradient) {
      if (d > 0.0) g += (df / d) * diff;
    }
  }
  value += v;
  if constexpr (kWithGradient) grad += g;
}

template <int D>
ImplicitField<D>::Lookup::Lookup(const ImplicitField& field, const Point& p) : field_(&field), p_(p) {
  std::int64_t lin = 0;
  for (int a = D - 1; a >= 0; --a) {
    const double t = (p[a] - field.lo_[a]) * field.inv_h_;
    if (!(t >= 0.0) || t >= static_cast<double>(field.dims_[a])) return;
    lin = lin * field.dims_[a] + static_cast<std::int64_t>(t);
  }
  cell_ = lin;
  __builtin_prefetch(field.offsets_.data() + lin);
}

template <int D>
void ImplicitField<D>::Lookup::range() {
  if (ranged_) return;
  ranged_ = true;
  if (cell_ < 0) return;
  begin_ = field_->offsets_[static_cast<std::size_t>(cell_)];
  end_ = field_->offsets_[static_cast<std::size_t>(cell_) + 1];
  if (begin_ < end_) __builtin_prefetch(field_->entries_.data() + begin_);
}

template <int D>
void ImplicitField<D>::Lookup::gather() const {
  if (!ranged_) return;
  for (std::uint32_t i = begin_; i < end_; ++i) __builtin_prefetch(field_->primitives_.data() + field_->entries_[i]);
}

template <int D>
template <bool kWithGradient>
FieldSample<D> ImplicitField<D>::Lookup::sum() {
  range();
  FieldSample<D> s;
  const ImplicitField& f = *field_;
  const std::uint32_t* list = f.entries_.data() + begin_;
  f.template accumulate<kWithGradient>(end_ - begin_, [&](std::size_t i) -> const Primitive& { return f.primitives_[list[i]]; }, p_,
                                       s.value, s.gradient);
  return s;
}

template <int D>
double ImplicitField<D>::value(const Point& p) const {
  return Lookup(*this, p).template sum<false>().value;
}

template <int D>
FieldSample<D> ImplicitField<D>::evaluate(const Point& p) const {
  return Lookup(*this, p).template sum<true>();
}

template <int D>
template <bool kWithGradient>
FieldSample<D> ImplicitField<D>::sum_naive(const Point& p) const {
  // Eq. 2 term by term, from the voxels and the parameters alone (field/kernel.hpp), sharing no
  // code with the index: the reference the indexed sums are tested against.
  FieldSample<D> s;
  for (const Voxel<D>& v : voxels_) {
    const double R = params_.support * v.width;
    const double k = params_.stiffness / v.width;
    const double e = R - 2.0 / k;
    const Point diff = p - v.center;
    const double d = diff.norm();
    s.value += kernel_value(d, e, k);
    if constexpr (kWithGradient) {
      if (d > 0.0) s.gradient += (kernel_derivative(d, e, k) / d) * diff;
    }
  }
  return s;
}

template <int D>
FieldSample<D> ImplicitField<D>::evaluate_naive(const Point& p) const {
  return sum_naive<true>(p);
}

template <int D>
double ImplicitField<D>::value_naive(const Point& p) const {
  return sum_naive<false>(p).value;
}

template <int D>
ImplicitField<D> ImplicitField<D>::learn(std::span<const Point> samples, const VoxelParams& vp,
                                         const FieldParams& params, VoxelReport* report) {
  check_params(params);
  Voxelization<D> v = voxelize<D>(samples, vp);
  if (report != nullptr) *report = v.report;
  return ImplicitField<D>(std::move(v.voxels), params);
}

template class ImplicitField<2>;
template class ImplicitField<3>;
template FieldSample<2> ImplicitField<2>::Lookup::sum<true>();
template FieldSample<2> ImplicitField<2>::Lookup::sum<false>();
template FieldSample<3> ImplicitField<3>::Lookup::sum<true>();
template FieldSample<3> ImplicitField<3>::Lookup::sum<false>();

}  // namespace jointlimits::field
