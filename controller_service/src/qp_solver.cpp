// Goldfarb-Idnani dual active-set QP solver on preallocated Eigen workspaces.

#include "quadnav/controller/qp_solver.hpp"

#include <Eigen/Householder>
#include <Eigen/Jacobi>

#include <algorithm>
#include <cmath>
#include <limits>
#include <new>

namespace quadnav::controller {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
// a normal whose component outside the span of the active normals (in the H^-1 metric) is
// below this fraction of its length counts as linearly dependent on them
constexpr double kDependenceTol = 1e-10;
// H is treated as singular when min_i L_ii^2 < kMinPivotRatio * max_i H_ii (condition ~1e13)
constexpr double kMinPivotRatio = 1e-13;
// rows are handled as sparse when at most this share of A is nonzero
constexpr double kSparseShare = 0.25;
// below this size the triangular inverse is a plain substitution
constexpr Eigen::Index kInverseLeafSize = 16;

// the plane rotation G with G [a; b] = [h; 0]; returns h
double make_rotation(double a, double b, Eigen::JacobiRotation<double>& rotation) {
  const double h = std::sqrt(a * a + b * b);
  if (h == 0.0) {
    rotation = Eigen::JacobiRotation<double>(1.0, 0.0);
  } else {
    rotation = Eigen::JacobiRotation<double>(a / h, b / h);
  }
  return h;
}

// L L' = a in place (lower triangle; the upper one is not touched), left-looking as in Eigen's
// unblocked LLT, which at these sizes is about twice as fast as the blocked one. False when a
// pivot is not positive.
bool cholesky_in_place(Eigen::Ref<Eigen::MatrixXd> a) {
  const auto n = a.rows();
  for (Eigen::Index k = 0; k < n; ++k) {
    const Eigen::Index rest = n - k - 1;
    const double pivot = a(k, k) - a.row(k).head(k).squaredNorm();
    if (!(pivot > 0.0)) return false;
    const double l_kk = std::sqrt(pivot);
    a(k, k) = l_kk;
    if (rest == 0) continue;
    auto below = a.col(k).tail(rest);
    if (k > 0) below.noalias() -= a.bottomLeftCorner(rest, k) * a.row(k).head(k).transpose();
    below /= l_kk;
  }
  return true;
}

// x = l^-1 for lower-triangular l by recursive halving: two half-size inverses and two
// triangular products, X21 = -X22 L21 X11. About 2.5x faster than solving against the identity.
// scratch must hold l.rows() / 2 + 1 rows and l.rows() / 2 columns.
void invert_lower(const Eigen::Ref<const Eigen::MatrixXd>& l, Eigen::Ref<Eigen::MatrixXd> x,
                  Eigen::Ref<Eigen::MatrixXd> scratch) {
  const auto n = l.rows();
  if (n <= kInverseLeafSize) {
    x.setZero();
    for (Eigen::Index j = 0; j < n; ++j) {
      auto col = x.col(j);
      col[j] = 1.0;
      for (Eigen::Index k = j; k < n; ++k) {
        col[k] /= l(k, k);
        col.tail(n - k - 1) -= col[k] * l.col(k).tail(n - k - 1);
      }
    }
    return;
  }
  const auto h = n / 2;
  invert_lower(l.topLeftCorner(h, h), x.topLeftCorner(h, h), scratch);
  invert_lower(l.bottomRightCorner(n - h, n - h), x.bottomRightCorner(n - h, n - h), scratch);
  auto l21_x11 = scratch.topLeftCorner(n - h, h);
  l21_x11.noalias() =
      l.bottomLeftCorner(n - h, h) * x.topLeftCorner(h, h).triangularView<Eigen::Lower>();
  auto x21 = x.bottomLeftCorner(n - h, h);
  x21.noalias() = x.bottomRightCorner(n - h, n - h).triangularView<Eigen::Lower>() * l21_x11;
  x21 = -x21;
  x.topRightCorner(h, n - h).setZero();
}

}  // namespace

QpSolver::QpSolver(int max_variables, int max_constraints, const QpSettings& settings)
    : settings_(settings) {
  reserve(max_variables, max_constraints);
}

void QpSolver::reserve(int max_variables, int max_constraints) {
  const int n = std::max(max_variables, capacity_n_);
  const int m = std::max(max_constraints, capacity_m_);
  if (n > capacity_n_) {
    chol_.resize(n, n);
    j_.resize(n, n);
    scratch_.resize(n / 2 + 1, n / 2);
    r_.resize(n, n);
    x_.resize(n);
    u_.resize(n);
    rhs_.resize(n);
    np_.resize(n);
    d_.resize(n);
    z_.resize(n);
    dual_.resize(n);
    reflector_.resize(n);
    work_.resize(n);
    active_.resize(n);
    guess_.resize(n);
    capacity_n_ = n;
  }
  if (m > capacity_m_) {
    ax_.resize(m);
    row_norm_.resize(m);
    y_.resize(m);
    row_active_.resize(m);
    row_nonzeros_.resize(m);
    capacity_m_ = m;
  }
  nonzero_cols_.resize(static_cast<size_t>(capacity_n_) * capacity_m_);
}

const QpResult& QpSolver::solve(const QpProblem& problem, QpStart start) {
  int guess_size = 0;
  const bool same_shape = previous_n_ == problem.h.rows() && previous_m_ == problem.a.rows();
  if (start == QpStart::kWarm && same_shape) {
    std::copy_n(active_.begin(), q_, guess_.begin());
    guess_size = q_;
  }
  return finish(run(problem, guess_size));
}

const QpResult& QpSolver::solve(const QpProblem& problem,
                                std::span<const QpActiveConstraint> guess) {
  reserve(static_cast<int>(problem.h.rows()), static_cast<int>(problem.a.rows()));
  const int guess_size = static_cast<int>(std::min<size_t>(guess.size(), guess_.size()));
  std::copy_n(guess.begin(), guess_size, guess_.begin());
  return finish(run(problem, guess_size));
}

std::span<const QpActiveConstraint> QpSolver::active_set() const {
  return {active_.data(), static_cast<size_t>(q_)};
}

QpStatus QpSolver::check_input(const QpProblem& problem) const {
  const auto n = problem.h.rows();
  const auto m = problem.a.rows();
  if (n < 1 || problem.h.cols() != n || problem.g.size() != n) return QpStatus::kInvalidInput;
  if (problem.a.cols() != n) return QpStatus::kInvalidInput;
  if (problem.lb.size() != m || problem.ub.size() != m) return QpStatus::kInvalidInput;
  // H is checked by its factorisation and A by its row norms, which are computed anyway
  if (!problem.g.allFinite() || problem.lb.hasNaN() || problem.ub.hasNaN()) {
    return QpStatus::kInvalidInput;
  }
  return QpStatus::kOptimal;
}

QpStatus QpSolver::factorize(const QpProblem& problem) {
  auto chol = chol_.topLeftCorner(n_, n_);
  chol.triangularView<Eigen::Lower>() = problem.h;
  // NaN or inf in the lower triangle always reaches a pivot or the pivot ratio
  const bool factored = cholesky_in_place(chol);
  const double min_pivot = chol.diagonal().minCoeff();
  if (!factored || min_pivot * min_pivot < kMinPivotRatio * problem.h.diagonal().maxCoeff()) {
    return problem.h.allFinite() ? QpStatus::kNotPositiveDefinite : QpStatus::kInvalidInput;
  }
  j_ready_ = false;
  return QpStatus::kOptimal;
}

// J = L^-T and the row pattern, formed on first use: a solve that adds no row needs neither
void QpSolver::prepare_updates(const QpProblem& problem) {
  if (j_ready_) return;
  auto j = j_.topLeftCorner(n_, n_);
  invert_lower(chol_.topLeftCorner(n_, n_), j, scratch_);
  j.transposeInPlace();
  analyze_rows(problem);
  j_ready_ = true;
}

// each row's nonzero columns, used when few of A's entries are nonzero
void QpSolver::analyze_rows(const QpProblem& problem) {
  std::fill_n(row_nonzeros_.begin(), m_, 0);
  int nonzeros = 0;
  for (int col = 0; col < n_; ++col) {
    const auto a_col = problem.a.col(col);
    for (int i = 0; i < m_; ++i) {
      if (a_col[i] == 0.0) continue;
      nonzero_cols_[static_cast<size_t>(i) * n_ + row_nonzeros_[i]++] = col;
      ++nonzeros;
    }
  }
  sparse_rows_ = nonzeros <= kSparseShare * m_ * n_;
}

void QpSolver::compute_ax(const QpProblem& problem) {
  auto ax = ax_.head(m_);
  const auto x = x_.head(n_);
  if (!sparse_rows_) {
    ax.noalias() = problem.a * x;
    return;
  }
  for (int i = 0; i < m_; ++i) {
    const int* cols = &nonzero_cols_[static_cast<size_t>(i) * n_];
    double sum = 0.0;
    for (int k = 0; k < row_nonzeros_[i]; ++k) sum += problem.a(i, cols[k]) * x[cols[k]];
    ax[i] = sum;
  }
}

// d_ = J' np_ for the normal of row `row`
void QpSolver::compute_d(int row) {
  auto d = d_.head(n_);
  const auto j = j_.topLeftCorner(n_, n_);
  const auto np = np_.head(n_);
  if (!sparse_rows_) {
    d.noalias() = j.transpose() * np;
    return;
  }
  d.setZero();
  const int* cols = &nonzero_cols_[static_cast<size_t>(row) * n_];
  for (int k = 0; k < row_nonzeros_[row]; ++k) {
    d.noalias() += np[cols[k]] * j.row(cols[k]).transpose();
  }
}

double QpSolver::load_normal(const QpProblem& problem, const QpActiveConstraint& c) {
  auto np = np_.head(n_);
  if (c.bound == QpBound::kUpper) {
    np = -problem.a.row(c.row).transpose();
    return -problem.ub[c.row];
  }
  np = problem.a.row(c.row).transpose();
  return problem.lb[c.row];
}

// d_ must hold J' np for the constraint's normal; returns false when it depends on the active set
bool QpSolver::add_by_qr(const QpActiveConstraint& c, double rhs, double multiplier) {
  auto d = d_.head(n_);
  const int free = n_ - q_;
  const double free_norm2 = d.tail(free).squaredNorm();
  if (free_norm2 <= kDependenceTol * kDependenceTol * d.squaredNorm()) return false;
  if (free > 1) {
    // one Householder reflection P with P d2 = (beta, 0, ..., 0); J2 <- J2 P keeps J2 orthogonal
    auto d2 = d.tail(free);
    auto essential = reflector_.head(free - 1);
    double tau = 0.0;
    double beta = 0.0;
    d2.makeHouseholder(essential, tau, beta);
    j_.block(0, q_, n_, free).applyHouseholderOnTheRight(essential, tau, work_.data());
    d[q_] = beta;
  }
  r_.col(q_).head(q_ + 1) = d.head(q_ + 1);
  active_[q_] = c;
  u_[q_] = multiplier;
  rhs_[q_] = rhs;
  row_active_[c.row] = 1;
  ++q_;
  return true;
}

void QpSolver::drop(int k) {
  row_active_[active_[k].row] = 0;
  for (int i = k; i + 1 < q_; ++i) {
    active_[i] = active_[i + 1];
    u_[i] = u_[i + 1];
    rhs_[i] = rhs_[i + 1];
    r_.col(i).head(i + 2) = r_.col(i + 1).head(i + 2);
  }
  --q_;
  // R is upper Hessenberg from column k on: rotate rows i, i+1 of R and columns i, i+1 of J
  auto j = j_.topLeftCorner(n_, n_);
  Eigen::JacobiRotation<double> rotation;
  for (int i = k; i < q_; ++i) {
    r_(i, i) = make_rotation(r_(i, i), r_(i + 1, i), rotation);
    r_(i + 1, i) = 0.0;
    if (i + 1 < q_) r_.block(i, i + 1, 2, q_ - i - 1).applyOnTheLeft(0, 1, rotation);
    // applyOnTheRight(p, q, G) combines the columns by G', so pass G' to combine them by G
    j.applyOnTheRight(i, i + 1, rotation.transpose());
  }
}

// the minimiser over the active set as equalities: x = -J2 J2' g + J1 R^-T b and
// u = R^-1 (R^-T b + J1' g)
void QpSolver::solve_on_active_set(const QpProblem& problem) {
  auto j = j_.topLeftCorner(n_, n_);
  auto v = d_.head(n_);
  v.noalias() = j.transpose() * problem.g;
  auto w = dual_.head(q_);
  w = rhs_.head(q_);
  r_.topLeftCorner(q_, q_).triangularView<Eigen::Upper>().transpose().solveInPlace(w);
  auto x = x_.head(n_);
  x.setZero();
  x.noalias() -= j.rightCols(n_ - q_) * v.tail(n_ - q_);
  x.noalias() += j.leftCols(q_) * w;
  auto u = u_.head(q_);
  u = w + v.head(q_);
  r_.topLeftCorner(q_, q_).triangularView<Eigen::Upper>().solveInPlace(u);
}

QpStatus QpSolver::run(const QpProblem& problem, int guess_size) {
  q_ = 0;
  iterations_ = 0;
  n_ = 0;
  m_ = 0;
  if (const QpStatus input = check_input(problem); input != QpStatus::kOptimal) return input;
  reserve(static_cast<int>(problem.h.rows()), static_cast<int>(problem.a.rows()));
  n_ = static_cast<int>(problem.h.rows());
  m_ = static_cast<int>(problem.a.rows());
  const double tol = settings_.feasibility_tol;

  auto row_norm = row_norm_.head(m_);
  row_norm = problem.a.rowwise().norm();
  if (!row_norm.allFinite()) return QpStatus::kInvalidInput;
  sparse_rows_ = false;
  std::fill_n(row_active_.begin(), m_, uint8_t{0});
  for (int i = 0; i < m_; ++i) {
    const double lb = problem.lb[i];
    const double ub = problem.ub[i];
    if (lb > ub || lb == kInf || ub == -kInf) return QpStatus::kInfeasible;
    if (row_norm[i] == 0.0 && (lb > tol || ub < -tol)) return QpStatus::kInfeasible;
  }

  if (const QpStatus chol = factorize(problem); chol != QpStatus::kOptimal) return chol;
  auto j = j_.topLeftCorner(n_, n_);
  auto x = x_.head(n_);
  auto d = d_.head(n_);

  // the start: equalities, then the guess, as an S-pair (minimiser on the set, duals >= 0)
  for (int i = 0; i < m_; ++i) {
    if (problem.lb[i] != problem.ub[i] || row_norm[i] == 0.0) continue;
    const QpActiveConstraint c{i, QpBound::kEquality};
    prepare_updates(problem);
    const double rhs = load_normal(problem, c);
    compute_d(c.row);
    add_by_qr(c, rhs, 0.0);
  }
  const int equalities = q_;
  for (int k = 0; k < guess_size && q_ < n_; ++k) {
    const QpActiveConstraint& c = guess_[k];
    if (c.row < 0 || c.row >= m_ || row_active_[c.row] || row_norm[c.row] == 0.0) continue;
    if (c.bound == QpBound::kEquality) continue;
    const double bound = c.bound == QpBound::kLower ? problem.lb[c.row] : problem.ub[c.row];
    if (!std::isfinite(bound)) continue;
    prepare_updates(problem);
    const double rhs = load_normal(problem, c);
    compute_d(c.row);
    add_by_qr(c, rhs, 0.0);
  }
  if (q_ > 0) {
    solve_on_active_set(problem);
    for (;;) {
      int worst = -1;
      for (int k = equalities; k < q_; ++k) {
        if (u_[k] < 0.0 && (worst < 0 || u_[k] < u_[worst])) worst = k;
      }
      if (worst < 0) break;
      if (iterations_ >= settings_.max_iterations) return QpStatus::kMaxIterations;
      ++iterations_;
      drop(worst);
      solve_on_active_set(problem);
    }
  } else {
    // x = -H^-1 g from the factor alone
    const auto chol = chol_.topLeftCorner(n_, n_).triangularView<Eigen::Lower>();
    x = -problem.g;
    chol.solveInPlace(x);
    chol.transpose().solveInPlace(x);
  }

  auto ax = ax_.head(m_);
  for (;;) {
    // the most violated row, measured as a distance in x
    compute_ax(problem);
    int p = -1;
    QpBound side = QpBound::kLower;
    double worst = tol;
    for (int i = 0; i < m_; ++i) {
      if (row_active_[i] || row_norm[i] == 0.0) continue;
      const double below = (problem.lb[i] - ax[i]) / row_norm[i];
      const double above = (ax[i] - problem.ub[i]) / row_norm[i];
      if (below > worst) {
        worst = below;
        p = i;
        side = QpBound::kLower;
      } else if (above > worst) {
        worst = above;
        p = i;
        side = QpBound::kUpper;
      }
    }
    if (p < 0) break;

    const QpActiveConstraint c{p, side};
    prepare_updates(problem);
    const double rhs = load_normal(problem, c);
    const auto np = np_.head(n_);
    double u_p = 0.0;
    for (;;) {
      if (iterations_ >= settings_.max_iterations) return QpStatus::kMaxIterations;
      ++iterations_;
      compute_d(p);
      auto z = z_.head(n_);
      z.noalias() = j.rightCols(n_ - q_) * d.tail(n_ - q_);
      auto dual = dual_.head(q_);
      dual = d.head(q_);
      r_.topLeftCorner(q_, q_).triangularView<Eigen::Upper>().solveInPlace(dual);

      // partial step: the largest dual step keeping the active inequalities' multipliers >= 0
      double t_dual = kInf;
      int blocking = -1;
      for (int k = equalities; k < q_; ++k) {
        if (dual[k] <= 0.0) continue;
        const double ratio = std::max(0.0, u_[k]) / dual[k];
        if (ratio < t_dual) {
          t_dual = ratio;
          blocking = k;
        }
      }
      // full step: the primal step that makes row p active
      const double free_norm2 = d.tail(n_ - q_).squaredNorm();
      const bool independent = free_norm2 > kDependenceTol * kDependenceTol * d.squaredNorm();
      const double t_primal = independent ? std::max(0.0, rhs - np.dot(x)) / free_norm2 : kInf;
      if (t_dual == kInf && t_primal == kInf) return QpStatus::kInfeasible;

      const double t = std::min(t_dual, t_primal);
      if (independent) x.noalias() += t * z;
      u_.head(q_) -= t * dual;
      u_p += t;
      if (t_primal <= t_dual) {
        add_by_qr(c, rhs, u_p);
        break;
      }
      drop(blocking);
    }
  }
  if (q_ > 0) solve_on_active_set(problem);  // removes the drift of the incremental steps
  return QpStatus::kOptimal;
}

const QpResult& QpSolver::finish(QpStatus status) {
  auto y = y_.head(m_);
  y.setZero();
  for (int k = 0; k < q_; ++k) {
    y[active_[k].row] = active_[k].bound == QpBound::kUpper ? -u_[k] : u_[k];
  }
  if (status == QpStatus::kOptimal) {
    previous_n_ = n_;
    previous_m_ = m_;
  } else {
    previous_n_ = -1;
    previous_m_ = -1;
  }
  result_.status = status;
  result_.iterations = iterations_;
  result_.active_set_size = q_;
  // Eigen's documented way to point a Map at other storage
  new (&result_.x) Eigen::Map<const Eigen::VectorXd>(x_.data(), n_);
  new (&result_.multipliers) Eigen::Map<const Eigen::VectorXd>(y_.data(), m_);
  return result_;
}

const char* to_string(QpStatus status) {
  switch (status) {
    case QpStatus::kOptimal:
      return "optimal";
    case QpStatus::kInfeasible:
      return "infeasible";
    case QpStatus::kMaxIterations:
      return "max_iterations";
    case QpStatus::kNotPositiveDefinite:
      return "not_positive_definite";
    case QpStatus::kInvalidInput:
      return "invalid_input";
  }
  return "unknown";
}

}  // namespace quadnav::controller
