r"""Oscillatory shear: the paper's deformation relaxation against UCM and linear Maxwell.

A square is sheared with the prescribed velocity
:math:`\mathbf U = (\gamma y\cos 2\pi\omega t, 0)` (paper Eq. 38), so the
velocity gradient is uniform and every model reduces to ODEs in time.  The
paper relaxes the *reference configuration* (Eq. 35); for the deformation
:math:`\mathcal A = \partial\mathbf X/\partial\mathbf s` this gives Eq. 22,

.. math:: \dot{\mathcal A} = \nabla\mathbf U\,\mathcal A
          - \frac{1}{\lambda_T}\big(\mathcal A - I\big)\mathcal A ,

with the Cauchy stress :math:`\sigma = G\mathcal A\mathcal A^T` (Eq. 14).  Its
shear stress is :math:`\sigma_{12} = G\mathcal A_{12}` with the closed form of
Eq. 46.  Two continuum Maxwell fluids are driven the same way:

* linear Maxwell (Eq. 50), :math:`\lambda_T\dot\tau + \tau = G\lambda_T(\nabla\mathbf U + \nabla\mathbf U^T)`:
  the same :math:`\sigma_{12}` (Eq. 51) and no normal stress;
* upper-convected Maxwell (Eq. 18): the same :math:`\sigma_{12}` again, but a
  first normal stress :math:`\sigma_{11} - G = Gm` with
  :math:`\lambda_T\dot m + m = 2\lambda_T\gamma\cos(2\pi\omega t)\mathcal A_{12}`,
  where Eq. 22 has :math:`\lambda_T\dot m + 2m` on the left: the paper's model
  relaxes normal stress twice as fast.

The three agree to :math:`O(\gamma)` and part at :math:`O(\gamma^2)`, which a
large amplitude makes visible.  The particle method (Eq. 22 on a mesh,
integrated with RK4) and the finite-element continuum models (at every
quadrature point) are run by the ``shear`` scene.  Run
``python examples/ex02_shear.py`` (``--quick`` for a shorter run).
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

import numpy as np

from comparisons.scenes.shear import ShearParams, exact_A12, run_fem, run_lagrangian


def solve(quick: bool = False, gamma: float = 2.0) -> dict:
    """Mean stresses of the three models; ``gamma`` large enough to show the O(γ²) terms."""
    p = ShearParams(gamma=gamma, t_end=1.0 if quick else 3.0, mesh_size=0.5 if quick else 0.2)
    return {
        "params": p,
        "Eq. 22 (particle method)": run_lagrangian(p),
        "UCM (Eq. 18, FEM)": run_fem(replace(p, model="ucm")),
        "linear Maxwell (Eq. 50, FEM)": run_fem(replace(p, model="linear-maxwell")),
    }


def visualize(solution: dict, path: Path) -> Path:
    """Shear stress (with Eq. 46) and first normal stress against time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    p = solution["params"]
    fig, (shear, normal) = plt.subplots(1, 2, figsize=(10, 3.6))
    for (name, result), style in zip(((k, v) for k, v in solution.items() if k != "params"),
                                     ("-", "--", ":")):
        t = result.series["t"]
        shear.plot(t, result.series["sigma12"], style, lw=2, label=name)
        normal.plot(t, np.asarray(result.series["sigma11"]) - p.shear_modulus, style, lw=2, label=name)
    t = np.linspace(0.0, p.t_end, 400)
    shear.plot(t, p.shear_modulus * exact_A12(t, p.gamma, p.omega, p.relaxation_time), "k", lw=0.8,
               label="G A12 of Eq. 46 (exact)")
    shear.set(xlabel="t", ylabel="σ12", title=f"shear stress, γ = {p.gamma:g}")
    normal.set(xlabel="t", ylabel="σ11 - G", title="first normal stress (zero for linear Maxwell)")
    shear.legend(fontsize=7)
    normal.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="a shorter run on a coarser mesh")
    parser.add_argument("--out", default="ex02_shear.png", help="figure file")
    args = parser.parse_args(argv)
    solution = solve(args.quick)
    for name, result in solution.items():
        if name != "params":
            peak = float(np.max(np.abs(np.asarray(result.series["sigma11"]) - solution["params"].shear_modulus)))
            errors = ", ".join(f"{k} = {v:.2e}" for k, v in result.errors.items())
            print(f"{name}: {errors}; max |sigma11 - G| = {peak:.3g}")
    print(f"wrote {visualize(solution, Path(args.out))}")


if __name__ == "__main__":
    main()
