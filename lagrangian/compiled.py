r"""Compiled (numba) kernels: the network rates (Eqs. 10-13 and 35 in one pass) and the
regularized-Stokeslet exchange between the channel and the cell.

Network rates
-------------
The vectorised kernel (:class:`lagrangian.elasticity.ForceKernel` with
:func:`lagrangian.relaxation.reference_rate`) is the readable reference: it
builds a dozen small ``(n_triangles, ...)`` temporaries per call, and on the
paper's 255-node disk numpy's per-call overhead, not arithmetic, is the cost
(``pvcell bench --only expansion-paper-numpy --only expansion-paper``).  :func:`network_rates` walks the triangles once and
computes, for each, the reference shape-function gradients, ``A`` (Eq. 10),
the law's ``P`` (Eq. 12), its vertex forces (Eq. 11), its node-area share
(Eq. 13) and its reference-area-weighted ``A^{-1}`` for the node-level
Eq. 35 (the average documented in :mod:`lagrangian.relaxation`), and also
flags the first triangle whose reference or current orientation is not
positive.  The arithmetic is the reference kernel's, term for term; the
tests hold the two to round-off.  ``pvcell bench`` measures the speed-up.

Laws are selected by an integer code (:data:`LAW_CODES`) rather than passed
as compiled functions so that the kernel can be cached on disk
(``cache=True``): a first-class function argument would force a recompile in
every process.

Stokeslet exchange
------------------
Every right-hand side of the cell sends the cell's forces to the channel's
~1,000 points and the channel's forces back to the cell's nodes
(:meth:`lagrangian.stokeslets.ChannelStokeslets.velocity_at_forces`).
:func:`stokeslet_sum` evaluates the first sum pair by pair, keeping each
pair's two kernel coefficients; :func:`stokeslet_sum_back` reuses them for
the second (the kernel is even in the offset).  numpy builds seven
``(n_points, n_nodes)`` temporaries for the same sums
(:func:`lagrangian.stokeslets.velocity`); the tests hold the two to round-off.

The logarithm
-------------
Each pair's isotropic coefficient needs ``ln(ρ + ε)``.  numba has no vector
logarithm without Intel's SVML (absent here: ``numba -s``), so ``math.log``
is a scalar call into libm inside the pair loop, which keeps LLVM from
vectorising the loop at all.  The hot kernels (:func:`stokeslet_sum`,
:func:`stokeslet_velocity`, :func:`stokeslet_self_sum`, :func:`stokeslet_matrix`)
therefore work a target at a time in three passes over its sources, each a
loop LLVM vectorises: the coefficients without the logarithm
(:func:`_coefficient_row`), the logarithm of the row (:func:`_log_in_place`),
then the sums.  :func:`_log_in_place` is fdlibm's ``__ieee754_log``
(Sun Microsystems, 1993; the ``e_log.c`` of FreeBSD's and musl's libm),
``x = 2^k (1 + f)`` with ``√2/2 ≤ 1 + f < √2`` and ``ln(1 + f) = f - s(f - R(s²))``,
``s = f/(2 + f)``, ``R`` its degree-14 polynomial, written on the bit patterns
with integer operations that AVX2 has, so it vectorises too; it is within
one unit in the last place of libm's (``tests/lagrangian/test_compiled.py``)
on the positive normal numbers the kernels give it (``ρ + ε ≥ ε > 0``).
Measured on the cell's sum at the entrance (654 wall points, 308 force points):
``stokeslet_sum`` 3.1 ms with libm's logarithm, 0.84 ms in passes
(``pvcell bench --only cell-rhs-sums-libm-log --only cell-rhs-sums`` times them
in one invocation).  The pair kernels with two blob sizes and the gradient
kernels (Jacobians only) keep libm's logarithm.

Threads
-------
The kernels whose outer loop runs over the targets, each target's row its
own (:func:`stokeslet_sum`, :func:`stokeslet_velocity`,
:func:`stokeslet_matrix`, :func:`stokeslet_gradient_matrix`,
:func:`stokeslet_gradient_sum`), run it as numba's ``prange``: blocks of
:data:`BLOCK_TARGETS` targets, each with its scratch rows, dealt to numba's
threads.  No sum crosses a block, so the results are the same bits on any
number of threads (``tests/lagrangian/test_compiled.py``).  The kernels that
add into other points' rows (:func:`stokeslet_self_sum`, each pair once for
both points, and :func:`stokeslet_sum_back`) stay serial: in parallel their
additions would race.  :func:`kernel_threads` sets the count for a block of
code (the channel's ``kernel_threads``, :mod:`comparisons.scenes.channel`);
the report's pool starts each worker on one thread, one transit per core
(:func:`comparisons.sweep.local_executor`).  The count is set, never
``NUMBA_NUM_THREADS`` in a running process: numba reads its environment
again as it compiles, and refuses a new count once its threads have
started.  What the threads save on a transit is timed by the
``-one-kernel-thread`` bench rows against their own.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from contextlib import contextmanager

import numba
import numpy as np
from numba import njit, prange

from lagrangian.elasticity import (
    CompressibleNeoHookean, IncompressibleNeoHookean, JScaledNeoHookean, StandardNeoHookean,
)

#: Integer code of each law class understood by :func:`network_rates`.
LAW_CODES = {JScaledNeoHookean: 0, IncompressibleNeoHookean: 1, CompressibleNeoHookean: 2, StandardNeoHookean: 3}


@njit(cache=True, inline="always")
def _first_piola(code, a11, a12, a21, a22, G, K):
    """``P(A)`` of the law with ``code``; the formulas of lagrangian.elasticity."""
    if code == 0:  # P = J G A
        J = a11 * a22 - a12 * a21
        return G * J * a11, G * J * a12, G * J * a21, G * J * a22
    if code == 1:  # P = G A
        return G * a11, G * a12, G * a21, G * a22
    J = a11 * a22 - a12 * a21
    tr = a11 * a11 + a12 * a12 + a21 * a21 + a22 * a22
    if code == 2:  # Eq. 9: P = G/J^2 A + (K (J - 1) - G tr(A A^T)/J^3) cof(A)
        c = K * (J - 1.0) - G * tr / J**3
        g = G / J**2
    else:  # standard: P = G/J A + (K (J - 1) - G tr(A A^T)/(2 J^2)) cof(A)
        c = K * (J - 1.0) - 0.5 * G * tr / J**2
        g = G / J
    return g * a11 + c * a22, g * a12 - c * a21, g * a21 - c * a12, g * a22 + c * a11


@njit(cache=True, inline="always")
def _add_triangle(X, i, j, k, g1x, g1y, g2x, g2y, det, code, G, K, force, area):
    """Eqs. 10-13 for one triangle given its reference gradients ``g1, g2`` and ``det = 2 dA0``:
    add its vertex forces to ``force`` and its node-area shares to ``area``; return ``A``."""
    g0x, g0y = -g1x - g2x, -g1y - g2y
    a11 = X[i, 0] * g0x + X[j, 0] * g1x + X[k, 0] * g2x
    a12 = X[i, 0] * g0y + X[j, 0] * g1y + X[k, 0] * g2y
    a21 = X[i, 1] * g0x + X[j, 1] * g1x + X[k, 1] * g2x
    a22 = X[i, 1] * g0y + X[j, 1] * g1y + X[k, 1] * g2y
    p11, p12, p21, p22 = _first_piola(code, a11, a12, a21, a22, G, K)
    a0 = 0.5 * det
    # Eq. 11: F_T^(m) = -dA0 P grad N_m.
    force[i, 0] -= a0 * (p11 * g0x + p12 * g0y)
    force[i, 1] -= a0 * (p21 * g0x + p22 * g0y)
    force[j, 0] -= a0 * (p11 * g1x + p12 * g1y)
    force[j, 1] -= a0 * (p21 * g1x + p22 * g1y)
    force[k, 0] -= a0 * (p11 * g2x + p12 * g2y)
    force[k, 1] -= a0 * (p21 * g2x + p22 * g2y)
    third = a0 / 3.0
    area[i] += third
    area[j] += third
    area[k] += third
    return a11, a12, a21, a22


# numpy's error model: a degenerate triangle (a reference blown up by a step too long for λ_T) divides
# by zero, giving inf or NaN, which ``bad`` reports for the caller to name the time and the cause; the
# default model raised ZeroDivisionError out of the kernel instead (the CLI's fuzz test found it).
@njit(cache=True, error_model="numpy")
def network_rates(X, s, triangles, code, G, K, inv_relaxation_time, force, rate, area):
    """Elastic force density (Eq. 13) and node-level reference rate (Eq. 35) at every node.

    Parameters
    ----------
    X, s : ndarray, shape (n_nodes, 2)
        Current and reference positions.
    triangles : ndarray of intp, shape (n_triangles, 3)
        Counter-clockwise node indices.
    code : int
        :data:`LAW_CODES` of the law.
    G, K : float
        Shear and bulk moduli (``K`` unused by the laws that have none).
    inv_relaxation_time : float
        ``1/λ_T``; 0 leaves ``rate`` zero (poroelastic network).
    force, rate : ndarray, shape (n_nodes, 2)
        Output: force density and ``ds/dt``, overwritten.
    area : ndarray, shape (n_nodes,)
        Output: the node areas ``dA_k`` of Eq. 13, overwritten.

    Returns
    -------
    int
        Index of the first triangle with a non-positive (or non-finite)
        reference or current area, or -1 when there is none.
    """
    n_nodes = X.shape[0]
    area[:] = 0.0
    binv = np.zeros((n_nodes, 4))
    force[:, :] = 0.0
    bad = -1
    for T in range(triangles.shape[0]):
        i, j, k = triangles[T, 0], triangles[T, 1], triangles[T, 2]
        e1x, e1y = s[j, 0] - s[i, 0], s[j, 1] - s[i, 1]
        e2x, e2y = s[k, 0] - s[i, 0], s[k, 1] - s[i, 1]
        det = e1x * e2y - e1y * e2x
        a11, a12, a21, a22 = _add_triangle(X, i, j, k, e2y / det, -e2x / det, -e1y / det, e1x / det, det,
                                           code, G, K, force, area)
        J = a11 * a22 - a12 * a21
        # J det is twice the current signed area; written so NaN also flags.
        if bad < 0 and not (det > 0.0 and J * det > 0.0):
            bad = T
        if inv_relaxation_time > 0.0:
            w = 0.5 * det / J  # dA0 A^{-1} = dA0 cof(A)^T / J
            for m in (i, j, k):
                binv[m, 0] += w * a22
                binv[m, 1] -= w * a12
                binv[m, 2] -= w * a21
                binv[m, 3] += w * a11
    for m in range(n_nodes):
        force[m, 0] /= area[m]
        force[m, 1] /= area[m]
        # The weights of the A^{-1} average sum to 3 dA_m.
        c = inv_relaxation_time / (3.0 * area[m])
        dx, dy = X[m, 0] - s[m, 0], X[m, 1] - s[m, 1]
        rate[m, 0] = c * (binv[m, 0] * dx + binv[m, 1] * dy)
        rate[m, 1] = c * (binv[m, 2] * dx + binv[m, 3] * dy)
    return bad


@njit(cache=True, error_model="numpy")  # as network_rates
def network_rates_per_triangle(X, R, triangles, code, G, K, inv_relaxation_time, ucm, force, rate, area):
    """Force density (Eq. 13) and the per-triangle reference rate of ``element`` or ``ucm``.

    The references and their rates are those of :mod:`lagrangian.relaxation`:
    ``element`` keeps the reference edge matrix ``S_T`` and relaxes it by
    ``(I - A^{-1}) S / λ_T``; ``ucm`` keeps ``H_T = (S^T S)^{-1}``, relaxes it
    by ``(E^{-1} E^{-T} - H) / λ_T`` and takes the forces from the Cholesky
    factor ``S`` of ``H^{-1}``.

    Parameters
    ----------
    X : ndarray, shape (n_nodes, 2)
    R : ndarray, shape (n_triangles, 2, 2)
        ``S_T`` (``ucm`` false) or ``H_T`` (``ucm`` true).
    triangles, code, G, K, inv_relaxation_time
        As :func:`network_rates`.
    ucm : bool
    force : ndarray, shape (n_nodes, 2)
    rate : ndarray, shape (n_triangles, 2, 2)
    area : ndarray, shape (n_nodes,)
        Outputs, overwritten.

    Returns
    -------
    int
        As :func:`network_rates`; a metric ``H`` that is not positive
        definite gives a NaN factor and is flagged too.
    """
    n_nodes = X.shape[0]
    area[:] = 0.0
    force[:, :] = 0.0
    bad = -1
    for T in range(triangles.shape[0]):
        i, j, k = triangles[T, 0], triangles[T, 1], triangles[T, 2]
        if ucm:
            h11, h12, h22 = R[T, 0, 0], 0.5 * (R[T, 0, 1] + R[T, 1, 0]), R[T, 1, 1]
            dh = h11 * h22 - h12 * h12
            m11, m12, m22 = h22 / dh, -h12 / dh, h11 / dh  # H^{-1}
            s11 = math.sqrt(m11) if m11 > 0.0 else math.nan
            s12 = m12 / s11
            c2 = m22 - s12 * s12
            s22 = math.sqrt(c2) if c2 > 0.0 else math.nan
            s21 = 0.0
        else:
            s11, s12, s21, s22 = R[T, 0, 0], R[T, 0, 1], R[T, 1, 0], R[T, 1, 1]
        # Columns of S are the reference edges e1 = (s11, s21), e2 = (s12, s22).
        det = s11 * s22 - s21 * s12
        a11, a12, a21, a22 = _add_triangle(X, i, j, k, s22 / det, -s12 / det, -s21 / det, s11 / det, det,
                                           code, G, K, force, area)
        J = a11 * a22 - a12 * a21
        if bad < 0 and not (det > 0.0 and J * det > 0.0):
            bad = T
        if inv_relaxation_time == 0.0:
            rate[T, :, :] = 0.0
        elif ucm:
            e1x, e1y = X[j, 0] - X[i, 0], X[j, 1] - X[i, 1]
            e2x, e2y = X[k, 0] - X[i, 0], X[k, 1] - X[i, 1]
            de = e1x * e2y - e2x * e1y
            # E^{-1} = [[e2y, -e2x], [-e1y, e1x]] / det E; rate = (E^{-1} E^{-T} - H) / λ_T.
            q11 = (e2y * e2y + e2x * e2x) / (de * de)
            q12 = -(e2y * e1y + e2x * e1x) / (de * de)
            q22 = (e1y * e1y + e1x * e1x) / (de * de)
            rate[T, 0, 0] = inv_relaxation_time * (q11 - R[T, 0, 0])
            rate[T, 0, 1] = inv_relaxation_time * (q12 - R[T, 0, 1])
            rate[T, 1, 0] = inv_relaxation_time * (q12 - R[T, 1, 0])
            rate[T, 1, 1] = inv_relaxation_time * (q22 - R[T, 1, 1])
        else:
            # (I - A^{-1}) S / λ_T with A^{-1} = [[a22, -a12], [-a21, a11]] / J.
            b11, b12, b21, b22 = a22 / J, -a12 / J, -a21 / J, a11 / J
            rate[T, 0, 0] = inv_relaxation_time * (s11 - (b11 * s11 + b12 * s21))
            rate[T, 0, 1] = inv_relaxation_time * (s12 - (b11 * s12 + b12 * s22))
            rate[T, 1, 0] = inv_relaxation_time * (s21 - (b21 * s11 + b22 * s21))
            rate[T, 1, 1] = inv_relaxation_time * (s22 - (b21 * s12 + b22 * s22))
    for m in range(n_nodes):
        force[m, 0] /= area[m]
        force[m, 1] /= area[m]
    return bad


#: Floating-point licences of the Stokeslet sums: reassociation, contraction to fused
#: multiply-adds and reciprocals, which let LLVM vectorise the pair loops (0.54 to 0.47 ms for
#: the cell's 673 x 66 sum, the largest part of a right-hand side), and not the no-NaN and
#: no-infinity assumptions of ``fastmath=True``, so that a NaN position still propagates to
#: the check that names it.
STOKESLET_MATH = {"reassoc", "contract", "arcp"}


#: Targets per block of the parallel kernels' ``prange``: each block allocates its scratch rows once, and
#: numba deals the blocks out to its threads.  A fixed size, not one per thread: the blocks, and so each
#: target's arithmetic, are the same whatever the thread count (and numba cannot cache a kernel that asks
#: for the count inside).
BLOCK_TARGETS = 64


@njit(cache=True, inline="always")
def _blocks(n):
    """``(count, size)``: ``n`` rows in ``count`` blocks of :data:`BLOCK_TARGETS` (the last shorter)."""
    return (n + BLOCK_TARGETS - 1) // BLOCK_TARGETS, BLOCK_TARGETS


@contextmanager
def kernel_threads(n: int) -> Iterator[None]:
    """numba's threads for the parallel kernels inside the block (module doc, "Threads"): ``n``, at most
    numba's own count (``NUMBA_NUM_THREADS``, every core unless the environment says fewer), or for 0
    the count the caller has (numba's by default; one inside the report's pool and while it runs).
    The count is the calling thread's own, and is restored after."""
    if n < 0:
        raise ValueError(f"kernel threads = {n} must be 0 (the caller's count) or more")
    before = numba.get_num_threads()
    if n > 0:
        numba.set_num_threads(min(n, numba.config.NUMBA_NUM_THREADS))
    try:
        yield
    finally:
        numba.set_num_threads(before)


@njit(cache=True, inline="always", fastmath=STOKESLET_MATH)
def _stokeslet_coefficients(r2, epsilon):
    """The isotropic and dyadic coefficients (times 4πμ) at squared distance ``r2``: the
    formulas of ``lagrangian.stokeslets._coefficients``, with one division."""
    rho = math.sqrt(r2 + epsilon * epsilon)
    rpe = rho + epsilon
    dyad = (rho + 2.0 * epsilon) / (rho * rpe * rpe)
    # ε (ρ + 2ε) / (ρ (ρ + ε)) = ε (ρ + ε) dyad
    return epsilon * rpe * dyad - math.log(rpe), dyad


#: fdlibm's coefficients of ``R`` (``e_log.c``: ``Lg1 ... Lg7``) and ``ln 2`` split in two for the exponent's term.
_LG = (6.666666666666735130e-01, 3.999999999940941908e-01, 2.857142874366239149e-01, 2.222219843214978396e-01,
       1.818357216161805012e-01, 1.531383769920937332e-01, 1.479819860511658591e-01)
_LN2_HI, _LN2_LO = 6.93147180369123816490e-01, 1.90821492927058770002e-10
#: Bit patterns of the reduction: adding ``_SQRT_HALF_SHIFT`` carries a mantissa above √2 into the exponent
#: (fdlibm's ``0x95f64`` on the high word), ``_EXPONENT_BIAS`` turns an exponent field ``E`` into the bits of
#: the double ``2^52 + 1 + E`` (integer-to-float conversion of 64-bit lanes is not in AVX2), ``_EXPONENT_OFFSET``
#: is what that double is offset by (``2^52 + 1`` and the bias 1023).
_SQRT_HALF_SHIFT = np.uint64(0x95F64 << 32)
_MANTISSA, _ONE = np.uint64(0x000FFFFFFFFFFFFF), np.uint64(0x3FF0000000000000)
_EXPONENT_BIAS, _FIFTY_TWO = np.uint64(0x4330000000000001), np.uint64(52)
_EXPONENT_OFFSET = 4503599627370497.0 + 1023.0


@njit(cache=True, inline="always", fastmath=STOKESLET_MATH, error_model="numpy")
def _log_in_place(x, mantissa, exponent):
    """``x[i] = ln x[i]`` for positive normal ``x``, in two vectorised passes (module doc, "The
    logarithm"); ``mantissa`` and ``exponent`` are scratch arrays of ``x``'s length.  Inlined, it is
    compiled under its caller's :data:`STOKESLET_MATH`, whose reassociation could undo fdlibm's order
    of the last terms: its test runs it inside such a kernel (``tests/lagrangian/test_compiled.py``)."""
    bits, m_bits, e_bits = x.view(np.uint64), mantissa.view(np.uint64), exponent.view(np.uint64)
    for i in range(x.shape[0]):
        h = bits[i] + _SQRT_HALF_SHIFT
        e_bits[i] = (h >> _FIFTY_TWO) + _EXPONENT_BIAS
        m_bits[i] = (h & _MANTISSA) - _SQRT_HALF_SHIFT + _ONE
    lg1, lg2, lg3, lg4, lg5, lg6, lg7 = _LG
    for i in range(x.shape[0]):
        f = mantissa[i] - 1.0
        k = exponent[i] - _EXPONENT_OFFSET
        s = f / (2.0 + f)
        z = s * s
        w = z * z
        r = z * (lg1 + w * (lg3 + w * (lg5 + w * lg7))) + w * (lg2 + w * (lg4 + w * lg6))
        half_f2 = 0.5 * f * f
        x[i] = k * _LN2_HI - ((half_f2 - (s * (half_f2 + r) + k * _LN2_LO)) - f)


@njit(cache=True, inline="always", fastmath=STOKESLET_MATH, error_model="numpy")
def _coefficient_row(tx, ty, sx, sy, epsilon, iso, dyad, scratch):
    """:func:`_stokeslet_coefficients` of the target ``(tx, ty)`` with every source ``(sx[k], sy[k])``
    into ``iso`` and ``dyad`` (1-D, the sources' length), by passes that vectorise (module doc, "The
    logarithm"); ``scratch`` has shape ``(3, n_sources)``."""
    e2 = epsilon * epsilon
    log_term = scratch[0]
    for k in range(sx.shape[0]):
        dx, dy = tx - sx[k], ty - sy[k]
        rho = math.sqrt(dx * dx + dy * dy + e2)
        rpe = rho + epsilon
        b = (rho + 2.0 * epsilon) / (rho * rpe * rpe)
        dyad[k] = b
        iso[k] = epsilon * rpe * b  # ε (ρ + 2ε) / (ρ (ρ + ε)), as _stokeslet_coefficients
        log_term[k] = rpe
    _log_in_place(log_term, scratch[1], scratch[2])
    for k in range(sx.shape[0]):
        iso[k] -= log_term[k]


@njit(cache=True, inline="always", fastmath=STOKESLET_MATH)
def _row_flow(tx, ty, sx, sy, fx, fy, iso, dyad):
    """``Σ_k iso_k f_k + dyad_k (f_k·x) x`` with ``x = (tx, ty) - (sx_k, sy_k)``: one target's flow
    from a row of coefficients (:func:`_coefficient_row`), as the pair ``(ux, uy)``."""
    ux, uy = 0.0, 0.0
    for k in range(sx.shape[0]):
        dx, dy = tx - sx[k], ty - sy[k]
        along = dyad[k] * (fx[k] * dx + fy[k] * dy)
        ux += iso[k] * fx[k] + along * dx
        uy += iso[k] * fy[k] + along * dy
    return ux, uy


@njit(cache=True, inline="always")
def _columns(points):
    """The two coordinates of ``points`` (shape (n, 2)) as contiguous arrays, for the row passes."""
    return np.ascontiguousarray(points[:, 0]), np.ascontiguousarray(points[:, 1])


@njit(cache=True, inline="always", fastmath=STOKESLET_MATH)
def _stokeslet_slopes(r2, epsilon):
    """The derivatives of :func:`_stokeslet_coefficients` with respect to ``r2``: with
    ``ρ = √(r² + ε²)``, ``d iso/dρ = -1/(ρ+ε) - ε(ρ² + 4ερ + 2ε²)/(ρ²(ρ+ε)²)`` and
    ``d dyad/dρ = -2(ρ² + 3ερ + ε²)/(ρ²(ρ+ε)³)``, each over ``2ρ``."""
    rho = math.sqrt(r2 + epsilon * epsilon)
    rpe = rho + epsilon
    e = epsilon
    d_iso = -1.0 / rpe - e * (rho * rho + 4.0 * e * rho + 2.0 * e * e) / (rho * rho * rpe * rpe)
    d_dyad = -2.0 * (rho * rho + 3.0 * e * rho + e * e) / (rho * rho * rpe * rpe * rpe)
    return 0.5 * d_iso / rho, 0.5 * d_dyad / rho


@njit(cache=True, inline="always", fastmath=STOKESLET_MATH)
def _stokeslet_gradient(dx, dy, fx, fy, epsilon):
    """``∂(4πμ u)/∂x`` of a force ``f`` at offset ``x``, ``u = iso f + dyad (f·x) x``:
    ``∂u_i/∂x_d = 2 iso' x_d f_i + 2 dyad' x_d (f·x) x_i + dyad f_d x_i + dyad (f·x) δ_id``
    (``'`` the derivative in ``r²``).  Returns the four entries ``(i, d)`` row by row."""
    r2 = dx * dx + dy * dy
    a, b = _stokeslet_coefficients(r2, epsilon)
    a1, b1 = _stokeslet_slopes(r2, epsilon)
    fdx = fx * dx + fy * dy
    g00 = 2.0 * a1 * dx * fx + 2.0 * b1 * dx * fdx * dx + b * fx * dx + b * fdx
    g01 = 2.0 * a1 * dy * fx + 2.0 * b1 * dy * fdx * dx + b * fy * dx
    g10 = 2.0 * a1 * dx * fy + 2.0 * b1 * dx * fdx * dy + b * fx * dy
    g11 = 2.0 * a1 * dy * fy + 2.0 * b1 * dy * fdx * dy + b * fy * dy + b * fdx
    return g00, g01, g10, g11


@njit(cache=True, parallel=True, fastmath=STOKESLET_MATH)
def stokeslet_gradient_matrix(targets, sources, forces, epsilon, scale, out, sources_first=False):
    """``out[2t + i, 2k + d] = scale ∂(4πμ u_i)/∂x_d`` of ``forces[k]`` at the offset
    ``x = targets[t] - sources[k]``: how the flow of each source's force at each target changes
    as the target moves (minus: as the source moves).  ``scale = 1/(4πμ)`` gives velocities.
    ``sources_first`` lays it out transposed, ``out[2k + d, 2t + i]``: a row is what a source's
    move does at every target, so a sparse factor on the sources
    (:class:`lagrangian.stokeslets.FlowJacobian`) meets contiguous rows.

    Parameters
    ----------
    targets : ndarray, shape (n_t, 2)
    sources, forces : ndarray, shape (n_s, 2)
    epsilon, scale : float
    out : ndarray, shape (2 n_t, 2 n_s), or (2 n_s, 2 n_t) with ``sources_first``
        Output.
    sources_first : bool
    """
    if sources_first:
        for k in prange(sources.shape[0]):
            for t in range(targets.shape[0]):
                g00, g01, g10, g11 = _stokeslet_gradient(targets[t, 0] - sources[k, 0],
                                                         targets[t, 1] - sources[k, 1], forces[k, 0], forces[k, 1],
                                                         epsilon)
                out[2 * k, 2 * t], out[2 * k + 1, 2 * t] = scale * g00, scale * g01
                out[2 * k, 2 * t + 1], out[2 * k + 1, 2 * t + 1] = scale * g10, scale * g11
        return
    for t in prange(targets.shape[0]):
        for k in range(sources.shape[0]):
            g00, g01, g10, g11 = _stokeslet_gradient(targets[t, 0] - sources[k, 0], targets[t, 1] - sources[k, 1],
                                                     forces[k, 0], forces[k, 1], epsilon)
            out[2 * t, 2 * k] = scale * g00
            out[2 * t, 2 * k + 1] = scale * g01
            out[2 * t + 1, 2 * k] = scale * g10
            out[2 * t + 1, 2 * k + 1] = scale * g11


@njit(cache=True, parallel=True, fastmath=STOKESLET_MATH)
def stokeslet_gradient_sum(targets, sources, forces, epsilons, scale, out):
    """The velocity gradient at each target of every source's force, each source with its own blob
    size: ``out[t] = scale Σ_k ∂(4πμ u)/∂x`` (:func:`stokeslet_gradient_matrix`'s blocks summed).

    Parameters
    ----------
    targets : ndarray, shape (n_t, 2)
    sources, forces : ndarray, shape (n_s, 2)
    epsilons : ndarray, shape (n_s,)
    scale : float
    out : ndarray, shape (n_t, 2, 2)
        Output, ``out[t, i, d] = ∂u_i/∂x_d``.
    """
    for t in prange(targets.shape[0]):
        g00, g01, g10, g11 = 0.0, 0.0, 0.0, 0.0
        for k in range(sources.shape[0]):
            if forces[k, 0] == 0.0 and forces[k, 1] == 0.0:
                continue
            h00, h01, h10, h11 = _stokeslet_gradient(targets[t, 0] - sources[k, 0], targets[t, 1] - sources[k, 1],
                                                     forces[k, 0], forces[k, 1], epsilons[k])
            g00 += h00
            g01 += h01
            g10 += h10
            g11 += h11
        out[t, 0, 0], out[t, 0, 1], out[t, 1, 0], out[t, 1, 1] = scale * g00, scale * g01, scale * g10, scale * g11


@njit(cache=True, parallel=True, fastmath=STOKESLET_MATH, error_model="numpy")
def stokeslet_sum(targets, sources, forces, epsilon, iso, dyad, out):
    """``4πμ u`` at ``targets`` of regularized ``forces`` at ``sources`` (the kernel of
    :mod:`lagrangian.stokeslets`), keeping the coefficients of every pair.

    Parameters
    ----------
    targets : ndarray, shape (n_t, 2)
    sources, forces : ndarray, shape (n_s, 2)
    epsilon : float
        Blob size.
    iso, dyad : ndarray, shape (n_t, n_s)
        Output: the isotropic and dyadic coefficients of each pair (times 4πμ).
    out : ndarray, shape (n_t, 2)
        Output: ``Σ_s iso f_s + dyad (f_s·x) x`` with ``x = target - source``.
    """
    sx, sy = _columns(sources)
    fx, fy = _columns(forces)
    n = targets.shape[0]
    count, size = _blocks(n)
    for block in prange(count):
        scratch = np.empty((3, sources.shape[0]))
        for t in range(block * size, min(n, (block + 1) * size)):
            tx, ty = targets[t, 0], targets[t, 1]
            a_row, b_row = iso[t], dyad[t]
            _coefficient_row(tx, ty, sx, sy, epsilon, a_row, b_row, scratch)
            out[t, 0], out[t, 1] = _row_flow(tx, ty, sx, sy, fx, fy, a_row, b_row)


@njit(cache=True, fastmath=STOKESLET_MATH)
def stokeslet_sum_libm(targets, sources, forces, epsilon, iso, dyad, out):
    """:func:`stokeslet_sum` pair by pair with libm's logarithm, the loop before the passes (module
    doc, "The logarithm"): the bench's baseline (``cell-rhs-sums-libm-log``) and the tests' reference."""
    for t in range(targets.shape[0]):
        ux, uy = 0.0, 0.0
        for k in range(sources.shape[0]):
            dx, dy = targets[t, 0] - sources[k, 0], targets[t, 1] - sources[k, 1]
            a, b = _stokeslet_coefficients(dx * dx + dy * dy, epsilon)
            iso[t, k], dyad[t, k] = a, b
            fx, fy = forces[k, 0], forces[k, 1]
            along = b * (fx * dx + fy * dy)
            ux += a * fx + along * dx
            uy += a * fy + along * dy
        out[t, 0], out[t, 1] = ux, uy


@njit(cache=True, fastmath=STOKESLET_MATH)
def stokeslet_sum_with(targets, sources, forces, iso, dyad, out):
    """:func:`stokeslet_sum` of another force set at the same ``sources``, from the coefficients
    that call kept (no square root or logarithm: a second set costs a fraction of the first).

    Parameters
    ----------
    targets, sources : ndarray
        The point sets of the :func:`stokeslet_sum` call that filled ``iso`` and ``dyad``.
    forces : ndarray, shape (n_s, 2)
    iso, dyad : ndarray, shape (n_t, n_s)
    out : ndarray, shape (n_t, 2)
        Output.
    """
    sx, sy = _columns(sources)
    fx, fy = _columns(forces)
    for t in range(targets.shape[0]):
        out[t, 0], out[t, 1] = _row_flow(targets[t, 0], targets[t, 1], sx, sy, fx, fy, iso[t], dyad[t])


@njit(cache=True, parallel=True, fastmath=STOKESLET_MATH, error_model="numpy")
def stokeslet_velocity(targets, sources, forces, epsilon, out):
    """``4πμ u`` at ``targets`` of regularized ``forces`` at ``sources``: :func:`stokeslet_sum`
    without keeping the coefficients, for a field evaluated once (the channel's full solve and
    its velocity at arbitrary points, :meth:`lagrangian.stokeslets.ChannelStokeslets.velocity`).

    Parameters
    ----------
    targets : ndarray, shape (n_t, 2)
    sources, forces : ndarray, shape (n_s, 2)
    epsilon : float
        Blob size.
    out : ndarray, shape (n_t, 2)
        Output.
    """
    sx, sy = _columns(sources)
    fx, fy = _columns(forces)
    n = targets.shape[0]
    count, size = _blocks(n)
    for block in prange(count):
        scratch = np.empty((3, sources.shape[0]))
        a_row, b_row = np.empty(sources.shape[0]), np.empty(sources.shape[0])
        for t in range(block * size, min(n, (block + 1) * size)):
            tx, ty = targets[t, 0], targets[t, 1]
            _coefficient_row(tx, ty, sx, sy, epsilon, a_row, b_row, scratch)
            out[t, 0], out[t, 1] = _row_flow(tx, ty, sx, sy, fx, fy, a_row, b_row)


@njit(cache=True, fastmath=STOKESLET_MATH, error_model="numpy")
def stokeslet_self_sum(points, forces, epsilon, out):
    """``4πμ u`` at ``points`` of regularized ``forces`` at the same ``points``: :func:`stokeslet_sum`
    with ``targets = sources``, each pair's coefficients formed once for both of its points (the
    kernel is even in the offset) and none kept.

    Parameters
    ----------
    points, forces : ndarray, shape (n, 2)
    epsilon : float
        Blob size.
    out : ndarray, shape (n, 2)
        Output.
    """
    n = points.shape[0]
    a0, _ = _stokeslet_coefficients(0.0, epsilon)  # a point's own blob: the offset is zero
    for t in range(n):
        out[t, 0], out[t, 1] = a0 * forces[t, 0], a0 * forces[t, 1]
    px, py = _columns(points)
    fx, fy = _columns(forces)
    ox, oy = np.zeros(n), np.zeros(n)
    scratch = np.empty((3, n))
    a_all, b_all = np.empty(n), np.empty(n)
    for t in range(n):
        ux, uy = 0.0, 0.0
        tx, ty, ftx, fty = px[t], py[t], fx[t], fy[t]
        a_row, b_row = a_all[t + 1:], b_all[t + 1:]
        _coefficient_row(tx, ty, px[t + 1:], py[t + 1:], epsilon, a_row, b_row, scratch[:, t + 1:])
        for j in range(n - t - 1):
            k = t + 1 + j
            dx, dy = tx - px[k], ty - py[k]
            a, b = a_row[j], b_row[j]
            along = b * (fx[k] * dx + fy[k] * dy)
            ux += a * fx[k] + along * dx
            uy += a * fy[k] + along * dy
            back = b * (ftx * dx + fty * dy)
            ox[k] += a * ftx + back * dx
            oy[k] += a * fty + back * dy
        ox[t] += ux
        oy[t] += uy
    for t in range(n):
        out[t, 0] += ox[t]
        out[t, 1] += oy[t]


@njit(cache=True, fastmath=STOKESLET_MATH)
def stokeslet_sum_back(targets, sources, forces_at_targets, iso, dyad, out):
    """The sum of :func:`stokeslet_sum` the other way: ``4πμ u`` at ``sources`` of forces at
    ``targets``, from the coefficients that call kept.

    Parameters
    ----------
    targets, sources : ndarray
        The point sets of the :func:`stokeslet_sum` call that filled ``iso`` and ``dyad``.
    forces_at_targets : ndarray, shape (n_t, 2)
    iso, dyad : ndarray, shape (n_t, n_s)
    out : ndarray, shape (n_s, 2)
        Output.
    """
    out[:, :] = 0.0
    for t in range(targets.shape[0]):
        gx, gy = forces_at_targets[t, 0], forces_at_targets[t, 1]
        for k in range(sources.shape[0]):
            dx, dy = targets[t, 0] - sources[k, 0], targets[t, 1] - sources[k, 1]
            a, b = iso[t, k], dyad[t, k]
            along = b * (gx * dx + gy * dy)
            out[k, 0] += a * gx + along * dx
            out[k, 1] += a * gy + along * dy


@njit(cache=True, parallel=True, fastmath=STOKESLET_MATH, error_model="numpy")
def stokeslet_matrix(targets, sources, epsilon, scale, out):
    """``out[2t + a, 2s + b] = scale (iso δ_ab + dyad x_a x_b)``: the matrix of
    :func:`lagrangian.stokeslets.velocity_matrix` (with ``scale = 1/(4πμ)``), filled in place.

    Parameters
    ----------
    targets : ndarray, shape (n_t, 2)
    sources : ndarray, shape (n_s, 2)
    epsilon, scale : float
    out : ndarray, shape (2 n_t, 2 n_s)
        Output, of any float type.
    """
    sx, sy = _columns(sources)
    n = targets.shape[0]
    count, size = _blocks(n)
    for block in prange(count):
        scratch = np.empty((3, sources.shape[0]))
        a_row, b_row = np.empty(sources.shape[0]), np.empty(sources.shape[0])
        for t in range(block * size, min(n, (block + 1) * size)):
            tx, ty = targets[t, 0], targets[t, 1]
            _coefficient_row(tx, ty, sx, sy, epsilon, a_row, b_row, scratch)
            for k in range(sources.shape[0]):
                dx, dy = tx - sx[k], ty - sy[k]
                a, b = a_row[k] * scale, b_row[k] * scale
                out[2 * t, 2 * k] = a + b * dx * dx
                out[2 * t, 2 * k + 1] = b * dx * dy
                out[2 * t + 1, 2 * k] = b * dx * dy
                out[2 * t + 1, 2 * k + 1] = a + b * dy * dy


@njit(cache=True, parallel=True, fastmath=STOKESLET_MATH, error_model="numpy")
def stokeslet_sum_pair(targets, target_epsilon, sources, forces, epsilon, iso, dyad, iso_back, dyad_back, out):
    """:func:`stokeslet_sum` where the targets' own forces have their own blob sizes: the sum
    is the same, and each pair also keeps the coefficients with the target's ``ε`` for the
    flow back (:func:`stokeslet_sum_back` with ``iso_back``, ``dyad_back``).  A target whose
    size is ``epsilon`` copies its row's coefficients; the others' rows take a second pass of
    :func:`_coefficient_row` (the logarithm vectorised, as :func:`stokeslet_sum`'s: the film's
    exchange, whose walls' ε differs from the forces', took its libm logarithm per pair).

    Parameters
    ----------
    targets : ndarray, shape (n_t, 2)
    target_epsilon : ndarray, shape (n_t,)
        Blob size of the forces that will sit at the targets.
    sources, forces : ndarray, shape (n_s, 2)
    epsilon : float
        Blob size of ``forces``.
    iso, dyad, iso_back, dyad_back : ndarray, shape (n_t, n_s)
        Output: the coefficients with ``epsilon`` and with the target's size.
    out : ndarray, shape (n_t, 2)
        Output, as in :func:`stokeslet_sum`.
    """
    sx, sy = _columns(sources)
    fx, fy = _columns(forces)
    n = targets.shape[0]
    count, size = _blocks(n)
    for block in prange(count):
        scratch = np.empty((3, sources.shape[0]))
        for t in range(block * size, min(n, (block + 1) * size)):
            tx, ty = targets[t, 0], targets[t, 1]
            _coefficient_row(tx, ty, sx, sy, epsilon, iso[t], dyad[t], scratch)
            if target_epsilon[t] == epsilon:
                iso_back[t, :] = iso[t]
                dyad_back[t, :] = dyad[t]
            else:
                _coefficient_row(tx, ty, sx, sy, target_epsilon[t], iso_back[t], dyad_back[t], scratch)
            out[t, 0], out[t, 1] = _row_flow(tx, ty, sx, sy, fx, fy, iso[t], dyad[t])


@njit(cache=True, fastmath=STOKESLET_MATH)
def stokeslet_matrix_pair(targets, target_epsilon, sources, epsilon, scale, out, out_back):
    """:func:`stokeslet_matrix` (sources of size ``epsilon``) and, in ``out_back``, the same
    layout with each target's own size: ``out_back.T`` is the matrix of the velocity at the
    sources of forces at the targets (the kernel is even in the offset).

    Parameters
    ----------
    targets : ndarray, shape (n_t, 2)
    target_epsilon : ndarray, shape (n_t,)
    sources : ndarray, shape (n_s, 2)
    epsilon, scale : float
    out, out_back : ndarray, shape (2 n_t, 2 n_s)
        Output.
    """
    for t in range(targets.shape[0]):
        own = target_epsilon[t]
        for k in range(sources.shape[0]):
            dx, dy = targets[t, 0] - sources[k, 0], targets[t, 1] - sources[k, 1]
            r2 = dx * dx + dy * dy
            a, b = _stokeslet_coefficients(r2, epsilon)
            a, b = a * scale, b * scale
            out[2 * t, 2 * k] = a + b * dx * dx
            out[2 * t, 2 * k + 1] = b * dx * dy
            out[2 * t + 1, 2 * k] = b * dx * dy
            out[2 * t + 1, 2 * k + 1] = a + b * dy * dy
            if own != epsilon:
                a, b = _stokeslet_coefficients(r2, own)
                a, b = a * scale, b * scale
            out_back[2 * t, 2 * k] = a + b * dx * dx
            out_back[2 * t, 2 * k + 1] = b * dx * dy
            out_back[2 * t + 1, 2 * k] = b * dx * dy
            out_back[2 * t + 1, 2 * k + 1] = a + b * dy * dy


@njit(cache=True)
def stokeslet_pressure_mean(targets, weights, sources, forces, epsilon):
    """``Σ_t w_t p(targets_t)`` of regularized ``forces`` at ``sources``: a weighted mean of
    the pressure (the formula of :func:`lagrangian.stokeslets.pressure_matrix`), for the
    mean-pressure row of the channel's system.

    Parameters
    ----------
    targets : ndarray, shape (n_t, 2)
    weights : ndarray, shape (n_t,)
    sources, forces : ndarray, shape (n_s, 2)
    epsilon : float
    """
    e2 = epsilon * epsilon
    total = 0.0
    for t in range(targets.shape[0]):
        p = 0.0
        for k in range(sources.shape[0]):
            dx, dy = targets[t, 0] - sources[k, 0], targets[t, 1] - sources[k, 1]
            r2 = dx * dx + dy * dy
            rho = math.sqrt(r2 + e2)
            g = (r2 + 2.0 * e2 + epsilon * rho) / (2.0 * math.pi * rho**3 * (rho + epsilon))
            p += g * (dx * forces[k, 0] + dy * forces[k, 1])
        total += weights[t] * p
    return total


@njit(cache=True)
def nearest_on_segments(points, a, ab, length2, distance, direction):
    """Distance from each point to the nearest of the segments ``a + t ab`` (``t`` in [0, 1]),
    and the unit vector from that nearest point toward the point (zero at distance 0).

    Every point against every segment, the first of equally near segments winning
    (:meth:`comparisons.geometry.ChannelGeometry.wall_distance`).  The cell's membrane
    asks for its walls at every right-hand side and in a dozen columns of every
    Jacobian, about 22 points against 74 segments: numpy's broadcast form of the same
    loops spent 0.16 ms a call on temporaries, a tenth of a transit.

    Parameters
    ----------
    points : ndarray, shape (n, 2)
    a, ab : ndarray, shape (m, 2)
        Each segment's start and its vector to the end.
    length2 : ndarray, shape (m,)
        ``|ab|^2``.
    distance : ndarray, shape (n,)
    direction : ndarray, shape (n, 2)
        Outputs, overwritten.
    """
    for p in range(points.shape[0]):
        best, bx, by = math.inf, 0.0, 0.0
        for s in range(a.shape[0]):
            t = ((points[p, 0] - a[s, 0]) * ab[s, 0] + (points[p, 1] - a[s, 1]) * ab[s, 1]) / length2[s]
            t = min(max(t, 0.0), 1.0)
            dx = points[p, 0] - (a[s, 0] + t * ab[s, 0])
            dy = points[p, 1] - (a[s, 1] + t * ab[s, 1])
            d = math.sqrt(dx * dx + dy * dy)
            if d < best:
                best, bx, by = d, dx, dy
        distance[p] = best
        if best > 0.0:
            direction[p, 0], direction[p, 1] = bx / best, by / best
        else:
            direction[p, 0], direction[p, 1] = 0.0, 0.0


@njit(cache=True)
def nearest_wall_with_curvature(points, a, ab, length2, distance, direction, curvature):
    """:func:`nearest_on_segments`, and the curvature of the distance function at each point:
    ``1/d`` where the nearest wall point is a segment's end (the distance is then ``|p - v|``,
    whose Hessian is ``(I - m mᵀ)/d``), 0 where it is inside a segment (a flat wall, whose
    distance is linear).  :mod:`lagrangian.contact` needs both for the barrier's exact Hessian.

    Parameters
    ----------
    points, a, ab, length2, distance, direction
        As for :func:`nearest_on_segments`.
    curvature : ndarray, shape (n,)
        Output, overwritten.
    """
    for p in range(points.shape[0]):
        best, bx, by, end = math.inf, 0.0, 0.0, False
        for s in range(a.shape[0]):
            t = ((points[p, 0] - a[s, 0]) * ab[s, 0] + (points[p, 1] - a[s, 1]) * ab[s, 1]) / length2[s]
            clipped = t <= 0.0 or t >= 1.0
            t = min(max(t, 0.0), 1.0)
            dx = points[p, 0] - (a[s, 0] + t * ab[s, 0])
            dy = points[p, 1] - (a[s, 1] + t * ab[s, 1])
            d = math.sqrt(dx * dx + dy * dy)
            if d < best:
                best, bx, by, end = d, dx, dy, clipped
        distance[p] = best
        if best > 0.0:
            direction[p, 0], direction[p, 1] = bx / best, by / best
            curvature[p] = 1.0 / best if end else 0.0
        else:
            direction[p, 0], direction[p, 1] = 0.0, 0.0
            curvature[p] = 0.0


@njit(cache=True)
def membrane_wall_forces(X, ds, gamma, k, distance, direction, k_repulsive, delta_w, out):
    """Nodal membrane force (Eqs. 58-59) plus wall repulsion (Eq. 60) on a closed membrane: the
    sum of :func:`lagrangian.membrane.forces` and :func:`lagrangian.walls.repulsion_forces` with
    the reference node lengths, in one pass (pN/µm).

    Parameters
    ----------
    X : ndarray, shape (N, 2)
        Membrane nodes, counter-clockwise.
    ds : ndarray, shape (N,)
        Reference length of segment ``j -> j+1``.
    gamma, k : float
        Eq. 59's resting tension and stiffness.
    distance, direction : ndarray, shapes (N,) and (N, 2)
        Each node's distance to the nearest wall and the unit vector from the wall to it.
    k_repulsive, delta_w : float
        Eq. 60's stiffness and range.
    out : ndarray, shape (N, 2)
        Output, overwritten.
    """
    n = X.shape[0]
    out[:, :] = 0.0
    for j in range(n):
        m = (j + 1) % n
        ex, ey = X[m, 0] - X[j, 0], X[m, 1] - X[j, 1]
        length = math.sqrt(ex * ex + ey * ey)
        # T τ = T e / L on segment j: node j takes it, node j+1 gives it back.
        pull = (gamma + k * (length / ds[j] - 1.0)) / length
        out[j, 0] += pull * ex
        out[j, 1] += pull * ey
        out[m, 0] -= pull * ex
        out[m, 1] -= pull * ey
    for j in range(n):
        push = k_repulsive * max(delta_w - distance[j], 0.0) * 0.5 * (ds[j] + ds[j - 1])
        out[j, 0] += push * direction[j, 0]
        out[j, 1] += push * direction[j, 1]
