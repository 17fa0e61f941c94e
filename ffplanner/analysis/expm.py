"""The matrix exponential of a stack of small matrices in a few batched numpy calls.

Why: the accuracy estimate discretizes the linearization on every interval of a plan
(:func:`ffplanner.analysis.linearization.discretize`), thousands of 10 × 10 to 70 × 70
matrices. SciPy's ``expm`` picks its Padé degree and scaling matrix by matrix, in
Python; on 1600 intervals of the serial task that took 70 ms, more than the SQP's four
iterations. Here every matrix gets the degree-13 Padé approximant with the scaling of
Higham (2005), "The scaling and squaring method for the matrix exponential revisited"
(SIAM J. Matrix Anal. Appl. 26(4), Algorithm 2.3), computed for the whole stack at once;
the squarings are done per group of matrices with the same scaling. The lower degrees
that Algorithm 2.3 takes for small norms save flops but need per-matrix branches; the
degree-13 approximant is as accurate for them (backward error below the unit roundoff
for ``‖A‖₁ ≤ θ₁₃``). The compiled kernel (``ffplanner/native/estimate.cpp``) does the
same per matrix; the numpy path is for installs without the extension.
"""

from __future__ import annotations

import numpy as np

from ffplanner import native

#: the coefficients of the degree-13 Padé approximant (Higham 2005, Table 10.4)
_B = (
    64764752532480000.0,
    32382376266240000.0,
    7771770303897600.0,
    1187353796428800.0,
    129060195264000.0,
    10559470521600.0,
    670442572800.0,
    33522128640.0,
    1323241920.0,
    40840800.0,
    960960.0,
    16380.0,
    182.0,
    1.0,
)
#: the largest 1-norm for which the degree-13 approximant needs no scaling
THETA_13 = 5.371920351148152


def expm(A: np.ndarray) -> np.ndarray:
    """``exp(A_k)`` for every matrix of ``A`` (K, n, n) or of one matrix (n, n); a
    matrix with non-finite entries gives all-NaN."""
    A = np.asarray(A, dtype=float)
    if A.ndim == 2:
        return expm(A[None])[0]
    if A.ndim != 3 or A.shape[1] != A.shape[2]:
        raise ValueError(f"expected square matrices (K, n, n), got shape {A.shape}")
    if native.available() and A.size:
        return native.expm_batch(A)
    return expm_numpy(A)


def expm_numpy(A: np.ndarray) -> np.ndarray:
    """:func:`expm` of a stack (K, n, n) by numpy's batched products alone."""
    K, n, _ = A.shape
    out = np.full_like(A, np.nan)
    finite = np.isfinite(A).all(axis=(1, 2))
    if not finite.any():
        return out
    X = A[finite]
    norm = np.abs(X).sum(axis=1).max(axis=1)  # the 1-norm: the largest column sum
    with np.errstate(divide="ignore"):
        s = np.ceil(np.log2(norm / THETA_13))
    s = np.where(norm > THETA_13, s, 0.0).astype(np.int64)
    X = X / np.ldexp(1.0, s)[:, None, None]
    eye = np.eye(n)
    b = _B
    X2 = X @ X
    X4 = X2 @ X2
    X6 = X4 @ X2
    U = X @ (X6 @ (b[13] * X6 + b[11] * X4 + b[9] * X2) + b[7] * X6 + b[5] * X4 + b[3] * X2 + b[1] * eye)
    V = X6 @ (b[12] * X6 + b[10] * X4 + b[8] * X2) + b[6] * X6 + b[4] * X4 + b[2] * X2 + b[0] * eye
    R = np.linalg.solve(V - U, V + U)
    # undo the scaling: matrices with the same s squared together
    for sq in np.unique(s[s > 0]):
        idx = np.flatnonzero(s == sq)
        P = R[idx]
        for _ in range(int(sq)):
            P = P @ P
        R[idx] = P
    out[finite] = R
    return out
