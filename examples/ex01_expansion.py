r"""The expanding disk: exact series, finite elements and particles, side by side.

The boundary of the unit disk is pushed outward at speed :math:`U_0`
(paper Section 3.2, Eq. 55).  The network moves by the force balance
:math:`\xi \mathbf U = \nabla\cdot\boldsymbol\sigma` (Eq. 6 with no fluid) and
relaxes as a Maxwell material of relaxation time :math:`\lambda_T`.
Linearised about rest (Eqs. A.5-A.8) the radial velocity obeys

.. math:: \lambda_T \partial_t U_r + U_r = \frac{2G\lambda_T}{\xi}
          \Big(U_r'' + \frac{U_r'}{r} - \frac{U_r}{r^2}\Big),
          \qquad U_r(R, t) = U_0,\quad U_r(r, 0) = 0,

a diffusion of the boundary's motion inward, balanced by relaxation.  Its
steady state is :math:`U_r/U_0 = I_1(\alpha r)/I_1(\alpha R)` with
:math:`\alpha^2 = \xi/(2G\lambda_T)`: a boundary layer of thickness
:math:`1/\alpha`.

Three descriptions of the same material are compared at three times:

* the continuum's exact solution, the Appendix-A series (Eq. A.17);
* its finite-element approximation (curved P2 triangles, BDF2 in time);
* the paper's particle method, a *discrete* Maxwell network: triangles whose
  stress comes from their deformation gradient (Eqs. 10-13), with a
  reference position at each node relaxing toward the current one (Eq. 35).
  It is advanced here with the linearly implicit ``ros2``.

The figure shows :math:`U_r/U_0` against the initial radius of each node
(top) and its difference from the series (bottom); the legend gives each
method's L2 error at the last time.  Run
``python examples/ex01_expansion.py`` (``--quick`` for coarse meshes).
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

import numpy as np

from comparisons.scenes.expansion import ExpansionParams, run_fem, run_lagrangian

TIMES = (0.01, 0.03, 0.1)


def solve(quick: bool = False) -> dict:
    """The three solutions' snapshots and the errors at ``t = 0.1``."""
    p = ExpansionParams(output_dt=0.01, integrator="ros2", dt=1e-3)
    if quick:
        p = replace(p, mesh_size=0.25, fem_mesh_size=0.2)
    particles, fem = run_lagrangian(p), run_fem(p)
    return {"params": p, "particles": particles, "fem": fem}


def visualize(solution: dict, path: Path) -> Path:
    """Three panels, one per time: the series as a line, FEM and particle nodes as dots."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    p, exact = solution["params"], solution["params"].exact()
    r = np.linspace(0.0, p.radius, 200)
    fig, axes = plt.subplots(2, len(TIMES), figsize=(10, 5), sharex=True, sharey="row",
                             gridspec_kw={"height_ratios": (2, 1)})
    for k, t in enumerate(TIMES):
        top, bottom = axes[0, k], axes[1, k]
        top.plot(r, exact.velocity(r, t) / p.u0, "k-", lw=1.5, label="exact series (continuum)")
        bottom.axhline(0.0, color="k", lw=1.0)
        for name, style in (("fem", dict(marker=".", ms=2, color="tab:blue")),
                            ("particles", dict(marker="o", ms=3, mfc="none", color="tab:red"))):
            result = solution[name]
            snap = min(result.extra["snapshots"], key=lambda s: abs(s["t"] - t))
            label = {"fem": "FEM, P2", "particles": "particle method"}[name]
            label += f" (L2 error {result.errors['U_r_L2_rel']:.1e} at t = 0.1)" if k == len(TIMES) - 1 else ""
            top.plot(snap["r0"], snap["U_r"] / p.u0, ls="none", label=label, **style)
            # The difference shows what the top row cannot: where each discretisation errs.
            bottom.plot(snap["r0"], (snap["U_r"] - exact.velocity(snap["r0"], t)) / p.u0, ls="none", **style)
        top.set_title(f"t = {t:g}")
        bottom.set_xlabel("initial radius r")
    axes[0, 0].set_ylabel("U_r / U0")
    axes[1, 0].set_ylabel("(U_r - series) / U0")
    axes[0, -1].legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="coarse meshes (seconds)")
    parser.add_argument("--out", default="ex01_expansion.png", help="figure file")
    args = parser.parse_args(argv)
    solution = solve(args.quick)
    for name in ("fem", "particles"):
        print(f"{name}: U_r_L2_rel = {solution[name].errors['U_r_L2_rel']:.3e} at t = 0.1")
    print(f"wrote {visualize(solution, Path(args.out))}")


if __name__ == "__main__":
    main()
