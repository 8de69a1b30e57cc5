"""Report section: the three reference relaxations side by side (the project's step beyond the paper).

:mod:`lagrangian.relaxation` derives them: ``node`` is the paper's Eq. 35 at
the nodes, ``element`` Eq. 22 exactly per triangle, ``ucm`` the
upper-convected Maxwell model (Eq. 17) per triangle.  This section measures
two things the derivation predicts:

* on the oscillatory shear (uniform ``∇U``) ``node`` and ``element`` both give
  Eq. 46 and ``ucm`` gives the UCM stress of the FEM reference, each to the
  time-integration error;
* held in one fixed non-uniform shape while it translates rigidly, the
  network's relaxed state depends on the distance travelled for ``node`` and
  not at all for ``element`` and ``ucm`` (the experiment of
  ``shared/experiments/translation_invariance.py``).

The expansion's side-by-side comparison is in the expansion section's
convergence table.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from comparisons import meshing
from comparisons.cache import memo
from comparisons.reporting import claim, publish, section
from comparisons.scenes.shear import ShearParams, exact_A12, run_fem as _run_fem, run_lagrangian as _run_lagrangian
from lagrangian.elasticity import ForceKernel
from lagrangian.relaxation import RELAXATIONS

run_fem = memo(_run_fem)
run_lagrangian = memo(_run_lagrangian)

#: The shear comparison: the scene's defaults (γ = 0.5) with rk4 at dt = 1e-2.
SHEAR = ShearParams(integrator="rk4", dt=1e-2)

#: The translation experiment (shared/experiments/translation_invariance.py): the paper's
#: 66-node cell mesh held in X = (1.25x + 0.01y², 0.78y + 0.0025xy), λ_T = 120 s, 150 s of
#: RK2, translating rigidly along x at each speed (µm/s).
TRAVEL_MESH = (8.0, 2.3)
TRAVEL_RELAXATION_TIME = 120.0
TRAVEL_T_END = 150.0
TRAVEL_SPEEDS = (0.02, 0.05, 0.1, 0.2, 0.4, 0.7, 1.0)
QUICK_TRAVEL_SPEEDS = (0.1, 0.4)
TRAVEL_STEPS = 3000
QUICK_TRAVEL_STEPS = 300


def _held_shape(points: np.ndarray) -> np.ndarray:
    x, y = points[:, 0], points[:, 1]
    return np.column_stack([1.25 * x + 0.01 * y**2, 0.78 * y + 0.0025 * x * y])


@memo
def travelled_state(name: str, speed: float, n_steps: int) -> tuple[np.ndarray, float]:
    """Right Cauchy-Green tensors ``AᵀA`` of every triangle after :data:`TRAVEL_T_END` of
    relaxation at ``speed``, and the smallest reference area (negative: a reference triangle
    inverted).  ``AᵀA`` rather than ``A``: ucm's ``A`` is defined only up to a rotation of its
    reference (lagrangian.relaxation), ``AᵀA`` is not."""
    mesh = meshing.disk(*TRAVEL_MESH)
    relaxation = RELAXATIONS[name](ForceKernel(mesh.triangles, mesh.n_nodes))
    X0 = _held_shape(mesh.points)
    reference, dt = relaxation.initial(mesh.points), TRAVEL_T_END / n_steps

    def at(t: float) -> np.ndarray:
        return X0 + np.array([speed * t, 0.0])

    for i in range(n_steps):  # RK2 (midpoint), as the experiment
        t = i * dt
        k1 = relaxation.rate(at(t), reference, TRAVEL_RELAXATION_TIME)
        k2 = relaxation.rate(at(t + dt / 2), reference + dt / 2 * k1, TRAVEL_RELAXATION_TIME)
        reference = reference + dt * k2
    with np.errstate(invalid="ignore", divide="ignore"):
        A = relaxation.deformation_gradient(at(TRAVEL_T_END), reference)
    return np.swapaxes(A, 1, 2) @ A, float(np.min(relaxation.reference_areas(reference)))


def _frame_independence(out: Path, quick: bool) -> str:
    import matplotlib.pyplot as plt

    speeds = np.array(QUICK_TRAVEL_SPEEDS if quick else TRAVEL_SPEEDS)
    n_steps = QUICK_TRAVEL_STEPS if quick else TRAVEL_STEPS
    travel = speeds * TRAVEL_T_END
    columns: dict[str, list | np.ndarray] = {"travel_um": travel}
    rows = []
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    strain = {}
    for name in RELAXATIONS:
        still, area_still = travelled_state(name, 0.0, n_steps)
        strain[name] = float(np.abs(still - np.eye(2)).max())
        errors, areas = [], []
        for v in speeds:
            A, area = travelled_state(name, float(v), n_steps)
            errors.append(float(np.abs(A - still).max()) if area > 0 else np.nan)
            areas.append(area)
        errors = np.array(errors)
        columns[f"{name}_max_dA"] = errors
        columns[f"{name}_min_reference_area"] = areas
        ax.loglog(travel, np.maximum(errors, 1e-17), "o-", label=f"{name}")
        inverted = [f"{d:g}" for d, a in zip(travel, areas) if a <= 0]
        rows.append([name, float(np.nanmax(errors)) if np.isfinite(errors).any() else np.nan,
                     ", ".join(inverted) or "none", strain[name]])
    ax.axhline(strain["node"], color="k", ls=":", lw=0.8, label="relaxed strain max|AᵀA - I| at rest")
    ax.set_xlabel("distance travelled in 150 s (µm)")
    ax.set_ylabel("max over triangles |AᵀA - AᵀA(at rest)|")
    ax.legend(fontsize=8)
    node = np.asarray(columns["node_max_dA"], dtype=float)
    at_transit = float(np.interp(60.0, travel, np.nan_to_num(node, nan=np.inf))) if len(travel) > 1 else float(node[-1])
    per_triangle = max(float(np.nanmax(columns[f"{n}_max_dA"])) for n in ("element", "ucm"))
    claim("Section 2.2.1", "Eq. 35 is equivalent to Eq. 22 when A is constant per triangle",
          "equivalent", f"node-level Eq. 35 on a mesh: after 60 µm of rigid travel its AᵀA is off by "
          f"{at_transit:.2g} against a relaxed strain of {strain['node']:.2g}; Eq. 22 per triangle: "
          f"{per_triangle:.1e}", "pvcell report (relaxation section)",
          "holds in part")
    return publish(
        out, "relaxation_frame_independence", fig, columns,
        "The paper's 66-node cell mesh held in one fixed non-uniform shape while its reference relaxes "
        f"(λ_T = {TRAVEL_RELAXATION_TIME:g} s, {TRAVEL_T_END:g} s, RK2 with {n_steps} steps) and the shape "
        "translates rigidly: the largest change of any triangle's AᵀA from the run at rest, against the "
        "distance travelled. A material law may not depend on where the network is. The node-level Eq. 35 "
        "multiplies the absolute displacement X - s by an average of A⁻¹ that jumps between triangles "
        "(lagrangian.relaxation), so its error grows with the travel and, past about 100 µm, inverts a "
        "reference triangle (missing points); element and ucm see only the current edges and stay at "
        "round-off. A missing point is an inverted reference.",
        ["relaxation", "largest change of AᵀA", "travel (µm) with an inverted reference", "relaxed strain at rest"],
        rows,
    )


def _shear(out: Path, quick: bool) -> str:
    import matplotlib.pyplot as plt

    p = SHEAR
    runs = {name: run_lagrangian(replace(p, relaxation=name)) for name in RELAXATIONS}
    ucm = run_fem(replace(p, model="ucm"))
    t = ucm.series["t"]
    exact = exact_A12(t, p.gamma, p.omega, p.relaxation_time)
    G = p.shear_modulus
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.5))
    columns: dict[str, np.ndarray] = {"t": t, "A12_exact": exact}
    rows = []
    for name, run in runs.items():
        left.plot(t, run.series["sigma11"] - G, "--" if name != "ucm" else "-", label=f"particle, {name}: σ11 - G")
        columns.update({f"{name}_{k}": run.series[k] for k in ("sigma11", "sigma12", "sigma22")})
        eq46 = float(np.abs(run.series["sigma12"] - G * exact).max() / np.abs(G * exact).max())
        vs_ucm = {k: float(np.abs(run.series[k] - ucm.series[k]).max() / np.abs(ucm.series[k]).max())
                  for k in ("sigma11", "sigma12", "sigma22")}
        rows.append([name, eq46, vs_ucm["sigma11"], vs_ucm["sigma12"], vs_ucm["sigma22"]])
        right.semilogy(t[1:], np.maximum(np.abs(run.series["sigma11"] - ucm.series["sigma11"])[1:] / G, 1e-17),
                       label=f"{name}")
    left.plot(t, ucm.series["sigma11"] - G, "k:", lw=2, label="FEM, UCM (Eq. 18): σ11 - G")
    left.set_xlabel("t (arb. time)")
    left.set_ylabel("stress (arb. stress)")
    left.legend(fontsize=7)
    right.set_xlabel("t (arb. time)")
    right.set_ylabel("|σ11 - σ11 of UCM| / G")
    right.legend()
    return publish(
        out, "relaxation_shear", fig, columns,
        f"The oscillatory shear at γ = {p.gamma:g} (rk4, dt = {p.dt:g}) with each relaxation, against "
        "Eq. 46 (σ12 = G A12, which Eq. 22 and UCM share) and against the FEM's upper-convected Maxwell "
        "stress. ∇U is uniform, so every strategy is exact in space: node and element are both Eq. 22 "
        "(and differ from UCM in σ11 only, which Eq. 22 relaxes twice as fast), ucm is UCM to the time error.",
        ["relaxation", "σ12 vs Eq. 46 (max rel.)", "σ11 vs UCM", "σ12 vs UCM", "σ22 vs UCM"], rows,
    )


@section("relaxation", "Three reference relaxations: Eq. 35, Eq. 22 per triangle, UCM per triangle", order=25)
def build(out: Path, quick: bool) -> str:
    """Shear side by side and frame independence (module doc)."""
    return "\n".join([
        "### On the oscillatory shear\n", _shear(out, quick),
        "### Frame independence: a network that travels\n", _frame_independence(out, quick),
    ])
