// The basis QP's reduction and step (ffplanner/solvers/qp_basis.py, BasisQP._solve_basis)
// after the band LU of A_B: the same arithmetic as the Python path in one call, which on
// the serial task's QPs spent more time in numpy's per-call overhead than in arithmetic.
#include "kernels.hpp"

#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

namespace ffp {
namespace {

// A CSC matrix (ncols columns) from its int64 index arrays and values.
struct Csc {
  const long *indptr, *indices;
  const double *data;
  long ncols;
};

Csc csc(CRef<IdxVec> indptr, CRef<IdxVec> indices, CRef<Eigen::VectorXd> data, long ncols,
        const char *name) {
  if (indptr.size() != ncols + 1 || indices.size() != data.size() ||
      indptr[ncols] > data.size())
    throw std::invalid_argument(std::string(name) + ": inconsistent CSC arrays");
  return Csc{indptr.data(), indices.data(), data.data(), ncols};
}

void gemv(const Csc &M, const double *x, double *y) {  // y += M x
  for (long j = 0; j < M.ncols; ++j) {
    const double xj = x[j];
    if (xj == 0.0) continue;
    for (long p = M.indptr[j]; p < M.indptr[j + 1]; ++p) y[M.indices[p]] += M.data[p] * xj;
  }
}

void gemv_t(const Csc &M, const double *x, double *y) {  // y += M^T x
  for (long j = 0; j < M.ncols; ++j) {
    double s = 0.0;
    for (long p = M.indptr[j]; p < M.indptr[j + 1]; ++p) s += M.data[p] * x[M.indices[p]];
    y[j] += s;
  }
}

double max_abs(const Eigen::VectorXd &v) { return v.size() ? v.cwiseAbs().maxCoeff() : 0.0; }

// Hr w = rhs; a singular Hr retried with delta Z^T Z (qp_reduced.solve_reduced).
bool solve_reduced(const RowMat &Hr, const Eigen::VectorXd &rhs, CRef<RowMat> Z,
                   Eigen::VectorXd &w) {
  const long r = rhs.size();
  if (r == 0) {
    w.resize(0);
    return true;
  }
  Eigen::MatrixXd ZtZ;
  for (double delta : {0.0, 1e-10, 1e-8, 1e-6}) {
    Eigen::MatrixXd M = Hr;
    if (delta != 0.0) {
      if (ZtZ.size() == 0) ZtZ = Z.transpose() * Z;
      M += delta * ZtZ;
    }
    Eigen::PartialPivLU<Eigen::MatrixXd> lu(M);
    const Eigen::VectorXd piv = lu.matrixLU().diagonal().cwiseAbs();
    if (!(piv.minCoeff() > 1e-15 * piv.maxCoeff())) continue;
    w = lu.solve(rhs);
    if (w.allFinite()) return true;
  }
  return false;
}

struct Step {
  const BandFactors &F;
  bool flip;
  CRef<RowMat> Z;
  const RowMat &Hr;
  const Csc &H, &A;
  const long *rows, *cols;
  long n, m, r;

  // the particular solution d_p = [A_B^-1 bv; 0] (or from A_B^-1 b already solved)
  Eigen::VectorXd particular(const Eigen::VectorXd &bv, const double *xb) const {
    Eigen::VectorXd dp = Eigen::VectorXd::Zero(n);
    std::vector<double> t(m);
    if (xb) {
      for (long q = 0; q < m; ++q) dp[cols[q]] = xb[q];
      return dp;
    }
    for (long q = 0; q < m; ++q) t[q] = bv[rows[q]];
    band_solve_vector(F, t.data(), flip);
    for (long q = 0; q < m; ++q) dp[cols[q]] = t[q];
    return dp;
  }

  // d = d_p + Z w with Hr w = -Z^T (gv + H d_p); y from A_B^T y_B = -(H d + gv)_B
  bool apply(const Eigen::VectorXd &gv, const Eigen::VectorXd &dp, Eigen::VectorXd &d,
             Eigen::VectorXd &y) const {
    Eigen::VectorXd t = gv;
    gemv(H, dp.data(), t.data());
    const Eigen::VectorXd rhs = -(Z.transpose() * t);
    Eigen::VectorXd w;
    if (!solve_reduced(Hr, rhs, Z, w)) return false;
    d = dp + Z * w;
    t = gv;
    gemv(H, d.data(), t.data());
    std::vector<double> v(m);
    for (long q = 0; q < m; ++q) v[q] = -t[cols[q]];
    band_solve_vector(F, v.data(), !flip);
    y.resize(m);
    for (long q = 0; q < m; ++q) y[rows[q]] = v[q];
    return true;
  }

  // -g - H d - A^T y and b - A d, and the larger of their max norms
  double residuals(const Eigen::VectorXd &g, const Eigen::VectorXd &b, const Eigen::VectorXd &d,
                   const Eigen::VectorXd &y, Eigen::VectorXd &rd, Eigen::VectorXd &rp) const {
    rd = -g;
    Eigen::VectorXd hd = Eigen::VectorXd::Zero(n), aty = Eigen::VectorXd::Zero(n);
    gemv(H, d.data(), hd.data());
    gemv_t(A, y.data(), aty.data());
    rd -= hd + aty;
    rp = b;
    Eigen::VectorXd ad = Eigen::VectorXd::Zero(m);
    gemv(A, d.data(), ad.data());
    rp -= ad;
    return std::max(max_abs(rd), max_abs(rp));
  }
};

}  // namespace

// Z = [-A_B^-1 A_F; I] (n, r) and Hr = Z^T H Z, symmetrized, and xb0 = A_B^-1 b (in the
// band order): the r + 1 right-hand sides [b_B | A_F] (A_F scattered from a_data[sel_f]
// to pos_f, its positions in the Fortran-ordered (m, r + 1) array) in one band solve.
void basis_reduce(CRef<Eigen::MatrixXd> AB, long kl, long ku, CRef<IdxVec> IPIV,
                  CRef<IdxVec> EXT, bool flip, CRef<Eigen::VectorXd> a_data, CRef<IdxVec> sel_f,
                  CRef<IdxVec> pos_f, CRef<Eigen::VectorXd> b, CRef<IdxVec> rows,
                  CRef<IdxVec> cols, CRef<IdxVec> free, CRef<IdxVec> h_indptr,
                  CRef<IdxVec> h_indices, CRef<Eigen::VectorXd> h_data, Ref<Eigen::VectorXd> xb0,
                  Ref<RowMat> Z, Ref<RowMat> Hr) {
  const BandFactors F = band_factors(AB, kl, ku, IPIV, EXT, "basis_reduce");
  const long m = F.n, r = free.size(), n = m + r, k = r + 1;
  if (b.size() != m || rows.size() != m || cols.size() != m || xb0.size() != m ||
      Z.rows() != n || Z.cols() != r || Hr.rows() != r || Hr.cols() != r ||
      sel_f.size() != pos_f.size())
    throw std::invalid_argument("basis_reduce: inconsistent shapes");
  const Csc H = csc(h_indptr, h_indices, h_data, n, "basis_reduce: H");
  RowMat X = RowMat::Zero(m, k);
  for (long q = 0; q < m; ++q) X(q, 0) = b[rows[q]];
  for (long e = 0; e < sel_f.size(); ++e) X(pos_f[e] % m, pos_f[e] / m) = a_data[sel_f[e]];
  band_solve_rows(F, X.data(), k, flip);
  for (long q = 0; q < m; ++q) xb0[q] = X(q, 0);
  Z.setZero();
  for (long q = 0; q < m; ++q) Z.row(cols[q]) = -X.row(q).tail(r);
  for (long f = 0; f < r; ++f) Z(free[f], f) = 1.0;
  RowMat HZ = RowMat::Zero(n, r);
  for (long j = 0; j < n; ++j)
    for (long p = H.indptr[j]; p < H.indptr[j + 1]; ++p) HZ.row(H.indices[p]) += H.data[p] * Z.row(j);
  Hr = Z.transpose() * HZ;
  const RowMat S = 0.5 * (Hr + Hr.transpose());
  Hr = S;
}

// The step d (n) and multipliers y (m) of the basis QP from its reduction (Z, Hr) and
// xb0 = A_B^-1 b (empty: solved here), with one step of iterative refinement when the
// KKT residual exceeds 1e-14 of the data's scale; err = (residual, scale). Returns 0, or
// 1 when the reduced system stays singular (the Python path then hands the QP on).
long basis_apply(CRef<Eigen::MatrixXd> AB, long kl, long ku, CRef<IdxVec> IPIV, CRef<IdxVec> EXT,
                 bool flip, CRef<RowMat> Z, CRef<RowMat> Hr, CRef<IdxVec> h_indptr,
                 CRef<IdxVec> h_indices, CRef<Eigen::VectorXd> h_data, CRef<IdxVec> a_indptr,
                 CRef<IdxVec> a_indices, CRef<Eigen::VectorXd> a_data, CRef<Eigen::VectorXd> g,
                 CRef<Eigen::VectorXd> b, CRef<IdxVec> rows, CRef<IdxVec> cols,
                 CRef<Eigen::VectorXd> xb0, Ref<Eigen::VectorXd> d, Ref<Eigen::VectorXd> y,
                 Ref<Eigen::VectorXd> err) {
  const BandFactors F = band_factors(AB, kl, ku, IPIV, EXT, "basis_apply");
  const long m = F.n, n = Z.rows(), r = Z.cols();
  if (n != m + r || Hr.rows() != r || Hr.cols() != r || g.size() != n || b.size() != m ||
      rows.size() != m || cols.size() != m || (xb0.size() != 0 && xb0.size() != m) ||
      d.size() != n || y.size() != m || err.size() != 2)
    throw std::invalid_argument("basis_apply: inconsistent shapes");
  const Csc H = csc(h_indptr, h_indices, h_data, n, "basis_apply: H");
  const Csc A = csc(a_indptr, a_indices, a_data, n, "basis_apply: A");
  const RowMat hr = Hr;
  const Step st{F, flip, Z, hr, H, A, rows.data(), cols.data(), n, m, r};
  const Eigen::VectorXd gv = g, bv = b;
  Eigen::VectorXd dd, yy, rd, rp;
  if (!st.apply(gv, st.particular(bv, xb0.size() ? xb0.data() : nullptr), dd, yy)) return 1;
  const double scale = std::max({1.0, max_abs(gv), max_abs(bv)});
  double e = st.residuals(gv, bv, dd, yy, rd, rp);
  if (e > 1e-14 * scale) {  // one step of iterative refinement
    Eigen::VectorXd cd, cy;
    if (st.apply(-rd, st.particular(rp, nullptr), cd, cy)) {
      dd += cd;
      yy += cy;
      e = st.residuals(gv, bv, dd, yy, rd, rp);
    }
  }
  d = dd;
  y = yy;
  err[0] = e;
  err[1] = scale;
  return 0;
}

}  // namespace ffp
