// Band LU with partial pivoting and its solves (ffplanner/solvers/band_lu.py).
#include "kernels.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace ffp {

// LAPACK's unblocked band LU with partial pivoting (dgbtf2, what dgbtrf runs for kl < 32),
// in place on AB (ldab, n) in LAPACK's band storage (A(i, j) at AB(kl + ku + i - j, j),
// ldab >= 2 kl + ku + 1): the same pivots and factors, without a BLAS call per column
// (the calls cost more than the arithmetic on these bands), and skipping the zeros inside
// the band (the QPs' bases are 80 % zeros there). IPIV (n,) gets the 0-based pivot rows,
// EXT (2 n,) each column's extent for band_solve: EXT[2 j] the number of L multipliers up
// to the last nonzero one, EXT[2 j + 1] the row of the first nonzero of U's column j.
// Returns 0, or j + 1 when column j has no nonzero pivot (LAPACK's info).
long band_lu(Ref<Eigen::MatrixXd> AB, long kl, long ku, Ref<IdxVec> IPIV, Ref<IdxVec> EXT) {
  const long n = AB.cols(), ldab = AB.outerStride(), kv = kl + ku;
  if (kl < 0 || ku < 0 || AB.rows() < 2 * kl + ku + 1)
    throw std::invalid_argument("band_lu: AB has " + std::to_string(AB.rows()) +
                                " rows, expected at least 2 kl + ku + 1");
  if (IPIV.size() != n || EXT.size() != 2 * n)
    throw std::invalid_argument("band_lu: IPIV (n,) and EXT (2 n,) expected");
  double *ab = AB.data();
  long info = 0, ju = 0;
  for (long j = 0; j < n; ++j) {
    if (j + kv < n) std::fill(ab + (j + kv) * ldab, ab + (j + kv) * ldab + kl, 0.0);  // fill-in
    long km = std::min(kl, n - 1 - j);
    double *cj = ab + j * ldab + kv;  // cj[p] = A(j + p, j)
    long jp = 0;
    double best = std::abs(cj[0]);
    for (long p = 1; p <= km; ++p)
      if (std::abs(cj[p]) > best) best = std::abs(cj[p]), jp = p;
    IPIV[j] = j + jp;
    if (cj[jp] == 0.0) {
      if (!info) info = j + 1;
      EXT[2 * j] = 0;
      continue;
    }
    ju = std::max(ju, std::min(j + ku + jp, n - 1));
    if (jp)
      for (long c = j; c <= ju; ++c) std::swap(ab[c * ldab + kv + j - c], ab[c * ldab + kv + j - c + jp]);
    while (km > 0 && cj[km] == 0.0) --km;  // the multipliers up to the last nonzero
    EXT[2 * j] = km;
    if (km > 0) {
      const double r = 1.0 / cj[0];
      for (long p = 1; p <= km; ++p) cj[p] *= r;
      for (long c = j + 1; c <= ju; ++c) {
        double *col = ab + c * ldab + kv + j - c;  // col[p] = A(j + p, c)
        const double f = col[0];
        if (f != 0.0)
          for (long p = 1; p <= km; ++p) col[p] -= cj[p] * f;
      }
    }
  }
  for (long j = 0; j < n; ++j) {  // U's columns: rows j - kv ... j, the first nonzero
    const double *col = ab + j * ldab + kv - j;  // col[i] = U(i, j)
    long i = std::max(0L, j - kv);
    while (i < j && col[i] == 0.0) ++i;
    EXT[2 * j + 1] = i;
  }
  return info;
}

BandFactors band_factors(CRef<Eigen::MatrixXd> AB, long kl, long ku, CRef<IdxVec> IPIV,
                         CRef<IdxVec> EXT, const char *who) {
  const long n = AB.cols();
  if (kl < 0 || ku < 0 || AB.rows() < 2 * kl + ku + 1 || IPIV.size() != n || EXT.size() != 2 * n)
    throw std::invalid_argument(std::string(who) +
                                ": AB (2 kl + ku + 1, n), IPIV (n,), EXT (2 n,) expected");
  return BandFactors{AB.data(), AB.outerStride(), n, kl, ku, IPIV.data(), EXT.data()};
}

void band_solve_vector(const BandFactors &F, double *b, bool trans) {
  const double *ab = F.ab;
  const long n = F.n, ldab = F.ldab, kv = F.kl + F.ku, *ipiv = F.ipiv, *ext = F.ext;
  if (!trans) {
    for (long j = 0; j + 1 < n; ++j) {  // L
      const long l = ipiv[j], lm = ext[2 * j];
      if (l != j) std::swap(b[l], b[j]);
      const double *cj = ab + j * ldab + kv, x = b[j];
      if (x != 0.0)
        for (long p = 1; p <= lm; ++p) b[j + p] -= cj[p] * x;
    }
    for (long j = n - 1; j >= 0; --j) {  // U
      const double *col = ab + j * ldab + kv - j;  // col[i] = U(i, j)
      const double x = (b[j] /= col[j]);
      if (x != 0.0)
        for (long i = ext[2 * j + 1]; i < j; ++i) b[i] -= col[i] * x;
    }
  } else {
    for (long j = 0; j < n; ++j) {  // U^T
      const double *col = ab + j * ldab + kv - j;
      double s = b[j];
      for (long i = ext[2 * j + 1]; i < j; ++i) s -= col[i] * b[i];
      b[j] = s / col[j];
    }
    for (long j = n - 2; j >= 0; --j) {  // L^T
      const long l = ipiv[j], lm = ext[2 * j];
      const double *cj = ab + j * ldab + kv;
      double s = b[j];
      for (long p = 1; p <= lm; ++p) s -= cj[p] * b[j + p];
      b[j] = s;
      if (l != j) std::swap(b[l], b[j]);
    }
  }
}

void band_solve_rows(const BandFactors &F, double *X, long k, bool trans) {
  const double *ab = F.ab;
  const long n = F.n, ldab = F.ldab, kv = F.kl + F.ku, *ipiv = F.ipiv, *ext = F.ext;
  auto row = [&](long i) { return X + i * k; };
  auto swap_rows = [&](long a, long b) {
    if (a != b) std::swap_ranges(row(a), row(a) + k, row(b));
  };
  if (!trans) {
    for (long j = 0; j + 1 < n; ++j) {  // L
      swap_rows(ipiv[j], j);
      const double *cj = ab + j * ldab + kv, *xj = row(j);
      for (long p = 1, lm = ext[2 * j]; p <= lm; ++p) {
        const double f = cj[p];
        if (f == 0.0) continue;
        double *xp = row(j + p);
        for (long c = 0; c < k; ++c) xp[c] -= f * xj[c];
      }
    }
    for (long j = n - 1; j >= 0; --j) {  // U
      const double *col = ab + j * ldab + kv - j;
      double *xj = row(j);
      const double r = 1.0 / col[j];
      for (long c = 0; c < k; ++c) xj[c] *= r;
      for (long i = ext[2 * j + 1]; i < j; ++i) {
        const double f = col[i];
        if (f == 0.0) continue;
        double *xi = row(i);
        for (long c = 0; c < k; ++c) xi[c] -= f * xj[c];
      }
    }
  } else {
    for (long j = 0; j < n; ++j) {  // U^T
      const double *col = ab + j * ldab + kv - j;
      double *xj = row(j);
      for (long i = ext[2 * j + 1]; i < j; ++i) {
        const double f = col[i];
        if (f == 0.0) continue;
        const double *xi = row(i);
        for (long c = 0; c < k; ++c) xj[c] -= f * xi[c];
      }
      const double r = 1.0 / col[j];
      for (long c = 0; c < k; ++c) xj[c] *= r;
    }
    for (long j = n - 2; j >= 0; --j) {  // L^T
      const double *cj = ab + j * ldab + kv;
      double *xj = row(j);
      for (long p = 1, lm = ext[2 * j]; p <= lm; ++p) {
        const double f = cj[p];
        if (f == 0.0) continue;
        const double *xp = row(j + p);
        for (long c = 0; c < k; ++c) xj[c] -= f * xp[c];
      }
      swap_rows(ipiv[j], j);
    }
  }
}

// Solves A X = B (trans false) or A^T X = B with the factors and extents of band_lu, in
// place on B (n, k): one vector directly, several row by row, all at once (the inner loops
// over the right-hand sides are contiguous and vectorize; one pass over the factors).
void band_solve(CRef<Eigen::MatrixXd> AB, long kl, long ku, CRef<IdxVec> IPIV, CRef<IdxVec> EXT,
                Ref<Eigen::MatrixXd> B, bool trans) {
  const BandFactors F = band_factors(AB, kl, ku, IPIV, EXT, "band_solve");
  if (B.rows() != F.n) throw std::invalid_argument("band_solve: B must have n rows");
  if (B.cols() == 1) {
    band_solve_vector(F, B.data(), trans);
    return;
  }
  RowMat X = B;
  band_solve_rows(F, X.data(), X.cols(), trans);
  B = X;
}

}  // namespace ffp
