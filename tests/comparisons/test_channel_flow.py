"""The channel-flow scene: plane Poiseuille, the pressure constraint, bad geometry."""

from dataclasses import replace

import numpy as np
import pytest

from comparisons.cli import main
from comparisons.params import InputError, resolve
from comparisons.scenes.channel_flow import ChannelFlowParams, run_fem, run_lagrangian

P = ChannelFlowParams()
# A coarse straight channel: spacing 0.8 µm (~450 points), a fraction of a second.
STRAIGHT = replace(P, narrow_width=44.0, wall_spacing=0.8)


def test_straight_channel_stokeslets_give_plane_poiseuille():
    run = run_lagrangian(STRAIGHT)
    # Issue 4 asks 1 % at the default spacing; at twice the spacing the offset wall
    # still gives 0.06 % (scene docstring), so 0.5 % leaves margin.
    assert run.errors["u_max_rel"] < 5e-3
    probes = run.extra["probes"]
    section = np.asarray(probes["x"]) == pytest.approx(0.5 * P.narrow_length)
    y, u = np.asarray(probes["y"])[section], np.asarray(probes["u"])[section]
    exact = STRAIGHT.poiseuille_u_max() * (1 - (y / 22.0) ** 2)
    # The profile away from the walls (|y| <= 6.3 of R = 22): within 1 % of u_max.
    np.testing.assert_allclose(u, exact, rtol=0, atol=1e-2 * STRAIGHT.poiseuille_u_max())


def test_solved_forces_meet_the_mean_pressure_drop():
    run = run_lagrangian(replace(P, wall_spacing=0.8, load="ring"))
    # The constraint row evaluated from the solved forces: LU round-off.
    assert run.extra["pressure_drop_check"] == pytest.approx(P.pressure_drop, rel=1e-9)


def test_flow_rate_is_the_profile_integral_in_a_straight_channel():
    run = run_lagrangian(STRAIGHT)
    # Q = (4/3) R u_max for the parabola; the discrete flow differs from the parabola by
    # the wall leak and the regularization, both below 1 % here.
    assert run.extra["flow_rate"] == pytest.approx(4 / 3 * 22.0 * run.extra["u_max"], rel=1e-2)


@pytest.mark.parametrize(
    "assignments, message",
    [
        ({"narrow_width": "50"}, "narrow_width = 50.0 is wider than the channel height = 44.0"),
        ({"wall_spacing": "13"}, "wall_spacing = 13.0 µm must be smaller than narrow_width = 12.6 µm"),
        ({"load": "ring", "ring_y": "20"}, "is outside the channel or within"),
        ({"load": "ring", "ring_x": "30"}, "is outside the channel or within"),
    ],
)
def test_impossible_geometry_is_refused_before_any_work(assignments, message):
    with pytest.raises(InputError, match=message):
        resolve(ChannelFlowParams, "lagrangian", assignments, scene="channel-flow")


def test_cli_reports_bad_geometry_in_one_line(capsys, tmp_path):
    assert main(["run", "channel-flow", "--set", "narrow_width=50", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert "narrow_width = 50.0 is wider" in err and err.count("\n") == 1
    assert not (tmp_path / "x").exists()


def test_straight_channel_fem_is_plane_poiseuille_to_round_off():
    # P2 velocities contain the parabola and P1 pressures the linear profile: exact up to
    # the sparse solver's round-off, on however coarse a mesh.
    run = run_fem(replace(P, narrow_width=44.0, fem_mesh_size=4.0, fem_corner_size=4.0))
    assert run.errors["u_max_rel"] < 1e-6


@pytest.mark.parametrize("load", ["none", "ring"])
def test_stokeslets_and_fem_agree_in_the_stepped_channel(load):
    p = replace(P, load=load)
    stokeslets = run_lagrangian(p).extra
    fem = run_fem(replace(p, fem_mesh_size=2.0)).extra  # coarse bulk, graded corners: u_max within 1e-5 of fine
    # Issue 4's bounds at the default wall spacing (measured: u_max -0.25 % / -0.17 %,
    # flow rate -1.1 % / -1.0 %, centreline 3.7 % / 3.5 % of u_max for none / ring).
    assert stokeslets["u_max"] == pytest.approx(fem["u_max"], rel=0.02)
    assert stokeslets["flow_rate"] == pytest.approx(fem["flow_rate"], rel=0.02)
    # Issue 18's bands, which the faster exchange of the cell must not move: u_max within
    # 0.3 % and the flow rate within 1.1 % of the FEM (measured at 896d8ca and after it:
    # u_max -0.20 % / -0.12 %, flow rate -1.05 % / -0.99 %; the fine FEM mesh moves these
    # by < 0.001 %).  The scene's solve is the exact one: the far-field exchange serves only
    # forces that move with the fluid.
    assert abs(stokeslets["u_max"] / fem["u_max"] - 1.0) < 3e-3
    assert abs(stokeslets["flow_rate"] / fem["flow_rate"] - 1.0) < 1.1e-2
    centre = np.asarray(stokeslets["probes"]["y"]) == 0.0
    difference = np.abs(np.asarray(stokeslets["probes"]["u"]) - np.asarray(fem["probes"]["u"]))[centre]
    assert difference.max() < 0.05 * fem["u_max"]


def test_straight_channel_u_max_is_within_a_thousandth_at_the_default_spacing():
    # Issue 18's band at the default (cell's) wall spacing 0.4 µm: measured 1.8e-4 (the
    # coarse STRAIGHT above, 0.8 µm, is 6e-4).
    run = run_lagrangian(replace(P, narrow_width=44.0))
    assert run.errors["u_max_rel"] < 1e-3
