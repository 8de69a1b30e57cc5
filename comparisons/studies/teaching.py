"""Report section for teaching: continuum against discrete viscoelasticity, side by side.

The radial expansion (paper Section 3.2) is the one scene where a continuum
solution, its finite-element approximation and the particle method all
exist: the same field, U_r / U0, at the same times, drawn by pyvista off
screen on each method's own mesh (the series on the FEM's).  The cell's
transit, animated, is in the channel section; this one links it.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from comparisons import pictures
from comparisons.reporting import SectionText, markdown_table, save_table, section
from comparisons.studies.channel import transit_gif_name
from comparisons.studies.expansion import BASE, PROFILE_FEM, PROFILE_LAGRANGIAN, QUICK_PROFILE_FEM, \
    QUICK_PROFILE_LAGRANGIAN, run_fem, run_lagrangian

#: Times of the side-by-side pictures: inside the boundary layer's first relaxation time, and the end.
TIMES = (0.01, 0.1)
OUTPUT_DT = 0.01


def _radial(points: np.ndarray, velocity: np.ndarray, u0: float) -> np.ndarray:
    r = np.linalg.norm(points, axis=1)
    e_r = points / np.where(r > 0, r, 1.0)[:, None]
    return np.einsum("ni,ni->n", velocity, e_r) / u0


def _frame_at(frames, t: float):
    return min(frames, key=lambda f: abs(f.t - t))


@section("teaching", "Continuum against discrete viscoelasticity (for teaching)", order=5)
def build(out: Path, quick: bool) -> SectionText:
    p = replace(BASE, output_dt=OUTPUT_DT)
    particle = run_lagrangian(replace(p, **(QUICK_PROFILE_LAGRANGIAN if quick else PROFILE_LAGRANGIAN)),
                              frames=True)
    fem = run_fem(replace(p, **(QUICK_PROFILE_FEM if quick else PROFILE_FEM)), frames=True)
    exact = p.exact()
    parts, rows = [], []
    for t in TIMES:
        f_particle, f_fem = _frame_at(particle.frames, t), _frame_at(fem.frames, t)
        series = exact.velocity(np.linalg.norm(f_fem.points, axis=1), t) / p.u0
        # The FEM's P2 midside nodes are extra points of its linear triangles: drawn, not connected.
        meshes = []
        for title, frame, values in (
            ("Appendix-A series (continuum, exact)", f_fem, series),
            ("FEM: linearised Maxwell, P2", f_fem, _radial(f_fem.points, f_fem.point_data["velocity"], p.u0)),
            ("particle method: reference relaxation", f_particle,
             _radial(f_particle.points, f_particle.point_data["velocity"], p.u0)),
        ):
            mesh = pictures.triangle_mesh(frame.points, frame.cells)
            mesh.point_data["U_r / U0"] = values
            meshes.append((f"{title}, t = {t:g}", mesh, "U_r / U0"))
            rows.append([t, title, float(values.min()), float(values.max()), len(frame.points)])
        name = f"teaching_expansion_t{t:g}.png"
        pictures.side_by_side(out / name, meshes, clim=(0.0, 1.0))
        parts.append(f"![{name}]({name})\n")
    table = save_table(out, "teaching_expansion", {k: [r[i] for r in rows] for i, k in enumerate(
        ["t", "panel", "U_r_min", "U_r_max", "n_points"])})
    last = {title: (lo, hi) for t, title, lo, hi, _ in rows if t == TIMES[-1]}
    series, particles = last["Appendix-A series (continuum, exact)"], last["particle method: reference relaxation"]
    finding = (f"The continuum's exact expansion and the paper's particle method, drawn side by side, show the "
               f"same velocity field: at t = {TIMES[-1]:g} the particles' U_r/U0 spans {particles[0]:.3f} to "
               f"{particles[1]:.3f} against the exact series' {series[0]:.3f} to {series[1]:.3f}.")
    return SectionText(finding=finding, body="\n".join([
        "The disk's boundary is pushed outward at speed U0 (Eq. 55), and the network's velocity U_r / U0 is "
        "drawn at the same two times three ways: the continuum's exact solution (the Appendix-A series, "
        "Eq. A.17), its finite-element approximation, and the paper's particle method, whose nodes carry a "
        "reference position that relaxes towards the current one (Eq. 35). At the first time the velocity is "
        "a boundary layer a few elements thick, which the particle method's coarser mesh resolves worst; by "
        "the end all three show the steady profile I1(αr)/I1(αR). The particle method is a discrete "
        "Maxwell fluid: its stress comes from triangle deformation gradients (Eqs. 10-13), not from a "
        "stress field, yet it converges to the same continuum (the convergence figures of the expansion "
        "section).\n",
        *parts,
        f"Each panel's range of U_r / U0 (table: [{table}]({table})):\n",
        markdown_table(["t", "panel", "U_r/U0 min", "U_r/U0 max", "points"], rows),
        "\nThe same idea for a cell: the transit animations of the channel section, "
        f"[λ_T = 2 min]({transit_gif_name(2.0)}) and [poroelastic]({transit_gif_name(math.inf)}), "
        "are the particle method only: no continuum model of the moving cell is solved (see `pvcell scenes`).\n",
    ]))
