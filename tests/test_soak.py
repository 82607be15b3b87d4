"""A few cycles of the soak benchmark (benchmarks/soak.py): clean physics, recordings verify."""

import json

import pytest
from benchmark_module import load_benchmark

pytestmark = [pytest.mark.slow, pytest.mark.render]


def test_soak_few_cycles_are_clean_and_recordings_verify(tmp_path):
    soak = load_benchmark("soak")
    # 3 C parts so the bin empties and is repoured. The unverified graspability cycle: parts
    # can bounce out of the output tray (an open finding of the 1,000-cycle soak), and this
    # pile is one where none does, so a new escape is a regression
    fig = soak.run_soak(6, tmp_path / "soak", parts="c", count=3, seed=1, method="graspability",
                        verify=False, verify_every=2, progress=False)
    saved = json.loads((tmp_path / "soak" / "soak.json").read_text())
    assert saved["cycles_run"] == fig.cycles_run == 6
    assert fig.nan_cycles == [] and fig.mujoco_warnings == {}
    assert fig.escaped_parts == 0
    assert fig.recordings_checked >= 3 and fig.recordings_verified == fig.recordings_checked
    assert fig.cycle_s_max >= fig.cycle_s_median > 0
    assert fig.piles >= 2, fig.outcomes  # the bin emptied and was repoured
    assert fig.clean and saved["clean"]
    assert sorted(p.name for p in (tmp_path / "soak").glob("*.rrd")) == []  # checked, removed
