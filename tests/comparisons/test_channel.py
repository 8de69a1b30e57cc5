"""The cell-in-channel scene: a coarse transit, its contract, its failure modes and the FEM check."""

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from comparisons.cli import main
from comparisons.params import InputError, resolve
from comparisons.registry import NumericalFailure
from comparisons.scenes.channel import (
    CellChannelParams, StateSamples, aspect_ratios, fem_check, run_lagrangian, transit,
)

# Coarse: 43 cell nodes (a 28-node cell, membrane nodes 4.8 µm apart, crosses the rounded corner),
# wall points every 1.6 µm (~270), 0.6 s of transit.
COARSE = dict(mesh_size=3.0, wall_spacing=1.6, t_end=0.01, output_interval=0.002)


@pytest.fixture(scope="module")
def coarse_run():
    p = CellChannelParams(**COARSE)
    return p, run_lagrangian(p, frames=True)


def test_a_short_run_moves_the_cell_downstream_and_keeps_it_inside(coarse_run):
    p, result = coarse_run
    trajectory = result.extra["trajectory"]
    # Independent estimate for the first sample (0.12 s, before the membrane comes within δ_w of a
    # wall: the smallest gap is then 1.26 µm): the rear, a membrane node on the axis, moves with the
    # fluid (Eq. 62), which there is nearly the undisturbed flow. A tracer on the axis of that flow
    # (Taylor-Hood FEM of the channel with these 2 µm corners, default mesh: 41.9 µm/s at x = -17.9,
    # rising toward the step) covers 5.44 µm from x = -17.86 in 0.12 s. The cell ahead of the rear
    # slows it (it fills most of the entrance); the band is ±30 %. Measured 4.89 µm; a third of the
    # pressure drop, or a cell at rest, falls outside.
    rear_advance = trajectory["rear_x"][1] - trajectory["rear_x"][0]
    assert trajectory["min_gap"][1] > 10 * p.delta_w  # still free: the estimate applies
    assert abs(rear_advance / 5.44 - 1.0) < 0.3, rear_advance
    # Over the whole 0.6 s the front enters the narrow section pressed on both walls, where no
    # estimate is at hand. Regression value (not derived): measured 19.25 µm (from x = -2 to 17.25)
    # on this fixed coarse mesh with the closed membrane (the printed one, which swells by 12 %
    # here, 15.05 µm); about ±20 %.
    advance = trajectory["front_x"][-1] - trajectory["front_x"][0]
    assert abs(advance / 19.25 - 1.0) < 0.2, advance
    assert min(trajectory["min_gap"][1:]) > 0.0  # every sampled membrane node inside the channel
    assert min(trajectory["min_J"]) > 0.0


def test_the_contract_has_equal_length_trajectory_lists_and_step_statistics(coarse_run):
    p, result = coarse_run
    lengths = {len(v) for v in result.extra["trajectory"].values()}
    assert lengths == {round(p.t_end / p.output_interval) + 1}
    assert result.extra["transit_time_min"] is None and "short of 51" in result.extra["transit_reason"]
    assert 0 < result.extra["dt_min"] <= result.extra["dt_mean"]
    # A frame at every sample and one each frame_distance of the rear's travel, in time order.
    frame_times = [f.t for f in result.frames]
    assert set(result.extra["trajectory"]["t_min"]) <= set(frame_times) and frame_times == sorted(frame_times)
    travelled = result.extra["rear_x_final"] - result.extra["trajectory"]["rear_x"][0]
    assert len(result.frames) - len(result.extra["trajectory"]["t_min"]) == int(travelled // p.frame_distance)
    assert [f.t for f in result.companion_frames["membrane"]] == frame_times
    assert result.polylines["walls"].shape[1:] == (2, 2)


def test_the_rest_state_has_the_paper_law_energy_zero():
    # Eq. 9 at A = I: W = 0 (and J = 1); the first sample is the undeformed cell.
    p = CellChannelParams(**{**COARSE, "t_end": 0.002})
    result = run_lagrangian(p)
    assert abs(result.extra["trajectory"]["max_strain_energy"][0]) < 1e-9
    assert result.extra["trajectory"]["min_J"][0] == pytest.approx(1.0, abs=1e-12)


def test_the_transit_is_the_rear_s_crossing_and_does_not_depend_on_the_output_times():
    # A short narrow section (1 µm) that the rear of a small cell (radius 3) passes within the run.
    p = CellChannelParams(**{**COARSE, "t_end": 0.5, "output_interval": 0.001, "mesh_size": 1.5},
                          narrow_length=1.0, outlet_length=80.0, radius=3.0, x_start=-4.0,
                          corner_radius=0.4)
    result = run_lagrangian(p)
    trajectory = result.extra["trajectory"]
    # The run ends at the crossing itself, sampled once more there: the rear is on the line to
    # the root finder's tolerance (1e-12 s, at a few µm/s: far below 1e-9 µm), ahead of the
    # sample before it.
    assert result.extra["transit_time_min"] == trajectory["t_min"][-1] < p.t_end
    assert trajectory["rear_x"][-1] == pytest.approx(p.transit_x, abs=1e-9)
    assert trajectory["rear_x"][-2] < p.transit_x
    # Sampled ten times less often, the same steps and the same crossing, bit for bit.
    sparse = run_lagrangian(replace(p, output_interval=0.01))
    assert sparse.extra["transit_time_min"] == result.extra["transit_time_min"]
    assert sparse.n_steps == result.n_steps


def test_a_transit_at_the_entrance_is_the_rear_s_crossing_of_the_corner_arcs_on_the_same_path():
    # The coarse cell at Table 1's drive: about 0.04 min to the exit, its rear past the corners' arcs
    # (x = corner_radius) well before.
    p = CellChannelParams(**{**COARSE, "t_end": 0.1, "output_interval": 0.005})
    whole, entrance = run_lagrangian(p), run_lagrangian(replace(p, transit_at="entrance"))
    assert replace(p, transit_at="entrance").transit_x == p.corner_radius
    at = entrance.extra["trajectory"]
    assert entrance.extra["status"] == whole.extra["status"] == "passed"
    # The root finder's tolerance, as above.
    assert at["rear_x"][-1] == pytest.approx(p.corner_radius, abs=1e-9)
    # The same steps up to the crossing (the line changes only the event): the exit transit's rear
    # passes x = corner_radius at the same time, to its dense output's accuracy (rtol 1e-3 of a
    # transit of tens of ms).
    full = whole.extra["trajectory"]
    crossing = np.interp(p.corner_radius, full["rear_x"], full["t_min"])
    assert entrance.extra["transit_time_min"] < whole.extra["transit_time_min"]
    assert entrance.extra["transit_time_min"] == pytest.approx(crossing, rel=2e-2)


def test_the_state_samples_spread_over_the_steps_and_keep_the_contact():
    samples = StateSamples(3)
    gaps = [1.0] * 100
    gaps[37] = 0.01  # the closest approach
    for k, gap in enumerate(gaps):
        samples.add(float(k), np.full((2, 2), k), np.zeros(1), gap)
    # Never more than twice the samples asked for in memory, whatever the number of steps.
    assert len(samples.kept) < 6
    times = [t for t, _, _ in samples.picked()]
    # Three spread from the first step to the last kept one, and the contact.
    assert times[0] == 0.0 and 37.0 in times and times[-1] >= 64.0 and len(times) == 4
    assert times == sorted(times)


def test_an_equilateral_triangle_has_aspect_ratio_one():
    X = np.array([[0.0, 0.0], [1.0, 0.0], [0.5, math.sqrt(3.0) / 2.0]])
    assert aspect_ratios(X, np.array([[0, 1, 2]]))[0] == pytest.approx(1.0, rel=1e-12)


def test_relaxation_time_is_in_minutes_and_inf_freezes_the_reference():
    from comparisons.scenes.channel import build

    assert build(CellChannelParams(**COARSE, relaxation_time=2.0)).model.rates.relaxation_time == 120.0
    assert math.isinf(build(CellChannelParams(**COARSE, relaxation_time=math.inf)).model.rates.relaxation_time)


def test_a_membrane_pushed_through_the_wall_is_caught_with_time_place_and_cause():
    # Without repulsion and with a loose tolerance the membrane is carried into the step face.
    # Eq. 60's pierce check (contact=paper): the barrier refuses k_repulsive = 0 at input.  The chord
    # iteration with its cap of 7 takes the steps that carry it there; Broyden's updates take others, and
    # the same loose run inverts a triangle first (the inverted-triangle check's own test is below).
    p = CellChannelParams(**{**COARSE, "t_end": 0.05}, contact="paper", k_repulsive=0.0, rtol=0.3, atol=0.3,
                          newton_updates="chord", newton_iterations=7)
    with pytest.raises(NumericalFailure, match=r"membrane crossed a channel wall at t = .* s: membrane node"):
        transit(p)


def test_a_collapsing_step_is_caught():
    p = CellChannelParams(**COARSE, dt_min=1.0)
    with pytest.raises(NumericalFailure, match="step size collapsed"):
        transit(p)


def test_an_inverted_triangle_is_caught(monkeypatch):
    # Flip one triangle of the initial mesh: the check of the first accepted step names it.
    from comparisons.scenes import channel

    real_build = channel.build

    def flipped(p):
        setup = real_build(p)
        X = setup.y0[0]
        tri = setup.triangles[0]
        X[tri[0]], X[tri[1]] = X[tri[1]].copy(), X[tri[0]].copy()
        return setup

    monkeypatch.setattr(channel, "build", flipped)
    with pytest.raises(NumericalFailure, match=r"inverted triangle at t = .*J <= 0"):
        transit(CellChannelParams(**COARSE))


def test_a_failed_run_saves_its_last_state_beside_the_output(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["run", "channel", "--quiet", "--out", str(out), "--set", "mesh_size=4", "--set",
                 "wall_spacing=1.6", "--set", "t_end=0.05", "--set", "output_interval=0.002", "--set", "contact=paper", "--set", "k_repulsive=0",
                 "--set", "rtol=0.3",
                 "--set", "atol=0.3"])
    assert code == 1
    assert not out.exists()
    failed = tmp_path / "run.failed"
    assert "membrane crossed" in json.loads((failed / "failure.json").read_text())["message"]
    assert (failed / "last_state_00000.vtu").exists()
    assert "last accepted state saved" in capsys.readouterr().err


@pytest.mark.parametrize("values, message", [
    ({"x_start": 0.0}, "must start in the upstream wide section"),
    ({"radius": 30.0}, "does not fit"),
    ({"mesh_size": 9.0}, "larger than the cell radius"),
    ({"output_interval": 90.0}, "longer than t_end"),
    # The CLI's fuzz test: 1e300 threads overflowed threadpoolctl's C call (exit 3).
    ({"blas_threads": 10**300}, "more than this machine's"),
    # The cap is bdf's: the explicit schemes have no Newton iteration, bdf-scipy keeps scipy's.
    ({"integrator": "rkf45", "newton_iterations": 4}, "has no Newton iteration"),
    ({"integrator": "bdf-scipy", "newton_iterations": 9}, "scipy's own cap of 4"),
    ({"newton_iterations": 0}, "must be positive"),
    # Broyden's updates are bdf's too; bdf-scipy keeps scipy's chord iteration.
    ({"integrator": "bdf-scipy", "newton_updates": "chord"}, "scipy's chord iteration"),
    ({"integrator": "dopri54", "newton_updates": "chord"}, "has no Newton iteration"),
    ({"newton_updates": "secant"}, "secant"),
    ({"kernel_threads": -1}, "kernel_threads = -1"),
    ({"kernel_threads": 10**300}, "kernel_threads"),
])
def test_bad_cell_parameters_are_rejected_before_any_work(values, message):
    with pytest.raises(InputError, match=message):
        resolve(CellChannelParams, "lagrangian", values)


def test_the_fem_check_agrees_with_the_stokeslets_away_from_the_walls():
    from comparisons.scenes.channel import build

    p = CellChannelParams(**COARSE, fem_mesh_size=2.0, fem_corner_size=0.05)
    setup = build(p)
    X = setup.y0[0] + np.array([-8.0, 0.0])  # the cell well away from every wall
    check = fem_check(p, setup.model, X, setup.y0[1] + np.array([-8.0, 0.0]))
    # Measured 1.2e-2 at this coarse wall spacing (1.6 µm): the regularized walls' slip and the
    # blob size ε = 1.6 µm, resolved by the FEM mesh at ε/2; the ceiling excludes a wrong force set.
    assert check["u_nodes_max_rel"] < 0.05


@pytest.mark.parametrize("relaxation", ["element", "ucm"])
def test_per_triangle_relaxations_run_the_cell_and_keep_their_references_sound(coarse_run, relaxation):
    p, node = coarse_run
    run = run_lagrangian(CellChannelParams(**COARSE, relaxation=relaxation))
    trajectory = run.extra["trajectory"]
    assert min(trajectory["min_reference_area"]) > 0.0
    # λ_T = 2 min against 0.6 s of transit: the reference barely moves, so the three
    # relaxations follow the same cell to the adaptive tolerance (rtol 1e-3 of ~10 µm moved).
    np.testing.assert_allclose(trajectory["rear_x"], node.extra["trajectory"]["rear_x"], atol=0.05)


@pytest.mark.parametrize("relaxation", ["node", "ucm"])
def test_the_newton_elimination_follows_the_dense_lus_cell(coarse_run, relaxation):
    """The elimination changes how each Newton step is solved (exactly for a per-triangle
    reference, dropping the neighbours' c/λ_T terms for the node one), not the implicit steps."""
    p, node = coarse_run
    runs = [run_lagrangian(CellChannelParams(**COARSE, relaxation=relaxation, relaxation_time=2.0,
                                             newton_elimination=flag)) for flag in (True, False)]
    eliminated, dense = (run.extra["trajectory"] for run in runs)
    # Both at the adaptive tolerance (rtol 1e-3 of ~10 µm moved; measured 0.013 µm apart for
    # node, 4e-4 for ucm): their step sequences part at round-off, which BDF's step control
    # amplifies to about that tolerance.
    np.testing.assert_allclose(eliminated["rear_x"], dense["rear_x"], atol=0.05)
    # Measured 185 against 170 steps (node), 150 against 149 (ucm); a round-off change alone
    # moves a transit's count by up to about 10 % (lagrangian.cell.CellModel, mobility_refresh).
    assert abs(runs[0].n_steps - runs[1].n_steps) <= 0.2 * runs[1].n_steps


def test_membrane_relaxes_needs_the_node_level_reference():
    with pytest.raises(InputError, match="membrane_relaxes needs node reference positions"):
        resolve(CellChannelParams, "lagrangian", {"membrane_relaxes": True, "relaxation": "element"})


def test_a_collapsed_reference_triangle_is_named_as_the_likely_cause():
    from comparisons.scenes.channel import build, collapsed_reference

    setup = build(CellChannelParams(mesh_size=3.0, wall_spacing=1.6, relaxation="node"))
    relaxation = setup.model.rates.relaxation
    X, s = relaxation.unpack(setup.y0)
    assert collapsed_reference(relaxation, X, s) is None  # a mesh at rest
    i, j, k = relaxation.triangles[5]
    s = s.copy()
    s[k] = s[i] + 0.5 * (s[j] - s[i]) + 1e-5 * (s[k] - s[i])  # triangle 5 flattened, still positive
    cause = collapsed_reference(relaxation, X, s)
    assert cause is not None and "triangle 5" in cause and "relaxation 'node'" in cause


@pytest.mark.parametrize("membrane, drift", [("nodes", (0.05, 1.0)), ("segments+correction", (0.0, 0.005))])
def test_a_squeezed_cell_keeps_its_area_only_with_the_closed_membrane(membrane, drift):
    # The first 0.6 s on the coarse channel: the cell squeezes into the entrance.  The printed
    # membrane (blobs at the nodes) lets the fluid through between them: measured 12.3 % drift; the
    # default holds the area to the integrator's tolerance (measured 1.2e-4), under the 0.5 %.
    result = run_lagrangian(CellChannelParams(**COARSE, membrane=membrane))
    low, high = drift
    assert low < result.extra["area_drift"] < high, result.extra["area_drift"]
    area = np.asarray(result.series["area"])
    assert np.max(np.abs(area / area[0] - 1.0)) <= result.extra["area_drift"] + 1e-15
    # Over every step, not only the samples: other output times give the same drift to the bit
    # (counted at the samples only, it would move with them).
    other = run_lagrangian(CellChannelParams(**{**COARSE, "output_interval": COARSE_OTHER_INTERVAL}, membrane=membrane))
    assert len(other.series["area"]) != len(area)
    assert other.extra["area_drift"] == result.extra["area_drift"]


#: Another output interval for the coarse run (min): samples at other times than COARSE's.
COARSE_OTHER_INTERVAL = 0.0013


def test_the_result_s_extremes_are_taken_over_every_step_whatever_the_output_interval():
    # The command, `pvcell run channel --set relaxation_time=2`, at its default output
    # interval (two samples: t = 0 and the transit) and at 0.005 min: the steps are the same (the
    # samples come from the dense output), so every extreme over them is the same to the bit.
    runs = [run_lagrangian(CellChannelParams(relaxation_time=2.0, output_interval=interval)).extra
            for interval in (0.25, 0.005)]
    assert len(runs[0]["trajectory"]["t_min"]) == 2 and len(runs[1]["trajectory"]["t_min"]) > 5
    for key in ("leak_speed_max", "min_gap", "correction_speed_peak", "area_drift", "wall_penetration_max"):
        assert runs[0][key] == runs[1][key], key
    assert runs[0]["extremes_over"] == "steps"
    # Two samples miss the contact: the sampled gap is the start's, the steps' is inside δ_w.
    assert runs[0]["min_gap"] < 0.05 < min(runs[0]["trajectory"]["min_gap"])
    # With step_extremes off the leak is the samples' (the 0.60 µm/s against the steps' 2.98).
    sampled = run_lagrangian(CellChannelParams(relaxation_time=2.0, step_extremes=False)).extra
    # The two modes evaluate the flow at other states between the steps: their trajectories differ by
    # round-off, which the Newton iteration's stopping test carries into the steps (measured 5e-7
    # relative in the gap), far below the steps' own error (rtol 1e-3), not to the bit.
    assert sampled["extremes_over"] == "samples"
    assert sampled["min_gap"] == pytest.approx(runs[0]["min_gap"], rel=1e-5)
    assert sampled["leak_speed_max"] == max(sampled["trajectory"]["leak_speed"]) < 0.5 * runs[0]["leak_speed_max"]


# 10x Table 1's load: ΔP = 1900 Pa, with the moduli x100 so that the network holds the cell at the
# entrance (G/ΔP = 7.5, the moduli-x10 case at 190 Pa), for 10 minutes on the coarse mesh.
PRESSED = dict(COARSE, t_end=10.0, output_interval=1.0, pressure_drop=1900.0, shear_modulus=14250.0,
               bulk_modulus=28500.0, relaxation_time=math.inf)


def test_a_cell_pressed_at_ten_times_the_load_never_crosses_a_flat_wall_or_a_rounded_corner():
    result = run_lagrangian(CellChannelParams(**PRESSED))
    extra = result.extra
    assert extra["status"] == "did_not_pass" and extra["simulated_min"] == pytest.approx(10.0)
    # Lodged: its front in the narrow section, pressed on both flat walls and both rounded corners.
    assert extra["front_x_final"] > 2.0 and -12.0 < extra["rear_x_final"] < 0.0
    # Over every accepted step no membrane point (node or segment point) is in a wall and no wall
    # vertex is inside the membrane: the largest penetration is minus the smallest gap.
    assert extra["wall_penetration_max"] < 0.0
    assert extra["area_drift"] < 5e-3


def test_eq_60_lets_the_same_pressed_cell_through_the_wall():
    # 9b6ab43's design: Eq. 60 at the nodes, scipy's Newton test, the forces' Jacobian. Its force
    # per length is at most k_rep δ_w = 950 Pa, below this load.
    p = CellChannelParams(**PRESSED, contact="paper", integrator="bdf-scipy", jacobian="forces")
    with pytest.raises(NumericalFailure, match=r"membrane crossed a channel wall at t = .* s: membrane node"):
        transit(p)


def test_a_lodged_run_exits_0_and_says_it_did_not_pass(tmp_path):
    out = tmp_path / "lodged"
    settings = [f"{k}={v}" for k, v in {**PRESSED, "t_end": 2.0}.items()]
    code = main(["run", "channel", "--quiet", "--no-vtk", "--out", str(out),
                 *[a for s in settings for a in ("--set", s)]])
    assert code == 0
    result = json.loads((out / "result.json").read_text())
    assert result["status"] == "did_not_pass" and result["transit_time_min"] is None
    assert result["wall_penetration_max"] < 0.0
    # The cell has stopped: its rear moves far slower than its free speed (about 2 mm/min at 1900 Pa).
    assert abs(result["rear_speed_final"]) < 1.0
    # Its menisci, fitted at the last state, carry a part of the drive; its network the rest.
    assert 0.0 < result["menisci_pressure"] < 1900.0
    assert result["menisci_front_radius"] < result["menisci_rear_radius"]


def test_the_full_jacobian_is_the_right_hand_side_s_derivative():
    from comparisons.scenes.channel import build
    from lagrangian.block_lu import as_matrix

    # The coarse cell at its start: the flow's change as the sources move is what the forces'
    # Jacobian misses.
    setup = build(CellChannelParams(**COARSE))
    model = setup.model
    y = setup.y0.ravel().copy()
    h = 1e-6
    columns = []
    for j in range(y.size):
        e = np.zeros_like(y)
        e[j] = h
        columns.append((np.ravel(model(0.0, y + e)) - np.ravel(model(0.0, y - e))) / (2 * h))
    fd = np.column_stack(columns)
    errors = {}
    for full in (True, False):
        model.full_jacobian = full
        J = as_matrix(model.jacobian(0.0, y))
        J = J.toarray() if hasattr(J, "toarray") else np.asarray(J)
        errors[full] = np.linalg.norm(J - fd) / np.linalg.norm(fd)
    # Central differences at h = 1e-6 µm: truncation and round-off near 1e-7 relative (measured
    # 1.6e-7). The forces' Jacobian misses the flow's change as the sources move (measured 0.11
    # here, 3.5e-2 on the lodged paper-mesh cell, where the full one was 3.7e-5).
    assert errors[True] < 1e-5, errors
    assert errors[True] < 0.1 * errors[False], errors


def test_a_stop_with_a_node_at_the_wall_names_the_contact_and_the_place():
    from comparisons.scenes.channel import build

    setup = build(CellChannelParams(**COARSE))
    model = setup.model
    X = model.rates.relaxation.unpack(setup.y0)[0].copy()
    assert model.contact_cause(X) is None  # the cell starts far from every wall
    # The whole cell moved up until its top node is 1e-6 µm under the wide section's top wall.
    j = int(np.argmax(X[model.loop, 1]))
    top = float(model.wall_vertices[:, 1].max())
    X[model.loop] += np.array([0.0, top - 1e-6 - X[model.loop[j], 1]])
    cause = model.contact_cause(X)
    assert cause is not None and cause.startswith(f"contact: gap 1e-06 µm at membrane node {j} ")


def test_the_progress_counts_the_rear_s_way_to_the_line_at_every_step():
    calls = []
    p = CellChannelParams(**{**COARSE, "t_end": 1.0, "output_interval": 0.5})
    run = transit(p, progress=lambda t, share: calls.append((t, share)))
    times, shares = np.array(calls).T
    # Reported at every accepted step (the output samples alone are t = 0 and the transit).
    assert len(calls) >= run.stats.n_accepted
    # The rear's way, not the time's: at the transit under a tenth of t_end has gone by, and the
    # share is the rear's, within the step's last move past the line.
    transit_min = times.max()
    assert transit_min < 0.1 * p.t_end
    assert shares.max() == pytest.approx(1.0, abs=0.05)
    assert shares[0] == pytest.approx(0.0, abs=1e-12)


def test_the_membrane_only_threshold_is_that_of_the_mesh_s_regular_polygon():
    from comparisons import menisci
    from comparisons.scenes.channel import membrane_only_threshold

    # gmsh puts the disk's boundary nodes evenly on the circle: the paper's mesh's membrane is the
    # regular 22-gon of circumradius R0, whose area and perimeter are closed forms.
    n, radius = 22, 8.0
    area = 0.5 * n * radius ** 2 * math.sin(2 * math.pi / n)
    perimeter = 2 * n * radius * math.sin(math.pi / n)
    expected = menisci.blocking_pressure(menisci.Entrance(), area, perimeter, 400.0, 1600.0).pressure
    # 1e-9: the mesh's nodes are on the circle to round-off (their radii agree to 1e-14).
    assert membrane_only_threshold(CellChannelParams()).pressure == pytest.approx(expected, rel=1e-9)
    # The film raises it: the narrow section narrower, the corner rounder.
    assert membrane_only_threshold(CellChannelParams(), gap=0.02).pressure > expected


def test_a_transit_on_the_walls_the_last_run_factorised_gives_its_numbers_to_the_bit():
    from comparisons.scenes import channel_flow

    p = CellChannelParams(**COARSE)
    channel_flow.forget_shared_stokeslets()
    fresh = transit(p)
    kept = channel_flow.shared_stokeslets(p, force_epsilon=p.cell_epsilon)
    # The drive, the cell and its model are not the walls: a run at another pressure takes the same channel.
    other_drive = replace(p, pressure_drop=40.0, relaxation_time=math.inf, mesh_size=2.5)
    assert channel_flow.shared_stokeslets(other_drive, force_epsilon=other_drive.cell_epsilon) is kept
    again = transit(p)
    assert again.setup.model.channel is kept
    for name, values in fresh.trajectory.items():
        assert np.array_equal(values, again.trajectory[name]), name
    assert again.stats.n_accepted == fresh.stats.n_accepted
    # Other walls get a channel of their own; the kept ones stay, up to SHARED_CHANNELS, the least recently
    # asked for let go first.
    others = [replace(p, wall_spacing=w) for w in (1.2, 1.4, 1.8)][: channel_flow.SHARED_CHANNELS]
    made = [channel_flow.shared_stokeslets(q, force_epsilon=q.cell_epsilon) for q in others[:-1]]
    assert all(c is not kept for c in made)
    assert channel_flow.shared_stokeslets(p, force_epsilon=p.cell_epsilon) is kept  # asked for again: kept
    channel_flow.shared_stokeslets(others[-1], force_epsilon=others[-1].cell_epsilon)
    assert len(channel_flow._SHARED) == channel_flow.SHARED_CHANNELS
    assert (others[0].walls_key(), others[0].cell_epsilon) not in channel_flow._SHARED  # the least recent
    assert channel_flow.shared_stokeslets(p, force_epsilon=p.cell_epsilon) is kept
