"""Tests of the topology stage (§4.5): tunnel loops, membranes, membrane resolution."""
import os

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from conftest import SHARED_MODELS
from MetamoldWorkbench.core.geometry import mesh as M, primitives as P
from MetamoldWorkbench.core.topology import loops as TL
from MetamoldWorkbench.core import topology as T
from MetamoldWorkbench.core.errors import MetamoldError

igl = pytest.importorskip("igl")


def _fertility():
    V, F = igl.read_triangle_mesh(os.path.join(SHARED_MODELS, "fertility.off"))
    return np.asarray(V, np.float64), np.asarray(F, np.int64)


CASES = {
    "torus_lying": lambda: P.torus(axis="z"),
    "torus_standing": lambda: P.torus(axis="x"),
    "double_torus": lambda: P.multi_torus(2),
    "pretzel": lambda: P.multi_torus(3),
    "fertility": _fertility,
}
GENUS = {"torus_lying": 1, "torus_standing": 1, "double_torus": 2, "pretzel": 3, "fertility": 4}
_cache = {}


def solved(name):
    """(V, F, tunnel loops, handle loops, (V2, F2, membrane_id)) per case, computed once."""
    if name not in _cache:
        V, F = CASES[name]()
        V, F = np.asarray(V, np.float64), np.asarray(F, np.int64)
        loops = T.tunnel_loops(V, F)
        handles = T.handle_loops(V, F)
        _cache[name] = (V, F, loops, handles, T.add_membranes(V, F, loops))
    return _cache[name]


def _non_separating(F, loops):
    """True when cutting the surface along all loops' edges leaves it connected."""
    E, fe = M.edges(F)
    cut = set()
    for lp in loops:
        for a, b in zip(lp, np.roll(lp, -1)):
            cut.add((min(a, b), max(a, b)))
    pairs, shared = M.face_adjacency(F)
    keep = np.array([(int(a), int(b)) not in cut for a, b in np.sort(shared, axis=1)])
    m = len(F)
    A = sp.coo_matrix((np.ones(keep.sum()), (pairs[keep, 0], pairs[keep, 1])), shape=(m, m))
    return connected_components(A, directed=False)[0] == 1


def _winding(V, F, Q):
    return igl.fast_winding_number(V, F, np.ascontiguousarray(Q))


# ------------------------------------------------------------------------------------------
# linking numbers and minimal disks (building blocks with known answers)
# ------------------------------------------------------------------------------------------

def test_linking_number_known_links():
    t = np.linspace(0, 2 * np.pi, 60, endpoint=False)
    A = np.stack([np.cos(t), np.sin(t), 0 * t], 1)
    hopf = np.stack([1 + np.cos(t), 0 * t, np.sin(t)], 1)
    assert abs(abs(T.linking_number(A, hopf)) - 1) < 1e-9
    assert abs(T.linking_number(A, hopf + [5, 0, 0])) < 1e-9
    # a curve going twice around the unit circle (z-wobble keeps it simple): linking number 2
    s = np.linspace(0, 4 * np.pi, 240, endpoint=False)
    twice = np.stack([np.cos(s), np.sin(s), 0.1 * np.sin(s / 2)], 1)
    assert abs(abs(T.linking_number(twice, hopf)) - 2) < 1e-6
    assert abs(T.linking_number(twice, hopf + [0, 0, 3])) < 1e-6


def test_membrane_disk_of_a_circle_is_the_flat_disk():
    L = 64
    t = 2 * np.pi * np.arange(L) / L
    X = np.stack([np.cos(t), np.sin(t), np.zeros(L)], 1) * 3.0
    Vd, Fd = T.membrane_disk(X)
    assert np.array_equal(Vd[:L], X)
    assert np.abs(Vd[:, 2]).max() < 1e-9                     # minimal surface = plane
    area = M.face_areas(Vd, Fd).sum()
    assert abs(area - L / 2 * 9.0 * np.sin(2 * np.pi / L)) < 1e-6   # inscribed polygon area
    bd = M.boundary_edges(Fd)
    want = np.sort(np.stack([np.arange(L), (np.arange(L) + 1) % L], 1), axis=1)
    assert np.array_equal(np.unique(bd, axis=0), np.unique(want, axis=0))
    assert M.euler_characteristic(Vd, Fd) == 1                # a disk
    # faces run the boundary k -> k+1
    he = {(int(a), int(b)) for f in Fd for a, b in zip(f, np.roll(f, -1))}
    assert all((k, (k + 1) % L) in he for k in range(L))
    assert np.all(np.cross(Vd[Fd[:, 1]] - Vd[Fd[:, 0]], Vd[Fd[:, 2]] - Vd[Fd[:, 0]])[:, 2] > 0)


# ------------------------------------------------------------------------------------------
# tunnel loops
# ------------------------------------------------------------------------------------------

def test_genus_zero_has_no_loops_and_no_membranes():
    V, F = P.icosphere(1.0, 3)
    assert T.tunnel_loops(V, F) == []
    V2, F2, mid = T.add_membranes(V, F, [])
    assert np.array_equal(V2, V) and np.array_equal(F2, F) and np.all(mid == -1)
    Vb, Fb = P.box()
    assert T.tunnel_loops(Vb, Fb) == []


def test_several_bodies_are_handled_one_by_one():
    V1, F1 = P.torus(axis="z")
    V2, F2 = P.multi_torus(2)
    V = np.vstack([V1, V2 + [0.0, 0.0, 5.0], P.icosphere(1.0, 2)[0] + [0.0, 9.0, 0.0]])
    F = np.vstack([F1, F2 + len(V1), P.icosphere(1.0, 2)[1] + len(V1) + len(V2)])
    loops = T.tunnel_loops(V, F)
    assert len(loops) == 3
    assert sorted(int(np.all(lp < len(V1))) for lp in loops) == [0, 0, 1]
    Vm, Fm, mid = T.add_membranes(V, F, loops)
    assert M.is_closed_manifold(Fm) and M.euler_characteristic(Vm, Fm) == 2 * 3


def test_open_mesh_is_refused():
    V, F = P.torus(axis="z")
    with pytest.raises(MetamoldError):
        T.tunnel_loops(V, F[1:])


@pytest.mark.parametrize("name", list(CASES))
def test_exactly_g_valid_nontrivial_loops(name):
    V, F, loops, handles, _ = solved(name)
    g = GENUS[name]
    assert M.genus(V, F) == g
    assert len(loops) == g and len(handles) == g
    E, _ = M.edges(F)
    edge_set = {(int(a), int(b)) for a, b in E}
    for lp in loops:
        assert lp.dtype == np.int64 and len(lp) >= 3
        assert len(np.unique(lp)) == len(lp)                    # simple
        for a, b in zip(lp, np.roll(lp, -1)):                   # along mesh edges, closed
            assert (min(a, b), max(a, b)) in edge_set
        assert _non_separating(F, [lp])                         # non-trivial on the surface
    allv = np.concatenate(loops)
    assert len(np.unique(allv)) == len(allv)                    # pairwise disjoint
    assert _non_separating(F, loops)                            # independent


@pytest.mark.parametrize("name", list(CASES))
def test_tunnel_disks_lie_outside_and_handle_disks_inside(name):
    V, F, loops, handles, _ = solved(name)
    for lp in loops:      # the plain minimal disk (no outward collar) spans a hole: outside
        Vd, Fd = T.membrane_disk(V[lp])
        w = _winding(V, F, M.face_centroids(Vd, Fd))
        assert np.median(w) < 0.1, np.median(w)
    for lp in handles:    # a handle loop's disk is a cross-section of the solid: inside
        Vd, Fd = T.membrane_disk(V[lp])
        w = _winding(V, F, M.face_centroids(Vd, Fd))
        assert np.median(w) > 0.9, np.median(w)


@pytest.mark.parametrize("name", list(CASES))
def test_tunnel_loops_pushed_out_do_not_link_the_solid(name):
    # Alexander duality: a tunnel loop is null outside, so pushed outwards it links no loop
    # pushed inwards; a handle loop pushed outwards links some loop pushed inwards.
    V, F, loops, handles, _ = solved(name)
    topo = TL._Topo(V, F)
    inside = [TL._push(topo, lp, -1.0) for lp in loops + handles]
    for lp in loops:
        out = TL._push(topo, lp, +1.0)
        assert all(abs(T.linking_number(out, q)) < 0.5 for q in inside)
    for lp in handles:
        out = TL._push(topo, lp, +1.0)
        assert max(abs(T.linking_number(out, q)) for q in inside) > 0.5


def test_loops_without_candidate_pool_agree():
    # the fall-back path (trees recomputed on the mesh minus the chosen loops) finds loops of
    # the same kind and about the same length as the default candidate pool
    V, F, loops, _, _ = solved("pretzel")
    alt = TL._loops_single(V, F, "tunnel", tries=0)
    assert len(alt) == 3 and _non_separating(F, alt)
    topo = TL._Topo(V, F)
    a = sorted(topo.loop_length(lp) for lp in loops)
    b = sorted(topo.loop_length(lp) for lp in alt)
    assert np.allclose(a, b, rtol=0.05)
    allv = np.concatenate(alt)
    assert len(np.unique(allv)) == len(allv)


def test_loops_are_deterministic():
    V, F = P.torus(axis="x")
    a, b = T.tunnel_loops(V, F), T.tunnel_loops(V, F)
    assert len(a) == len(b) == 1 and np.array_equal(a[0], b[0])


def test_torus_loops_are_the_inner_equator():
    V, F, loops, _, _ = solved("torus_lying")
    X = V[loops[0]]
    assert len(loops[0]) == 64
    assert np.allclose(np.hypot(X[:, 0], X[:, 1]), 1.25) and np.allclose(X[:, 2], 0.0)
    V, F, loops, _, _ = solved("torus_standing")
    X = V[loops[0]]           # hole along x: inner equator in the plane x = 0
    assert np.allclose(np.hypot(X[:, 1], X[:, 2]), 1.25) and np.allclose(X[:, 0], 0.0)


@pytest.mark.parametrize("name,g", [("double_torus", 2), ("pretzel", 3)])
def test_each_hole_gets_one_loop(name, g):
    V, F, loops, _, _ = solved(name)
    step = 2.0 * 2.0 + 0.6 * 0.7
    centers = np.array([[i * step, 0.0] for i in range(g)])
    W = np.zeros((g, g), dtype=np.int64)
    for i, lp in enumerate(loops):
        XY = V[lp][:, :2]
        for j, c in enumerate(centers):
            a = np.arctan2(XY[:, 1] - c[1], XY[:, 0] - c[0])
            d = np.diff(np.concatenate([a, a[:1]]))
            W[i, j] = int(round(abs(((d + np.pi) % (2 * np.pi) - np.pi).sum()) / (2 * np.pi)))
    assert np.array_equal(np.sort(W, axis=0), np.vstack([np.zeros((g - 1, g), int),
                                                         np.ones((1, g), int)]))
    assert np.all(W.sum(axis=1) == 1)


# ------------------------------------------------------------------------------------------
# membranes
# ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("name", list(CASES))
def test_membranes_close_the_genus_and_stay_outside(name):
    V, F, loops, _, (V2, F2, mid) = solved(name)
    g = GENUS[name]
    m = len(F)
    assert mid.dtype == np.int64 and len(mid) == len(F2)
    assert np.all(mid[:m] == -1) and np.all(mid[m:] >= 0)
    assert set(np.unique(mid[m:]).tolist()) == set(range(2 * g))
    assert np.array_equal(V2[:len(V)], V)
    assert np.array_equal(V2[F2[:m]], V[F])                      # model faces kept, in order
    assert M.is_closed_manifold(F2)
    he = np.stack([F2.ravel(), np.roll(F2, -1, axis=1).ravel()], 1)
    assert len(np.unique(he, axis=0)) == len(he)                 # consistently oriented
    assert M.face_components(F2)[0] == 1
    assert M.genus(V2, F2) == 0
    for i in range(g):                                           # two copies per membrane
        assert (mid == 2 * i).sum() == (mid == 2 * i + 1).sum() > 0
    # the solid membranes are slabs of the default thickness (2% of the mean edge), thinning to
    # 0 at the loop: added volume between 0 and thickness x area of one copy
    E, _ = M.edges(F)
    t = 0.02 * np.linalg.norm(V[E[:, 0]] - V[E[:, 1]], axis=1).mean()
    dv = M.signed_volume(V2, F2) - M.signed_volume(V, F)
    a0 = M.face_areas(V2, F2[m:][mid[m:] % 2 == 0]).sum()
    assert 0.5 * t * a0 < dv < 1.01 * t * a0
    w = _winding(V, F, M.face_centroids(V2, F2)[m:])
    assert w.max() < 0.5                                         # membranes outside the solid


def test_membrane_copies_are_offset_by_the_thickness():
    V, F, loops, _, _ = solved("torus_lying")
    V2, F2, mid = T.add_membranes(V, F, loops, thickness=0.1)
    z0 = V2[np.unique(F2[mid == 0])][:, 2]
    z1 = V2[np.unique(F2[mid == 1])][:, 2]
    # lying torus: membrane in the plane z = 0, copies at +-0.05 away from the loop
    assert np.isclose(np.median(np.abs(z0)), 0.05) and np.isclose(np.median(np.abs(z1)), 0.05)
    assert np.sign(np.median(z0)) == -np.sign(np.median(z1))
    V3, F3, mid3 = T.add_membranes(V, F, loops, thickness=0.0)
    assert np.abs(V3[len(V):, 2]).max() < 1e-9


def test_overlapping_loops_are_refused():
    V, F, loops, _, _ = solved("torus_lying")
    with pytest.raises(MetamoldError):
        T.add_membranes(V, F, [loops[0], loops[0]])


# ------------------------------------------------------------------------------------------
# resolve_membranes (§4.5: keep same-label membranes, drop the others)
# ------------------------------------------------------------------------------------------

def test_resolve_membranes_hand_made_labelings():
    V, F, loops, _, (V2, F2, mid) = solved("double_torus")
    C = M.face_centroids(V2, F2)
    labels = np.zeros(len(F2), dtype=np.int64)
    keep, info = T.resolve_membranes(F2, mid, labels)
    assert keep.tolist() == [True, True] and info["n_kept"] == 2
    # loop 0: sides differ; loop 1: same label 3 on both sides
    labels[mid == 0] = 1
    labels[mid == 1] = 2
    labels[(mid == 2) | (mid == 3)] = 3
    keep, info = T.resolve_membranes(F2, mid, labels)
    assert keep.tolist() == [False, True]
    assert info["reason"] == ["different labels", "same label"]
    # a segment boundary crossing membrane 1 (split by a plane through its centre)
    cx = np.median(C[mid == 2, 1])
    labels[(mid >= 2) & (C[:, 1] > cx)] = 4
    keep, info = T.resolve_membranes(F2, mid, labels)
    assert keep.tolist() == [False, False]
    assert info["reason"][1] == "boundary crosses membrane"
    none = T.resolve_membranes(F, -np.ones(len(F), np.int64), np.zeros(len(F), np.int64))
    assert none[0].size == 0 and none[1]["n_kept"] == 0


# ------------------------------------------------------------------------------------------
# picture (Fig. 9a/b)
# ------------------------------------------------------------------------------------------

def test_render_loops_png(tmp_path):
    from MetamoldWorkbench.core.io import render
    V, F, loops, _, mem = solved("torus_lying")
    path = str(tmp_path / "loops.png")
    img = T.render_loops_png(path, V, F, loops, mem, view_dir=(0.3, -0.5, 1.0), size=(200, 150))
    back = render.read_png(path)
    assert back.shape == img.shape == (150, 408, 3)
    def coloured(a):
        a = a.astype(int)
        return int((np.ptp(a, axis=2) > 40).sum())
    assert coloured(back[:, :200]) > 20          # the loop band is drawn
    assert coloured(back[:, 208:]) > coloured(back[:, :200])   # the membrane fills the hole
    plain = T.render_loops_png(path, V, F, [], None, view_dir=(0.3, -0.5, 1.0), size=(200, 150))
    assert coloured(plain) == 0
