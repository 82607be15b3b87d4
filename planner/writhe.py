"""Gaussian linking integral of straight segment pairs and the writhe matrix T.

Klenin & Langowski, Biopolymers 54:307 (2000). For segment 1 = (p1, p2), segment 2 = (p3, p4)
and r_ij = p_j - p_i::

    n1 = unit(r13 x r14), n2 = unit(r14 x r24), n3 = unit(r24 x r23), n4 = unit(r23 x r13)
    Omega* = asin(n1.n2) + asin(n2.n3) + asin(n3.n4) + asin(n4.n1)
    GLI    = sign((r34 x r12) . r13) * Omega* / (4 pi)

Degenerate pairs (touching, collinear or coplanar segments, where a normal or the sign's triple
product vanishes) give exactly 0: two segments in one plane have zero Gauss integral.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

_EPS = 1e-12  # relative tolerance for vanishing cross and triple products


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    out = np.empty_like(a)
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def gli(p1: npt.ArrayLike, p2: npt.ArrayLike, p3: npt.ArrayLike, p4: npt.ArrayLike, *,
        signed: bool = False) -> npt.NDArray[np.float64]:
    """Gaussian linking integral of segments (p1, p2) and (p3, p4), vectorised over pairs.

    Args:
        p1, p2: (..., 3) endpoints of the first segments [any length unit].
        p3, p4: (..., 3) endpoints of the second segments, broadcastable against p1.
        signed: return the signed GLI in [-1/2, 1/2]; otherwise |GLI| in [0, 1/2].

    Returns:
        (...,) float64 linking integral; 0 for degenerate pairs, never NaN.
    """
    p1, p2, p3, p4 = np.broadcast_arrays(*(np.asarray(p, dtype=np.float64) for p in (p1, p2, p3, p4)))
    r13, r14, r23, r24 = p3 - p1, p4 - p1, p3 - p2, p4 - p2
    normals = [_cross(r13, r14), _cross(r14, r24), _cross(r24, r23), _cross(r23, r13)]
    scale = np.maximum.reduce([_dot(r, r) for r in (r13, r14, r23, r24)])
    degenerate = np.zeros(scale.shape, bool)
    units = []
    for n in normals:
        norm = np.sqrt(_dot(n, n))
        degenerate |= ~(norm > _EPS * scale)
        units.append(n / np.where(norm > 0, norm, 1.0)[..., None])
    omega = np.zeros(scale.shape)
    for a, b in zip(units, units[1:] + units[:1], strict=True):
        omega += np.arcsin(np.clip(_dot(a, b), -1.0, 1.0))
    r12, r34 = p2 - p1, p4 - p3
    triple = _dot(_cross(r34, r12), r13)
    lengths = np.sqrt(_dot(r34, r34) * _dot(r12, r12) * _dot(r13, r13))
    degenerate |= ~(np.abs(triple) > _EPS * lengths)
    value = omega / (4.0 * np.pi)
    value = value * np.sign(triple) if signed else np.abs(value)
    return np.where(degenerate | ~np.isfinite(value), 0.0, value)


def writhe_matrix(segments: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """Unsigned writhe matrix T of n 3-D segments, upper triangle only.

    Args:
        segments: (n, 2, 3) segment endpoints [m].

    Returns:
        (n, n) float64 with T[i, j] = |GLI(i, j)| for i < j and 0 on and below the diagonal
        (T is symmetric; its lower half is left out).
    """
    seg = np.asarray(segments, dtype=np.float64)
    if seg.ndim != 3 or seg.shape[1:] != (2, 3):
        raise ValueError(f"segments must have shape (n, 2, 3), got {seg.shape}")
    n = seg.shape[0]
    out = np.zeros((n, n))
    if n < 2:
        return out
    i, j = np.triu_indices(n, k=1)
    out[i, j] = gli(seg[i, 0], seg[i, 1], seg[j, 0], seg[j, 1])
    return out
