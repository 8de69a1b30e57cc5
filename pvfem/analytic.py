r"""Exact solution of the linear-expansion test (paper Section 3.2, Appendix A).

A disk of radius :math:`R` of porous viscoelastic network, with the simple
constitutive law :math:`\sigma = G\mathcal A\mathcal A^T` (Eq. A.1) and zero
fluid velocity, has its boundary pushed outwards with the prescribed radial
velocity :math:`U_0`.  Linearising the upper-convected Maxwell model about
:math:`\sigma = GI` (Eqs. A.5-A.6) gives, for the radial network velocity
:math:`U_r(r, t)` (Eq. A.8),

.. math:: \lambda_T\,\partial_t U_r + U_r = D\,\Big(U_r'' + \frac{U_r'}{r}
          - \frac{U_r}{r^2}\Big), \qquad D = \frac{2G\lambda_T}{\xi},

with :math:`U_r(R, t) = U_0` and :math:`U_r(r, 0) = 0`.  Here
:math:`\lambda_T` = ``relaxation_time``, :math:`G` = ``shear_modulus``,
:math:`\xi` = ``xi`` (drag coefficient), :math:`U_0` = ``u0``.

General radius
--------------
The paper writes parts of the appendix with :math:`R = 1` (:math:`V(1) =
U_0`, integrals over :math:`[0, 1]`, :math:`c_k` "the zeros of
:math:`J_1`").  This module is written for a general radius :math:`R`:
:math:`c_k = j_{1,k}/R` with :math:`j_{1,k}` the :math:`k`-th positive zero of
:math:`J_1`, :math:`V(R) = U_0`, and the inner product is
:math:`\langle f, g\rangle = \int_0^R r f g\,dr`.  For :math:`R = 1` every
formula reduces to the paper's.

Solution (Eqs. A.11-A.17)
-------------------------
.. math:: U_r(r, t) = V(r) + \sum_{k\ge1} D_k\,J_1(c_k r)\,e^{-\mu_k t},
          \qquad \mu_k = \frac{D c_k^2 + 1}{\lambda_T}
          = \frac{2G c_k^2}{\xi} + \frac{1}{\lambda_T},

with the steady state (Eq. A.12/A.13)

.. math:: V(r) = U_0\,\frac{I_1(\alpha r)}{I_1(\alpha R)}, \qquad
          \alpha = \sqrt{\xi / (2G\lambda_T)} = 1/\sqrt{D},

evaluated with the exponentially scaled ``scipy.special.ive`` as
:math:`U_0\,\mathrm{ive}(1,\alpha r)/\mathrm{ive}(1,\alpha R)\,
e^{\alpha(r-R)}` so that it stays finite when :math:`\alpha R \gtrsim 700`
(small :math:`\lambda_T`), where :math:`I_1` itself overflows.

Closed form of the coefficients
-------------------------------
Eq. A.16 defines :math:`D_k = -\langle V, \phi_k\rangle / \langle\phi_k,
\phi_k\rangle` with :math:`\phi_k(r) = J_1(c_k r)`.  Both integrals have
closed forms.  Write :math:`\mathcal L f = f'' + f'/r - f/r^2`; then
:math:`\mathcal L V = \alpha^2 V` and :math:`\mathcal L\phi_k = -c_k^2
\phi_k`.  Since :math:`r\mathcal L f = (r f')' - f/r`, Green's identity on
:math:`[0, R]` gives

.. math:: (\alpha^2 + c_k^2)\int_0^R r V\phi_k\,dr
          = \int_0^R r(\phi_k\mathcal L V - V\mathcal L\phi_k)\,dr
          = \big[r(\phi_k V' - V\phi_k')\big]_0^R
          = -R\,U_0\,c_k J_1'(j_{1,k}) = -R\,U_0\,c_k J_0(j_{1,k}),

(both :math:`V` and :math:`\phi_k` vanish like :math:`r` at the origin,
:math:`\phi_k(R) = 0`, and :math:`J_1'(x) = J_0(x) - J_1(x)/x`).  The norm is
the standard Fourier-Bessel one, :math:`\int_0^R r\phi_k^2\,dr =
\tfrac{R^2}{2}J_1'(j_{1,k})^2 = \tfrac{R^2}{2}J_0(j_{1,k})^2` (equal to
:math:`\tfrac{R^2}{2}J_2(j_{1,k})^2`, as :math:`J_0 + J_2 = 2J_1/x = 0` there).
Hence

.. math:: D_k = \frac{2U_0\,c_k}{R\,(\alpha^2 + c_k^2)\,J_0(j_{1,k})}
              = \frac{2U_0\,j_{1,k}}{(\alpha^2R^2 + j_{1,k}^2)\,J_0(j_{1,k})}.

Since :math:`|J_0(j_{1,k})| \sim \sqrt{2/(\pi j_{1,k})}`, :math:`|D_k|` decays
only like :math:`k^{-1/2}` (and the terms :math:`D_k J_1(c_k r)` at fixed
:math:`r > 0` like :math:`1/k`): at :math:`t = 0` the series represents
:math:`-V`, which jumps at :math:`r = R`, and converges slowly, Gibbs-like.

Number of terms
---------------
For :math:`t > 0`, ``n_terms(t, tol)`` is the smallest :math:`n` for which
the bound :math:`\sum_{k>n} b_k \le \mathrm{tol}\,|U_0|` holds, with
:math:`b_k = |D_k|\,\max|J_1|\,e^{-\mu_k t}` (:math:`\max|J_1| \approx
0.5819`, uniform in :math:`r`).  The :math:`b_k` are computed in chunks of
doubling size; the remainder beyond the last computed term :math:`N` is
bounded by the geometric series :math:`b_N q/(1 - q)`, :math:`q =
b_N/b_{N-1} < 1`.  This is valid because :math:`\log b_k` is eventually
concave in :math:`k` (the exponent :math:`-\mu_k t` is quadratic in
:math:`j_{1,k}`, whose spacing tends to :math:`\pi`, while :math:`\log|D_k|`
varies only logarithmically), so the ratios :math:`b_{k+1}/b_k` decrease.
Ten terms suffice at the paper's :math:`t = 0.1` (in fact three do at
``tol = 1e-14``); small times need many more (roughly
:math:`j_{1,n} \approx R\sqrt{\xi\ln(1/\mathrm{tol})/(2Gt)}`).

* :math:`t = 0`: ``velocity`` returns the initial condition exactly -- 0 for
  :math:`r < R` and :math:`U_0` at :math:`r = R` -- rather than summing.
* Very small :math:`t > 0`: the number of terms is capped at
  :data:`MAX_TERMS` (100 000).  When the cap binds the truncation bound is
  *not* met; ``velocity`` then emits a :class:`RuntimeWarning` (unless
  ``n_terms`` is given explicitly).  With the paper's parameters the cap is
  reached only for :math:`t \lesssim 10^{-10}`.
* ``n_terms`` may be passed to ``velocity`` to override the automatic choice.

Elastic limit
-------------
:math:`\lambda_T = \infty` is supported explicitly: then :math:`\alpha = 0`,
:math:`D = \infty`, :math:`\mu_k = 2Gc_k^2/\xi`, :math:`D_k =
2U_0/(j_{1,k}J_0(j_{1,k}))` and :math:`V(r) = U_0 r/R` -- the linear profile
of an elastic solid (:func:`elastic_limit`, the remark on the paper's Fig. 7).
All formulas are continuous in :math:`1/\lambda_T \to 0`.

The poroelastic diffusion time scale quoted in Section 3.2.1 is
:math:`R^2\xi/G` (``poroelastic_time``; 0.5 for the paper's parameters).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.special import ive, j0, j1, jn_zeros, jnp_zeros

__all__ = ["ExpansionSolution", "elastic_limit", "MAX_TERMS", "J1_MAX"]

#: Cap on the number of series terms chosen automatically (very small t).
MAX_TERMS = 100_000

#: max_x |J_1(x)|, attained at the first zero of J_1' (x ~ 1.8412).
J1_MAX = float(j1(jnp_zeros(1, 1)[0]))

# Relative slack allowed for radii just outside [0, R] (mesh rounding);
# such radii are clipped to R.
_RADIUS_SLACK = 1e-9
# Number of terms evaluated at once in velocity() (bounds the memory use).
_CHUNK = 4096


@lru_cache(maxsize=8)
def _j1_zeros_cached(count: int) -> np.ndarray:
    zeros = jn_zeros(1, count)
    zeros.setflags(write=False)
    return zeros


def _j1_zeros(n: int) -> np.ndarray:
    """First ``n`` positive zeros of J_1 (cached by power-of-two blocks)."""
    if n <= 0:
        return np.empty(0)
    count = 64
    while count < n:
        count *= 2
    return _j1_zeros_cached(count)[:n]


def elastic_limit(r, radius: float, u0: float) -> np.ndarray:
    r"""Linear profile :math:`U_0 r / R`: the :math:`\lambda_T\to\infty` limit
    of the steady state (an elastic solid; the remark on the paper's Fig. 7)."""
    return u0 * np.asarray(r, dtype=float) / radius


@dataclass(frozen=True)
class ExpansionSolution:
    """Series solution of the linearised Maxwell linear-expansion test.

    Parameters are the disk ``radius`` R, the drag coefficient ``xi``, the
    relaxation time ``relaxation_time`` (lambda_T, may be ``math.inf``), the
    elastic modulus ``shear_modulus`` G and the boundary velocity ``u0``.
    See the module docstring for the formulas and the general-R convention.
    """

    radius: float
    xi: float
    relaxation_time: float
    shear_modulus: float
    u0: float

    def __post_init__(self) -> None:
        for name in ("radius", "xi", "relaxation_time", "shear_modulus"):
            value = float(getattr(self, name))
            if not value > 0 or math.isnan(value):
                raise ValueError(f"{name} must be positive, got {value!r}")
        for name in ("radius", "xi", "shear_modulus", "u0"):
            if not math.isfinite(float(getattr(self, name))):
                raise ValueError(f"{name} must be finite")

    # ------------------------------------------------------------------
    # Derived scales
    # ------------------------------------------------------------------
    @property
    def diffusivity(self) -> float:
        """D = 2 G lambda_T / xi (inf for lambda_T = inf)."""
        return 2.0 * self.shear_modulus * self.relaxation_time / self.xi

    @property
    def alpha(self) -> float:
        """Steady-state decay rate alpha = sqrt(xi / (2 G lambda_T)) (0 for inf)."""
        return math.sqrt(self.xi / (2.0 * self.shear_modulus * self.relaxation_time))

    @property
    def poroelastic_time(self) -> float:
        """Poroelastic diffusion time scale R^2 xi / G (Section 3.2.1)."""
        return self.radius**2 * self.xi / self.shear_modulus

    @property
    def is_elastic(self) -> bool:
        """True for lambda_T = inf (the elastic limit)."""
        return math.isinf(self.relaxation_time)

    # ------------------------------------------------------------------
    # Series ingredients
    # ------------------------------------------------------------------
    def wavenumbers(self, n: int) -> np.ndarray:
        """c_k = j_{1,k} / R, k = 1..n."""
        return _j1_zeros(n) / self.radius

    def decay_rates(self, n: int) -> np.ndarray:
        """mu_k = (D c_k^2 + 1)/lambda_T = 2 G c_k^2 / xi + 1/lambda_T, k = 1..n."""
        c = self.wavenumbers(n)
        return 2.0 * self.shear_modulus * c**2 / self.xi + 1.0 / self.relaxation_time

    def coefficients(self, n: int) -> np.ndarray:
        """D_k, k = 1..n, in closed form:
        2 U0 j_k / ((alpha^2 R^2 + j_k^2) J0(j_k)), j_k the k-th zero of J1."""
        j = _j1_zeros(n)
        ar2 = (self.alpha * self.radius) ** 2
        return 2.0 * self.u0 * j / ((ar2 + j**2) * j0(j))

    # ------------------------------------------------------------------
    # Fields
    # ------------------------------------------------------------------
    def _radii(self, r) -> np.ndarray:
        r = np.asarray(r, dtype=float)
        if np.any(r < 0) or np.any(r > self.radius * (1.0 + _RADIUS_SLACK)):
            raise ValueError(f"radii must lie in [0, R] = [0, {self.radius}]")
        return np.minimum(r, self.radius)

    def steady(self, r: np.ndarray) -> np.ndarray:
        """Steady state V(r) = U0 I1(alpha r)/I1(alpha R) (U0 r/R for lambda_T = inf),
        evaluated overflow-free with the exponentially scaled ive."""
        r = self._radii(r)
        a = self.alpha
        if a == 0.0:
            return elastic_limit(r, self.radius, self.u0)
        R = self.radius
        return self.u0 * ive(1, a * r) / ive(1, a * R) * np.exp(a * (r - R))

    def n_terms(self, t: float, tol: float = 1e-14) -> int:
        """Number of series terms whose neglected tail is bounded by tol*|U0| at time t.

        Returns 0 if U0 = 0, and MAX_TERMS for t = 0 or when the bound cannot
        be met within MAX_TERMS terms (very small t); see the module docstring.
        """
        t = float(t)
        if t < 0:
            raise ValueError("t must be non-negative")
        if not tol > 0:
            raise ValueError("tol must be positive")
        if self.u0 == 0.0:
            return 0
        if t == 0.0:
            return MAX_TERMS
        log_target = math.log(tol * abs(self.u0))
        n = 64
        while True:
            n = min(n, MAX_TERMS)
            # s_k = b_k / (tol |U0|), computed through logarithms (no overflow).
            log_b = (np.log(np.abs(self.coefficients(n))) + math.log(J1_MAX)
                     - self.decay_rates(n) * t)
            s = np.exp(log_b - log_target)
            log_q = log_b[-1] - log_b[-2]
            if log_q < 0.0 and log_q <= log_b[-2] - log_b[-3]:
                q = math.exp(log_q)
                remainder = s[-1] * q / (1.0 - q)
                # tails[i] = sum_{k > i} s_k (+ remainder), i = 0..n
                tails = np.concatenate([np.cumsum(s[::-1])[::-1], [0.0]]) + remainder
                ok = np.nonzero(tails <= 1.0)[0]
                if ok.size:
                    return int(ok[0])
            if n >= MAX_TERMS:
                return MAX_TERMS
            n *= 2

    def velocity(self, r: np.ndarray, t: float, *, tol: float = 1e-14,
                 n_terms: int | None = None) -> np.ndarray:
        """Radial network velocity U_r(r, t) (Eq. A.17, general R).

        ``n_terms`` overrides the automatic choice ``self.n_terms(t, tol)``.
        At t = 0 the initial condition (0 for r < R, U0 at r = R) is returned
        exactly.
        """
        t = float(t)
        if t < 0:
            raise ValueError("t must be non-negative")
        r = self._radii(r)
        if t == 0.0:
            return np.where(r >= self.radius, float(self.u0), 0.0)
        if n_terms is None:
            n = self.n_terms(t, tol)
            if n >= MAX_TERMS and self.u0 != 0.0:
                warnings.warn(
                    f"t = {t:g}: the series tail bound tol = {tol:g} is not met "
                    f"within MAX_TERMS = {MAX_TERMS} terms", RuntimeWarning,
                    stacklevel=2)
        else:
            n = int(n_terms)
            if n < 0:
                raise ValueError("n_terms must be non-negative")
        out = self.steady(r)
        if n == 0:
            return out
        weights = self.coefficients(n) * np.exp(-self.decay_rates(n) * t)
        c = self.wavenumbers(n)
        flat = r.reshape(-1, 1)
        acc = np.zeros(flat.shape[0])
        for start in range(0, n, _CHUNK):
            stop = min(start + _CHUNK, n)
            acc += j1(flat * c[start:stop]) @ weights[start:stop]
        return out + acc.reshape(r.shape)
