"""Gaussian linking integral and writhe matrix: analytic cases, quadrature, degeneracies."""

import numpy as np
import pytest

from planner.grasp.writhe import gli, writhe_matrix


def gauss_integral(p1, p2, p3, p4, n=160):
    """Signed Gauss linking integral of two straight segments by Gauss-Legendre quadrature."""
    x, w = np.polynomial.legendre.leggauss(n)
    s, w = (x + 1) / 2, w / 2
    a, b = p2 - p1, p4 - p3
    r = (p1 + s[:, None] * a)[:, None, :] - (p3 + s[:, None] * b)[None, :, :]
    f = (r @ np.cross(a, b)) / np.linalg.norm(r, axis=-1) ** 3
    return float((w[:, None] * w[None, :] * f).sum() / (4 * np.pi))


def square_loop_edges(corners):
    c = np.asarray(corners, float)
    return [(c[i], c[(i + 1) % 4]) for i in range(4)]


def loop_linking(loop_a, loop_b):
    return sum(float(gli(a0, a1, b0, b1, signed=True)) for a0, a1 in loop_a for b0, b1 in loop_b)


def test_far_apart_segments_are_near_zero():
    p1, p2 = np.array([0.0, 0, 0]), np.array([1.0, 0, 0])
    p3, p4 = np.array([0.0, 1000, 1]), np.array([0.0, 1000, 2])
    assert abs(float(gli(p1, p2, p3, p4))) < 1e-6


def test_coplanar_segments_are_zero():
    rng = np.random.default_rng(0)
    pts = rng.random((200, 4, 3))
    pts[..., 2] = 0.25  # a horizontal plane, crossing and non-crossing pairs alike
    assert np.all(gli(pts[:, 0], pts[:, 1], pts[:, 2], pts[:, 3]) == 0.0)
    normal = np.array([1.0, 2.0, 3.0]) / np.sqrt(14.0)  # a tilted plane
    tilted = pts - (pts @ normal)[..., None] * normal
    assert np.all(np.abs(gli(tilted[:, 0], tilted[:, 1], tilted[:, 2], tilted[:, 3])) < 1e-9)


def test_linked_square_loops_have_linking_number_one():
    a = square_loop_edges([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]])
    b = square_loop_edges([[0, 0, -1], [2, 0, -1], [2, 0, 1], [0, 0, 1]])
    assert abs(loop_linking(a, b)) == pytest.approx(1.0, abs=1e-9)
    reversed_b = [(q, p) for p, q in reversed(b)]
    assert loop_linking(a, reversed_b) == pytest.approx(-loop_linking(a, b), abs=1e-9)


def test_unlinked_square_loops_have_linking_number_zero():
    a = square_loop_edges([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]])
    b = square_loop_edges([[3, 0, -1], [5, 0, -1], [5, 0, 1], [3, 0, 1]])
    assert loop_linking(a, b) == pytest.approx(0.0, abs=1e-9)


def test_agrees_with_numerical_double_integration():
    rng = np.random.default_rng(42)
    checked = 0
    while checked < 25:
        p1, p2, p3, p4 = rng.uniform(-1, 1, (4, 3))
        p3, p4 = p3 + [0, 0, 0.6], p4 + [0, 0, 0.6]  # keep the pair apart: smooth integrand
        closest = np.min(np.linalg.norm(
            np.linspace(p1, p2, 50)[:, None] - np.linspace(p3, p4, 50)[None], axis=-1))
        if closest < 0.3:
            continue
        ref = gauss_integral(p1, p2, p3, p4)
        assert float(gli(p1, p2, p3, p4, signed=True)) == pytest.approx(ref, abs=1e-6)
        assert float(gli(p1, p2, p3, p4)) == pytest.approx(abs(ref), abs=1e-6)
        checked += 1


def test_degenerate_pairs_give_zero_not_nan():
    o, x, y = np.zeros(3), np.array([1.0, 0, 0]), np.array([0.0, 1, 1])
    cases = [
        (o, x, x, y),  # touching at an endpoint
        (o, x, 2 * x, 3 * x),  # collinear
        (o, x, o, x),  # identical
        (o, o, x, y),  # zero-length first segment
        (o, x, y, y),  # zero-length second segment
        (o, x, 0.5 * x, 0.5 * x + y),  # T-junction: one ends on the other
    ]
    for p1, p2, p3, p4 in cases:
        for signed in (False, True):
            v = float(gli(p1, p2, p3, p4, signed=signed))
            assert np.isfinite(v) and v == 0.0


def test_nearly_crossing_segments_stay_bounded():
    p1, p2 = np.array([-1.0, 0, 0]), np.array([1.0, 0, 0])
    for dz in (1e-3, 1e-6, 1e-9):
        v = float(gli(p1, p2, np.array([0.0, -1, dz]), np.array([0.0, 1, dz])))
        assert 0.0 <= v <= 0.5
    assert float(gli(p1, p2, np.array([0.0, -1e6, 1e-3]), np.array([0.0, 1e6, 1e-3]))) \
        == pytest.approx(0.5, abs=1e-3)


def test_writhe_matrix_is_upper_triangular_and_matches_pairwise():
    rng = np.random.default_rng(3)
    seg = rng.random((30, 2, 3))
    t = writhe_matrix(seg)
    assert t.shape == (30, 30)
    assert np.all(np.tril(t) == 0.0)
    assert np.all((t >= 0) & (t <= 0.5))
    i, j = 4, 17
    assert t[i, j] == pytest.approx(float(gli(seg[i, 0], seg[i, 1], seg[j, 0], seg[j, 1])))
    assert writhe_matrix(np.zeros((0, 2, 3))).shape == (0, 0)
    assert writhe_matrix(seg[:1]).shape == (1, 1)
    with pytest.raises(ValueError):
        writhe_matrix(np.zeros((3, 3)))
