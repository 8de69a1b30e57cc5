r"""The explicit step limit of the particle method, found by running past it.

Linearised at rest, the free network obeys :math:`\dot{\mathbf w} =
(M^{-1}K/\xi - 1/\lambda_T)\,\mathbf w` for :math:`\mathbf w = \mathbf X -
\mathbf s` (Eqs. 6, 11-13 and 35; ``K`` the P1 stiffness of the law's
tangent, ``M`` the node areas): every mode decays, the fastest at the rate
:math:`\rho_h/\xi + 1/\lambda_T` with :math:`\rho_h \approx \kappa G/h^2` the
spectral radius of :math:`M^{-1}K`.  An explicit Runge-Kutta scheme whose
stability function keeps :math:`|R(-x)| \le 1` on :math:`[0, \beta]` is stable
only for

.. math:: \Delta t \le \frac{\beta}{\kappa G/(\xi h^2) + 1/\lambda_T},

with :math:`\kappa = 32/3` for :math:`P = JGA` from a von Neumann analysis on
the equilateral lattice (:mod:`lagrangian.stability`), :math:`\beta = 2` for
forward Euler and :math:`2.785` for RK4, and ``h`` the shortest edge.  On an
unstructured mesh this prediction is safe: the true limit lies above it.

Here the expansion scene (the paper's Section 3.2, the paper's mesh) is run
with forward Euler and RK4 at steps from half the predicted limit to three
times it.  Below the limit the error at ``t = 0.1`` is the mesh's; past the
true limit the stiffest mode grows by :math:`|R| > 1` each step until a
triangle inverts and the run stops with a message naming the limit.  The
linearly implicit ``ros2`` has no such limit (it is shown for comparison).
Run ``python examples/ex03_stability.py`` (``--quick`` for fewer steps).
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

import numpy as np

from comparisons import meshing
from comparisons.scenes.expansion import ExpansionParams, run_lagrangian
from lagrangian.diagnostics import NumericalFailure
from lagrangian.elasticity import JScaledNeoHookean
from lagrangian.integrators import INTEGRATORS
from lagrangian.stability import predicted_dt_limit

FACTORS = (0.5, 0.8, 1.0, 1.2, 1.4, 1.6, 1.8, 2.0, 2.5, 3.0)


def solve(quick: bool = False) -> dict:
    """For each scheme and step (as a multiple of the predicted limit): the error, or the failure."""
    p = ExpansionParams(mesh_size=0.2) if quick else ExpansionParams()
    h = meshing.disk(p.radius, p.mesh_size).min_edge
    law = JScaledNeoHookean(p.shear_modulus)
    factors = FACTORS[::2] + (FACTORS[-1],) if quick else FACTORS
    runs = {}
    for name in ("euler", "rk4", "ros2"):
        # ros2 is measured against euler's limit: it has none of its own.
        limit = predicted_dt_limit(INTEGRATORS["euler" if name == "ros2" else name], law, p.xi, h,
                                   p.relaxation_time)
        rows = []
        for f in factors:
            try:
                error, message = run_lagrangian(replace(p, integrator=name, dt=f * limit)).errors["U_r_L2_rel"], ""
            except NumericalFailure as failure:
                error, message = np.nan, str(failure)
            rows.append((f, f * limit, error, message))
        runs[name] = {"limit": limit, "rows": rows}
    return {"params": p, "h": h, "runs": runs}


def stability_summary(rows) -> str:
    """The largest stable and the smallest unstable step, as multiples of the predicted limit.

    A run is stable when its error stays within ten times the smallest one: below the
    limit the error is the mesh's and barely moves with dt, while a growing mode, even
    one caught before it inverts a triangle, multiplies it.
    """
    errors = np.array([error for _, _, error, _ in rows], dtype=float)
    floor = np.nanmin(errors)
    stable = [f for (f, *_), e in zip(rows, errors) if e <= 10.0 * floor]
    unstable = [f for (f, *_), e in zip(rows, errors) if not e <= 10.0 * floor]
    return (f"stable up to {max(stable):g} x, " +
            (f"unstable from {min(unstable):g} x" if unstable else "never unstable here"))


def visualize(solution: dict, path: Path) -> Path:
    """Error at t = 0.1 against dt / predicted limit; failed runs drawn as crosses on the top axis."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4))
    top = 1.0
    for k, ((name, run), colour) in enumerate(zip(solution["runs"].items(), ("tab:red", "tab:blue", "tab:green"))):
        f, _, error, _ = map(np.array, zip(*run["rows"]))
        error = error.astype(float)
        ok = np.isfinite(error)
        label = f"{name} (predicted limit {run['limit']:.2g})" if name != "ros2" else "ros2 (linearly implicit)"
        ax.semilogy(f[ok], error[ok], "o-", color=colour, label=label)
        # One row of crosses per scheme, so that a scheme's failures do not hide another's.
        ax.semilogy(f[~ok], np.full((~ok).sum(), top * 2.0**k), "x", color=colour, ms=10, mew=2)
    ax.axvline(1.0, color="k", ls=":", lw=1)
    ax.text(1.02, 2e-4, "predicted\nlimit", fontsize=8)
    ax.set(xlabel="dt / predicted explicit limit (forward Euler's for ros2)", ylabel="U_r_L2_rel at t = 0.1",
           title="Running past the explicit limit (x: the run stopped)", ylim=(1e-4, 8 * top))
    ax.legend(fontsize=8, loc="center left")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="a coarser mesh and fewer steps sizes")
    parser.add_argument("--out", default="ex03_stability.png", help="figure file")
    args = parser.parse_args(argv)
    solution = solve(args.quick)
    for name, run in solution["runs"].items():
        print(f"{name}: predicted limit {run['limit']:.3g}; {stability_summary(run['rows'])}")
    message = next((m for run in solution["runs"].values() for *_, m in run["rows"] if m), "")
    if message:
        print(f"the message of a failed run: {message}")
    print(f"wrote {visualize(solution, Path(args.out))}")


if __name__ == "__main__":
    main()
