// The generalized-alpha residuals of Eq. (13) on every interval, for Euclidean
// coordinates (ffplanner/transcription/rows_scheme.py, SchemeRows.ga_residual): the same
// products and differences in the same order as the numpy expressions there, so the
// residuals are the same to the last bit.
#include "kernels.hpp"

#include <algorithm>
#include <stdexcept>
#include <string>

namespace ffp {

void ga_residual(CRef<RowMat> X, long nv, long oq, long ov, long oqdd, long oa, CRef<RowMat> C,
                 double alpha_m, double alpha_f, Ref<Eigen::VectorXd> out) {
  const long N = X.rows();
  const long last = std::max({oq, ov, oqdd, oa}) + nv;
  if (N < 2 || C.rows() != N - 1 || C.cols() != 5 || out.size() != (N - 1) * 3 * nv ||
      last > X.cols() || std::min({oq, ov, oqdd, oa}) < 0) {
    throw std::invalid_argument("ga_residual: expected X (N, nxs) with the four blocks inside, C (N - 1, 5) "
                                "and out ((N - 1) * 3 * nv); got N = " + std::to_string(N) +
                                ", C (" + std::to_string(C.rows()) + ", " + std::to_string(C.cols()) +
                                "), out " + std::to_string(out.size()));
  }
  const double am1 = 1 - alpha_m, af1 = 1 - alpha_f;
  for (long k = 0; k + 1 < N; ++k) {
    const double *x0 = X.row(k).data(), *x1 = X.row(k + 1).data();
    // (1 - gamma) h, gamma h, h, (1/2 - beta) h^2, beta h^2 of interval k
    const double va0 = C(k, 0), va1 = C(k, 1), qv0 = C(k, 2), qa0 = C(k, 3), qa1 = C(k, 4);
    double *rv = out.data() + k * 3 * nv, *rq = rv + nv, *ra = rq + nv;
    for (long i = 0; i < nv; ++i) {
      rv[i] = ((x1[ov + i] - x0[ov + i]) - va0 * x0[oa + i]) - va1 * x1[oa + i];
      rq[i] = (((x1[oq + i] - x0[oq + i]) - qv0 * x0[ov + i]) - qa0 * x0[oa + i]) - qa1 * x1[oa + i];
      ra[i] = ((am1 * x1[oa + i] + alpha_m * x0[oa + i]) - af1 * x1[oqdd + i]) - alpha_f * x0[oqdd + i];
    }
  }
}

}  // namespace ffp
