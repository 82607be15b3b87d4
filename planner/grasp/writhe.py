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
_CHUNK = 4096  # pairs per vectorised batch in writhe_matrix


F64 = npt.NDArray[np.float64]
Vec = tuple[F64, F64, F64]  # x, y, z components, each (...,)


def _sub(a: Vec, b: Vec) -> Vec:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def _cross(a: Vec, b: Vec) -> Vec:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _dot(a: Vec, b: Vec) -> F64:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _gli(p1: Vec, p2: Vec, p3: Vec, p4: Vec, signed: bool) -> F64:
    r13, r14, r23, r24 = _sub(p3, p1), _sub(p4, p1), _sub(p3, p2), _sub(p4, p2)
    scale = np.maximum(np.maximum(_dot(r13, r13), _dot(r14, r14)),
                       np.maximum(_dot(r23, r23), _dot(r24, r24)))
    r12, r34 = _sub(p2, p1), _sub(p4, p3)
    triple = _dot(_cross(r34, r12), r13)
    degenerate = ~(np.abs(triple) > _EPS * np.sqrt(_dot(r34, r34) * _dot(r12, r12)
                                                    * _dot(r13, r13)))
    units = []
    for n in (_cross(r13, r14), _cross(r14, r24), _cross(r24, r23), _cross(r23, r13)):
        norm = np.sqrt(_dot(n, n))
        small = ~(norm > _EPS * scale)
        degenerate |= small
        inv = 1.0 / np.where(small, 1.0, norm)
        units.append((n[0] * inv, n[1] * inv, n[2] * inv))
    omega = np.zeros(triple.shape)
    for a, b in zip(units, units[1:] + units[:1], strict=True):
        omega += np.arcsin(np.clip(_dot(a, b), -1.0, 1.0))
    value = omega * (1.0 / (4.0 * np.pi))
    value = value * np.sign(triple) if signed else np.abs(value)
    return np.where(degenerate | ~np.isfinite(value), 0.0, value)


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
    pts = np.broadcast_arrays(*(np.asarray(p, dtype=np.float64) for p in (p1, p2, p3, p4)))
    c1, c2, c3, c4 = ((p[..., 0], p[..., 1], p[..., 2]) for p in pts)
    return _gli(c1, c2, c3, c4, signed=signed)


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
    a, b = seg[:, 0].T.copy(), seg[:, 1].T.copy()  # (3, n) components, contiguous

    def take(c: np.ndarray, idx: np.ndarray) -> Vec:
        return (c[0][idx], c[1][idx], c[2][idx])

    values = np.empty(i.size)
    for s in range(0, i.size, _CHUNK):  # chunks keep the ~60 temporaries in cache
        ii, jj = i[s:s + _CHUNK], j[s:s + _CHUNK]
        values[s:s + _CHUNK] = _gli(take(a, ii), take(b, ii), take(a, jj), take(b, jj), False)
    out[i, j] = values
    return out
