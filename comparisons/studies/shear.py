"""Report section for the oscillatory shear (paper Figs. 3 and 4, and Eq. 22 against UCM).

Every number here comes from the scene's own methods
(:mod:`comparisons.scenes.shear`); this module only chooses the settings,
tabulates and plots.
"""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from comparisons.convergence import fit_order
from comparisons.cache import memo
from comparisons.reporting import claim, publish, save_table, section
from comparisons.speed import speed_chart
from comparisons.scenes.shear import ShearParams, exact_A12, run_fem as _run_fem, run_lagrangian as _run_lagrangian
from lagrangian.integrators import EXPLICIT

# The scene runs, through the report's cache (a re-run of an unchanged tree reuses them).
run_fem = memo(_run_fem)
run_lagrangian = memo(_run_lagrangian)

#: Time of the paper's Fig. 3b, near a peak of A12.
T_CHECK = 2.2

#: Time steps per integrator for the convergence study, each dividing 2.2: each
#: range stays in the asymptotic regime (RK4 from dt = 0.1 is not quite: the
#: local slope from 0.1 to 0.05 is 3.83, against 3.96 from 0.025 to 0.0125) and above round-off (RK4 errors reach ~1e-13 at dt = 1e-3).
STEPS = {
    "euler": [1e-2, 5e-3, 2e-3, 1e-3, 5e-4, 2e-4, 1e-4],
    "midpoint": [4e-2, 2e-2, 1e-2, 5e-3, 2e-3, 1e-3],
    "rk4": [5e-2, 2.5e-2, 1.25e-2, 6.25e-3],
}
QUICK_STEPS = {"euler": [1e-2, 5e-3, 2.5e-3], "midpoint": [4e-2, 2e-2, 1e-2], "rk4": [5e-2, 2.5e-2, 1.25e-2]}


def step_error(p: ShearParams, integrator: str, dt: float, t_check: float = T_CHECK) -> float:
    """``|A12(t_check) - Eq. 46| / max_t |Eq. 46|`` of the particle method with one integrator."""
    return step_point(p, integrator, dt, t_check)[0]


@memo
def step_point(p: ShearParams, integrator: str, dt: float, t_check: float = T_CHECK) -> tuple[float, float]:
    """The :func:`step_error` of one run and its wall time (s, one run outside the cache)."""
    start = time.perf_counter()
    run = _run_lagrangian(replace(p, integrator=integrator, dt=dt, t_end=t_check, output_dt=t_check))
    wall = time.perf_counter() - start
    t = np.linspace(0.0, p.t_end, 5001)
    scale = np.max(np.abs(exact_A12(t, p.gamma, p.omega, p.relaxation_time)))
    exact = exact_A12(t_check, p.gamma, p.omega, p.relaxation_time)
    return float(abs(run.series["A12"][-1] - exact) / scale), wall


def _time_history(out: Path, quick: bool) -> str:
    import matplotlib.pyplot as plt

    p = ShearParams()
    dt_euler = 1e-3 if quick else 1e-4
    runs = {
        f"euler, dt={dt_euler:g}": run_lagrangian(replace(p, integrator="euler", dt=dt_euler)),
        "rk4, dt=0.01": run_lagrangian(replace(p, integrator="rk4", dt=1e-2)),
    }
    t = next(iter(runs.values())).series["t"]
    exact = exact_A12(t, p.gamma, p.omega, p.relaxation_time)
    scale = np.max(np.abs(exact))
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    top.plot(t, exact, "k-", lw=2.5, label="Eq. 46 (exact)")
    columns = {"t": t, "A12_exact": exact}
    rows = []
    for label, run in runs.items():
        a12 = run.series["A12"]
        top.plot(t, a12, "--", label=f"particle method, {label}")
        err = np.abs(a12 - exact) / scale
        bottom.semilogy(t[1:], np.maximum(err[1:], 1e-17), label=label)
        columns[f"A12 {label}"] = a12
        rows.append([label, run.errors["A12_max_rel"]])
    euler_error = runs[f"euler, dt={dt_euler:g}"].errors["A12_max_rel"]
    claim("Fig. 3a", "the particle method's A12 follows the exact Eq. 46", "curves on top of each other",
          f"max relative error {euler_error:.2e} (euler, dt = {dt_euler:g})",
          f"pvcell run shear --set integrator=euler --set dt={dt_euler:g}", euler_error < 1e-3)
    top.set_ylabel("A12 (dimensionless)")
    top.legend()
    bottom.set_xlabel("t (arb. time)")
    bottom.set_ylabel("|A12 - exact| / max|exact|")
    bottom.legend()
    return publish(
        out, "shear_A12_history", fig, columns,
        "A12 of the particle method (reference relaxation, Eq. 35) against the exact Eq. 46 over t in [0, 5] "
        "(paper Fig. 3a), and the relative error over time. Both integrators track the exact solution; the "
        "error of forward Euler is first order in dt, that of RK4 is smaller by orders of magnitude at a "
        "hundred times the step.",
        ["run", "A12_max_rel"], rows,
    )


def _step_convergence(out: Path, quick: bool) -> str:
    import matplotlib.pyplot as plt

    p = ShearParams()
    steps = QUICK_STEPS if quick else STEPS
    for name in EXPLICIT:  # warm-up: the first run of a scheme pays for loading, not stepping
        _run_lagrangian(replace(p, integrator=name, dt=0.05, t_end=0.1, output_dt=0.1))
    fig, ax = plt.subplots(figsize=(6, 4.5))
    columns: dict[str, list] = {"integrator": [], "dt": [], "error_at_2.2": [], "wall_s": []}
    rows = []
    for name in EXPLICIT:
        dts = np.array(steps[name])
        errors, walls = np.array([step_point(p, name, dt) for dt in dts]).T
        order = fit_order(dts, errors)
        ax.loglog(dts, errors, "o-", label=f"{name} (fitted order {order:.2f})")
        columns["integrator"] += [name] * len(dts)
        columns["dt"] += dts.tolist()
        columns["error_at_2.2"] += errors.tolist()
        columns["wall_s"] += walls.tolist()
        rows.append([name, EXPLICIT[name].order, f"{order:.3f}", float(errors.min())])
        if name == "euler":
            claim("Fig. 3b", "forward Euler converges at first order in dt", "order 1",
                  f"fitted order {order:.3f} (dt {dts.max():g} to {dts.min():g})", "pvcell report (shear section)",
                  abs(order - 1.0) <= 0.1)
    ax.set_xlabel("dt (arb. time)")
    ax.set_ylabel("|A12(2.2) - exact| / max|exact|")
    ax.legend()
    text = publish(
        out, "shear_step_convergence", fig, columns,
        "Error of A12 at t = 2.2 against the time step for each registered integrator (paper Fig. 3b, "
        "where forward Euler shows order 1). There is no spatial error in this scene, so the fitted slopes "
        "are the integrators' orders.",
        ["integrator", "design order", "fitted order", "smallest error"], rows,
    )
    speed = speed_chart(
        out, "shear_speed_accuracy", columns["integrator"],
        [f"{i}, dt {d:g}" for i, d in zip(columns["integrator"], columns["dt"])],
        columns["wall_s"], columns["error_at_2.2"], error_label="|A12(2.2) - exact| / max|exact|",
        caption="The same runs as error against wall time (one run each, after a warm-up of every scheme): "
                "there is no spatial error, so the chart compares the integrators alone. RK4 reaches any "
                "error below 1e-4 at a small fraction of the others' cost; forward Euler is never on the "
                "front except at the coarsest errors.",
    )
    return text + "\n#### Speed against accuracy\n\n" + speed


def _linear_maxwell(out: Path, quick: bool) -> str:
    import matplotlib.pyplot as plt

    base = ShearParams(gamma=1e-3)
    names = ("sigma11", "sigma12", "sigma22")

    def differences(p: ShearParams) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        model = run_lagrangian(p)
        maxwell = run_fem(replace(p, model="linear-maxwell"))
        t = model.series["t"]
        return t, {
            k: np.abs(model.series[k] - maxwell.series[k]) / np.max(np.abs(maxwell.series[k])) for k in names
        }

    t, diff = differences(base)
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.5))
    for k in names:
        left.semilogy(t[1:], np.maximum(diff[k][1:], 1e-18), label=k)
    left.axhline(base.gamma**2, color="k", ls=":", label="γ² = 1e-6")
    left.set_xlabel("t (arb. time)")
    left.set_ylabel("|σ_model - σ_linear Maxwell| / max|σ_linear Maxwell|")
    left.legend(loc="lower right", fontsize=8)
    left.set_title("γ = 1e-3 (exact zeros drawn at 1e-18)")
    gammas = np.array([1e-1, 3e-2, 1e-2, 3e-3, 1e-3] if not quick else [1e-1, 1e-2, 1e-3])
    peak = np.array([differences(replace(base, gamma=g, t_end=2.0 if quick else 5.0))[1]["sigma11"].max()
                     for g in gammas])
    order = fit_order(gammas, peak)
    right.loglog(gammas, peak, "o-", label=f"max over t of σ11 difference (slope {order:.2f})")
    right.loglog(gammas, gammas**2, "k:", label="γ²")
    right.set_xlabel("γ (1/arb. time)")
    right.set_ylabel("max_t relative σ11 difference")
    right.legend()
    others = max(float(diff["sigma12"].max()), float(diff["sigma22"].max()))
    claim("Fig. 4", "particle method and linearised Maxwell differ only in σ11, at O(γ²)", "order 2 in γ",
          f"σ11 difference order {order:.2f}; σ12, σ22 differ by {others:.1e}", "pvcell report (shear section)",
          abs(order - 2.0) <= 0.1 and others < 1e-6)
    csv2 = save_table(out, "shear_linear_maxwell_gamma", {"gamma": gammas, "sigma11_max_rel_diff": peak})
    rows = [[k, float(diff[k].max())] for k in names]
    return publish(
        out, "shear_linear_maxwell", fig, {"t": t, **{f"{k}_rel_diff": diff[k] for k in names}},
        f"Left (paper Fig. 4): at γ = 1e-3 the particle method's stress differs from the linearised Maxwell "
        f"model (FEM, Eq. 50) only in σ11, by G A12² (Eq. 49 against Eq. 52), below γ²; σ12 and σ22 agree to "
        f"the time-integration error. Right: the σ11 difference scales as γ^{order:.2f} (table "
        f"[{csv2}]({csv2})), the quadratic order the paper claims.",
        ["component", "max relative difference at γ = 1e-3"], rows,
    )


def _ucm(out: Path, quick: bool) -> str:
    import matplotlib.pyplot as plt

    p = ShearParams()
    model = run_fem(replace(p, model="relaxation"))
    ucm = run_fem(replace(p, model="ucm"))
    G = p.shear_modulus
    t = model.series["t"]
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.5))
    left.plot(t, model.series["sigma11"] - G, label="Eq. 22 (paper's model): σ11 - G")
    left.plot(t, ucm.series["sigma11"] - G, label="UCM, Eq. 18: σ11 - G")
    left.plot(t, model.series["sigma12"], ":", label="Eq. 22: σ12")
    left.plot(t, ucm.series["sigma12"], "--", label="UCM: σ12")
    left.set_xlabel("t (arb. time)")
    left.set_ylabel("stress (arb. stress)")
    left.legend(fontsize=8)
    rows = []
    columns = {"t": t}
    for k in ("sigma11", "sigma12", "sigma22"):
        d = np.abs(model.series[k] - ucm.series[k]) / G
        rows.append([k, float(d.max())])
        columns[f"{k}_model"] = model.series[k]
        columns[f"{k}_ucm"] = ucm.series[k]
        if k != "sigma22":
            right.semilogy(t[1:], np.maximum(d[1:], 1e-17), label=f"|Δ{k}| / G")
    late = t > 5 * p.relaxation_time
    ratio = float(np.max(np.abs(ucm.series["sigma11"][late] - G)) / np.max(np.abs(model.series["sigma11"][late] - G)))
    right.set_xlabel("t (arb. time)")
    right.set_ylabel("|σ_Eq.22 - σ_UCM| / G")
    right.legend()
    return publish(
        out, "shear_ucm", fig, columns,
        f"At γ = 0.5 the paper's deformation relaxation (Eq. 22) and the upper-convected Maxwell model "
        f"(Eq. 18), both solved by the FEM reference, give the same shear stress σ12 and σ22 = G to the "
        f"integration tolerance; they differ only in the first normal stress σ11, which Eq. 22 relaxes at "
        f"rate 2/λ_T and UCM at 1/λ_T. After the transient (t > 5 λ_T) UCM's normal-stress excursion is "
        f"{ratio:.2f} times the paper model's.",
        ["component", "max over t of abs(Eq. 22 - UCM) / G"], rows,
    )


@section("shear", "Oscillatory shear (paper Section 3.1)", order=10)
def build(out: Path, quick: bool) -> str:
    """The shear section: Fig. 3a, Fig. 3b, Fig. 4, and Eq. 22 against UCM."""
    return "\n".join(
        [
        "### A12 over time (Fig. 3a)\n", _time_history(out, quick),
        "### Time-step convergence at t = 2.2 (Fig. 3b)\n", _step_convergence(out, quick),
        "### Against the linearised Maxwell model (Fig. 4)\n", _linear_maxwell(out, quick),
        "### Against the upper-convected Maxwell model\n", _ucm(out, quick),
        ]
    )
