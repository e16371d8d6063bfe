"""Tubeness (paper §4.2.2): shapes whose tube radius is known."""
import numpy as np
import pytest

from MetamoldWorkbench.core.geometry import mesh, primitives

from MetamoldWorkbench.core.prepare import meshlab

from MetamoldWorkbench.core.io import render
from MetamoldWorkbench.core.fields import tubeness as T


@pytest.fixture(scope="module")
def long_cylinder():
    # radius 1, height 16: mid-height vertices (|z| < 4) are more than pi from the caps, so
    # the geodesic disk wraps around before it reaches a cap; near-square quads
    return primitives.cylinder(radius=1.0, height=16.0, segments=48, rings=120)


def test_cylinder_radius_is_half_circumference(long_cylinder):
    V, F = long_cylinder
    mid = np.flatnonzero(np.abs(V[:, 2]) < 4.0)[::25]
    R = T.tube_radius(V, F, mid)
    # Dijkstra along the rings is exact up to the polygon: half its perimeter, s sin(pi/s) r
    polygon = 48 * np.sin(np.pi / 48)
    np.testing.assert_allclose(R, polygon, rtol=1e-9)
    # and within 0.1 % of pi r (the polygon's shortfall, 0.07 % for 48 segments)
    assert np.all(np.abs(R / np.pi - 1.0) < 1e-3)


def test_remeshed_cylinder_radius():
    # irregular triangles: edge distances overestimate geodesics; 3 % tolerance covers the
    # isotropic remesher's triangles (measured here: 0.1 %)
    V, F = primitives.cylinder(radius=0.5, height=8.0, segments=48, rings=120)
    V, F = meshlab.isotropic_remesh(V, F, 0.08)
    mid = np.flatnonzero(np.abs(V[:, 2]) < 1.5)[::40]
    R = T.tube_radius(V, F, mid)
    assert len(mid) >= 10
    assert np.all(np.abs(R / (0.5 * np.pi) - 1.0) < 0.03)


def test_torus_is_a_tube_everywhere():
    # a handle is a tube too: from any vertex the disk wraps the small circle at pi r
    V, F = primitives.torus(R=2.0, r=0.5, nu=96, nv=32)
    R = T.tube_radius(V, F, np.arange(0, len(V), 53))
    np.testing.assert_allclose(R, 0.5 * 32 * np.sin(np.pi / 32), rtol=1e-9)


def test_worker_processes_give_the_same_radii():
    """The sweeps shared by two worker processes give the same R at every centre as here.
    One mesh of two bodies, a torus (R = pi 0.5) and a capped cylinder of radius 1 (pi
    mid-height, no hole near its caps), so a radius given to the wrong centre shows."""
    Vt, Ft = primitives.torus(R=2.0, r=0.5, nu=96, nv=32)
    Vc, Fc = primitives.cylinder(radius=1.0, height=16.0, segments=48, rings=120)
    V, F = np.vstack([Vt, Vc + [10.0, 0.0, 0.0]]), np.vstack([Ft, Fc + len(Vt)])
    centres = np.arange(0, len(V), 11)
    here = T.tube_radius(V, F, centres, workers=0)
    shared = T.tube_radius(V, F, centres, workers=2)
    assert np.array_equal(here, shared)
    finite = np.unique(np.round(here[np.isfinite(here)], 6))
    assert len(finite) >= 2 and (~np.isfinite(here)).any()


def test_cylinder_tubeness_field_sampled(long_cylinder):
    V, F = long_cylinder
    t = T.compute_tubeness(V, F, samples=300)  # 300 of 5810 vertices, the rest interpolated
    assert t.shape == (len(V),) and t.dtype == np.float64
    mid = np.abs(V[:, 2]) < 4.0
    expected = 1.0 / np.log1p(np.pi / mesh.bbox_diagonal(V))   # R in bbox diagonals
    np.testing.assert_allclose(t[mid], expected, rtol=0.01)
    assert np.all(t >= 0)


def test_tubeness_does_not_depend_on_scale(long_cylinder):
    V, F = long_cylinder
    a = T.compute_tubeness(V, F, samples=200)
    b = T.compute_tubeness(V * 10.0, F, samples=200)
    np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12)
    # with a fixed unit in mm instead, the field changes with the size
    c = T.compute_tubeness(V, F, samples=200, unit_mm=1.0)
    d = T.compute_tubeness(V * 10.0, F, samples=200, unit_mm=1.0)
    mid = np.abs(V[:, 2]) < 3.0   # away from the blend with the samples near the caps
    polygon = 48 * np.sin(np.pi / 48)
    np.testing.assert_allclose(c[mid], 1.0 / np.log1p(polygon), rtol=1e-3)
    np.testing.assert_allclose(d[mid], 1.0 / np.log1p(10 * polygon), rtol=1e-3)


def test_sphere_has_no_tube():
    V, F = primitives.icosphere(1.0, 4)
    t = T.compute_tubeness(V, F, samples=300)
    # no hole below the cap at any sample: t is exactly 0 everywhere
    assert np.all(t == 0.0)


def test_flat_plate_has_no_tube():
    # a 4 x 4 x 0.4 plate remeshed isotropically (the raw box has 10:1 slivers on its rim,
    # whose anisotropic edge metric makes holes the prepare stage's remeshing removes)
    V, F = primitives.box((4.0, 4.0, 0.4), n=20)
    V, F = meshlab.isotropic_remesh(V, F, 0.1)
    t = T.compute_tubeness(V, F, samples=300)
    assert np.all(t == 0.0)


def test_noise_filter_is_what_keeps_the_plate_flat(monkeypatch):
    # without the persistence filter the Dijkstra fronts' momentary holes read as tubes
    V, F = primitives.box((4.0, 4.0, 0.4), n=20)
    V, F = meshlab.isotropic_remesh(V, F, 0.1)
    monkeypatch.setattr(T, "PERSISTENCE_EDGES", 0.0)
    t = T.compute_tubeness(V, F, samples=150)
    assert t.max() > 1.0


def test_tubeness_from_radius_formula():
    t = T.tubeness_from_radius(np.array([np.e - 1.0, np.inf, 2.0 * (np.e - 1.0)]), unit=2.0)
    np.testing.assert_allclose(t, [1.0 / np.log1p((np.e - 1) / 2.0), 0.0, 1.0])


def test_harmonic_interpolation_keeps_samples_and_range():
    V, F = primitives.icosphere(1.0, 3)
    known = np.array([0, 5, 11])
    vals = np.array([1.0, 3.0, 2.0])
    x = T.harmonic_interpolate(V, F, known, vals)
    np.testing.assert_allclose(x[known], vals)
    assert x.min() >= 1.0 - 1e-12 and x.max() <= 3.0 + 1e-12
    # harmonic: every free vertex is the weighted mean of its neighbours
    E, _ = mesh.edges(F)
    w = 1.0 / np.linalg.norm(V[E[:, 0]] - V[E[:, 1]], axis=1)
    num = np.zeros(len(V))
    den = np.zeros(len(V))
    np.add.at(num, E[:, 0], w * x[E[:, 1]])
    np.add.at(num, E[:, 1], w * x[E[:, 0]])
    np.add.at(den, E[:, 0], w)
    np.add.at(den, E[:, 1], w)
    free = np.setdiff1d(np.arange(len(V)), known)
    np.testing.assert_allclose(x[free], num[free] / den[free], rtol=1e-8)


def test_farthest_point_samples_cover_every_component():
    A = primitives.icosphere(1.0, 2)
    B = primitives.icosphere(0.1, 1, center=(5.0, 0.0, 0.0))
    V = np.vstack([A[0], B[0]])
    F = np.vstack([A[1], B[1] + len(A[0])])
    S = T.farthest_point_samples(V, 5, F)
    assert np.any(S >= len(A[0])) and np.any(S < len(A[0]))
    assert len(np.unique(S)) == len(S)


def test_render_tubeness_png(tmp_path, long_cylinder):
    V, F = long_cylinder
    t = np.abs(V[:, 2])          # any field: the picture must show its range
    path = tmp_path / "tubeness.png"
    img = T.render_tubeness_png(str(path), V, F, t, size=(160, 120))
    back = render.read_png(str(path))
    assert back.shape == (120, 160, 3)
    np.testing.assert_array_equal(back, img)
    assert len(np.unique(back.reshape(-1, 3), axis=0)) > 20


def _torus_with_membrane(R=2.0, r=0.5, nu=64, nv=24, gap=0.02):
    """A torus cut open along its inner equator (loop vertices duplicated) and closed by two
    fan disks spanning the hole, like a §4.5 topological membrane. Returns V, F, surface."""
    V, F = primitives.torus(R=R, r=r, nu=nu, nv=nv)
    n, w0 = len(V), nv // 2                         # W = pi: the inner equator
    ring = np.arange(nu) * nv + w0
    dup = n + np.arange(nu)
    W = F % nv
    below = np.any(W == w0 + 1, axis=1)             # faces on the z < 0 side of the ring
    lookup = np.full(n, -1)
    lookup[ring] = dup
    Fb = F.copy()
    hit = below[:, None] & (lookup[F] >= 0)
    Fb[hit] = lookup[F[hit]]
    V2 = np.vstack([V, V[ring], [[0, 0, gap]], [[0, 0, -gap]]])
    cA, cB = n + nu, n + nu + 1
    i, j = np.arange(nu), (np.arange(nu) + 1) % nu
    half = {tuple(e) for f in Fb for e in ((f[0], f[1]), (f[1], f[2]), (f[2], f[0]))}
    caps = []
    for c, loop in ((cA, ring), (cB, dup)):
        fan = np.stack([np.full(nu, c), loop[i], loop[j]], axis=1)
        if (int(fan[0, 1]), int(fan[0, 2])) in half:   # glue with opposite orientation
            fan = fan[:, ::-1]
        caps.append(fan)
    F2 = np.vstack([Fb] + caps)
    surface = np.r_[np.ones(len(F), bool), np.zeros(2 * nu, bool)]
    return V2, F2, surface


def test_membrane_does_not_cut_the_tube_when_surface_is_given():
    V2, F2, surface = _torus_with_membrane()
    assert mesh.is_closed_manifold(F2) and mesh.genus(V2, F2) == 0
    V, F = primitives.torus(R=2.0, r=0.5, nu=64, nv=24)
    ref = T.compute_tubeness(V, F, samples=300)
    assert np.all(ref > 0)
    t = T.compute_tubeness(V2, F2, samples=300, surface=surface, unit_mm=mesh.bbox_diagonal(V))
    np.testing.assert_allclose(t[:len(V)], ref, rtol=1e-12)
    assert np.all(t[-2:] > 0)                        # membrane centres: interpolated
    # without the mask the membrane cuts the handle open: no tube wraps around it any more
    cut = T.compute_tubeness(V2, F2, samples=300)
    assert np.median(cut[:len(V)]) == 0.0
