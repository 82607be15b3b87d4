"""The ``paper`` preset (the authors' pipeline) on synthetic scenes with known structure."""

import numpy as np
import pytest

from planner.grasp import synthetic as syn
from planner.grasp.entanglement import entanglement_map, window_size_px
from planner.grasp.plan import plan
from planner.presets import PRESET_NAMES, preset

PX_PER_MM = 1.134  # twin camera at 1.0 m
PAPER = preset("paper")


def frame(wires, shape=(340, 400)):
    return syn.wires_frame(wires, shape, PX_PER_MM)


def rod(p0, p1, base=None):
    return syn.Wire(np.linspace(p0, p1, 80), 7, 7, base=base)


def e_at(result, x_mm, y_mm):
    u, v = result.working.to_working(x_mm * PX_PER_MM, y_mm * PX_PER_MM)
    return float(result.E[int(round(float(v))), int(round(float(u)))])


def crossing_and_parallel():
    """Two rods crossing in an X on the right, two parallel rods 25 mm apart on the left."""
    return [rod((30, 60), (30, 240)), rod((55, 60), (55, 240)),
            rod((200, 80), (320, 220)), rod((200, 220), (320, 80))]


def test_paper_preset_windows_are_relative_to_the_roi():
    cfg = PAPER.topology
    (su, sv), (tu, tv) = window_size_px((10, 20, 310, 220), 0.0015, cfg)
    assert (su, sv, tu, tv) == (150, 100, 30, 20)
    metric = preset("metric").topology
    assert window_size_px((10, 20, 310, 220), 0.0015, metric) == ((80, 80), (13, 13))


def test_crossing_rods_give_high_e_at_the_crossing_and_parallel_rods_low_e():
    result = plan(frame(crossing_and_parallel()), "topology", PAPER)
    assert result.entanglement is not None and not result.tangle_free
    assert result.entanglement.E_s.shape == (6, 6)  # half the side, a tenth stride
    e_cross = e_at(result, 260, 150)
    e_parallel = e_at(result, 42, 150)
    assert e_cross > 0.8
    assert e_parallel < 0.25
    assert e_cross > 3 * e_parallel


def test_parallel_rods_alone_are_untangled():
    result = plan(frame([rod((120, 60), (120, 240)), rod((150, 60), (150, 240))]), "topology",
                  PAPER)
    assert result.n_segments >= 4
    assert result.writhe == pytest.approx(0.0, abs=1e-9)
    assert result.tangle_free
    # the map itself, had it been computed, is zero everywhere
    emap = entanglement_map(result.writhe_matrix, result.segments_2d, result.topology,
                            result.working.roi, result.working.pitch, PAPER.topology)
    assert float(emap.E.max()) == 0.0


def _ring_pair(hooked: bool):
    """Two C-rings whose arcs cross twice. Hooked: ring a lies over b at one crossing and under
    it at the other (they cannot be pulled apart from above); overlapping: a lies over b at
    both crossings."""
    a_pts = syn.place(syn.c_ring_centreline(), 150, 170, -np.pi / 2)
    b_pts = syn.place(syn.c_ring_centreline(), 205, 170, np.pi / 2)
    crossings = [(177.5, 170 - 30.2), (177.5, 170 + 30.2)]

    def bump(points, at):
        d = np.hypot(points[:, 0] - at[0], points[:, 1] - at[1])
        return 7.0 * np.exp(-((d / 9.0) ** 2))

    a_base = bump(a_pts, crossings[0]) + (0 if hooked else bump(a_pts, crossings[1]))
    b_base = bump(b_pts, crossings[1]) if hooked else np.zeros(len(b_pts))
    return [syn.Wire(b_pts, 7, 7, base=b_base), syn.Wire(a_pts, 7, 7, base=a_base)]


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_hooked_pair_has_higher_writhe_than_overlapping_pair(name):
    cfg = preset(name)
    hooked = plan(frame(_ring_pair(hooked=True)), "topology", cfg)
    overlapping = plan(frame(_ring_pair(hooked=False)), "topology", cfg)
    assert overlapping.writhe > 0.0
    assert hooked.writhe > 1.2 * overlapping.writhe


def test_paper_segments_are_deterministic_and_of_the_authors_order():
    pile = syn.random_pile(8, np.random.default_rng(3), (330.0, 280.0), spread=0.3,
                           ring_wire=7.0)
    a = plan(frame(pile), "topology", PAPER)
    b = plan(frame(pile), "topology", PAPER)
    assert np.array_equal(a.segments_2d, b.segments_2d)
    assert 15 <= a.n_segments <= 150  # the authors' FLD finds ~25-50 on such crops
    # 2-D segments are in working pixels, inside the ROI
    u0, v0, u1, v1 = a.working.roi
    assert a.segments_2d[:, 0::2].min() >= u0 - 1 and a.segments_2d[:, 0::2].max() <= u1
    assert a.segments_2d[:, 1::2].min() >= v0 - 1 and a.segments_2d[:, 1::2].max() <= v1
    # 3-D endpoints are in the authors' units: 250 px image, grey levels up to 255
    assert a.segments_3d[..., :2].max() < 250 and -a.segments_3d[..., 2].max() <= 255
    assert (-a.segments_3d[..., 2]).max() == 255  # the stretch puts the top at 255


def test_unknown_preset_lists_the_valid_ones():
    with pytest.raises(ValueError, match="metric"):
        preset("authors")
