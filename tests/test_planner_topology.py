"""Topology coordinates and the entanglement map on synthetic wire images."""

import dataclasses

import numpy as np
import pytest

from planner.config import PlannerConfig
from planner.grasp import synthetic as syn
from planner.grasp.entanglement import entanglement_map, window_grid
from planner.grasp.plan import plan
from planner.grasp.topology import density_of

PX_PER_MM = 1.134  # twin camera at 1.0 m


def frame(wires, shape=(300, 300)):
    return syn.wires_frame(wires, shape, PX_PER_MM)


def straight(p0, p1, n=80):
    return np.linspace(p0, p1, n)


def twisted_pair(x0=30.0, x1=230.0, y=130.0, amp=15.0, crossings=4):
    """Two wires winding around each other, alternating which one is on top."""
    x = np.linspace(x0, x1, 240)
    phase = (x - x0) / (x1 - x0) * crossings * np.pi
    xc = x0 + np.arange(crossings + 1) * (x1 - x0) / crossings

    def bumps(on_top):
        return sum(7.0 * np.exp(-(((x - xc[k]) / 6.0) ** 2)) for k in on_top)

    a = syn.Wire(np.stack([x, y + amp * np.sin(phase)], 1), 7, 7,
                 base=bumps(range(1, crossings, 2)))
    b = syn.Wire(np.stack([x, y - amp * np.sin(phase)], 1), 7, 7,
                 base=bumps(range(0, crossings + 1, 2)))
    return [a, b]


def overlapped_pair():
    return [syn.Wire(straight((40, 80), (220, 180)), 7, 7),
            syn.Wire(straight((40, 180), (220, 80)), 7, 7)]


def test_twisted_pair_has_larger_writhe_than_overlapped_pair():
    twisted = plan(frame(twisted_pair()), "topology")
    overlapped = plan(frame(overlapped_pair()), "topology")
    assert overlapped.writhe > 0.0
    assert twisted.writhe > 1.3 * overlapped.writhe


def test_flat_isolated_part_has_zero_writhe_and_ranks_by_graspability():
    result = plan(frame([syn.s_hook(130, 130, 0.4)]), "topology")
    assert result.writhe == pytest.approx(0.0, abs=1e-9)
    assert result.tangle_free and not result.fallback_used
    baseline = plan(frame([syn.s_hook(130, 130, 0.4)]), "graspability")
    assert [(g.u, g.v, g.angle) for g in result.grasps] == \
        [(g.u, g.v, g.angle) for g in baseline.grasps]


def tangled_and_isolated():
    """A tangled cluster on the right, one C-ring alone on the left (400 x 300 px image)."""
    cluster = [syn.c_ring(250, 120, 0.0), syn.s_hook(260, 130, 0.7), syn.c_ring(270, 150, 2.0),
               syn.s_hook(245, 145, -0.6)]
    return [syn.c_ring(70, 130, 1.0)] + cluster


def test_isolated_part_has_lower_entanglement_than_tangled_cluster():
    result = plan(frame(tangled_and_isolated(), shape=(300, 400)), "topology")
    work, e = result.working, result.E
    assert e is not None and e.shape == work.height.shape
    assert e.min() >= 0.0 and e.max() <= 1.0
    iso_u, iso_v = work.to_working(70 * PX_PER_MM, 130 * PX_PER_MM)
    clu_u, clu_v = work.to_working(255 * PX_PER_MM, 135 * PX_PER_MM)
    e_iso = e[int(iso_v), int(iso_u)]
    e_clu = e[int(clu_v), int(clu_u)]
    assert e_iso < 0.5 * e_clu
    best = result.grasps[0]  # the topology method picks the isolated ring
    assert best.u < 130 * PX_PER_MM


def test_center_mask_covers_the_crossing():
    result = plan(frame(overlapped_pair()), "topology")
    topo, work = result.topology, result.working
    assert topo.center is not None
    u, v = work.to_working(130 * PX_PER_MM, 130 * PX_PER_MM)  # where the two wires cross
    r = round(0.005 / work.pitch)
    assert topo.center_mask[int(v) - r:int(v) + r + 1, int(u) - r:int(u) + r + 1].any()
    assert topo.center_mask.mean() < 0.1


def test_density_follows_the_paper_definition():
    upper = np.array([0.0, 0.0, 0.1, 0.2, 0.3, 0.6])  # non-zero mean 0.3: one above it
    assert density_of(upper) == pytest.approx(0.25)
    assert density_of(np.zeros(5)) == 0.0


def test_window_statistics_match_brute_force_sub_matrices():
    rng = np.random.default_rng(7)
    n = 60
    seg2d = rng.uniform(0, 100, (n, 4)).astype(np.float32)
    t = np.triu(rng.random((n, n)) * (rng.random((n, n)) > 0.3), 1)
    cfg = PlannerConfig().topology
    from planner.grasp.topology import Topology

    topo = Topology(writhe=float(t.sum() / n), density=density_of(t[np.triu_indices(n, 1)]),
                    center=(0, 1), center_mask=np.zeros((100, 100), bool))
    emap = entanglement_map(t, seg2d, topo, (0, 0, 100, 100), 0.0015, cfg)
    windows, grid = window_grid((0, 0, 100, 100), 80, 13)
    assert np.array_equal(emap.windows, windows)
    mid = np.stack([(seg2d[:, 0] + seg2d[:, 2]) / 2, (seg2d[:, 1] + seg2d[:, 3]) / 2], 1)
    for k, (u0, v0, u1, v1) in enumerate(windows):
        idx = np.flatnonzero((mid[:, 0] >= u0) & (mid[:, 0] < u1) & (mid[:, 1] >= v0)
                             & (mid[:, 1] < v1))
        sub = t[np.ix_(idx, idx)][np.triu_indices(len(idx), 1)]
        w_ref = sub.sum() / len(idx) if len(idx) else 0.0
        assert emap.W_s.ravel()[k] == pytest.approx(w_ref)
        assert emap.D_s.ravel()[k] == pytest.approx(density_of(sub))
    assert np.all((emap.E_s >= 0) & (emap.E_s <= 1 + 1e-12))
    assert sum(emap.weights) == pytest.approx(1.0)


def test_segments_are_deterministic_and_of_the_right_order():
    pile = syn.random_pile(6, np.random.default_rng(1), (260.0, 260.0), spread=0.3)
    a = plan(frame(pile), "topology")
    b = plan(frame(pile), "topology")
    assert 20 <= a.n_segments <= 400
    assert np.array_equal(a.segments_2d, b.segments_2d)
    assert np.array_equal(a.writhe_matrix, b.writhe_matrix)
    assert a.segments_3d.shape == (a.n_segments, 2, 3)
    # segments on the parts' edges are lifted to the part's top, never left on the floor
    assert np.all(-a.segments_3d[..., 2] >= PlannerConfig().segments.height_gain * 0.006)


@pytest.mark.parametrize("sigma", [0.0003, 0.001])
def test_depth_noise_does_not_make_a_lone_part_tangled(sigma):
    f = frame([syn.s_hook(130, 130, 0.4)])
    noise = np.random.default_rng(0).normal(0.0, sigma, f.depth.shape).astype(np.float32)
    result = plan(dataclasses.replace(f, depth=f.depth + noise), "topology")
    assert 0.0 < result.writhe < PlannerConfig().topology.w_tangle
    assert result.tangle_free and result.grasps
    tangled = plan(frame(overlapped_pair()), "topology")
    assert tangled.writhe > PlannerConfig().topology.w_tangle and not tangled.tangle_free
