"""The relaxation section: the shear side by side and the frame-independence experiment."""

import numpy as np

from comparisons.studies import relaxation as study


def test_node_relaxation_depends_on_the_distance_travelled_and_the_per_triangle_ones_do_not():
    # The experiment of shared/experiments/translation_invariance.py at a tenth of its steps.
    n = study.QUICK_TRAVEL_STEPS
    change = {}
    for name in ("node", "element", "ucm"):
        still, _ = study.travelled_state(name, 0.0, n)
        moved, area = study.travelled_state(name, 0.4, n)  # 60 µm, the paper's transit
        change[name] = np.abs(moved - still).max()
        assert area > 0
    # element and ucm: round-off of positions ~100 µm apart (measured ~1e-14).
    assert change["element"] < 1e-11 and change["ucm"] < 1e-11
    # node: measured 0.053 against a relaxed strain of 0.15 (the 0.044 in A itself);
    # a regression value at ±20 % on the fixed mesh and steps.
    assert 0.8 * 0.0529 < change["node"] < 1.2 * 0.0529


def test_quick_section_writes_its_figures_and_tables(tmp_path):
    text = study.build(tmp_path, quick=True)
    for name in ("relaxation_shear", "relaxation_frame_independence"):
        assert (tmp_path / f"{name}.png").stat().st_size > 0
        assert (tmp_path / f"{name}.csv").read_text().count("\n") > 1
        assert f"{name}.png" in text
