"""Report section for the cell relaxing from a shape mode in unbounded fluid (the whole cell model).

Every number comes from the scene's two methods
(:mod:`comparisons.scenes.cell_relaxation`) and its exact membrane-only rate
:func:`~comparisons.scenes.cell_relaxation.membrane_only_rate`.  The order:

1. the FEM's outer disk, chosen by measurement (membrane-only rate against
   the exact one as the disk grows);
2. the membrane-only limit: both methods against the exact rate, the particle
   method also against its own linearised operator, over four meshes;
3. the whole cell (Table 1, law ``standard``) with and without relaxation:
   the FEM's self-convergence, then the particle method's amplitude history
   against the FEM over the meshes, with the fitted order.

The measuring functions are public so that the tests call what the report shows.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from comparisons.cache import memo
from comparisons.convergence import fit_order
from comparisons.reporting import SectionText, publish, section
from comparisons.scenes.cell_relaxation import (CellRelaxationParams, exact_amplitude, membrane_only_rate,
                                                run_fem as _run_fem, run_lagrangian as _run_lagrangian)

run_fem = memo(_run_fem)
run_lagrangian = memo(_run_lagrangian)

BASE = CellRelaxationParams()
#: The membrane-only limit: no network force, no membrane stiffness (scene doc).
MEMBRANE_ONLY = {"shear_modulus": 0.0, "bulk_modulus": 0.0, "membrane_stiffness": 0.0, "t_end": 0.04,
                 "n_outputs": 16}
#: λ_T comparable to the decay time (1/79 s at Table 1): 1e-4 min = 6 ms.
RELAXATION_TIME = 1e-4
#: Particle meshes (mesh_size, µm): 66, 123, 211, 411 nodes; 22 to 63 membrane nodes.
PARTICLE_MESHES = (2.3, 1.6, 1.15, 0.8)
QUICK_PARTICLE_MESHES = (2.3, 1.6)
#: The FEM reference: h = 1 µm, outer disk 256 R0 (truncation 1.7e-5 a0 against 1024 R0 at h = 2),
#: BDF2 at 3.125e-5 s (time error ~6e-6 a0: 1.4e-3, 3.6e-4, 6.9e-5 a0 at 5e-4, 2.5e-4, 1.25e-4 s
#: against 6.25e-5 s, second order).  Its own mesh error is estimated from the self-convergence.
FEM_REFERENCE = {"fem_mesh_size": 1.0, "fem_outer_ratio": 256.0, "fem_dt": 3.125e-5}
QUICK_FEM_REFERENCE = {"fem_mesh_size": 2.8, "fem_outer_ratio": 64.0, "fem_dt": 2.5e-4}
#: FEM self-convergence meshes, against the reference mesh at the same outer disk and step.
FEM_MESHES = (2.8, 2.0, 1.4)
QUICK_FEM_MESHES = (4.0, 3.4)
#: Outer disk radii (over R0) of the truncation study, on the h = 2 mesh.
OUTER_RATIOS = (16.0, 64.0, 256.0, 1024.0)
QUICK_OUTER_RATIOS = (8.0, 16.0, 32.0)


#: The quick variant runs two decay times only.
QUICK_TIMES = {"t_end": 0.01, "n_outputs": 10}


def _settings(quick: bool) -> dict:
    return QUICK_FEM_REFERENCE if quick else FEM_REFERENCE


def _base(quick: bool, **values) -> CellRelaxationParams:
    return replace(BASE, **values, **(QUICK_TIMES if quick else {}))


def _truncation_points(quick: bool) -> tuple[tuple[float, ...], float, float, list[CellRelaxationParams]]:
    ratios = QUICK_OUTER_RATIOS if quick else OUTER_RATIOS
    mesh, dt = (4.0, 5e-4) if quick else (2.0, 1e-4)
    return ratios, mesh, dt, [replace(BASE, **MEMBRANE_ONLY, fem_mesh_size=mesh, fem_outer_ratio=r, fem_dt=dt)
                              for r in ratios]


def truncation(quick: bool) -> dict:
    """FEM membrane-only rate against the outer disk's radius: its error against the exact rate, and its
    change against the largest disk (the truncation alone, the mesh's and the step's error removed),
    with that change's fitted exponent in ``R0/R∞``."""
    ratios, mesh, dt, points = _truncation_points(quick)
    runs = [run_fem(p) for p in points]
    rates = np.array([r.extra["decay_rate_s"] for r in runs])
    change = np.abs(rates[:-1] - rates[-1]) / rates[-1]
    return {"ratio": list(ratios), "rate_rel": [r.errors["decay_rate_rel"] for r in runs],
            "change": list(change) + [0.0], "exponent": fit_order(np.reciprocal(ratios[:-1]), change),
            "mesh": mesh, "dt": dt}


def _membrane_only_points(quick: bool) -> list[CellRelaxationParams]:
    return [replace(BASE, **MEMBRANE_ONLY, mesh_size=h) for h in (QUICK_PARTICLE_MESHES if quick else PARTICLE_MESHES)]


def _membrane_only_fem(quick: bool) -> CellRelaxationParams:
    return replace(BASE, **MEMBRANE_ONLY, **_settings(quick))


def membrane_only(quick: bool) -> dict:
    """Both methods in the membrane-only limit against the exact rate (particle over the meshes)."""
    meshes = QUICK_PARTICLE_MESHES if quick else PARTICLE_MESHES
    runs = [run_lagrangian(p) for p in _membrane_only_points(quick)]
    fem = run_fem(_membrane_only_fem(quick))
    spacing = [r.extra["mean_membrane_spacing_um"] for r in runs]
    own = [float(np.max(np.abs(r.series["amplitude"] - np.array(r.extra["discrete_membrane_only"]))))
           / BASE.amplitude for r in runs]
    return {"meshes": list(meshes), "runs": runs, "fem": fem, "spacing": spacing,
            "rate_rel": [r.errors["decay_rate_rel"] for r in runs], "own_max": own,
            "order": fit_order(spacing, [r.errors["decay_rate_rel"] for r in runs])}


def _history_error(a: np.ndarray, reference: np.ndarray) -> float:
    return float(np.max(np.abs(np.asarray(a) - np.asarray(reference))) / BASE.amplitude)


def _self_convergence_points(quick: bool, relaxation_time: float) -> list[CellRelaxationParams]:
    """The FEM reference, then the coarser meshes at its outer disk and step."""
    base = replace(_base(quick, relaxation_time=relaxation_time), **_settings(quick))
    return [base] + [replace(base, fem_mesh_size=h) for h in (QUICK_FEM_MESHES if quick else FEM_MESHES)]


def fem_self_convergence(quick: bool, relaxation_time: float = float("inf")) -> dict:
    """The whole cell on the FEM meshes against a finer one (same outer disk and step)."""
    meshes, finest = QUICK_FEM_MESHES if quick else FEM_MESHES, _settings(quick)["fem_mesh_size"]
    base, *points = _self_convergence_points(quick, relaxation_time)
    reference = run_fem(base).series["amplitude"]
    errors = [_history_error(run_fem(p).series["amplitude"], reference) for p in points]
    order = fit_order(meshes, errors)
    # The reference's own error, if e(h) = C h^p: the finest difference is C (h^p - h_ref^p).
    estimate = errors[-1] / ((meshes[-1] / finest) ** order - 1.0)
    return {"meshes": list(meshes), "finest": finest, "error": errors, "order": order,
            "reference_error": float(estimate)}


def _particle_points(quick: bool, relaxation_time: float, meshes: tuple[float, ...] | None = None,
                     reference: dict | None = None) -> tuple[CellRelaxationParams, list[CellRelaxationParams]]:
    """The FEM reference and the particle runs of :func:`particle_convergence`."""
    base = _base(quick, relaxation_time=relaxation_time)
    meshes = (QUICK_PARTICLE_MESHES if quick else PARTICLE_MESHES) if meshes is None else meshes
    return (replace(base, **(_settings(quick) if reference is None else reference)),
            [replace(base, mesh_size=h) for h in meshes])


def prefetch_calls(quick: bool) -> list[tuple]:
    """Every run of the section, ``(function, args)``, for the full report's pool to start early
    (:meth:`comparisons.studies.channel.TransitPool.prefetch_calls`): the section computes them
    in the order :func:`build` asks for them."""
    *_, truncated = _truncation_points(quick)
    calls = [(run_fem, (p,)) for p in truncated]
    calls += [(run_lagrangian, (p,)) for p in _membrane_only_points(quick)] + [(run_fem, (_membrane_only_fem(quick),))]
    for lam in (float("inf"), RELAXATION_TIME):
        fem, particles = _particle_points(quick, lam)
        calls += [(run_fem, (p,)) for p in _self_convergence_points(quick, lam) + [fem]]
        calls += [(run_lagrangian, (p,)) for p in particles]
    return calls


def particle_convergence(quick: bool, relaxation_time: float = float("inf"), *,
                         meshes: tuple[float, ...] | None = None, reference: dict | None = None) -> dict:
    """The particle method's amplitude history against the FEM reference over the meshes.

    Parameters
    ----------
    quick : bool
        The quick variant's times, meshes and FEM reference.
    relaxation_time : float
        λ_T (min); ``inf`` for no relaxation.
    meshes : tuple of float, optional
        Particle mesh sizes (µm) instead of the variant's.
    reference : dict, optional
        The FEM reference's settings (``fem_mesh_size``, ``fem_outer_ratio``, ``fem_dt``) instead
        of the variant's.
    """
    fem_point, points = _particle_points(quick, relaxation_time, meshes, reference)
    meshes = tuple(p.mesh_size for p in points)
    fem = run_fem(fem_point)
    runs = [run_lagrangian(p) for p in points]
    spacing = [r.extra["mean_membrane_spacing_um"] for r in runs]
    errors = [_history_error(r.series["amplitude"], fem.series["amplitude"]) for r in runs]
    return {"meshes": list(meshes), "spacing": spacing, "error": errors, "order": fit_order(spacing, errors),
            "runs": runs, "fem": fem}


def _plot(ax, t, curves, title):
    for label, a, style in curves:
        ax.semilogy(t * 1e3, np.abs(a) / BASE.amplitude, style, label=label)
    ax.set_xlabel("t (ms)")
    ax.set_ylabel("|a(t)| / a(0)")
    ax.set_title(title)
    ax.legend(fontsize=7)


@section("cell-relaxation", "The cell relaxing in unbounded fluid (Sections 2 and 4.1)", order=45)
def build(out: Path, quick: bool) -> SectionText:
    """The section: outer disk, membrane-only limit, whole cell with and without relaxation."""
    import matplotlib.pyplot as plt

    parts = []
    cut = truncation(quick)
    parts.append("### The FEM's outer disk\n")
    parts.append(
        f"Membrane-only rate of the FEM (h = {cut['mesh']:g} µm, BDF2 {cut['dt']:g} s) against the exact "
        f"nγ/(4μR) = {membrane_only_rate(2, BASE.gamma, BASE.mu, BASE.radius):g}/s as the no-slip outer "
        "disk grows, and its change against the largest disk (the truncation alone): that goes like "
        f"(R0/R∞)^{cut['exponent']:.2f} (the outer flow of mode 2 decays like 1/r), down to the mesh's own "
        f"error; hence the reference's R∞ = {_settings(quick)['fem_outer_ratio']:g} R0.\n\n"
        + _table(["R∞/R0", "rate error (rel.)", "change against the largest"],
                 zip(cut["ratio"], cut["rate_rel"], cut["change"])))

    mem = membrane_only(quick)
    t = mem["fem"].series["t"]
    fig, ax = plt.subplots(figsize=(6, 4))
    curves = [("exact e^{-σt}", exact_amplitude(replace(BASE, **MEMBRANE_ONLY), t) , "k-"),
              ("FEM", mem["fem"].series["amplitude"], "C0o")]
    curves += [(f"particles, {r.size['n_nodes']} nodes", r.series["amplitude"], f"C{i + 1}--")
               for i, r in enumerate(mem["runs"])]
    _plot(ax, t, curves, "membrane only (G = K = k = 0)")
    columns = {"t_s": t, "exact": curves[0][1], "fem": mem["fem"].series["amplitude"]}
    columns.update({f"particles_{r.size['n_nodes']}": r.series["amplitude"] for r in mem["runs"]})
    rows = [[r.size["n_nodes"], h, r.extra["decay_rate_s"], rel, own, r.extra["area_drift"]]
            for r, h, rel, own in zip(mem["runs"], mem["spacing"], mem["rate_rel"], mem["own_max"])]
    rows.append([f"FEM ({mem['fem'].size['n_dofs']} DOFs)", "", mem["fem"].extra["decay_rate_s"],
                 mem["fem"].errors["decay_rate_rel"], "", ""])
    parts.append("### Membrane only: the exact rate\n")
    parts.append(publish(
        out, "cell_relaxation_membrane_only", fig, columns,
        f"The particle method's rate converges to the exact one at order {mem['order']:.2f} in the membrane "
        f"spacing (membrane = {BASE.membrane}, ε = {BASE.epsilon_ratio:g} of the spacing: the channel's "
        f"0.4 µm at 66 nodes), and the FEM is within {mem['fem'].errors['decay_rate_rel']:.1e} of it. "
        "Every particle run follows its own operator linearised at t = 0 (last-but-one column), so its "
        "error is the discretisation's: the paper's second-order differencing of Eq. 58 and the line "
        "density's interpolation, which damp a mode of few nodes per wavelength (lagrangian.spreading), "
        "and the blobs' smoothing, O(ε).",
        ["nodes", "membrane spacing (µm)", "rate (1/s)", "rate error (rel.)", "max |a - own operator|/a0",
         "area drift"], rows))

    orders = []
    for label, lam in (("λ_T = inf (poroelastic)", float("inf")),
                       (f"λ_T = {RELAXATION_TIME:g} min = {RELAXATION_TIME * 60e3:g} ms", RELAXATION_TIME)):
        self_conv = fem_self_convergence(quick, lam)
        conv = particle_convergence(quick, lam)
        orders.append(conv["order"])
        t = conv["fem"].series["t"]
        fig, ax = plt.subplots(figsize=(6, 4))
        curves = [("FEM reference", conv["fem"].series["amplitude"], "k-"),
                  ("exact, membrane only", exact_amplitude(BASE, t), "k:")]
        curves += [(f"particles, {r.size['n_nodes']} nodes", r.series["amplitude"], f"C{i + 1}--")
                   for i, r in enumerate(conv["runs"])]
        _plot(ax, t, curves, f"Table 1 cell, {label}")
        columns = {"t_s": t, "fem": conv["fem"].series["amplitude"]}
        columns.update({f"particles_{r.size['n_nodes']}": r.series["amplitude"] for r in conv["runs"]})
        name = "cell_relaxation_" + ("poroelastic" if lam == float("inf") else "relaxing")
        rows = [[r.size["n_nodes"], h, r.extra["decay_rate_s"], e, r.extra["area_drift"]]
                for r, h, e in zip(conv["runs"], conv["spacing"], conv["error"])]
        rows.append(["FEM", "", conv["fem"].extra["decay_rate_s"], "", ""])
        parts.append(f"### Whole cell, {label}\n")
        parts.append(
            "FEM self-convergence (max over t of |Δa|/a0 against the reference, h = "
            f"{self_conv['finest']:g} µm, same outer disk and step): order {self_conv['order']:.2f}, so the "
            f"reference's own mesh error is about {self_conv['reference_error']:.1e} a0.\n\n"
            + _table(["FEM h (µm)", "max |Δa|/a0"], zip(self_conv["meshes"], self_conv["error"])) + "\n")
        parts.append(publish(
            out, name, fig, columns,
            f"The particle method's amplitude history converges to the FEM's at order {conv['order']:.2f} "
            f"in the membrane spacing; its finest error is {conv['error'][-1]:.2e} a0, "
            f"{conv['error'][-1] / self_conv['reference_error']:.0f} times the FEM reference's estimated "
            f"error (and {conv['error'][0] / self_conv['reference_error']:.0f} times at the paper's 66 nodes).",
            ["nodes", "membrane spacing (µm)", "fitted rate (1/s)", "max |a - a_FEM|/a0", "area drift"], rows))
    finding = (f"In unbounded fluid the particle method converges in its membrane spacing: the membrane-only rate "
               f"to the exact nγ/(4μR) at order {mem['order']:.2f}, and the whole cell's amplitude to the FEM's at "
               f"order {orders[0]:.2f} (poroelastic) and {orders[1]:.2f} (λ_T = {RELAXATION_TIME:g} min).")
    return SectionText("\n".join(parts), finding)


def _table(header, rows) -> str:
    from comparisons.reporting import markdown_table

    return markdown_table(header, [list(r) for r in rows])
