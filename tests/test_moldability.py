"""Moldability (paper §4.2.2): m_ij = exp(dist_ij) - 1 under the tube-weighted metric."""
import igl
import numpy as np
import pytest

from MetamoldWorkbench.core.geometry import directions, mesh, primitives

from MetamoldWorkbench.core.prepare import meshlab

from MetamoldWorkbench.core.io import render
from MetamoldWorkbench.core.fields import moldability as M
from MetamoldWorkbench.core.fields import tubeness as T


def ray_visibility(V, F, D):
    """Test-local CPU visibility: a face is visible from d when it faces d and the ray from
    its centroid towards +d hits nothing (igl AABB). (m, k) bool."""
    tree = igl.AABB()
    tree.init(V, F)
    C = mesh.face_centroids(V, F)
    N = mesh.face_normals(V, F)
    eps = 1e-6 * mesh.bbox_diagonal(V)
    out = np.zeros((len(F), len(D)), dtype=bool)
    for j, d in enumerate(np.asarray(D, dtype=np.float64)):
        fid, _, _ = tree.intersect_ray_first(V, F, C + eps * d, np.tile(d, (len(F), 1)))
        out[:, j] = (fid < 0) & (N @ d > 0)
    return out


def facing(V, F, D):
    """Exact visibility on a convex shape: the faces whose normal has n . d > 0."""
    return mesh.face_normals(V, F) @ np.asarray(D, dtype=np.float64).T > 0


@pytest.fixture(scope="module")
def sphere():
    return primitives.icosphere(1.0, 3)


def test_zero_on_visible_positive_beyond(sphere):
    V, F = sphere
    D = directions.fibonacci_directions(20)
    vis = facing(V, F, D)
    m = M.compute_moldability(V, F, vis, np.zeros(len(V)))
    assert m.shape == (len(F), 20) and m.dtype == np.float32
    assert np.all(m[vis] == 0.0)
    C = mesh.face_centroids(V, F)
    far = (C @ D.T) < -0.1          # hidden faces clear of the visible rim
    assert far.any() and np.all(m[far] > 0)
    assert np.all(np.isfinite(m))


def test_hemisphere_field_grows_towards_the_opposite_pole(sphere):
    V, F = sphere
    d = np.array([[0.0, 0.0, 1.0]])
    m, mv = M.compute_moldability(V, F, facing(V, F, d), np.zeros(len(V)), return_vertex=True)
    mv = mv[:, 0].astype(np.float64)
    # latitude bands of the lower hemisphere, from the equator to the south pole
    z = V[:, 2]
    edges = np.linspace(0.0, -1.0001, 9)
    band = [mv[(z <= a) & (z > b)].mean() for a, b in zip(edges[:-1], edges[1:])]
    assert np.all(np.diff(band) > 0)
    # and vertex by vertex: rank correlation with the polar angle (0.994 here; edge paths
    # zigzag, so it is not exactly 1)
    h = z < -0.05
    rank_z = np.argsort(np.argsort(-z[h]))
    rank_m = np.argsort(np.argsort(mv[h]))
    assert np.corrcoef(rank_z, rank_m)[0, 1] > 0.98
    # at the south pole: a quarter great circle (pi/2 r) in bbox diagonals (2 sqrt(3) r);
    # the visible faces' vertices reach a little below the equator and edge paths are a few
    # percent longer than geodesics, so 6 %
    pole = np.argmin(z)
    expected = np.expm1((np.pi / 2) / (2 * np.sqrt(3)))
    assert abs(mv[pole] / expected - 1.0) < 0.06
    # per-face value = mean of its vertices
    np.testing.assert_allclose(m[:, 0], mv[F].mean(axis=1), rtol=1e-6)


def test_sphere_symmetry_across_directions(sphere):
    V, F = sphere
    D = directions.fibonacci_directions(12)
    _, mv = M.compute_moldability(V, F, facing(V, F, D), np.zeros(len(V)), return_vertex=True)
    # the vertex farthest from each direction's visible cap costs about the same
    anti = np.argmin(V @ D.T, axis=0)
    vals = mv[anti, np.arange(12)]
    assert vals.max() / vals.min() < 1.1


def test_uniform_tubeness_stretches_the_metric(sphere):
    # t = c everywhere: every edge is (1 + c) times longer, so dist scales exactly
    V, F = sphere
    d = np.array([[0.3, -0.2, 0.93]])
    vis = facing(V, F, d)
    _, m0 = M.compute_moldability(V, F, vis, np.zeros(len(V)), return_vertex=True)
    _, m2 = M.compute_moldability(V, F, vis, np.full(len(V), 2.0), return_vertex=True)
    np.testing.assert_allclose(np.log1p(m2.astype(np.float64)),
                               3.0 * np.log1p(m0.astype(np.float64)), rtol=1e-4, atol=1e-6)


def test_normalisation_by_bounding_box(sphere):
    V, F = sphere
    D = directions.fibonacci_directions(8)
    vis = facing(V, F, D)
    t = np.zeros(len(V))
    a = M.compute_moldability(V, F, vis, t)
    b = M.compute_moldability(V * 10.0, F, vis, t)
    np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-7)       # size does not matter
    c = M.compute_moldability(V, F, vis, t, unit_mm=mesh.bbox_diagonal(V))
    np.testing.assert_allclose(a, c, rtol=1e-6)                   # the default unit
    # with a fixed unit (1 mm) the 10x larger model is 10x further in dist
    _, u1 = M.compute_moldability(V, F, vis, t, unit_mm=1.0, return_vertex=True)
    _, u10 = M.compute_moldability(V * 10.0, F, vis, t, unit_mm=1.0, return_vertex=True)
    np.testing.assert_allclose(np.log1p(u10.astype(np.float64)),
                               10.0 * np.log1p(u1.astype(np.float64)), rtol=1e-4, atol=1e-6)
    assert u10.max() > 1e3 * a.max()


@pytest.fixture(scope="module")
def body_with_arm():
    # a ball (radius 1.5) with a horizontal arm (radius 0.3) along +x, seen from +z
    body = primitives.icosphere(1.5, 3)
    arm = primitives.cylinder(0.3, 4.0, 32, 20, center=(2.5, 0.0, 0.0), axis="x")
    V, F = primitives.union(body, arm)
    return meshlab.isotropic_remesh(V, F, 0.09)


def test_tube_weighting_lengthens_paths_around_a_protrusion(body_with_arm):
    V, F = body_with_arm
    t = T.compute_tubeness(V, F, samples=400)
    arm = (V[:, 0] > 2.2) & (V[:, 0] < 3.8)
    expected_t = 1.0 / np.log1p(np.pi * 0.3 / mesh.bbox_diagonal(V))
    assert abs(np.median(t[arm]) / expected_t - 1.0) < 0.05
    assert np.median(t[V[:, 0] < -0.5]) < 0.05          # the ball is no tube
    vis = ray_visibility(V, F, np.array([[0.0, 0.0, 1.0]]))
    m_tube = M.compute_moldability(V, F, vis, t)[:, 0].astype(np.float64)
    m_geo = M.compute_moldability(V, F, vis, np.zeros(len(V)))[:, 0].astype(np.float64)
    C = mesh.face_centroids(V, F)
    under_arm = (C[:, 0] > 2.4) & (C[:, 0] < 3.6) & (C[:, 2] < -0.2)
    under_ball = (C[:, 0] < 0.0) & (C[:, 2] < -1.0)
    hidden = under_arm | under_ball
    ratio = np.ones(len(F))
    ratio[hidden] = np.log1p(m_tube[hidden]) / np.log1p(m_geo[hidden])
    # wrapping under the arm is (1 + t) ~ 9x longer than the plain geodesic; under the ball
    # the metric is unchanged
    assert np.median(ratio[under_arm]) > 0.9 * (1.0 + expected_t)
    assert np.all(ratio[under_arm] > 5.0)
    assert np.median(ratio[under_ball]) < 1.05
    assert np.all(m_tube >= m_geo * (1 - 1e-5))


def test_empty_visible_region_is_capped_not_inf(sphere):
    V, F = sphere
    vis = facing(V, F, np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]))
    vis[:, 1] = False
    messages = []
    m = M.compute_moldability(V, F, vis, np.zeros(len(V)),
                              progress=lambda f, msg: messages.append(msg))
    assert np.all(np.isfinite(m))
    np.testing.assert_allclose(m[:, 1], np.float32(np.expm1(M.DIST_CAP)), rtol=1e-6)
    assert m[:, 0].max() < 1.0
    assert any("1 direction(s) see no face" in s for s in messages)


def test_unreachable_component_is_capped():
    A = primitives.icosphere(1.0, 2)
    B = primitives.icosphere(1.0, 2, center=(5.0, 0.0, 0.0))
    V = np.vstack([A[0], B[0]])
    F = np.vstack([A[1], B[1] + len(A[0])])
    vis = facing(V, F, np.array([[0.0, 0.0, 1.0]]))
    vis[len(A[1]):] = False           # nothing of the second ball is visible
    m = M.compute_moldability(V, F, vis, np.zeros(len(V)))
    assert np.all(np.isfinite(m))
    np.testing.assert_allclose(m[len(A[1]):, 0], np.float32(np.expm1(M.DIST_CAP)), rtol=1e-6)
    assert m[:len(A[1]), 0].max() < 1.0


def test_worker_processes_give_the_same_field(sphere):
    """The directions shared by two worker processes: the same field, per face and per
    vertex, as here; one direction sees nothing (capped), the others differ."""
    V, F = sphere
    D = directions.fibonacci_directions(40)
    vis = facing(V, F, D)
    vis[:, 7] = False
    t = np.linspace(0.0, 1.0, len(V))
    here = M.compute_moldability(V, F, vis, t, return_vertex=True, workers=0)
    shared = M.compute_moldability(V, F, vis, t, return_vertex=True, workers=2)
    assert np.array_equal(here[0], shared[0]) and np.array_equal(here[1], shared[1])
    assert here[0][:, 7].min() == pytest.approx(np.expm1(M.DIST_CAP))
    assert len(np.unique(here[0].max(axis=0))) > 10


def test_bad_inputs_are_rejected(sphere):
    V, F = sphere
    with pytest.raises(ValueError):
        M.compute_moldability(V, F, np.zeros((len(F) - 1, 2), bool), np.zeros(len(V)))
    with pytest.raises(ValueError):
        M.compute_moldability(V, F, np.zeros((len(F), 2), bool), np.zeros(len(V) - 1))
    with pytest.raises(ValueError):
        M.compute_moldability(V, F, np.zeros((len(F), 2), bool), np.full(len(V), np.nan))


def test_render_moldability_png(tmp_path, sphere):
    V, F = sphere
    d = np.array([[0.0, 0.0, 1.0]])
    vis = facing(V, F, d)
    m = M.compute_moldability(V, F, vis, np.zeros(len(V)))
    path = tmp_path / "moldability.png"
    img = M.render_moldability_png(str(path), V, F, m[:, 0], vis[:, 0], size=(160, 120),
                                   view_dir=(1.0, 0.0, -0.3))
    back = render.read_png(str(path))
    assert back.shape == (120, 2 * 160 + 8, 3)
    np.testing.assert_array_equal(back, img)
    left = back[:, :160].astype(int)
    r, g, b = left[..., 0], left[..., 1], left[..., 2]
    red = (r > 100) & (g < 0.3 * r) & (b < 0.3 * r)
    assert red.sum() > 1000          # the visible cap, shaded red (3060 pixels here)
    # with the direction drawn as an arrow
    img2 = M.render_moldability_png(str(path), V, F, m[:, 0], size=(160, 120), direction=d[0])
    assert img2.shape == (120, 160, 3)
    assert len(np.unique(back[:, 168:].reshape(-1, 3), axis=0)) > 20
