"""Per-body consistency certificate, repair and retraction for `ParameterEstimate`, with
few numpy calls (docs/math.md section 9; timings: docs/benchmarks_analysis.md section 1)."""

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
    """Indices of the symmetric (k, 4, 4) matrices not positive definite (one batched Cholesky)."""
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
    """Lower Cholesky factors of symmetric (k, 4, 4) matrices, NaN where not positive definite."""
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
    """`make_consistent` on one body, bit for bit: Sigma_c's one eigenvalue <= floor lifted to
    `lift` (I + d (1 - u u^T)). J: Sigma from the batched `pseudo_inertia`. None where
    make_consistent takes another way (m <= 0, not finite, no or two low eigenvalues, u unsure)."""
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
    """numpy's Cholesky, inverse and eigvalsh kernels (failures come back as NaN/inf)."""
    if _eigvalsh_kernel is None:
        return factors, np.linalg.inv, np.linalg.eigvalsh
    return _cholesky_nan, _inv_kernel, _eigvalsh_kernel


@np.errstate(invalid="ignore")  # the kernel flags a failed factor as invalid (decorated:
def _cholesky_nan(a: np.ndarray) -> np.ndarray:  # 0.5 us less a call than a with-block)
    return _cholesky_kernel(a)


def direction(S, lam: float) -> tuple | None:
    """Unit eigenvector of the symmetric 3 x 3 S for its simple eigenvalue lam (the longest cross
    product of two rows of S - lam 1); None where lam is close to another eigenvalue."""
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


def held(body: list, h0: tuple, floor: float, keep: float) -> list | None:
    """The body if certified, else h0 + s (h - h0), s = keep s*, s* the root of the concave
    q(s) = m - h(s)^T W^-1 h(s), W = Sigma - f 1 (docs/math.md section 9). None where W is not
    positive definite or q(0) <= 0."""
    m, hx, hy, hz, ixx, ixy, iyy, ixz, iyz, izz = body
    t = 0.5 * (ixx + iyy + izz) - floor
    d0 = t - ixx  # W's Cholesky factor, row by row
    if not d0 > 0.0:
        return None
    l00 = math.sqrt(d0)
    l10, l20 = -ixy / l00, -ixz / l00
    d1 = t - iyy - l10 * l10
    if not d1 > 0.0:
        return None
    l11 = math.sqrt(d1)
    l21 = (-iyz - l20 * l10) / l11
    d2 = t - izz - l20 * l20 - l21 * l21
    if not d2 > 0.0:
        return None
    l22 = math.sqrt(d2)
    ax, ay, az = h0  # a = L^-1 h0, b = L^-1 (h - h0): h(s)^T W^-1 h(s) = |a + s b|^2
    bx, by, bz = hx - ax, hy - ay, hz - az
    ax /= l00
    ay = (ay - l10 * ax) / l11
    az = (az - l20 * ax - l21 * ay) / l22
    bx /= l00
    by = (by - l10 * bx) / l11
    bz = (bz - l20 * bx - l21 * by) / l22
    q0 = m - (ax * ax + ay * ay + az * az)
    q1 = -2.0 * (ax * bx + ay * by + az * bz)  # q(s) = q0 + q1 s - q2 s^2
    q2 = bx * bx + by * by + bz * bz
    if q0 + q1 - q2 > 0.0:  # q(1): certified as it is
        return body
    if not q0 > 0.0:
        return None
    root = math.sqrt(q1 * q1 + 4.0 * q0 * q2)  # q(1) <= 0 < q0: q2 > 0, a root in (0, 1]
    s = keep * (2.0 * q0 / (root - q1) if q1 < 0.0 else (q1 + root) / (2.0 * q2))
    h0x, h0y, h0z = h0
    return [m, h0x + s * (hx - h0x), h0y + s * (hy - h0y), h0z + s * (hz - h0z),
            ixx, ixy, iyy, ixz, iyz, izz]


def clip(body: list, lower: list, upper: list) -> list:
    """The body into its box (as np.maximum then np.minimum)."""
    out = []
    for x, lo, hi in zip(body, lower, upper):
        x = lo if x < lo else x
        out.append(hi if x > hi else x)
    return out


