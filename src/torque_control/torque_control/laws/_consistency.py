"""The consistency certificate's per-body work with fewer numpy calls, for
`ParameterEstimate`.

A body pi_b = (m, hx, hy, hz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz) is certified when its
pseudo-inertia in the mass-first order minus the margin, [[m, h^T], [h, Sigma - f 1]]
(Sigma = 1/2 tr(I) 1 - I), is positive definite. `refused` says which bodies fail, from one
batched LAPACK call; `repair` is `make_consistent` on one body in scalar arithmetic, with the
same products and the same LAPACK eigenvalues, so its numbers are make_consistent's to the
last bit. That matters: where a line search leaves a body at the margin, whether its
previous value passes the certificate is decided by rounding, and a different rounding
anywhere upstream changes the run (B = J(end) - J(start) rewritten as J(end - start) in
`_towards` moved the payload run's first-period RMS from 0.24 to 0.32 rad). numpy's
per-call overhead on a 3 x 3 or 4 x 4 (3-8 us a call, most of it the np.linalg wrapper
around the kernel) was most of a repair step's time.
"""

from __future__ import annotations

import math

import numpy as np

try:  # numpy's batched kernels: a failed factor comes back as NaN, no exception
    from numpy.linalg._umath_linalg import cholesky_lo as _cholesky_kernel
    from numpy.linalg._umath_linalg import eigvalsh_lo as _eigvalsh_kernel
    from numpy.linalg._umath_linalg import inv as _inv_kernel
except ImportError:  # (private module: np.linalg's functions instead)
    _cholesky_kernel = _eigvalsh_kernel = _inv_kernel = None


def refused(matrices: np.ndarray) -> list[int]:
    """Indices of the symmetric (k, 4, 4) matrices that are not positive definite: one
    batched Cholesky factorization (np.linalg.cholesky raises without saying which)."""
    if _cholesky_kernel is None:
        try:
            np.linalg.cholesky(matrices)
            return []
        except np.linalg.LinAlgError:
            return [k for k in range(len(matrices)) if not positive_definite(matrices[k])]
    last = factors(matrices)[:, 3, 3]
    total = float(last.sum())
    if total == total:  # no NaN: every factor exists (one reduction, not isnan + any)
        return []
    return [k for k, x in enumerate(last.tolist()) if x != x]


def factors(matrices: np.ndarray) -> np.ndarray:
    """The lower Cholesky factors of the symmetric (k, 4, 4) matrices, NaN for those not
    positive definite (LAPACK's, as np.linalg.cholesky's)."""
    if _cholesky_kernel is None:
        out = np.full_like(matrices, np.nan)
        for k in range(len(matrices)):
            if positive_definite(matrices[k]):
                out[k] = np.linalg.cholesky(matrices[k])
        return out
    return _cholesky_nan(matrices)


def positive_definite(matrix: np.ndarray) -> bool:
    try:
        np.linalg.cholesky(matrix)
    except np.linalg.LinAlgError:
        return False
    return True


def repair(body: list, J: list, floor: float, lift: float) -> list | None:
    """`make_consistent` on one body: Sigma_c = Sigma - h h^T / m's one eigenvalue <= floor
    raised to `lift` (I + d (1 - u u^T), u its unit eigenvector, d = lift - lambda_min; m
    and h kept). J: the upper-left 3 x 3 (Sigma) of the body's `pseudo_inertia` from the
    batched product. None where make_consistent takes another way: m <= 0 or not finite,
    no eigenvalue <= floor, two, or u not well defined."""
    m, hx, hy, hz = body[:4]
    if not m > 0.0:
        return None
    h = (hx, hy, hz)
    S = [[J[i][j] - h[i] * h[j] / m for j in range(3)] for i in range(3)]
    lam0, lam1, _ = _eigenvalues(S)
    if not lam0 <= floor or lam1 <= floor:  # (NaN: not <=)
        return None
    u = direction(S, lam0)
    if u is None:
        return None
    ux, uy, uz = u
    d = lift - lam0
    ixx, ixy, iyy, ixz, iyz, izz = body[4:]
    return [m, hx, hy, hz, ixx + d * (1.0 - ux * ux), ixy + d * (-ux * uy),
            iyy + d * (1.0 - uy * uy), ixz + d * (-ux * uz), iyz + d * (-uy * uz),
            izz + d * (1.0 - uz * uz)]


def _eigenvalues(S: list) -> list:
    """Ascending, of the symmetric 3 x 3 S (LAPACK's kernel, as np.linalg.eigvalsh's)."""
    return kernels()[2](np.array(S)).tolist()


def kernels() -> tuple:
    """numpy's Cholesky, inverse and eigvalsh kernels (the np.linalg wrappers' without
    their checks; a failed factor or inverse comes back as NaN/inf, no exception)."""
    if _eigvalsh_kernel is None:
        return factors, np.linalg.inv, np.linalg.eigvalsh
    return _cholesky_nan, _inv_kernel, _eigvalsh_kernel


def _cholesky_nan(a: np.ndarray) -> np.ndarray:
    with np.errstate(invalid="ignore"):  # the kernel flags a failed factor as invalid
        return _cholesky_kernel(a)


def direction(S, lam: float) -> tuple | None:
    """The unit eigenvector of the symmetric 3 x 3 S (nested rows) for its simple
    eigenvalue lam: the longest cross product of two rows of S - lam 1 (scalar arithmetic:
    a fifth of a batched numpy eigh on one body). None where all three are too short to
    trust (lam close to another eigenvalue)."""
    (a, b, c), (_, d, e), (_, _, f) = S
    a, d, f = a - lam, d - lam, f - lam
    best, norm2 = None, 0.0
    for x, y in (((a, b, c), (b, d, e)), ((a, b, c), (c, e, f)), ((b, d, e), (c, e, f))):
        w = (x[1] * y[2] - x[2] * y[1], x[2] * y[0] - x[0] * y[2], x[0] * y[1] - x[1] * y[0])
        n2 = w[0] * w[0] + w[1] * w[1] + w[2] * w[2]
        if n2 > norm2:
            best, norm2 = w, n2
    scale = a * a + d * d + f * f + 2.0 * (b * b + c * c + e * e)  # ||S - lam 1||_F^2
    if best is None or norm2 <= 1e-12 * scale * scale:
        return None
    inv = 1.0 / math.sqrt(norm2)
    return best[0] * inv, best[1] * inv, best[2] * inv


def certified(body: list, floor: float) -> bool | None:
    """The body's certificate by the Cholesky factor of [[m, h^T], [h, Sigma - f 1]] in
    scalar arithmetic; None where a pivot is within 1e-12 of its terms of zero (or not
    finite): only there could LAPACK's factor of the batched product decide otherwise (both
    are backward stable to ~1e-15 of the entries)."""
    m, hx, hy, hz, ixx, ixy, iyy, ixz, iyz, izz = body
    if not m > 0.0:
        return None
    t = 0.5 * (ixx + iyy + izz)
    l00 = math.sqrt(m)
    l10, l20, l30 = hx / l00, hy / l00, hz / l00
    d = _pivot(t - ixx - floor, (l10,))
    if d is None or d < 0.0:
        return None if d is None else False
    l11 = math.sqrt(d)
    l21, l31 = (-ixy - l20 * l10) / l11, (-ixz - l30 * l10) / l11
    d = _pivot(t - iyy - floor, (l20, l21))
    if d is None or d < 0.0:
        return None if d is None else False
    l22 = math.sqrt(d)
    d = _pivot(t - izz - floor, (l30, l31, (-iyz - l30 * l20 - l31 * l21) / l22))
    return None if d is None else d > 0.0


def _pivot(a: float, row: tuple) -> float | None:
    """a - sum(row^2), None if within 1e-12 of its terms of zero or not finite."""
    squares = 0.0
    for x in row:
        squares += x * x
    d = a - squares
    return d if abs(d) > 1e-12 * (abs(a) + squares) else None


def clip(body: list, lower: list, upper: list) -> list:
    """The body into its box (as np.maximum then np.minimum)."""
    out = []
    for x, lo, hi in zip(body, lower, upper):
        x = lo if x < lo else x
        out.append(hi if x > hi else x)
    return out


