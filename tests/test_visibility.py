"""Visible faces per direction (paper §4.2.1): known answers on hand-made shapes.

Convention: face i is visible for d when seen from +infinity * d. Defaults cap_deg=5, phi_deg=7:
a fragment needs the cone of half-angle 7 deg around the view direction free (so faces within
7 deg of grazing fail), relaxed by the 5 deg cap (so for convex parts the limit becomes about
88 deg between normal and d).
"""
import math

import numpy as np
import pytest

from MetamoldWorkbench.core.geometry import primitives as pr
from MetamoldWorkbench.core.fields import visibility as vz
from MetamoldWorkbench.core.geometry.directions import fibonacci_directions
from MetamoldWorkbench.core.errors import MetamoldError
from MetamoldWorkbench.core.geometry.mesh import face_areas, face_centroids, face_normals


def unit(*v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


def tilt_x(deg):
    """Direction tilted from +z toward +x by ``deg`` degrees."""
    a = math.radians(deg)
    return np.array([math.sin(a), 0.0, math.cos(a)])


@pytest.fixture(scope="module")
def sphere():
    return pr.icosphere(1.0, 4)            # 5120 faces


@pytest.fixture(scope="module")
def cube():
    return pr.box((2.0, 2.0, 2.0), n=6)     # 432 faces


def visible_area_fraction(V, F, vis):
    A = face_areas(V, F)
    return (A[:, None] * vis).sum(axis=0) / A.sum()


def test_sphere_sees_a_hemisphere(sphere):
    V, F = sphere
    D = fibonacci_directions(20)
    frac = visible_area_fraction(V, F, vz.compute_visibility(V, F, D))
    assert frac.shape == (20,)
    assert np.all(np.abs(frac - 0.5) <= 0.02), frac
    # exactly: normals within 90 - phi + theta = 88 deg of d, (1 - cos 88deg) / 2 = 0.4826
    assert np.all(np.abs(frac - (1 - math.cos(math.radians(88.0))) / 2) < 0.003), frac
    # plain z-buffer (no cap, no Lipschitz threshold): the front-facing half (a face that is
    # edge-on to within float32 rounding may go either way)
    plain = vz.compute_visibility(V, F, D, cap_deg=0.0, phi_deg=0.0)
    N = face_normals(V, F)
    assert (plain == (N @ D.T > 0)).mean() >= 0.9995
    assert np.all(np.abs(visible_area_fraction(V, F, plain) - 0.5) < 0.002)
    # the 7 deg threshold alone drops the band within 7 deg of grazing: (1 - cos 83deg)/2 = 0.439
    # plus the faces straddling the band's edge
    strict = visible_area_fraction(V, F, vz.compute_visibility(V, F, D, cap_deg=0.0))
    assert np.all(np.abs(strict - (1 - math.cos(math.radians(83.0))) / 2) < 0.003), strict


def side_faces(V, F, axis, sign):
    N = face_normals(V, F)
    return N[:, axis] * sign > 0.99


def test_cube_sees_the_faces_facing_d(cube):
    V, F = cube
    N = face_normals(V, F)
    # directions far (>= 10 deg) from every face plane: visible = facing d, with or without cap
    D = np.array([unit(1, 0.5, 0.7), unit(-0.3, 1, 0.4), unit(0.4, -0.6, -1),
                  unit(0.26, 0.2, 0.95)])
    for cap, phi in ((5.0, 7.0), (0.0, 7.0), (5.0, 0.0), (0.0, 0.0)):
        vis = vz.compute_visibility(V, F, D, cap_deg=cap, phi_deg=phi)
        assert np.array_equal(vis, N @ D.T > 0.1), (cap, phi)


def test_cube_side_faces_decided_by_the_cap(cube):
    V, F = cube
    top, px, mx = side_faces(V, F, 2, 1), side_faces(V, F, 0, 1), side_faces(V, F, 0, -1)
    # d 4 deg from +z toward +x: the +x side is 86 deg from d, within phi = 7 deg of grazing;
    # the 5 deg cap tilts the view to about 82 deg and makes it visible again.
    d = tilt_x(4.0)[None]
    relaxed = vz.compute_visibility(V, F, d)[:, 0]
    strict = vz.compute_visibility(V, F, d, cap_deg=0.0)[:, 0]
    assert relaxed[top].all() and strict[top].all()
    assert relaxed[px].all()
    assert not strict[px].any()
    assert not relaxed[mx].any()                    # 94 deg: the cap cannot reach it
    # Without the Lipschitz threshold: d 3 deg past the -x side's plane (the side faces away
    # from d at 93 deg) is still seen from the cap, 7 deg past it is not.
    for deg, expect in ((3.0, True), (7.0, False)):
        d = tilt_x(deg)[None]
        relaxed = vz.compute_visibility(V, F, d, phi_deg=0.0)[:, 0]
        strict = vz.compute_visibility(V, F, d, cap_deg=0.0, phi_deg=0.0)[:, 0]
        assert not strict[mx].any()
        assert relaxed[mx].all() == expect and relaxed[mx].any() == expect, deg


def test_mushroom_underside_hidden_from_above():
    V, F = pr.mushroom()
    C, N = face_centroids(V, F), face_normals(V, F)
    cap_top = (C[:, 2] > 2.05) & (N[:, 2] > 0.3)
    underside = (C[:, 2] < 1.95) & (C[:, 2] > 1.0) & (N[:, 2] < -0.3)   # cap's lower face
    stem_side = (np.hypot(C[:, 0], C[:, 1]) < 0.62) & (C[:, 2] < 1.9) & (np.abs(N[:, 2]) < 0.2)
    assert underside.sum() > 50 and stem_side.sum() > 50
    D = np.array([[0.0, 0.0, 1.0], tilt_x(3.0), [0.0, 0.0, -1.0]])
    calls = []
    vis = vz.compute_visibility(V, F, D, progress=lambda f, msg: calls.append(f))
    assert vis.shape == (len(F), 3) and vis.dtype == bool
    assert calls and calls[-1] == 1.0 and all(0 < f <= 1 for f in calls)
    for j in (0, 1):
        assert vis[cap_top, j].all()
        assert not vis[underside, j].any()
        assert not vis[stem_side, j].any()          # under the cap, even tilted by the cap
    # from below: the underside outside the stem is seen, the cap's top is not
    outer = underside & (np.hypot(C[:, 0], C[:, 1]) > 0.8)
    assert vis[outer, 2].mean() > 0.97
    assert not vis[cap_top, 2].any()


def ledge():
    """A floor under a floating roof (4 high) that ends at x = 0; floor for x > 0 is open."""
    Vb, Fb = pr.box((4.0, 2.0, 1.0), n=24, center=(0.0, 0.0, -0.5))
    Vr, Fr = pr.box((3.0, 4.0, 0.5), n=4, center=(-1.5, 0.0, 4.25))
    return np.vstack([Vb, Vr]), np.vstack([Fb, Fr + len(Vb)]), len(Fb)


def test_face_seen_only_from_inside_the_cap_counts_as_visible():
    V, F, nb = ledge()
    C, N = face_centroids(V, F), face_normals(V, F)
    floor = (np.arange(len(F)) < nb) & (N[:, 2] > 0.99) & (np.abs(C[:, 1]) < 0.9)
    x = C[:, 0]
    strip = floor & (x < 0) & (x > -0.15)     # needs a tilt of at most atan(0.15 / 4) = 2.1 deg
    deep = floor & (x < -0.6)                 # needs more than atan(0.6 / 4) = 8.5 deg
    open_ = floor & (x > 0.1)
    assert strip.sum() >= 8
    d = np.array([[0.0, 0.0, 1.0]])
    strict = vz.compute_visibility(V, F, d, cap_deg=0.0, phi_deg=0.0)[:, 0]
    relaxed = vz.compute_visibility(V, F, d, cap_deg=5.0, phi_deg=0.0)[:, 0]
    assert strict[open_].all() and relaxed[open_].all()
    assert not strict[strip].any()
    assert relaxed[strip].all()
    assert not relaxed[deep].any()
    # With phi = 7 > theta = 5 the cone around every cap direction contains d itself, so the
    # cap cannot reveal what an occluder hides from d: the strip stays hidden.
    # Open floor closer to the roof's edge than 4 tan(7 - 5 deg) = 0.14 also fails the cone test;
    # beyond 4 tan(7 - 3.5 deg) = 0.25 (the rim samples' worst reach is 5 cos 45 = 3.5 deg) it
    # passes. Margins of one rim pixel (0.065 at R = 256, rim 128) on both sides.
    default = vz.compute_visibility(V, F, d, resolution=256)[:, 0]
    assert not default[strip].any()
    assert floor[(x > 0) & (x < 0.07)].sum() >= 8
    assert not default[floor & (x > 0) & (x < 0.07)].any()
    assert default[floor & (x > 0.35)].all()


@pytest.mark.parametrize("name", ["mushroom", "torus_x", "double_torus"])
def test_agrees_with_ray_casting(name):
    V, F = {"mushroom": lambda: pr.mushroom(n=2),
            "torus_x": lambda: pr.torus(2.0, 0.7, 64, 24, axis="x"),
            "double_torus": lambda: pr.multi_torus(2, nu=48, nv=20)}[name]()
    rng = np.random.default_rng(7)
    D = rng.normal(size=(16, 3))
    D /= np.linalg.norm(D, axis=1, keepdims=True)
    # cap 0 and phi 0: the same notion as the oracle. Disagreements are faces that are partly
    # hidden, where pixel centres and the oracle's 4 sample points fall on different parts.
    vis = vz.compute_visibility(V, F, D, cap_deg=0.0, phi_deg=0.0)
    ref = vz.visibility_reference(V, F, D)
    agree = (vis == ref).mean()
    assert agree >= 0.99, agree
    assert 0.2 < ref.mean() < 0.5              # the case is not trivial


def test_sub_pixel_faces_are_not_hidden(sphere):
    V, F = sphere
    D = fibonacci_directions(8)
    # 24 x 24 pixels for 5120 faces: most faces cover no pixel centre at all
    vis = vz.compute_visibility(V, F, D, cap_deg=0.0, phi_deg=0.0, resolution=24)
    front = face_normals(V, F) @ D.T > 0
    assert (vis == front).mean() >= 0.99
    assert vz.raster_resolution(V, F) >= 64


def test_two_pass_fallback_matches_packed_atomics(monkeypatch):
    V, F = pr.mushroom(n=2)
    D = fibonacci_directions(6)
    a = vz.compute_visibility(V, F, D)
    monkeypatch.setenv("METAMOLD_OPENCL_NO_INT64_ATOMICS", "1")
    b = vz.compute_visibility(V, F, D)
    assert (a == b).mean() > 0.999


def _envelope_on_device(depth, K, group):
    """L of one render from the ``envelope_mark`` kernel, run with ``group`` items per render."""
    import pyopencl as cl
    ctx, queue, kernels, _, _ = vz._runtime(vz.opencl_device())
    R = depth.shape[0]
    bits = np.where(np.isfinite(depth), depth.astype(np.float32).view(np.uint32), 0xFFFFFFFF)
    zb = (bits.astype(np.uint64) << np.uint64(32)).ravel()          # face id 0 everywhere
    mf = cl.mem_flags
    bZ = cl.Buffer(ctx, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=zb)
    bL = cl.Buffer(ctx, mf.READ_WRITE, size=R * R * 4)
    bN = cl.Buffer(ctx, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=np.float32([0, 0, 1]))
    bFr = cl.Buffer(ctx, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=np.zeros(12, np.float32))
    bSlot = cl.Buffer(ctx, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=np.zeros(1, np.int32))
    bVis = cl.Buffer(ctx, mf.READ_WRITE | mf.COPY_HOST_PTR, hostbuf=np.zeros(1, np.uint8))
    kernels["envelope_mark"](queue, (group, 1), (group, 1), bZ, bL, np.int32(R), np.float32(K),
                             np.float32(-2.0), np.float32(0.02), bN, bFr, np.int32(1), bSlot,
                             bVis)
    L = np.empty(R * R, np.float32)
    cl.enqueue_copy(queue, L, bL)
    return L.reshape(R, R)


@pytest.mark.parametrize("group", [1, 64])
def test_lipschitz_envelope_is_the_exact_octagonal_envelope(group):
    """L(p) = min_q z(q) + K chamfer(p - q) against brute force, on a depth map with background
    and a side (37) that leaves a remainder after the vectors of 8. Group 1 is how a CPU runs
    it; 64 items meeting at a barrier per row is how a GPU does."""
    rng = np.random.default_rng(5)
    R, K = 37, 1.0 / np.tan(np.radians(7.0))
    depth = rng.uniform(0.0, 300.0, (R, R))
    depth[rng.random((R, R)) < 0.3] = np.inf                      # background pixels
    got = _envelope_on_device(depth, K, group)
    y, x = np.mgrid[:R, :R]
    q = np.isfinite(depth)
    dx = np.abs(x.ravel()[:, None] - x[q][None, :])
    dy = np.abs(y.ravel()[:, None] - y[q][None, :])
    cham = np.maximum(dx, dy) - np.minimum(dx, dy) + np.sqrt(2.0) * np.minimum(dx, dy)
    want = (depth[q][None, :] + K * cham).min(axis=1).reshape(R, R)
    assert np.allclose(got, want, rtol=0, atol=1e-3)
    assert (got[q] < depth[q] - 1.0).mean() > 0.3           # the envelope bites on the surface


def test_device_choice(monkeypatch):
    import pyopencl as cl
    dev = vz.opencl_device("cpu")
    assert dev.type & cl.device_type.CPU
    monkeypatch.setenv(vz.ENV_DEVICE, dev.name[:6])
    assert vz.opencl_device().int_ptr == dev.int_ptr
    assert dev.name.strip() in vz.device_description()
    with pytest.raises(MetamoldError, match="no OpenCL device matches"):
        vz.opencl_device("no-such-accelerator")
    monkeypatch.setattr(cl, "get_platforms", lambda: [])
    with pytest.raises(MetamoldError, match="pocl-opencl-icd"):
        vz.opencl_device()


def test_picture(tmp_path):
    from MetamoldWorkbench.core.io import render
    V, F = pr.mushroom(n=2)
    vis = vz.compute_visibility(V, F, np.array([[0.0, 0.0, 1.0]]))[:, 0]
    path = vz.render_visibility_png(str(tmp_path / "vis.png"), V, F, vis)
    img = render.read_png(path)
    red = (img[..., 0] > 180) & (img[..., 1] < 90)
    assert red.sum() > 1000
