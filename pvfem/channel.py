r"""Continuum reference for the channel flow (paper Section 4.2, Eqs. 64-67).

Stokes flow in a polygonal channel whose solid walls are no-slip and whose
inlet and outlet (vertical edges) carry the Poiseuille profile of Eq. 64
with an unknown amplitude :math:`u_{\max}`, fixed by the prescribed mean
pressure drop (Eq. 67), with an optional body force made of regularized
point forces (the same forces the regularized-Stokeslet solver sees):

.. math:: \mu\Delta\mathbf u - \nabla p + \mathbf f = 0, \qquad
          \nabla\cdot\mathbf u = 0 \quad\text{in } \Omega,

.. math:: \mathbf u = 0 \text{ on the walls}, \qquad
          \mathbf u = u_{\max}\,(1 - (y - y_c)^2/R^2,\ 0)
          \text{ on the inlet and the outlet} \qquad (64)

(:math:`y_c` the centre and :math:`R` the half height of each end line),

.. math:: \frac1{2R}\int_{\text{inlet}} p\,dy
          - \frac1{2R}\int_{\text{outlet}} p\,dy = \Delta P, \qquad (67)

.. math:: \mathbf f(\mathbf x) = \sum_k \mathbf f_k\,
          \phi_\varepsilon(\mathbf x - \mathbf x_k), \qquad
          \phi_\varepsilon(r) = \frac{3\varepsilon^3}{2\pi(r^2 +
          \varepsilon^2)^{5/2}}

(Cortez 2001's blob, :math:`\int_{\mathbb R^2}\phi_\varepsilon = 1`).
Sign convention: the paper's operator :math:`S` (Eq. 67) is *outlet minus
inlet*, and Eq. 65 sets :math:`S\Pi\mathbf f = \Delta P`; here
:math:`\Delta P = p_{\rm inlet} - p_{\rm outlet}` is the physical pressure
drop, positive for a flow toward :math:`+x` (the issue's and Table 1's
190 Pa), i.e. the opposite sign of the paper's :math:`S p`.  Units of the
project: µm, pN, s, so μ in Pa·s = pN·s/µm², p in Pa = pN/µm², u in µm/s.

Discretisation
--------------
Taylor-Hood on a straight-sided triangle mesh (:func:`channel_mesh`):
:math:`\mathbf u` in vector P2, :math:`p` in P1.  Weak form, for
:math:`\mathbf v` vanishing on the whole boundary and all :math:`q`:

.. math:: \mu(\nabla\mathbf u, \nabla\mathbf v) - (p, \nabla\cdot\mathbf v)
          = (\mathbf f, \mathbf v), \qquad -(\nabla\cdot\mathbf u, q) = 0.

The velocity is prescribed on the whole boundary (nodal values at the P2
DOFs; the parabola is quadratic along a vertical edge, so it is imposed
exactly), which fixes the pressure only up to a constant: one P1 DOF is
pinned and its continuity row dropped.  The continuity rows add up to
:math:`-(\nabla\cdot\mathbf u, 1) = -\int_{\partial\Omega}\mathbf u\cdot
\mathbf n`, zero for the boundary data whenever the inlet and the outlet
have the same half height (both carry :math:`\tfrac43 u_{\max}R`), so the
dropped row is implied by the others.  Unequal end heights admit no
solution with one :math:`u_{\max}` and are refused.

:math:`u_{\max}` by superposition
---------------------------------
The problem is linear in :math:`(u_{\max}, \mathbf f)`.  Two solves with
the same matrix: :math:`(\mathbf u_1, p_1)` with the unit profile and no
force, :math:`(\mathbf u_0, p_0)` with zero boundary data and the force.
With :math:`D(p)` the left side of Eq. 67 (invariant under adding a
constant to :math:`p`, so the pinning cancels),

.. math:: u_{\max} = \frac{\Delta P - D(p_0)}{D(p_1)}, \qquad
          \mathbf u = \mathbf u_0 + u_{\max}\mathbf u_1, \quad
          p = p_0 + u_{\max}p_1 .

Chosen over a Lagrange multiplier for :math:`u_{\max}` because the saddle
point matrix then depends on the mesh and μ only: it is factorised once
(``splu``) in :class:`ChannelStokes`, the unit solve is done once and kept,
and every new force set costs one load assembly and one pair of triangular
solves, while :math:`\Delta P` enters only through the scalar formula above
(a multiplier would put the Eq. 67 row and the profile column into the
matrix, and either :math:`\Delta P` or the force into every right side
anyway).  The returned pressure is shifted so that the outlet mean is zero
(then the inlet mean is :math:`\Delta P`).  :math:`D` is evaluated exactly
for the P1 trace: ``unit_load`` on a ``FacetBasis`` of the inlet (outlet)
facets gives :math:`\int p\,dy` as a dot product with the DOF vector.

Load of the regularized forces
------------------------------
:math:`(\mathbf f, \mathbf v_i) = \sum_k \mathbf f_k \int_\Omega
\phi_\varepsilon(\mathbf x - \mathbf x_k)N_i(\mathbf x)\,d\mathbf x` with
:math:`N_i` the scalar P2 basis functions, for blobs :math:`\varepsilon`
that may be much smaller than the elements (:func:`regularized_load`).
Every (element, force) pair is integrated with the degree-``LOAD_ORDER``
triangle rule on an :math:`n\times n` uniform subdivision of the element,

.. math:: n = \Big\lceil \frac{h_e}{\alpha(\varepsilon + d_{ek})}\Big\rceil,

:math:`h_e` the element's longest edge, :math:`d_{ek}` a lower bound of the
distance from :math:`\mathbf x_k` to the element and :math:`\alpha` =
``LOAD_RESOLUTION``: the sub-triangles are small against the length over
which :math:`\phi_\varepsilon` varies there (ε inside the blob, the
distance in its :math:`r^{-5}` tail).  Pairs with :math:`n = 1` (almost all
of them) are the ordinary rule on the whole element, computed for all
pairs at once; for the few with :math:`n > 1` the fine integral replaces
the ordinary one.  Only the mass of :math:`\phi_\varepsilon` inside the
channel is applied; :func:`blob_mass` gives it exactly (a polygon's
angular integral), so the loss is known: the total load
:math:`\sum_i(\mathbf f,\mathbf v_i)` over one component, which the P2
basis functions' partition of unity makes :math:`\int_\Omega \mathbf f`,
equals :math:`\sum_k\mathbf f_k M_k` with :math:`M_k` = ``blob_mass``.
The quadrature is written in numpy rather than as a ``LinearForm`` because
a scikit-fem ``Basis`` on the composite rule would tabulate the values and
gradients of all twelve vector basis functions at every fine point of every
element; the load needs six scalar values on the reference triangle only.

Measured on the straight channel, mesh_size 1.5 (edges 1-2 µm), three
blobs (centre; 1 µm from a wall; 0.1 µm from a wall-outlet corner): the
largest error of the total load against :func:`blob_mass`, and of the load
vector against ``order=19, resolution=0.05`` (relative to its largest
entry; that reference itself matches :func:`blob_mass` to 1e-14):

=====================  ========  ========  ========  ========  =========
order, α               4, 0.5    8, 1      8, 0.5    10, 0.5   8, 0.25
=====================  ========  ========  ========  ========  =========
ε = 0.4: total         7.1e-7    2.5e-7    1.6e-9    9.2e-12   2.9e-12
ε = 0.4: vector        1.9e-6    6.8e-7    3.1e-9    1.0e-11   3.5e-12
ε = 0.1: vector        1.5e-7    1.7e-7    2.0e-10   1.0e-12   5.9e-13
ε = 1.0: vector        9.2e-6    3.1e-6    1.3e-8    6.1e-11   3.8e-11
=====================  ========  ========  ========  ========  =========

Default (``LOAD_ORDER`` = 10, α = ``LOAD_RESOLUTION`` = 0.5): ~1e-11, at
the cost of (8, 0.5) within 50 %.  The mass lost outside the channel, from
:func:`blob_mass`: 2.6e-6 for the centre blob at ε = 0.4 (22 µm from the
walls), 1.1e-2 at 1 µm from a wall, 35 % at 0.1 µm from a corner; in a half
plane it is :math:`\tfrac12 - (\arctan t + t/(1+t^2))/\pi \approx
2/(3\pi t^3)`, :math:`t = D/\varepsilon`.

Factorisation
-------------
SuperLU's default column ordering (COLAMD) with partial pivoting fills the
saddle-point matrix heavily.  Instead the unknowns are put in a geometric
nested-dissection order with the pressures after the velocities of each
block (:func:`_nested_dissection`), the matrix is scaled symmetrically
(unit velocity diagonal, pressure rows and columns by their largest
coupling), and factorised with ``SymmetricMode`` and a diagonal pivot
threshold of 0.1 (``PIVOT_THRESHOLD``).  At 96 843 DOFs (stepped channel,
mesh_size 0.9, corner_size 1e-3, corner_distance 5) the factors have 2.98e7
entries, against 4.26e7 for COLAMD and 1.94e8 for the same order with
partial pivoting (threshold 1), and the factorisation took about half
COLAMD's time and a twentieth of partial pivoting's, ordering and scaling
included (``pvcell bench --only channel-fem`` times build and solve).
Without the scaling, a corner-graded mesh (60 k DOFs, corner_size 1e-4)
pivots off the diagonal: 4.2e7 entries instead of 1.9e7, and nearly three
times the time.  Solutions agree with COLAMD's to 6e-13.

Convergence (measured, stepped channel at the defaults)
-------------------------------------------------------
The re-entrant corners make the velocity singular like :math:`r^{0.5445}`
(Dean & Montagnon), so on uniform meshes the energy error is
:math:`O(h^{0.54})` and outputs such as :math:`u_{\max}` converge like
:math:`h^{1.09}`.  Successive differences of :math:`u_{\max}` (µm/s) and
their orders, mesh_size h = 4, 2, 1, 0.5:

* uniform: 0.195, 0.0986, 0.0451 (orders 0.98, 1.13);
* corner_size = h/20, corner_distance 10 (a fixed size ratio): 9.6e-3,
  4.2e-3, 2.0e-3 (1.20, 1.05): a 20 times smaller error, the same order;
* corner_size 1e-3, corner_distance 10: 1.1e-3, 9.7e-5, 6.1e-6 (3.5, 4.0);
  centreline velocity (27 points, max over them / u_max) 1.6e-3, 2.9e-4,
  5.5e-5 (2.5, 2.4);
* corner_size 1e-4: 1.3e-3, 1.0e-4, 7.6e-6 (3.7, 3.7).

With a fixed corner size the limit is off by :math:`\approx 0.09\,
h_c^{1.09}` µm/s (h_c = corner_size; 6e-4 at 1e-2, 4.6e-5 at 1e-3), so
the grading must hold corner_distance fixed and shrink corner_size with the
target accuracy.  Best estimate :math:`u_{\max}` = 34.733724 µm/s (±2e-6);
the ~1e5-DOF setting mesh_size 0.9, corner_size 1e-3, corner_distance 5
(96 843 DOFs) gives 34.733742 (5e-7 relative), a uniform mesh of 1.9e5
DOFs (h = 0.5) 34.777 (1.3e-3).

How the mean end pressures are evaluated matters little at the defaults:
across the inlet and outlet lines the pressure varies by 0.016 Pa (the
imposed parabola is not quite the developed profile 44 µm from the step).
Against the exact P1-trace mean used here, :math:`u_{\max}` changes by
8.6e-5 relative if the centre values :math:`p(x, 0)` are used, -8.4e-7 for
the profile-weighted mean, -5.1e-7 for the trapezoid rule on 11 points and
-2.3e-8 on 45; moving both lines 1 µm inward changes it by 7.6e-4 (the
mean gradient's share, not an evaluation error).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import gmsh
import numpy as np
import scipy.sparse
from scipy.sparse.linalg import splu
from scipy.spatial import cKDTree
from skfem import Basis, ElementTriP1, ElementTriP2, ElementVector, FacetBasis, MeshTri
from skfem.quadrature import get_quadrature
from skfem.refdom import RefTri

from pvfem.forms import divergence, unit_load, vector_laplace
from pvfem.mesh import elements, gmsh_model

WALL, INLET, OUTLET = "wall", "inlet", "outlet"
LOAD_ORDER = 10          # degree of the triangle rule of the load, on elements and sub-triangles
LOAD_RESOLUTION = 0.5    # alpha: sub-triangle edge <= alpha (eps + distance to the blob)
LOAD_CHUNK = 2_000_000   # quadrature points evaluated at once (memory bound, not accuracy)
DISSECTION_LEAF = 64     # unknowns below which nested dissection stops splitting
PIVOT_THRESHOLD = 0.1    # SuperLU diagonal pivot threshold (measured, module doc)
GRADING_SLOPE = 0.25     # default growth of the element size per unit distance from a point


# ---------------------------------------------------------------------------
# Mesh


def _threshold(field, points: list[int], size: float, mesh_size: float, distance: float) -> int:
    """gmsh Distance + Threshold: ``size`` at the points, linear to ``mesh_size``
    at ``distance``."""
    d = field.add("Distance")
    field.setNumbers(d, "PointsList", points)
    t = field.add("Threshold")
    field.setNumber(t, "InField", d)
    field.setNumber(t, "SizeMin", size)
    field.setNumber(t, "SizeMax", mesh_size)
    field.setNumber(t, "DistMin", 0.0)
    field.setNumber(t, "DistMax", distance)
    return t


def channel_mesh(vertices: np.ndarray, kinds: list[str], mesh_size: float, *,
                 corner_points: np.ndarray = (), corner_size: float | None = None,
                 corner_distance: float | None = None,
                 refine_points: np.ndarray = (), refine_size: float | None = None,
                 refine_distance: float | None = None) -> MeshTri:
    """Triangle mesh of a polygonal channel with named boundaries.

    gmsh (built-in kernel, one plane surface, Frontal-Delaunay) with target
    edge ``mesh_size``, made finer near two sets of points by Distance +
    Threshold fields (their minimum): ``corner_size`` at the
    ``corner_points`` growing linearly to ``mesh_size`` at distance
    ``corner_distance`` from them, and likewise ``refine_size`` /
    ``refine_distance`` around the ``refine_points`` (where regularized
    forces sit).  The points need not be vertices of the polygon.

    Parameters
    ----------
    vertices : ndarray, shape (n, 2)
        Corners of the polygon, counter-clockwise; edge ``i`` runs from
        vertex ``i`` to vertex ``i + 1`` (cyclically).
    kinds : list of str
        Name of each edge's boundary (``"wall"``, ``"inlet"``, ``"outlet"``
        for :class:`ChannelStokes`; any names are kept).
    mesh_size : float
        Target edge length away from the points.
    corner_points, refine_points : array_like, shape (m, 2), optional
        Points to grade toward.
    corner_size, refine_size : float, optional
        Edge length at those points, in ``(0, mesh_size]``; required when
        the points are given.
    corner_distance : float, optional
        Distance over which the size grows back to ``mesh_size``; required
        with ``corner_points``.  It has no default because it must stay
        fixed while ``mesh_size`` is refined: then the grading zone keeps
        its extent and the size slope falls with ``mesh_size``, which is
        what restores the convergence order at re-entrant corners (module
        doc of :mod:`pvfem.channel`); a distance proportional to
        ``mesh_size`` (a fixed slope) only lowers the constant.
    refine_distance : float, optional
        The same around ``refine_points``; default ``(mesh_size -
        refine_size) / GRADING_SLOPE``, a size growing by a quarter of the
        distance travelled (the flow of a blob is smooth on the scale ε,
        there is no singularity to grade toward).

    Returns
    -------
    skfem.MeshTri
        Counter-clockwise triangles; ``mesh.boundaries[kind]`` holds the
        facet indices of every edge kind.
    """
    vertices = np.asarray(vertices, dtype=float)
    if vertices.ndim != 2 or vertices.shape[1] != 2 or len(vertices) < 3:
        raise ValueError("vertices must have shape (n, 2) with n >= 3")
    if len(kinds) != len(vertices):
        raise ValueError(f"{len(kinds)} edge kinds for {len(vertices)} edges")
    x, y = vertices.T
    if np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y) <= 0.0:
        raise ValueError("vertices must be counter-clockwise")
    if not mesh_size > 0.0:
        raise ValueError("mesh_size must be positive")
    gradings = []
    for name, points, size, distance in (("corner", corner_points, corner_size, corner_distance),
                                         ("refine", refine_points, refine_size, refine_distance)):
        points = np.asarray(points, dtype=float).reshape(-1, 2)
        if not len(points):
            continue
        if size is None or not 0.0 < size <= mesh_size:
            raise ValueError(f"{name}_size must be in (0, mesh_size] when {name}_points are given")
        if distance is None:
            if name == "corner":
                raise ValueError("corner_distance is required with corner_points "
                                 "(see the docstring)")
            distance = (mesh_size - size) / GRADING_SLOPE
        if not distance > 0.0:
            distance = mesh_size   # size == mesh_size: no grading, any positive distance
        gradings.append((points, size, distance))

    with gmsh_model("pvfem-channel"):
        geo = gmsh.model.geo
        corners = [geo.addPoint(px, py, 0.0) for px, py in vertices]
        lines = [geo.addLine(corners[i], corners[(i + 1) % len(corners)])
                 for i in range(len(corners))]
        geo.addPlaneSurface([geo.addCurveLoop(lines)])
        # Grading points are free geometric points (not embedded): the
        # Distance field needs only their coordinates.
        graded = [(list(geo.addPoint(px, py, 0.0) for px, py in points), size, distance)
                  for points, size, distance in gradings]
        geo.synchronize()
        gmsh.option.setNumber("Mesh.Algorithm", 6)   # Frontal-Delaunay
        if graded:
            field = gmsh.model.mesh.field
            thresholds = [_threshold(field, tags, size, mesh_size, distance)
                          for tags, size, distance in graded]
            smallest = field.add("Min")
            field.setNumbers(smallest, "FieldsList", thresholds)
            field.setAsBackgroundMesh(smallest)
            # The field alone sets the size, on the boundary curves too.
            for option in ("Mesh.MeshSizeExtendFromBoundary", "Mesh.MeshSizeFromPoints",
                           "Mesh.MeshSizeFromCurvature"):
                gmsh.option.setNumber(option, 0)
            gmsh.option.setNumber("Mesh.MeshSizeMax", mesh_size)
        else:
            gmsh.option.setNumber("Mesh.MeshSizeMin", mesh_size)
            gmsh.option.setNumber("Mesh.MeshSizeMax", mesh_size)
        gmsh.model.mesh.generate(2)
        points, triangles, index = elements(2, 3)
        edge_nodes = []
        for line in lines:
            _, _, nodes = gmsh.model.mesh.getElements(1, line)
            edge_nodes.append(np.array([index[int(n)] for n in nodes[0]]).reshape(-1, 2))

    # Orient counter-clockwise (skfem's mapping does not need it, but the
    # project's meshes all are, so that det > 0 means "not inverted"), and
    # keep it: MeshTri sorts each triangle's nodes unless told not to.
    e1 = points[triangles[:, 1]] - points[triangles[:, 0]]
    e2 = points[triangles[:, 2]] - points[triangles[:, 0]]
    clockwise = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0] < 0.0
    triangles[clockwise] = triangles[clockwise][:, [0, 2, 1]]
    mesh = MeshTri(np.ascontiguousarray(points.T), np.ascontiguousarray(triangles.T),
                   sort_t=False)

    # Facet index of every gmsh boundary segment, through the sorted node pair.
    n = mesh.nvertices
    key = mesh.facets[0].astype(np.int64) * n + mesh.facets[1]
    order = np.argsort(key)
    boundaries: dict[str, list[np.ndarray]] = {}
    for kind, pairs in zip(kinds, edge_nodes):
        pairs = np.sort(pairs, axis=1)
        wanted = pairs[:, 0].astype(np.int64) * n + pairs[:, 1]
        found = order[np.searchsorted(key, wanted, sorter=order)]
        if not np.array_equal(key[found], wanted):
            raise RuntimeError("gmsh boundary segment that is no facet of the triangle mesh")
        boundaries.setdefault(kind, []).append(found)
    return mesh.with_boundaries({k: np.concatenate(v) for k, v in boundaries.items()})


# ---------------------------------------------------------------------------
# Regularized forces


def blob(r2: np.ndarray, epsilon: float) -> np.ndarray:
    r"""Cortez (2001) blob :math:`\phi_\varepsilon` at squared distances ``r2``."""
    s = r2 + epsilon * epsilon
    return (1.5 / np.pi) * epsilon ** 3 / (s * s * np.sqrt(s))


def blob_mass(vertices: np.ndarray, point: np.ndarray, epsilon: float) -> float:
    r"""Integral of :math:`\phi_\varepsilon(\mathbf x - \mathbf x_k)` over a polygon.

    The mass of the blob inside the radius :math:`\rho` is :math:`1 -
    \varepsilon^3/(\rho^2 + \varepsilon^2)^{3/2}`; over the triangle spanned
    by :math:`\mathbf x_k` and an edge it is therefore the angular integral
    of :math:`\frac1{2\pi}(1 - \varepsilon^3/(\rho(\theta)^2 +
    \varepsilon^2)^{3/2})`, :math:`\rho(\theta) = d/\cos(\theta -
    \theta_n)` the distance to the edge's line.  Summed over the edges with
    signed angles this is the polygon's integral (winding number), for
    :math:`\mathbf x_k` inside or outside.  The angular integrals are smooth
    and done by adaptive quadrature (``scipy.integrate.quad``) to about
    1e-14.

    Parameters
    ----------
    vertices : ndarray, shape (n, 2)
        Polygon, counter-clockwise.
    point : ndarray, shape (2,)
        Blob centre :math:`\mathbf x_k`, not on an edge.
    epsilon : float
        Blob size.

    Returns
    -------
    float
        The mass, in ``[0, 1]``; ``1 - blob_mass`` is the part lost outside.
    """
    from scipy.integrate import quad

    rel = np.asarray(vertices, dtype=float) - np.asarray(point, dtype=float)
    total = 0.0
    for a, b in zip(rel, np.roll(rel, -1, axis=0)):
        cross = a[0] * b[1] - a[1] * b[0]
        length = np.linalg.norm(b - a)
        d = abs(cross) / length          # distance from the centre to the edge's line
        if d == 0.0:
            continue                     # edge's line through the centre: zero angle
        theta_a = np.arctan2(a[1], a[0])
        sweep = np.arctan2(cross, np.dot(a, b))   # signed angle a -> b, in (-pi, pi)
        # Angle of the foot of the perpendicular, measured from a.
        normal = np.arctan2(*(a - np.dot(a, b - a) / length ** 2 * (b - a))[::-1])
        offset = np.angle(np.exp(1j * (normal - theta_a)))

        def lost(t):  # 1/(2 pi) eps^3 / (rho^2 + eps^2)^{3/2} along the edge
            rho2 = (d / np.cos(t - offset)) ** 2
            return epsilon ** 3 / (rho2 + epsilon ** 2) ** 1.5

        tail, _ = quad(lost, 0.0, sweep, epsabs=1e-15, epsrel=1e-13, limit=200)
        total += (sweep - tail) / (2.0 * np.pi)
    return float(total)


def _composite_rule(n: int, X: np.ndarray, W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The rule (X, W) on each of the n^2 sub-triangles of a uniform subdivision
    of the reference triangle: n(n+1)/2 upright ones and n(n-1)/2 flipped."""
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    up = (i + j < n)
    down = (i + j < n - 1)
    upright = (np.stack((i[up], j[up]))[:, :, None] + X[:, None, :]) / n
    flipped = (np.stack((i[down], j[down]))[:, :, None] + 1.0 - X[:, None, :]) / n
    points = np.concatenate((upright, flipped), axis=1).reshape(2, -1)
    weights = np.tile(W / n ** 2, n * n)
    return points, weights


def _p2_values(X: np.ndarray) -> np.ndarray:
    """Scalar P2 reference basis values at reference points, shape (6, n)."""
    element = ElementTriP2()
    return np.array([element.lbasis(X, j)[0] for j in range(6)])


def regularized_load(basis: Basis, force_points: np.ndarray, forces: np.ndarray,
                     epsilon: float, *, order: int = LOAD_ORDER,
                     resolution: float = LOAD_RESOLUTION) -> np.ndarray:
    r"""Load vector :math:`(\mathbf f, \mathbf v_i)` of regularized forces (module doc).

    Parameters
    ----------
    basis : skfem.Basis
        Vector P2 basis on a ``MeshTri`` (affine triangles).
    force_points : ndarray, shape (m, 2)
        Blob centres :math:`\mathbf x_k`.
    forces : ndarray, shape (m, 2)
        Forces :math:`\mathbf f_k` (pN).
    epsilon : float
        Blob size ε (µm).
    order : int, optional
        Degree of the triangle rule (skfem's, at most 19).
    resolution : float, optional
        α: sub-triangles are at most ``α (ε + distance)`` across.

    Returns
    -------
    ndarray, shape (basis.N,)
        The load in the basis' DOF numbering (pN).
    """
    points = np.asarray(force_points, dtype=float).reshape(-1, 2)
    forces = np.asarray(forces, dtype=float).reshape(-1, 2)
    if len(points) != len(forces):
        raise ValueError("force_points and forces must have the same shape (m, 2)")
    if not epsilon > 0.0:
        raise ValueError("epsilon must be positive")
    mesh = basis.mesh
    corners = mesh.p[:, mesh.t]                       # (2, 3, n_el)
    origin = corners[:, 0]
    jacobian = np.stack((corners[:, 1] - origin, corners[:, 2] - origin), axis=-1)  # (2, n_el, 2)
    area2 = np.abs(jacobian[0, :, 0] * jacobian[1, :, 1] - jacobian[0, :, 1] * jacobian[1, :, 0])
    centroid = corners.mean(axis=1)
    radius = np.linalg.norm(corners - centroid[:, None], axis=0).max(axis=0)
    edge = np.linalg.norm(corners - np.roll(corners, -1, axis=1), axis=0).max(axis=0)
    X, W = get_quadrature(RefTri, order)
    # local[e, j, c]: integral over element e of f_c N_j.
    local = np.zeros((mesh.t.shape[1], 6, 2))

    def integrate(elements: np.ndarray, blobs: np.ndarray | None, X: np.ndarray,
                  W: np.ndarray) -> np.ndarray:
        """sum over blobs of f_k int_e phi(x - x_k) N_j for the given elements,
        (all blobs if ``blobs`` is None, else one blob per element)."""
        N = _p2_values(X)
        out = np.zeros((len(elements), 6, 2))
        step = max(1, LOAD_CHUNK // len(W))
        for start in range(0, len(elements), step):
            e = elements[start:start + step]
            x = origin[:, e, None] + np.einsum("cea,aq->ceq", jacobian[:, e], X)
            if blobs is None:
                f = np.zeros((2,) + x.shape[1:])
                for xk, fk in zip(points, forces):
                    phi = blob((x[0] - xk[0]) ** 2 + (x[1] - xk[1]) ** 2, epsilon)
                    f += fk[:, None, None] * phi
            else:
                k = blobs[start:start + step]
                phi = blob((x[0] - points[k, 0, None]) ** 2 + (x[1] - points[k, 1, None]) ** 2,
                           epsilon)
                f = forces[k].T[:, :, None] * phi
            out[start:start + step] = np.einsum("ceq,jq,q,e->ejc", f, N, W, area2[e])
        return out

    everything = np.arange(mesh.t.shape[1])
    local += integrate(everything, None, X, W)

    # Pairs that need subdividing: n > 1 only where d < edge / alpha - eps.
    tree = cKDTree(centroid.T)
    reach = edge.max() / resolution - epsilon + radius.max()
    if reach > 0.0:
        candidates = tree.query_ball_point(points, reach)
        k = np.repeat(np.arange(len(points)), [len(c) for c in candidates])
        e = np.concatenate([np.asarray(c, dtype=np.int64) for c in candidates]) \
            if len(points) else np.zeros(0, dtype=np.int64)
        distance = np.maximum(np.linalg.norm(points[k].T - centroid[:, e], axis=0) - radius[e], 0.0)
        n = np.ceil(edge[e] / (resolution * (epsilon + distance))).astype(np.int64)
        for m in np.unique(n[n > 1]):
            pick = n == m
            fine_X, fine_W = _composite_rule(int(m), X, W)
            correction = (integrate(e[pick], k[pick], fine_X, fine_W)
                          - integrate(e[pick], k[pick], X, W))
            np.add.at(local, e[pick], correction)

    # Vector DOF of scalar local function j, component c: element_dofs[2 j + c].
    dofs = basis.element_dofs.reshape(6, 2, -1).transpose(2, 0, 1)   # (n_el, 6, 2)
    return np.bincount(dofs.ravel(), weights=local.ravel(), minlength=basis.N)


# ---------------------------------------------------------------------------
# Stokes solver


def _nested_dissection(graph: scipy.sparse.csr_matrix, located: np.ndarray,
                       last: np.ndarray) -> np.ndarray:
    """Fill-reducing order of a saddle-point matrix from its unknowns' positions.

    Geometric nested dissection: split the unknowns at the median of their
    longer coordinate extent, take the unknowns of the second half coupled to
    the first as the separator, order both halves recursively and the
    separator last.  Inside every leaf and separator the ``last`` unknowns
    (the pressures) follow the others, so that when a pressure's zero
    diagonal is reached the velocities coupled to it have been eliminated and
    the Schur complement has filled it: diagonal pivots then suffice.
    """
    order: list[np.ndarray] = []
    weight = np.zeros(graph.shape[0])

    def leaf(idx: np.ndarray) -> np.ndarray:
        return idx[np.argsort(last[idx], kind="stable")]

    def split(idx: np.ndarray) -> None:
        if len(idx) <= DISSECTION_LEAF:
            order.append(leaf(idx))
            return
        x = located[:, idx]
        axis = int(np.argmax(np.ptp(x, axis=1)))
        first = x[axis] < np.median(x[axis])
        left, right = idx[first], idx[~first]
        if not len(left) or not len(right):
            order.append(leaf(idx))
            return
        weight[left] = 1.0
        coupled = (abs(graph[right]) @ weight) > 0.0
        weight[left] = 0.0
        split(left)
        split(right[~coupled])
        order.append(leaf(right[coupled]))

    split(np.arange(graph.shape[0]))
    return np.concatenate(order)


def _end_profile(mesh: MeshTri, facets: np.ndarray, name: str) -> tuple[float, float, float]:
    """Abscissa, centre y_c and half height R of a vertical end line."""
    nodes = mesh.p[:, np.unique(mesh.facets[:, facets])]
    if np.ptp(nodes[0]) > 1e-9 * np.ptp(nodes[1]):
        raise ValueError(f"the {name} must be one vertical segment")
    lo, hi = nodes[1].min(), nodes[1].max()
    return float(nodes[0].mean()), 0.5 * (lo + hi), 0.5 * (hi - lo)


@dataclass(frozen=True)
class ChannelFlow:
    r"""The Stokes flow in the channel for one pressure drop and force set.

    Attributes
    ----------
    u_max : float
        Amplitude of the Poiseuille profile at the inlet and outlet (µm/s).
    pressure_drop : float
        The prescribed :math:`\Delta P = p_{\rm inlet} - p_{\rm outlet}` (Pa).
    mean_pressure_inlet, mean_pressure_outlet : float
        :math:`\frac1{2R}\int p\,dy` over the end lines (Pa), computed from
        the returned pressure (whose constant makes the outlet's zero).
    half_height : float
        R of the end lines (µm).
    applied_force : ndarray, shape (2,)
        :math:`\int_\Omega\mathbf f` as integrated by the load (pN); less
        than :math:`\sum_k\mathbf f_k` by the blob mass outside the channel.
    velocity : ndarray, shape (basis.N,)
        Vector P2 DOFs of :math:`\mathbf u`.
    pressure : ndarray, shape (pressure_basis.N,)
        P1 DOFs of :math:`p` (its values at the mesh vertices).
    basis, pressure_basis : skfem.Basis
        The velocity and pressure spaces.
    n_dofs : int
        All velocity and pressure DOFs (boundary ones included).
    assembly_s, factorisation_s : float
        Wall-clock time of the solver's one-time matrix assembly and
        ``splu`` factorisation (shared by every flow of one
        :class:`ChannelStokes`).
    load_s : float
        Time to integrate this force set (0 without forces).
    solve_s : float
        Time of this flow's triangular solves and superposition.
    """

    u_max: float
    pressure_drop: float
    mean_pressure_inlet: float
    mean_pressure_outlet: float
    half_height: float
    applied_force: np.ndarray
    velocity: np.ndarray
    pressure: np.ndarray
    basis: Basis
    pressure_basis: Basis
    n_dofs: int
    assembly_s: float
    factorisation_s: float
    load_s: float
    solve_s: float

    def evaluate(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Velocity and pressure at points inside the mesh.

        Parameters
        ----------
        points : ndarray, shape (n, 2)

        Returns
        -------
        u : ndarray, shape (n, 2)
        p : ndarray, shape (n,)
        """
        x = np.atleast_2d(np.asarray(points, dtype=float)).T
        u = (self.basis.probes(x) @ self.velocity).reshape(2, -1).T
        return u, self.pressure_basis.probes(x) @ self.pressure

    def flow_rate(self, x: float) -> float:
        r""":math:`\int u_x\,dy` across the mesh along the vertical line at ``x`` (µm²/s).

        Exact for the discrete velocity: the line is cut into its pieces in
        the triangles it crosses (and the mesh edges lying on it, counted
        once), on each of which :math:`u_x` is one quadratic polynomial of
        y, integrated by 2-point Gauss-Legendre.  The flux through different
        lines agrees only to discretisation error: Taylor-Hood velocities
        are divergence-free against P1 test functions, not pointwise.
        """
        mesh = self.basis.mesh
        corners = mesh.p[:, mesh.t]                    # (2, 3, n_el)
        side = corners[0] - x
        # Triangles the line passes through (not those it only touches).
        through = np.flatnonzero((side.min(axis=0) < 0.0) & (side.max(axis=0) > 0.0))
        a, b = corners[:, :, through], np.roll(corners[:, :, through], -1, axis=1)
        sa, sb = side[:, through], np.roll(side[:, through], -1, axis=0)
        cuts = sa * sb < 0.0
        y_cut = np.where(cuts, a[1] + sa / np.where(cuts, sa - sb, 1.0) * (b[1] - a[1]), np.nan)
        y_cut = np.where(sa == 0.0, a[1], y_cut)       # a vertex on the line
        pieces = [(through, np.nanmin(y_cut, axis=0), np.nanmax(y_cut, axis=0))]
        # Edges on the line, integrated in one adjacent triangle (u is continuous).
        ends = mesh.p[:, mesh.facets]
        on = np.flatnonzero((ends[0, 0] == x) & (ends[0, 1] == x))
        pieces.append((mesh.f2t[0, on], ends[1, 0, on], ends[1, 1, on]))
        element = np.concatenate([p[0] for p in pieces])
        lo = np.concatenate([p[1] for p in pieces])
        hi = np.concatenate([p[2] for p in pieces])
        if not len(element):
            raise ValueError(f"the line x = {x} does not cross the mesh")
        gauss = np.array([-1.0, 1.0]) / np.sqrt(3.0)
        mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
        y = (mid[:, None] + half[:, None] * gauss).ravel()
        element = np.repeat(element, 2)
        ux = _p2_field(self.basis, self.velocity, 0, element, np.stack((np.full_like(y, x), y)))
        return float(np.sum(ux * np.repeat(np.abs(half), 2)))


def _p2_field(basis: Basis, u: np.ndarray, component: int, element: np.ndarray,
              x: np.ndarray) -> np.ndarray:
    """Component of a vector P2 field at points ``x`` (2, n) lying in the given elements."""
    mesh = basis.mesh
    corners = mesh.p[:, mesh.t[:, element]]            # (2, 3, n)
    J = np.stack((corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=-1)
    X = np.linalg.solve(J.transpose(1, 0, 2), (x - corners[:, 0]).T[..., None])[..., 0].T
    N = _p2_values(X)                                   # (6, n)
    dofs = basis.element_dofs.reshape(6, 2, -1)[:, component, element]
    return np.sum(N * u[dofs], axis=0)


class ChannelStokes:
    """Taylor-Hood Stokes solver in a channel, factorised once (module doc).

    Parameters
    ----------
    mesh : skfem.MeshTri
        Mesh with boundaries ``"wall"``, ``"inlet"`` and ``"outlet"``
        covering the whole boundary (:func:`channel_mesh`); the inlet and
        outlet vertical segments of equal height.
    mu : float
        Viscosity (Pa·s = pN·s/µm²).

    Attributes
    ----------
    half_height : float
        R of the end lines.
    n_dofs : int
        Velocity and pressure DOFs.
    assembly_s, factorisation_s, unit_solve_s : float
        Wall-clock times of the one-time assembly, factorisation (ordering
        and scaling included) and unit-profile solve.
    """

    def __init__(self, mesh: MeshTri, mu: float):
        if not mu > 0.0:
            raise ValueError("mu must be positive")
        missing = {WALL, INLET, OUTLET} - set(mesh.boundaries or {})
        if missing:
            raise ValueError(f"mesh has no boundary named {sorted(missing)}")
        named = np.concatenate([mesh.boundaries[k] for k in (WALL, INLET, OUTLET)])
        if not np.array_equal(np.sort(named), np.sort(mesh.boundary_facets())):
            raise ValueError("the wall, inlet and outlet facets must cover the boundary once")
        self.mu = float(mu)
        start = time.perf_counter()
        V = Basis(mesh, ElementVector(ElementTriP2()))
        Q = V.with_element(ElementTriP1())
        K = vector_laplace.assemble(V).tocsr()
        B = divergence.assemble(V, Q).tocsr()
        ends = {}
        for name in (INLET, OUTLET):
            facets = mesh.boundaries[name]
            _, centre, R = _end_profile(mesh, facets, name)
            w = unit_load.assemble(FacetBasis(mesh, ElementTriP1(), facets=facets))
            ends[name] = (centre, R, w / w.sum())    # mean over the line: weights @ p
        if not np.isclose(ends[INLET][1], ends[OUTLET][1], rtol=1e-9):
            raise ValueError(f"inlet and outlet half heights differ ({ends[INLET][1]} and "
                             f"{ends[OUTLET][1]}): no flow with one u_max conserves mass")
        # Unit profile (Eq. 64, u_max = 1) at the x-component DOFs of both ends.
        g = np.zeros(V.N)
        for name in (INLET, OUTLET):
            centre, R, _ = ends[name]
            dofs = V.get_dofs(mesh.boundaries[name]).all("u^1")
            g[dofs] = 1.0 - ((V.doflocs[1, dofs] - centre) / R) ** 2
        boundary = V.get_dofs().flatten()
        interior = V.complement_dofs(boundary)
        # Pin the first outlet vertex (any vertex would do: the constant cancels in Eq. 67).
        pinned = int(mesh.facets[0, mesh.boundaries[OUTLET][0]])
        free = np.delete(np.arange(Q.N), pinned)
        div = B[free][:, interior]
        A = scipy.sparse.bmat([[self.mu * K[interior][:, interior], -div.T],
                               [-div, None]], format="csc")
        self.assembly_s = time.perf_counter() - start
        start = time.perf_counter()
        A = A.tocsr()
        located = np.concatenate((V.doflocs[:, interior], Q.doflocs[:, free]), axis=1)
        pressure = np.r_[np.zeros(len(interior), dtype=bool), np.ones(len(free), dtype=bool)]
        self._order = _nested_dissection(A, located, pressure)
        # Symmetric scaling: unit velocity diagonal, pressure couplings of order one.
        # Without it the pressures' filled-in pivots scale like the local element
        # area, and on corner-graded meshes SuperLU's threshold pivoting leaves
        # the diagonal and the fill more than doubles (module doc).
        diagonal = A.diagonal()
        scale = np.zeros(A.shape[0])
        scale[~pressure] = 1.0 / np.sqrt(diagonal[~pressure])
        coupling = abs(A[pressure] @ scipy.sparse.diags(scale)).max(axis=1)
        scale[pressure] = 1.0 / coupling.toarray().ravel()
        self._scale = scale[self._order]
        S = scipy.sparse.diags(scale)
        self._lu = splu((S @ A @ S)[self._order][:, self._order].tocsc(), permc_spec="NATURAL",
                        options={"SymmetricMode": True, "DiagPivotThresh": PIVOT_THRESHOLD})
        self.factorisation_s = time.perf_counter() - start

        self.basis, self.pressure_basis = V, Q
        self.half_height = ends[INLET][1]
        self.n_dofs = int(V.N + Q.N)
        self._K, self._B = K, B
        self._interior, self._boundary, self._free = interior, boundary, free
        self._mean_in, self._mean_out = ends[INLET][2], ends[OUTLET][2]
        start = time.perf_counter()
        self._unit = self._solve(np.zeros(V.N), g)
        self.unit_solve_s = time.perf_counter() - start

    def _solve(self, load: np.ndarray,
               g: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Velocity and pressure DOFs for the load and boundary values g (zero inside;
        None: zero boundary values)."""
        I, Bd = self._interior, self._boundary
        rhs = np.concatenate((load[I], np.zeros(len(self._free))))
        if g is not None:
            rhs[:len(I)] -= self.mu * (self._K[I][:, Bd] @ g[Bd])
            rhs[len(I):] += self._B[self._free][:, Bd] @ g[Bd]
        else:
            g = np.zeros(self.basis.N)
        x = np.empty_like(rhs)
        x[self._order] = self._scale * self._lu.solve(self._scale * rhs[self._order])
        u = g.copy()
        u[I] = x[:len(I)]
        p = np.zeros(self.pressure_basis.N)
        p[self._free] = x[len(I):]
        return u, p

    def mean_pressure_difference(self, p: np.ndarray) -> float:
        """Left side of Eq. 67, inlet mean minus outlet mean, of P1 DOFs ``p``."""
        return float(self._mean_in @ p - self._mean_out @ p)

    def solve(self, pressure_drop: float, force_points: np.ndarray | None = None,
              forces: np.ndarray | None = None, epsilon: float | None = None) -> ChannelFlow:
        r"""The flow for a pressure drop and an optional set of regularized forces.

        Parameters
        ----------
        pressure_drop : float
            :math:`\Delta P = p_{\rm inlet} - p_{\rm outlet}` (Pa); the
            paper's :math:`Sp` of Eq. 67 is its negative.
        force_points, forces : ndarray, shape (m, 2), optional
            Blob centres (µm), inside the mesh (its boundary included; the
            blob's mass outside is lost, see ``ChannelFlow.applied_force``),
            and forces (pN).
        epsilon : float, optional
            Blob size (µm); required with forces.

        Returns
        -------
        ChannelFlow
        """
        V = self.basis
        load = np.zeros(V.N)
        load_s = 0.0
        if force_points is not None or forces is not None:
            if force_points is None or forces is None or epsilon is None:
                raise ValueError("force_points, forces and epsilon go together")
            points = np.asarray(force_points, dtype=float).reshape(-1, 2)
            try:
                V.mesh.element_finder()(points[:, 0], points[:, 1])
            except ValueError:
                raise ValueError("a force point lies outside the channel") from None
            start = time.perf_counter()
            load = regularized_load(V, points, forces, epsilon)
            load_s = time.perf_counter() - start
        start = time.perf_counter()
        u1, p1 = self._unit
        if force_points is None:
            u0, p0 = np.zeros(V.N), np.zeros(self.pressure_basis.N)   # nothing to solve
        else:
            u0, p0 = self._solve(load)
        # Eq. 67 for u = u0 + u_max u1 (superposition, module doc).
        u_max = ((pressure_drop - self.mean_pressure_difference(p0))
                 / self.mean_pressure_difference(p1))
        u, p = u0 + u_max * u1, p0 + u_max * p1
        p -= self._mean_out @ p
        solve_s = time.perf_counter() - start
        applied = np.array([load[V.nodal_dofs[c]].sum() + load[V.facet_dofs[c]].sum()
                            for c in range(2)])
        return ChannelFlow(
            u_max=float(u_max), pressure_drop=float(pressure_drop),
            mean_pressure_inlet=float(self._mean_in @ p),
            mean_pressure_outlet=float(self._mean_out @ p),
            half_height=self.half_height, applied_force=applied, velocity=u, pressure=p,
            basis=V, pressure_basis=self.pressure_basis, n_dofs=self.n_dofs,
            assembly_s=self.assembly_s, factorisation_s=self.factorisation_s,
            load_s=load_s, solve_s=solve_s)
