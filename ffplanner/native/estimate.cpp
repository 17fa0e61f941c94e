// The per-interval loops of the accuracy estimate (ffplanner/analysis/accuracy.py and
// linearization.py) in compiled code: the matrix exponential of every interval's
// linearization, the running products of the transition matrices and the adjoint sweep
// that charges each interval's defect to the output error at a set of target nodes.
// In Python each was a loop over the intervals whose per-step overhead exceeded the
// arithmetic (10-20 us a step against 1 us of 10 x 10 products).
#include "kernels.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace ffp {
namespace {

// The degree-13 Pade coefficients and the largest 1-norm it needs no scaling for
// (Higham 2005, "The scaling and squaring method for the matrix exponential revisited").
constexpr double B13[14] = {64764752532480000.0, 32382376266240000.0, 7771770303897600.0,
                            1187353796428800.0,  129060195264000.0,   10559470521600.0,
                            670442572800.0,      33522128640.0,       1323241920.0,
                            40840800.0,          960960.0,            16380.0,
                            182.0,               1.0};
constexpr double THETA13 = 5.371920351148152;

void check_stack(const char *name, Eigen::Index rows, Eigen::Index cols, Eigen::Index n) {
  if (n <= 0 || cols != n || rows % n) {
    throw std::invalid_argument(std::string(name) + ": expected a stack of (" +
                                std::to_string(n) + ", " + std::to_string(n) +
                                ") matrices, got (" + std::to_string(rows) + ", " +
                                std::to_string(cols) + ")");
  }
}

}  // namespace

void expm_batch(Ref<RowMat> X) {
  const long n = X.cols();
  check_stack("expm_batch", X.rows(), X.cols(), n);
  const long K = X.rows() / n;
  const Eigen::MatrixXd I = Eigen::MatrixXd::Identity(n, n);
  Eigen::MatrixXd A(n, n), A2(n, n), A4(n, n), A6(n, n), U(n, n), V(n, n), R(n, n);
  for (long k = 0; k < K; ++k) {
    A = X.middleRows(k * n, n);
    if (!A.allFinite()) {
      X.middleRows(k * n, n).setConstant(std::numeric_limits<double>::quiet_NaN());
      continue;
    }
    const double norm = A.cwiseAbs().colwise().sum().maxCoeff();
    const int s = norm > THETA13 ? static_cast<int>(std::ceil(std::log2(norm / THETA13))) : 0;
    A *= std::ldexp(1.0, -s);
    A2.noalias() = A * A;
    A4.noalias() = A2 * A2;
    A6.noalias() = A4 * A2;
    R = B13[13] * A6 + B13[11] * A4 + B13[9] * A2;
    U.noalias() = A6 * R;
    U += B13[7] * A6 + B13[5] * A4 + B13[3] * A2 + B13[1] * I;
    R.noalias() = A * U;
    U = R;
    R = B13[12] * A6 + B13[10] * A4 + B13[8] * A2;
    V.noalias() = A6 * R;
    V += B13[6] * A6 + B13[4] * A4 + B13[2] * A2 + B13[0] * I;
    R = (V - U).partialPivLu().solve(V + U);
    for (int i = 0; i < s; ++i) {
      A.noalias() = R * R;
      R = A;
    }
    X.middleRows(k * n, n) = R;
  }
}

long transition_products(CRef<RowMat> PHI, Ref<RowMat> P, Ref<Eigen::VectorXd> LOG_SCALE) {
  const long n = PHI.cols();
  check_stack("transition_products", PHI.rows(), PHI.cols(), n);
  const long K = PHI.rows() / n;
  if (P.rows() != PHI.rows() || P.cols() != n || LOG_SCALE.size() != K) {
    throw std::invalid_argument("transition_products: P (K n, n) and LOG_SCALE (K) expected");
  }
  Eigen::MatrixXd cur = Eigen::MatrixXd::Identity(n, n), next(n, n);
  double log_scale = 0.0;
  for (long k = 0; k < K; ++k) {
    next.noalias() = PHI.middleRows(k * n, n) * cur;
    const double norm = next.norm();
    if (!(std::isfinite(norm) && norm > 0.0)) return k;
    cur = next / norm;
    log_scale += std::log(norm);
    P.middleRows(k * n, n) = cur;
    LOG_SCALE[k] = log_scale;
  }
  return -1;
}

void adjoint_contributions(CRef<RowMat> PHI, CRef<RowMat> DELTA, CRef<RowMat> JY, long ny,
                           CRef<IdxVec> TARGETS, Ref<RowMat> OUT) {
  const long nx = PHI.cols(), K = DELTA.rows(), T = TARGETS.size(), nv = JY.cols();
  check_stack("adjoint_contributions: PHI", PHI.rows(), PHI.cols(), nx);
  if (PHI.rows() != K * nx || DELTA.cols() != nx || ny <= 0 || JY.rows() != (K + 1) * ny ||
      2 * nv != nx || OUT.rows() != K || OUT.cols() != T * ny) {
    throw std::invalid_argument("adjoint_contributions: expected PHI (K nx, nx), DELTA (K, nx), "
                                "JY ((K + 1) ny, nx / 2) and OUT (K, T ny)");
  }
  for (long i = 0; i < T; ++i) {
    if (TARGETS[i] < 1 || TARGETS[i] > K) {
      throw std::invalid_argument("adjoint_contributions: target nodes must lie in 1 .. K");
    }
  }
  RowMat lam = RowMat::Zero(T * ny, nx), next(T * ny, nx);
  for (long k = K - 1; k >= 0; --k) {
    // the targets at node k + 1 start their adjoint there: e_{k+1} gets delta_k directly
    for (long i = 0; i < T; ++i) {
      if (TARGETS[i] == k + 1) lam.block(i * ny, 0, ny, nv) = JY.middleRows((k + 1) * ny, ny);
    }
    OUT.row(k) = (lam * DELTA.row(k).transpose()).transpose();
    next.noalias() = lam * PHI.middleRows(k * nx, nx);
    lam.swap(next);
  }
}

}  // namespace ffp
