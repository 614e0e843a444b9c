// GCC 12 reports a false -Wmaybe-uninitialized inside Eigen 3.4's triangular matrix-vector
// product (TriangularMatrixVector.h, instantiated by the Householder QR that JacobiSVD uses). A
// warning's pragma state is that of the header line it points to, so the pragma has to come
// before Eigen/Core is first included; it covers the headers only, not this file's code.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
#include "jointlimits/solver/task_priority.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/QR>
#include <Eigen/SVD>
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <type_traits>
#include <utility>

#include "../core/inline_vector.hpp"

namespace jointlimits::solver {
namespace {

using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

/// The matrices of one step. With Max = Eigen::Dynamic they live on the heap; with a fixed Max
/// (kSmall) they are Eigen's fixed-capacity matrices, on the stack, for problems whose every
/// dimension fits (fits_small): with heap matrices throughout, a projection (5 × 5 steps) made
/// 527 heap allocations, most of them here; now it makes 88 (docs/solver.md).
template <int Max>
struct Dense {
  using Mat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::ColMajor, Max, Max>;
  using Vec = Eigen::Matrix<double, Eigen::Dynamic, 1, Eigen::ColMajor, Max, 1>;
  using Indices = Eigen::Matrix<Index, Eigen::Dynamic, 1, Eigen::ColMajor, Max, 1>;
};
constexpr int kSmall = 8;

/// a · b: Eigen's coefficient-based (lazy) product for the fixed-capacity matrices, whose sizes
/// are at most kSmall, and its default product otherwise. (For dynamic sizes, even bounded ones,
/// the default dispatches at run time to the blocked GEMM and GEMV kernels, whose overhead is
/// larger than such a small product.) Lazy means no temporary: the destination must not be
/// an operand.
template <int Max, class A, class B>
auto mul(const A& a, const B& b) {
  if constexpr (Max == Eigen::Dynamic) {
    return a * b;
  } else {
    return a.lazyProduct(b);
  }
}

/// The levels of one step, highest first. (This bookkeeping and the step's others live inside
/// their containers for up to 8 levels: core::InlineVector.)
using Levels = core::InlineVector<const Task*, 8>;

/// Per level, per row of an inequality level: 1 when the row is active (no rows for equality
/// levels). One flat array; level i's rows are flags[offset[i] .. offset[i + 1]).
class Clamped {
 public:
  explicit Clamped(const Levels& levels) {
    offset_.push_back(0);
    for (const Task* t : levels) offset_.push_back(offset_.back() + (t->kind == TaskKind::kInequality ? static_cast<std::size_t>(t->error.size()) : 0));
    flags_.assign(offset_.back(), 0);
  }
  [[nodiscard]] std::span<char> operator[](std::size_t level) { return {flags_.data() + offset_[level], offset_[level + 1] - offset_[level]}; }
  [[nodiscard]] std::span<const char> operator[](std::size_t level) const {
    return {flags_.data() + offset_[level], offset_[level + 1] - offset_[level]};
  }

 private:
  core::InlineVector<char, 32> flags_;
  core::InlineVector<std::size_t, 9> offset_;
};

bool params_finite(const SolverParams& p) {
  return std::isfinite(p.singular_region) && std::isfinite(p.max_damping) && std::isfinite(p.min_damping) &&
         std::isfinite(p.rank_tolerance) && std::isfinite(p.inequality_target) && std::isfinite(p.max_step) && std::isfinite(p.step_tolerance) &&
         std::isfinite(p.task_tolerance);
}

bool well_formed(const Task& t, int n) {
  return t.jacobian.cols() == n && t.jacobian.rows() == t.error.size() && t.jacobian.allFinite() &&
         t.error.allFinite();
}

bool well_formed(const Levels& levels, int n, const SolverParams& p) {
  if (n < 0 || !params_finite(p)) return false;
  return std::all_of(levels.begin(), levels.end(), [n](const Task* t) { return well_formed(*t, n); });
}

Levels pointers(std::span<const Task> levels) {
  Levels out;
  for (const Task& t : levels) out.push_back(&t);
  return out;
}

/// The rows one level takes in this step and what it asks of them: J_a Δθ = target.
template <int Max>
struct ActiveRows {
  typename Dense<Max>::Mat jacobian;  // m_a × n
  typename Dense<Max>::Vec target;    // m_a
};

/// Equality: every row, target e. Inequality: the rows the clamping loop activated, target
/// inequality_target − g.
template <int Max>
ActiveRows<Max> select_rows(const Task& t, const SolverParams& p, std::span<const char> clamped) {
  if (t.kind == TaskKind::kEquality) return {t.jacobian, t.error};
  const Index m = t.error.size();
  auto taken = [&](Index r) { return clamped[static_cast<std::size_t>(r)] != 0; };
  Index count = 0;
  for (Index r = 0; r < m; ++r) count += taken(r) ? 1 : 0;
  ActiveRows<Max> out{typename Dense<Max>::Mat(count, t.jacobian.cols()), typename Dense<Max>::Vec(count)};
  Index k = 0;
  for (Index r = 0; r < m; ++r) {
    if (!taken(r)) continue;
    out.jacobian.row(k) = t.jacobian.row(r);
    out.target(k) = p.inequality_target - t.error(r);
    ++k;
  }
  return out;
}

/// A Gram matrix is used instead of its factor only when every eigenvalue is at least this times
/// the largest (σ_min/σ_max ≥ 10⁻⁴): squaring the conditioning then costs at most ε_mach κ² ≤
/// 10⁻⁸ relative accuracy.
constexpr double kGramRatio = 1e-8;

/// Whether eigenvalues (increasing, of a Gram matrix) pass kGramRatio.
template <class V>
bool well_conditioned(const V& increasing) {
  const Index p = increasing.size();
  return p > 0 && increasing(p - 1) > 0.0 && increasing(0) >= kGramRatio * increasing(p - 1);
}

/// The eigenvalues (increasing) of a symmetric p × p matrix and, when `vectors` is given, its
/// eigenvectors (columns, same order). At p = 2 in closed form: the one Jacobi rotation that
/// zeroes the off-diagonal entry (the stable tangent formula) diagonalises it exactly, about a
/// tenth of the cost of Eigen's iterative SelfAdjointEigenSolver, used for every other p. False
/// when the solver fails or the result is not finite.
template <class M, class V>
bool symmetric_eigen(const M& g, V& values, M* vectors) {
  if (g.rows() == 2) {
    const double a = g(0, 0), b = g(1, 0), c = g(1, 1);
    double t = 0.0;  // tangent of the rotation angle
    if (b != 0.0) {
      const double theta = (c - a) / (2.0 * b);
      t = (theta >= 0.0 ? 1.0 : -1.0) / (std::abs(theta) + std::sqrt(theta * theta + 1.0));
    }
    const double cs = 1.0 / std::sqrt(t * t + 1.0);
    const double sn = t * cs;
    const double l0 = a - t * b;  // eigenvector (cs, −sn)
    const double l1 = c + t * b;  // eigenvector (sn, cs)
    const bool order = l0 <= l1;
    values.resize(2);
    values << (order ? l0 : l1), (order ? l1 : l0);
    if (vectors != nullptr) {
      vectors->resize(2, 2);
      if (order) {
        *vectors << cs, sn, -sn, cs;
      } else {
        *vectors << sn, cs, cs, -sn;
      }
    }
    return std::isfinite(l0) && std::isfinite(l1);
  }
  const Eigen::SelfAdjointEigenSolver<M> es(g, vectors != nullptr ? Eigen::ComputeEigenvectors : Eigen::EigenvaluesOnly);
  if (es.info() != Eigen::Success) return false;
  values = es.eigenvalues();
  if (vectors != nullptr) *vectors = es.eigenvectors();
  return true;
}

/// The indices of the columns of m that are not exactly zero (of its rows: pass m.transpose()).
template <int Max, class M>
typename Dense<Max>::Indices nonzero_columns(const M& m) {
  typename Dense<Max>::Indices out(m.cols());
  Index k = 0;
  for (Index j = 0; j < m.cols(); ++j) {
    if (!m.col(j).isZero(0.0)) out(k++) = j;
  }
  out.conservativeResize(k);
  return out;
}

/// The truncated singular value decomposition B = U Σ Wᵀ (m × k) that the rank-revealing
/// pseudo-inverse keeps: σ > 0, σ ≥ tol · σ_max and σ ≥ tol. B is one level's active rows in the
/// coordinates of an orthonormal basis N of the higher levels' null space (B = J N), so a
/// direction a higher level removed is not among B's columns at all, and B's small singular
/// values are the level's own.
///
/// Exactly zero rows and columns of B are set aside first: they carry exact zero singular values
/// (a zero column j has the right vector e_j), so only the compact rest C is decomposed. (A
/// tracker's data level has whole zero blocks: the degrees of freedom of a limb no point
/// explains.) The complement keeps the set-aside e_j as they are, so the basis N stays a unit
/// vector in every coordinate no level has touched, and the zero columns of J stay zero columns
/// of J N further down. C is decomposed in one of three ways, cheapest first:
/// - one row (a joint-limit constraint): σ = |c|, w = cᵀ/σ;
/// - well conditioned (every eigenvalue of the smaller Gram matrix, CᵀC or CCᵀ, at least
///   kGramRatio times the largest, i.e. σ_min/σ_max ≥ 10⁻⁴): a symmetric eigensolver on that
///   Gram matrix, 5–10 times faster than the SVD. The squared conditioning costs at most
///   ε_mach κ² ≤ 10⁻⁸ relative accuracy there;
/// - otherwise (rank-deficient or ill-conditioned) the Jacobi SVD, after a Householder QR when C
///   is tall (the SVD of its square factor R; Qᵀ applied reflector by reflector, never formed).
template <int Max>
class Spectral {
  using Mat = typename Dense<Max>::Mat;
  using Vec = typename Dense<Max>::Vec;

 public:
  Spectral(const Mat& b, double tol) : k_(b.cols()) {
    rows_ = nonzero_columns<Max>(b.transpose());
    cols_ = nonzero_columns<Max>(b);
    if (rows_.size() == 0 || cols_.size() == 0) return;
    if (static_cast<Index>(rows_.size()) == b.rows() && static_cast<Index>(cols_.size()) == b.cols()) {
      c_ = b;
    } else {
      c_ = b(rows_, cols_);
    }
    if (c_.rows() == 1) {
      const double norm = c_.row(0).norm();
      if (norm > 0.0 && norm >= tol) {  // > 0: a row of subnormal entries can have a zero norm
        way_ = Way::kRow;
        sigma_ = Vec::Constant(1, norm);
        w_ = c_.row(0).transpose() / norm;
      }
      return;
    }
    if (gram(tol)) return;
    svd(tol);
  }

  [[nodiscard]] Index rank() const { return sigma_.size(); }
  [[nodiscard]] const Vec& sigma() const { return sigma_; }  // kept, decreasing

  /// Σ w(σ) w_i u_iᵀ r over the kept singular values (a k-vector), w(σ) = σ / (σ² + λ²): the
  /// damped pseudo-inverse (λ² > 0) or the undamped one (λ² = 0, w = 1/σ) applied to r (m).
  [[nodiscard]] Vec apply_pinv(const Vec& r, double lambda2) const {
    if (rank() == 0) return Vec::Zero(k_);
    const Vec rc = static_cast<Index>(rows_.size()) == r.size() ? r : Vec(r(rows_));
    Vec x;
    switch (way_) {
      case Way::kNone: return Vec::Zero(k_);
      case Way::kRow: {
        const double s = sigma_(0);
        x = w_ * (rc(0) * (lambda2 > 0.0 ? s / (s * s + lambda2) : 1.0 / s));
        break;
      }
      case Way::kTall: {  // C = U Σ Wᵀ with U = C W Σ⁻¹: Σ w(σ) w uᵀ r = W diag(1/(σ² + λ²)) Wᵀ Cᵀ r
        const auto kept = w_.leftCols(rank());
        Vec c = mul<Max>(kept.transpose(), Vec(mul<Max>(c_.transpose(), rc)));
        for (Index i = 0; i < c.size(); ++i) c(i) /= sigma_(i) * sigma_(i) + lambda2;
        x = mul<Max>(kept, c);
        break;
      }
      case Way::kWide: {  // CCᵀ = U Σ² Uᵀ, W = Cᵀ U Σ⁻¹: Σ w(σ) w uᵀ r = Cᵀ U diag(1/(σ² + λ²)) Uᵀ r
        Vec c = mul<Max>(u_.transpose(), rc);
        for (Index i = 0; i < c.size(); ++i) c(i) /= sigma_(i) * sigma_(i) + lambda2;
        x = mul<Max>(c_.transpose(), Vec(mul<Max>(u_, c)));
        break;
      }
      case Way::kSvd: {
        Vec c;
        if (tall_) {
          const Vec qtr = qr_.householderQ().adjoint() * rc;
          c = mul<Max>(u_.transpose(), qtr.head(u_.rows()));
        } else {
          c = mul<Max>(u_.transpose(), rc);
        }
        for (Index i = 0; i < c.size(); ++i) {
          const double s = sigma_(i);
          c(i) *= lambda2 > 0.0 ? s / (s * s + lambda2) : 1.0 / s;
        }
        x = mul<Max>(w_.leftCols(rank()), c);
        break;
      }
    }
    if (static_cast<Index>(cols_.size()) == k_) return x;
    Vec out = Vec::Zero(k_);
    out(cols_) = x;
    return out;
  }

  /// basis · complement(), for one row without forming the complement: the set-aside columns of
  /// the basis, then its other columns B times the reflector H = I − 2 u uᵀ / uᵀu without its
  /// first column, O(n k) instead of the O(n k²) product. With u = w + sign(w₀) e₀, H maps e₀ to
  /// −sign(w₀) w, so its other columns are an orthonormal complement of the one vector w.
  template <class M>
  [[nodiscard]] Mat times_complement(const M& basis) const {
    if (way_ != Way::kRow) return mul<Max>(basis, complement());
    const auto kc = static_cast<Index>(cols_.size());
    Vec u = w_.col(0);
    u(0) += u(0) >= 0.0 ? 1.0 : -1.0;
    const double f = -2.0 / u.squaredNorm();
    const Mat bc = kc == k_ ? Mat(basis) : Mat(basis(Eigen::all, cols_));
    const Vec bu = mul<Max>(bc, u);
    Mat out(basis.rows(), k_ - 1);
    Index col = 0;
    Index next = 0;
    for (Index j = 0; j < k_; ++j) {
      if (next < kc && cols_(next) == j) {
        ++next;
      } else {
        out.col(col++) = basis.col(j);
      }
    }
    out.rightCols(kc - 1) = bc.rightCols(kc - 1) + f * mul<Max>(bu, u.tail(kc - 1).transpose());
    return out;
  }

  /// An orthonormal basis (k × (k − rank)) of the directions the kept right vectors leave: the
  /// unit vectors of the set-aside zero columns first, then the compact complement.
  [[nodiscard]] Mat complement() const {
    if (rank() == 0) return Mat::Identity(k_, k_);
    if (way_ == Way::kRow) return times_complement(Mat::Identity(k_, k_));  // one vector: its reflector
    const auto kc = static_cast<Index>(cols_.size());
    Mat compact;
    if (w_.cols() == kc) {
      compact = w_.rightCols(kc - rank());  // a full set of right vectors
    } else {
      // The kept vectors (wide): the last columns of a Householder basis of them.
      const Eigen::HouseholderQR<Mat> qr(w_);
      compact = (qr.householderQ() * Mat::Identity(kc, kc)).rightCols(kc - rank());
    }
    if (kc == k_) return compact;
    Mat out = Mat::Zero(k_, k_ - rank());
    Index col = 0;
    Index next = 0;
    for (Index j = 0; j < k_; ++j) {
      if (next < cols_.size() && cols_(next) == j) {
        ++next;
      } else {
        out(j, col++) = 1.0;
      }
    }
    out(cols_, Eigen::seqN(col, compact.cols())) = compact;
    return out;
  }

 private:
  enum class Way { kNone, kRow, kTall, kWide, kSvd };

  // The kept prefix of decreasing singular values.
  static Index kept_count(const Vec& s, double tol) {
    if (s.size() == 0) return 0;
    const double largest = s(0);
    Index kept = 0;
    while (kept < s.size() && s(kept) > 0.0 && s(kept) >= tol * largest && s(kept) >= tol) ++kept;
    return kept;
  }

  // The eigensolver way; false (nothing set) when the Gram matrix is not well conditioned.
  bool gram(double tol) {
    const bool tall = c_.rows() >= c_.cols();
    const Mat g = tall ? Mat(mul<Max>(c_.transpose(), c_)) : Mat(mul<Max>(c_, c_.transpose()));
    Vec l;  // increasing
    Mat e;
    if (!symmetric_eigen(g, l, &e)) return false;
    if (!well_conditioned(l)) return false;
    const Index p = l.size();
    Vec s(p);
    Mat vectors(p, p);
    for (Index i = 0; i < p; ++i) {
      s(i) = std::sqrt(l(p - 1 - i));
      vectors.col(i) = e.col(p - 1 - i);
    }
    const Index kept = kept_count(s, tol);
    sigma_ = s.head(kept);
    if (kept == 0) return true;
    if (tall) {
      way_ = Way::kTall;
      w_ = std::move(vectors);
    } else {
      way_ = Way::kWide;
      u_ = vectors.leftCols(kept);
      w_ = mul<Max>(c_.transpose(), u_);
      for (Index i = 0; i < kept; ++i) w_.col(i) /= sigma_(i);
    }
    return true;
  }

  void svd(double tol) {
    Eigen::JacobiSVD<Mat> svd;
    if (c_.rows() > c_.cols()) {
      tall_ = true;
      qr_.compute(c_);
      const Mat r = qr_.matrixQR().topRows(c_.cols()).template triangularView<Eigen::Upper>();
      svd.compute(r, Eigen::ComputeThinU | Eigen::ComputeFullV);
    } else {
      svd.compute(c_, Eigen::ComputeThinU | Eigen::ComputeFullV);
    }
    const Index kept = kept_count(svd.singularValues(), tol);
    sigma_ = svd.singularValues().head(kept);
    if (kept == 0) return;
    way_ = Way::kSvd;
    w_ = svd.matrixV();
    u_ = svd.matrixU().leftCols(kept);
  }

  Index k_ = 0;
  typename Dense<Max>::Indices rows_, cols_;  // B's nonzero rows and columns
  Mat c_;                                     // B(rows_, cols_)
  Way way_ = Way::kNone;
  bool tall_ = false;
  Eigen::HouseholderQR<Mat> qr_;
  Vec sigma_;
  Mat w_;  // right vectors (compact): all of them (kTall, kSvd) or the kept ones (kRow, kWide)
  Mat u_;  // left vectors (compact) of the kept values (kWide, kSvd)
};

/// λ² of the damping rule for a level whose smallest kept singular value is sigma_min.
double damping_squared(double sigma_min, const SolverParams& p) {
  double l2 = 0.0;
  const double eps = p.singular_region;
  if (eps > 0.0 && sigma_min < eps) {
    const double q = sigma_min / eps;
    l2 = (1.0 - q * q) * p.max_damping * p.max_damping;
  }
  const double floor = std::max(0.0, p.min_damping);
  return std::max(l2, floor * floor);
}

/// P = N Nᵀ of an orthonormal basis N of the remaining null space, symmetrised.
template <class M>
MatrixXd projector_of(const M& basis) {
  const M p = basis * basis.transpose();
  return 0.5 * (p + p.transpose());
}

/// A result that is not finite (an overflow from huge but finite inputs) is reported as malformed.
StepResult checked(StepResult step) {
  if (!step.delta.allFinite() || !step.projector.allFinite()) return {};
  return step;
}

/// Tall equality levels (more rows than unknowns, e.g. a tracker's n data residuals) replaced,
/// once per step, by at most n rows R and a target c with |J x − e|² = |R x − c|² + |t|² for
/// every x: through the Gram matrix when it is well conditioned (compress_by_gram), else by the
/// Householder QR J = Q [R; 0] (Q never formed), c the first n entries of Qᵀ e and t the rest.
/// Every pass of the clamping loop and every level's decomposition then works on at most n × n
/// matrices; the reported residuals add |t|² back, so they are those of the original rows.
/// (RᵀR = JᵀJ: J P and R P have the same singular values and right vectors.)
struct Compressed {
  std::vector<Task> storage;  // the compressed copies (reserved: pointers into it stay valid)
  Levels levels;
  core::InlineVector<double, 8> tail2;  // per level: |t|², 0 when not compressed
  core::InlineVector<int, 8> rows;      // per level: the original row count
};

/// The Gram way of compressing a tall level J (m × n): with G = JᵀJ over J's nonzero columns
/// = W Λ Wᵀ well conditioned (every eigenvalue ≥ kGramRatio times the largest), R = Λ^½ Wᵀ
/// (one row per nonzero column; J's zero columns stay zero columns of R) and c = Λ^−½ Wᵀ Jᵀ e
/// give |J x − e|² = |R x − c|² + |e|² − |c|². One pass over J (a symmetric rank update) instead
/// of the Householder QR's n reflections of every row: about half the time at 3,000 × 23.
/// False when G is not well conditioned (then the QR is used: no squared conditioning).
bool compress_by_gram(const Task& t, Task& c, double& tail2) {
  const Index n = t.jacobian.cols();
  const Dense<Eigen::Dynamic>::Indices nz = nonzero_columns<Eigen::Dynamic>(t.jacobian);
  const auto k = static_cast<Index>(nz.size());
  c.jacobian.setZero(k, n);
  c.error.setZero(k);
  if (k == 0) {
    tail2 = t.error.squaredNorm();
    return true;
  }
  const MatrixXd jn = k == n ? t.jacobian : MatrixXd(t.jacobian(Eigen::all, nz));
  MatrixXd g = MatrixXd::Zero(k, k);
  g.selfadjointView<Eigen::Lower>().rankUpdate(jn.transpose());
  const Eigen::SelfAdjointEigenSolver<MatrixXd> es(g);  // reads the lower triangle
  if (es.info() != Eigen::Success) return false;
  const VectorXd& l = es.eigenvalues();  // increasing
  if (!well_conditioned(l)) return false;
  const VectorXd b = es.eigenvectors().transpose() * (jn.transpose() * t.error);
  const VectorXd root = l.cwiseSqrt();
  c.jacobian(Eigen::all, nz) = root.asDiagonal() * es.eigenvectors().transpose();
  c.error = b.cwiseQuotient(root);
  tail2 = std::max(0.0, t.error.squaredNorm() - c.error.squaredNorm());
  return true;
}

Compressed compress(const Levels& levels, int n) {
  Compressed out;
  const auto tall = [n](const Task* t) { return t->kind == TaskKind::kEquality && t->jacobian.rows() > n && n > 0; };
  if (std::any_of(levels.begin(), levels.end(), tall)) out.storage.reserve(levels.size());
  out.levels = levels;
  out.tail2.assign(levels.size(), 0.0);
  for (std::size_t i = 0; i < levels.size(); ++i) {
    const Task& t = *levels[i];
    out.rows.push_back(static_cast<int>(t.jacobian.rows()));
    if (!tall(&t)) continue;
    Task& c = out.storage.emplace_back();
    c.name = t.name;
    c.kind = TaskKind::kEquality;
    if (!compress_by_gram(t, c, out.tail2[i])) {
      const Eigen::HouseholderQR<MatrixXd> qr(t.jacobian);
      const VectorXd qte = qr.householderQ().adjoint() * t.error;
      c.jacobian = qr.matrixQR().topRows(n).triangularView<Eigen::Upper>();
      c.error = qte.head(n);
      out.tail2[i] = qte.tail(qte.size() - n).squaredNorm();
    }
    out.levels[i] = &c;
  }
  return out;
}

/// The Cholesky factor L (lower triangle, in place; the strict upper triangle is left alone) of
/// a symmetric k × k matrix; false when a pivot is not positive (not positive definite). A plain
/// loop: for the sizes here (k ≤ n, a few to a few tens) Eigen's LLT spends more in its blocking
/// and dispatch than in the arithmetic.
template <class M>
bool cholesky_in_place(M& a) {
  const Index k = a.rows();
  for (Index j = 0; j < k; ++j) {
    double d = a(j, j);
    for (Index q = 0; q < j; ++q) d -= a(j, q) * a(j, q);
    if (!(d > 0.0)) return false;
    d = std::sqrt(d);
    a(j, j) = d;
    for (Index i = j + 1; i < k; ++i) {
      double v = a(i, j);
      for (Index q = 0; q < j; ++q) v -= a(i, q) * a(j, q);
      a(i, j) = v / d;
    }
  }
  return true;
}

/// x = (L Lᵀ)⁻¹ y for a factor from cholesky_in_place, in place on y.
template <class M, class V>
void cholesky_solve(const M& l, V& y) {
  const Index k = l.rows();
  for (Index i = 0; i < k; ++i) {
    double v = y(i);
    for (Index q = 0; q < i; ++q) v -= l(i, q) * y(q);
    y(i) = v / l(i, i);
  }
  for (Index i = k - 1; i >= 0; --i) {
    double v = y(i);
    for (Index q = i + 1; q < k; ++q) v -= l(q, i) * y(q);
    y(i) = v / l(i, i);
  }
}

/// The lowest level's step by Cholesky, where it provably equals Spectral's. B = J N (m × k,
/// m ≥ k), G = BᵀB: if G − μI is positive definite for μ = max(ε², tol², tol² tr G,
/// kGramRatio tr G) (ε: singular_region, left out when ≤ 0; tol: rank_tolerance), then, as
/// σ_max² ≤ tr G, every singular value has σ² > μ: all are kept, none is in the singular region
/// (λ is the floor), and G is well conditioned, so Spectral would take its Gram way. Its result
/// Σ σ/(σ² + λ²) w uᵀ r is then (G + λ²I)⁻¹ Bᵀ r, and the level leaves no null space. Two
/// Cholesky factorisations instead of an eigensolver (docs/solver.md). Only the lowest level: a
/// higher one needs its right vectors for the complement. False (nothing set but g) when the
/// test fails; Spectral is used then.
template <int Max>
bool cholesky_lowest(const typename Dense<Max>::Mat& b, const typename Dense<Max>::Vec& r, const SolverParams& p,
                     typename Dense<Max>::Vec& x, double& l2, typename Dense<Max>::Mat& g) {
  using Mat = typename Dense<Max>::Mat;
  const Index k = b.cols();
  if (k == 0 || b.rows() < k) return false;
  if constexpr (Max == Eigen::Dynamic) {
    g = Mat::Zero(k, k);
    g.template selfadjointView<Eigen::Lower>().rankUpdate(b.transpose());
    g.template triangularView<Eigen::StrictlyUpper>() = g.transpose();
  } else {
    g = mul<Max>(b.transpose(), b);
  }
  const double trace = g.trace();
  if (!(trace > 0.0) || !std::isfinite(trace)) return false;
  const double tol2 = p.rank_tolerance * p.rank_tolerance;
  double mu = std::max({tol2, tol2 * trace, kGramRatio * trace});
  if (p.singular_region > 0.0) mu = std::max(mu, p.singular_region * p.singular_region);
  Mat f = g;
  f.diagonal().array() -= mu;
  if (!cholesky_in_place(f)) return false;
  l2 = damping_squared(std::sqrt(mu), p);  // σ_min > √μ ≥ ε: the floor
  f = g;
  f.diagonal().array() += l2;
  if (!cholesky_in_place(f)) return false;
  x = mul<Max>(b.transpose(), r);
  cholesky_solve(f, x);
  return true;
}

/// One pass's result before clamped_step has picked the last one: the step, the basis of the
/// null space left and the levels' reports. A level solved by cholesky_lowest leaves its Gram
/// matrix: its σ_min (an eigenvalue) is computed by finish() for the returned pass only.
template <int Max>
struct PriorityPass {
  typename Dense<Max>::Vec delta;
  typename Dense<Max>::Mat basis;
  core::InlineVector<LevelReport, 8> levels;  // empty: a non-finite result
  typename Dense<Max>::Mat gram;
  int gram_level = -1;
};

/// One pass of the recursive scheme with fixed active rows. P_{i−1} is kept as an orthonormal
/// basis N of its range (P = N Nᵀ, N = I at the top): J_i P_{i−1} and J_i N have the same
/// singular values, and right vectors V = N W, so each level decomposes the m_i × k matrix J_i N
/// (Spectral, or cholesky_lowest for the lowest level) and the basis shrinks to N times the
/// complement of its kept W.
template <int Max>
PriorityPass<Max> priority_pass(const Compressed& c, int n, const SolverParams& p, const Clamped& clamped) {
  using Mat = typename Dense<Max>::Mat;
  using Vec = typename Dense<Max>::Vec;
  const Levels& levels = c.levels;
  PriorityPass<Max> out;
  out.delta = Vec::Zero(n);
  out.basis = Mat::Identity(n, n);
  Vec& delta = out.delta;
  Mat& basis = out.basis;
  // Until a level has moved, Δθ is 0 and N is I: the products with them are skipped (they
  // would give the same values).
  bool moved = false;
  bool identity = true;
  // Δθ += N v, for a level's step v in the coordinates of the basis.
  auto advance = [&](const Vec& v) {
    if (identity) {
      delta += v;
    } else {
      delta += mul<Max>(basis, v);
    }
    moved = true;
  };
  for (std::size_t i = 0; i < levels.size(); ++i) {
    const ActiveRows<Max> rows = select_rows<Max>(*levels[i], p, clamped[i]);
    LevelReport rep;
    rep.active_rows = levels[i]->kind == TaskKind::kEquality ? c.rows[i] : static_cast<int>(rows.jacobian.rows());
    if (rows.jacobian.rows() > 0) {
      if (basis.cols() > 0) {
        // J N and e − J Δθ; with N = I and Δθ = 0 the rows themselves (no copies).
        Mat projected;
        if (!identity) projected.noalias() = mul<Max>(rows.jacobian, basis);
        const Mat& b = identity ? rows.jacobian : projected;
        Vec remaining;
        if (moved) remaining.noalias() = rows.target - mul<Max>(rows.jacobian, delta);
        const Vec& r = moved ? remaining : rows.target;
        Vec x;
        double l2 = 0.0;
        if (i + 1 == levels.size() && cholesky_lowest<Max>(b, r, p, x, l2, out.gram)) {
          rep.rank = static_cast<int>(b.cols());
          rep.damping = std::sqrt(l2);
          advance(x);
          basis.resize(n, 0);
          out.gram_level = static_cast<int>(i);
        } else {
          const Spectral<Max> a(b, p.rank_tolerance);
          rep.rank = static_cast<int>(a.rank());
          if (a.rank() > 0) {
            rep.sigma_min = a.sigma()(a.rank() - 1);
            l2 = damping_squared(rep.sigma_min, p);
            rep.damping = std::sqrt(l2);
            advance(a.apply_pinv(r, l2));
            basis = a.times_complement(basis);
            identity = false;
          }
        }
      }
      rep.residual = std::sqrt((rows.target - mul<Max>(rows.jacobian, delta)).squaredNorm() + c.tail2[i]);
    }
    out.levels.push_back(rep);
  }
  if (!delta.allFinite() || !basis.allFinite()) out.levels.clear();
  return out;
}

/// The StepResult of the pass clamped_step returned: σ_min of a level solved by
/// cholesky_lowest (the square root of its Gram matrix's smallest eigenvalue) and the projector.
template <int Max>
StepResult finish(PriorityPass<Max>&& pass, bool diagnostics) {
  if (pass.levels.empty()) return {};
  StepResult out;
  if (diagnostics) {
    if (pass.gram_level >= 0) {
      typename Dense<Max>::Vec l;
      if (!symmetric_eigen<typename Dense<Max>::Mat>(pass.gram, l, nullptr)) return {};
      pass.levels[static_cast<std::size_t>(pass.gram_level)].sigma_min = std::sqrt(std::max(0.0, l(0)));
    }
    out.projector = projector_of(pass.basis);
  }
  out.delta = pass.delta;
  out.levels.assign(pass.levels.begin(), pass.levels.end());
  return checked(std::move(out));
}

/// The paper's step with fixed active rows: Δθ = J_C^+ C + (I − J_C^+ J_C) J_d^{+λ} e_d.
/// `d_rows` and `d_tail2`: the data level's original row count and compressed-away residual
/// (Compressed).
template <int Max>
StepResult simple_pass(const ActiveRows<Max>& c, const ActiveRows<Max>& d, int d_rows, double d_tail2, int n, const SolverParams& p) {
  using Vec = typename Dense<Max>::Vec;
  StepResult out;
  out.projector = MatrixXd::Identity(n, n);
  Vec dc = Vec::Zero(n), d0 = Vec::Zero(n);
  LevelReport rc, rd;
  rc.active_rows = static_cast<int>(c.jacobian.rows());
  if (rc.active_rows > 0) {
    const Spectral<Max> a(c.jacobian, p.rank_tolerance);
    rc.rank = static_cast<int>(a.rank());
    if (a.rank() > 0) {
      rc.sigma_min = a.sigma()(a.rank() - 1);
      dc = a.apply_pinv(c.target, 0.0);
      out.projector = projector_of(a.complement());
    }
    rc.residual = (c.target - c.jacobian * dc).norm();
  }
  // The data level is decomposed alone (not projected): its rank, σ_min and λ are those of J_d.
  rd.active_rows = d_rows;
  if (d.jacobian.rows() > 0) {
    const Spectral<Max> a(d.jacobian, p.rank_tolerance);
    rd.rank = static_cast<int>(a.rank());
    if (a.rank() > 0) {
      rd.sigma_min = a.sigma()(a.rank() - 1);
      const double l2 = damping_squared(rd.sigma_min, p);
      rd.damping = std::sqrt(l2);
      d0 = a.apply_pinv(d.target, l2);
    }
  }
  out.delta = dc + out.projector * VectorXd(d0);
  if (d.jacobian.rows() > 0) rd.residual = std::sqrt((d.target - d.jacobian * out.delta).squaredNorm() + d_tail2);
  out.levels = {rc, rd};
  return checked(std::move(out));
}

/// Clamping (Baerlocher and Boulic 2004): solves without any inequality row, then activates the
/// inequality row whose linearised value g + J_r Δθ the step leaves farthest below the target (on
/// the highest level that has such a row) and solves again, until the step leaves no row below
/// the target. One row at a time, so that a row another row's activation already keeps inside is
/// not held needlessly. Rows are only ever added: at most (number of inequality rows + 1) passes,
/// and one pass when no inequality is in the way.
template <class Pass>
auto clamped_step(const Levels& levels, const SolverParams& p, Pass&& pass) {
  Clamped clamped(levels);
  for (;;) {
    auto step = pass(clamped);
    if (step.levels.empty()) return step;  // no levels, or a non-finite result
    // The row the step leaves farthest below the target, on the highest level that has one.
    char* worst = nullptr;
    for (std::size_t i = 0; i < levels.size() && worst == nullptr; ++i) {
      const Task& t = *levels[i];
      if (t.kind != TaskKind::kInequality) continue;
      double lowest = p.inequality_target;
      for (Index r = 0; r < t.error.size(); ++r) {
        char& c = clamped[i][static_cast<std::size_t>(r)];
        const double predicted = t.error(r) + t.jacobian.row(r).dot(step.delta);
        if (c == 0 && predicted < lowest) {
          lowest = predicted;
          worst = &c;
        }
      }
    }
    if (worst == nullptr) return step;
    *worst = 1;
  }
}

/// Whether every matrix of a step on these (compressed) levels fits Dense<kSmall>: n, each
/// level's rows and, for the simple rule, the rows of every level but the last stacked together.
bool fits_small(const Levels& levels, int n, bool stacked) {
  if (n > kSmall) return false;
  Index constraint_rows = 0;
  for (std::size_t i = 0; i < levels.size(); ++i) {
    if (levels[i]->jacobian.rows() > kSmall) return false;
    if (i + 1 < levels.size()) constraint_rows += levels[i]->jacobian.rows();
  }
  return !stacked || constraint_rows <= kSmall;
}

/// step(std::integral_constant<int, Max>{}) with Max = kSmall when the step fits (fits_small),
/// else Max = Eigen::Dynamic: the one place that picks the matrices' capacity.
template <class Step>
StepResult with_capacity(const Levels& levels, int n, bool stacked, Step&& step) {
  return fits_small(levels, n, stacked) ? step(std::integral_constant<int, kSmall>{})
                                        : step(std::integral_constant<int, Eigen::Dynamic>{});
}

StepResult priority_checked(const Levels& levels, int n, const SolverParams& p) {
  if (levels.empty()) return {VectorXd::Zero(n), {}, p.diagnostics ? MatrixXd::Identity(n, n) : MatrixXd()};
  const Compressed c = compress(levels, n);
  return with_capacity(c.levels, n, false, [&](auto max) {
    return finish(clamped_step(c.levels, p, [&](const Clamped& cl) { return priority_pass<decltype(max)::value>(c, n, p, cl); }),
                  p.diagnostics);
  });
}

/// solve()'s kSimple rule: every level but the last stacked as one constraint (its active rows,
/// inequality rows with target inequality_target − g), the last level as data.
template <int Max>
StepResult stacked_simple_compressed(const Compressed& cd, int n, const SolverParams& p) {
  return clamped_step(cd.levels, p, [&](const Clamped& clamped) {
    const Levels& levels = cd.levels;
    std::vector<ActiveRows<Max>> parts;
    Index m = 0;
    for (std::size_t i = 0; i + 1 < levels.size(); ++i) {
      parts.push_back(select_rows<Max>(*levels[i], p, clamped[i]));
      m += parts.back().target.size();
    }
    ActiveRows<Max> c{typename Dense<Max>::Mat(m, n), typename Dense<Max>::Vec(m)};
    Index k = 0;
    for (const ActiveRows<Max>& part : parts) {
      c.jacobian.middleRows(k, part.target.size()) = part.jacobian;
      c.target.segment(k, part.target.size()) = part.target;
      k += part.target.size();
    }
    return simple_pass<Max>(c, select_rows<Max>(*levels.back(), p, clamped[levels.size() - 1]), cd.rows.back(), cd.tail2.back(), n, p);
  });
}

StepResult stacked_simple_checked(const Levels& levels, int n, const SolverParams& p) {
  if (levels.empty()) return priority_checked(levels, n, p);
  const Compressed cd = compress(levels, n);
  return with_capacity(cd.levels, n, true, [&](auto max) { return stacked_simple_compressed<decltype(max)::value>(cd, n, p); });
}

bool required_met(const std::vector<Task>& levels, const SolverParams& p) {
  for (std::size_t i = 0; i < levels.size(); ++i) {
    const Task& t = levels[i];
    if (t.kind == TaskKind::kInequality) {
      if (t.error.size() > 0 && t.error.minCoeff() < -p.task_tolerance) return false;
    } else if (i + 1 < levels.size() && t.error.norm() > p.task_tolerance) {
      return false;
    }
  }
  return true;
}

std::vector<double> unmet_of(const std::vector<Task>& levels) {
  std::vector<double> out;
  out.reserve(levels.size());
  for (const Task& t : levels) {
    if (t.kind == TaskKind::kInequality) {
      out.push_back(t.error.size() > 0 ? std::max(0.0, -t.error.minCoeff()) : 0.0);
    } else {
      out.push_back(t.error.norm());
    }
  }
  return out;
}

}  // namespace

StepResult priority_step(std::span<const Task> levels, int n, const SolverParams& params) {
  const Levels ptrs = pointers(levels);
  if (!well_formed(ptrs, n, params)) return {};
  return priority_checked(ptrs, n, params);
}

StepResult simple_step(const Task& constraint, const Task& data, int n, const SolverParams& params) {
  Levels ptrs;
  ptrs.push_back(&constraint);
  ptrs.push_back(&data);
  if (!well_formed(ptrs, n, params)) return {};
  const Compressed cd = compress(ptrs, n);
  return with_capacity(cd.levels, n, false, [&](auto max) {
    constexpr int Max = decltype(max)::value;
    return clamped_step(cd.levels, params, [&](const Clamped& c) {
      return simple_pass<Max>(select_rows<Max>(*cd.levels[0], params, c[0]), select_rows<Max>(*cd.levels[1], params, c[1]),
                              cd.rows[1], cd.tail2[1], n, params);
    });
  });
}

StepResult step(std::span<const Task> levels, int n, const SolverParams& params, StepRule rule) {
  if (rule == StepRule::kPriority) return priority_step(levels, n, params);
  const Levels ptrs = pointers(levels);
  if (!well_formed(ptrs, n, params)) return {};
  return stacked_simple_checked(ptrs, n, params);
}

const char* to_string(Outcome o) {
  switch (o) {
    case Outcome::kConverged: return "converged";
    case Outcome::kIterationLimit: return "iteration-limit";
    case Outcome::kConflict: return "conflict";
    case Outcome::kInvalidInput: return "invalid-input";
  }
  return "invalid-input";
}

// The loop decides on the linearisation at the current configuration before applying anything:
// linearise → step → cap → (stop?) → apply → linearise … A step below step_tolerance is not
// applied: the solve stops there with kConverged (every required task met) or kConflict.
// So `iterations` counts apply() calls, and a problem that is already solved converges with
// iterations = 0. kIterationLimit: a step at or above tolerance was computed when max_iterations
// steps had already been applied (that step is not applied).
// `last_step`, `levels` and `unmet` all describe the final configuration: `last_step` and
// `levels` are those of the last step computed (the one that decided the outcome, applied or
// not), and `unmet` comes from the linearisation that step was computed from, which is the
// linearise() after the last apply() (no further call is needed). On kInvalidInput `unmet` is
// empty.
SolveResult solve(const Problem& problem, const SolverParams& params, StepRule rule) {
  SolveResult out;
  out.outcome = Outcome::kInvalidInput;
  const int n = problem.dof;
  if (n < 0 || !problem.linearise || !problem.apply || !params_finite(params)) return out;
  std::vector<Task> levels;
  problem.linearise(levels);
  const std::size_t count = levels.size();
  const double cap = std::max(0.0, params.max_step);
  for (;;) {
    Levels ptrs = pointers(levels);
    if (!well_formed(ptrs, n, params)) return out;
    StepResult step = rule == StepRule::kSimple ? stacked_simple_checked(ptrs, n, params)
                                                : priority_checked(ptrs, n, params);
    if (step.delta.size() != n) return out;  // a non-finite step
    double norm = step.delta.norm();
    if (norm > cap) {  // norm > cap ≥ 0: no division by zero
      step.delta *= cap / norm;
      norm = step.delta.norm();
    }
    out.last_step = norm;
    out.levels = std::move(step.levels);
    if (norm < params.step_tolerance) {
      out.outcome = required_met(levels, params) ? Outcome::kConverged : Outcome::kConflict;
      break;
    }
    if (out.iterations >= params.max_iterations) {
      out.outcome = Outcome::kIterationLimit;
      break;
    }
    problem.apply(step.delta);
    ++out.iterations;
    problem.linearise(levels);
    if (levels.size() != count) return out;
  }
  out.unmet = unmet_of(levels);
  return out;
}

}  // namespace jointlimits::solver
