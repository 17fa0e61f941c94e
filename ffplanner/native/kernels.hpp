// The linear-algebra kernels of ffplanner's QPs and accuracy estimate in compiled code (band.cpp,
// basis.cpp, estimate.cpp), registered with the node loop's module (nodes.cpp). Eigen only.
#pragma once

#include <Eigen/Dense>

namespace ffp {

using RowMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using IdxVec = Eigen::Matrix<long, Eigen::Dynamic, 1>;
template <class T> using Ref = Eigen::Ref<T>;
template <class T> using CRef = const Eigen::Ref<const T> &;

// The factors of band_lu: LAPACK's band storage (ldab, n), 0-based pivots, the extents.
struct BandFactors {
  const double *ab;
  long ldab, n, kl, ku;
  const long *ipiv, *ext;
};

BandFactors band_factors(CRef<Eigen::MatrixXd> AB, long kl, long ku, CRef<IdxVec> IPIV,
                         CRef<IdxVec> EXT, const char *who);
// x <- A^-1 x (A^-T x with trans) for one vector x (n,)
void band_solve_vector(const BandFactors &F, double *x, bool trans);
// X <- A^-1 X (A^-T X) for X (n, k) row-major, all k right-hand sides per row
void band_solve_rows(const BandFactors &F, double *X, long k, bool trans);

long band_lu(Ref<Eigen::MatrixXd> AB, long kl, long ku, Ref<IdxVec> IPIV, Ref<IdxVec> EXT);
void band_solve(CRef<Eigen::MatrixXd> AB, long kl, long ku, CRef<IdxVec> IPIV, CRef<IdxVec> EXT,
                Ref<Eigen::MatrixXd> B, bool trans);

void basis_reduce(CRef<Eigen::MatrixXd> AB, long kl, long ku, CRef<IdxVec> IPIV,
                  CRef<IdxVec> EXT, bool flip, CRef<Eigen::VectorXd> a_data, CRef<IdxVec> sel_f,
                  CRef<IdxVec> pos_f, CRef<Eigen::VectorXd> b, CRef<IdxVec> rows,
                  CRef<IdxVec> cols, CRef<IdxVec> free, CRef<IdxVec> h_indptr,
                  CRef<IdxVec> h_indices, CRef<Eigen::VectorXd> h_data, Ref<Eigen::VectorXd> xb0,
                  Ref<RowMat> Z, Ref<RowMat> Hr);

long basis_apply(CRef<Eigen::MatrixXd> AB, long kl, long ku, CRef<IdxVec> IPIV, CRef<IdxVec> EXT,
                 bool flip, CRef<RowMat> Z, CRef<RowMat> Hr, CRef<IdxVec> h_indptr,
                 CRef<IdxVec> h_indices, CRef<Eigen::VectorXd> h_data, CRef<IdxVec> a_indptr,
                 CRef<IdxVec> a_indices, CRef<Eigen::VectorXd> a_data, CRef<Eigen::VectorXd> g,
                 CRef<Eigen::VectorXd> b, CRef<IdxVec> rows, CRef<IdxVec> cols,
                 CRef<Eigen::VectorXd> xb0, Ref<Eigen::VectorXd> d, Ref<Eigen::VectorXd> y,
                 Ref<Eigen::VectorXd> err);

// the generalized-alpha residuals (N - 1, 3, nv) of the Euclidean blocks of X (N, nxs) at
// offsets oq, ov, oqdd, oa; C (N - 1, 5) their coefficients per interval (scheme.cpp)
void ga_residual(CRef<RowMat> X, long nv, long oq, long ov, long oqdd, long oa, CRef<RowMat> C,
                 double alpha_m, double alpha_f, Ref<Eigen::VectorXd> out);

// The accuracy estimate's per-interval loops (estimate.cpp). exp(X_k) in place for a stack
// X (K n, n) (all-NaN for a non-finite matrix);
void expm_batch(Ref<RowMat> X);
// the products PHI_k ... PHI_0, each normalized to Frobenius norm 1 with the running log
// of the norms aside, into P (K n, n) and LOG_SCALE (K): -1, or the first k whose product
// is not finite;
long transition_products(CRef<RowMat> PHI, Ref<RowMat> P, Ref<Eigen::VectorXd> LOG_SCALE);
// the adjoint sweep of accuracy._contributions: OUT (K, T ny) from PHI (K nx, nx), the
// defects DELTA (K, nx), the output Jacobians JY ((K + 1) ny, nx / 2) and target nodes.
void adjoint_contributions(CRef<RowMat> PHI, CRef<RowMat> DELTA, CRef<RowMat> JY, long ny,
                           CRef<IdxVec> TARGETS, Ref<RowMat> OUT);

}  // namespace ffp
