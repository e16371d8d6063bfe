"""Tests of the segmentation stage (paper §4.1, §4.3, §4.4): ILP optimum, energy, constraints."""
import itertools

import igl
import networkx as nx
import numpy as np
import pytest
from scipy.sparse.csgraph import dijkstra

from MetamoldWorkbench.core.geometry import mesh as M
from MetamoldWorkbench.core.geometry import primitives as P
from MetamoldWorkbench.core.segmentation.clustering import cluster_faces, cluster_sums
from MetamoldWorkbench.core.geometry.directions import fibonacci_directions
from MetamoldWorkbench.core.errors import MetamoldError
from MetamoldWorkbench.core.segmentation import energy, label_weight_mu, segment, transfer_labels
from MetamoldWorkbench.core.segmentation.energy import _pair_areas_and_moldability
from MetamoldWorkbench.core.segmentation.solvers import (_binary_min_cut, _highs_solve,
                                                         _labeling_energy)
from MetamoldWorkbench.core.segmentation.stage1 import _stage1, _ufl_model
from MetamoldWorkbench.core.segmentation.stage2 import _stage2_bound


def reference_moldability(V, F, D):
    """Test-local moldability (independent of moldability.py).

    A face is visible from d if n . d > 0 and a ray from its centroid along d hits nothing
    (igl.AABB). Per vertex m = exp(dist) - 1 with dist the Dijkstra edge-length distance to a
    vertex of a visible face, normalised by the bounding-box diagonal; face value = mean of
    its vertices. Returns (m (m, k) float32, visible (m, k) bool).
    """
    N = M.face_normals(V, F)
    Cc = M.face_centroids(V, F)
    diag = M.bbox_diagonal(V)
    vis = (N @ D.T) > 1e-9
    tree = igl.AABB()
    tree.init(V, F)
    for j, d in enumerate(D):
        idx = np.flatnonzero(vis[:, j])
        hit, _, _ = tree.intersect_ray_first(V, F, Cc[idx] + 1e-6 * diag * d,
                                             np.tile(d, (len(idx), 1)))
        vis[idx[hit >= 0], j] = False
    G, _ = M.vertex_adjacency(V, F)
    G = G / diag
    mv = np.zeros((len(V), len(D)))
    for j in range(len(D)):
        src = np.unique(F[vis[:, j]])
        mv[:, j] = np.exp(dijkstra(G, directed=False, indices=src, min_only=True)) - 1
    return mv[F].mean(axis=1).astype(np.float32), vis


_CACHE = {}


def _case(name):
    if name not in _CACHE:
        if name == "mushroom":
            V, F = P.mushroom(n=0)                       # 568 faces
            D = fibonacci_directions(20)
        elif name == "mushroom40":
            V, F = P.mushroom(n=1)                       # 828 faces
            D = fibonacci_directions(40)
        elif name == "sphere":
            V, F = P.icosphere(10.0, 3)                  # 1280 faces
            D = fibonacci_directions(40)
        elif name == "tiny":
            V, F = P.icosphere(1.0, 1)                   # 80 faces
            V = V * np.array([2.0, 1.0, 0.7])
            D = fibonacci_directions(8)
        m, vis = reference_moldability(V, F, D)
        _CACHE[name] = (V, F, D, m, vis)
    return _CACHE[name]


def _pieces(F, labels):
    """(number of distinct labels, number of connected label regions)."""
    pairs, _ = M.face_adjacency(F)
    same = labels[pairs[:, 0]] == labels[pairs[:, 1]]
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components
    G = sp.coo_matrix((np.ones(same.sum()), (pairs[same, 0], pairs[same, 1])),
                      shape=(len(F), len(F)))
    return len(np.unique(labels)), connected_components(G, directed=False)[0]


def _pair_optimum_networkx(c, pairs, w_a, w_b):
    """min over binary labelings of sum c[i, x_i] + sum_(x_u != x_v) (w_a + w_b): exact float
    minimum cut with networkx (independent of the module's scipy max-flow)."""
    G = nx.DiGraph()
    n = len(c)
    for i in range(n):
        G.add_edge("s", i, capacity=float(c[i, 1]))    # cut when i on the sink side (label 1)
        G.add_edge(i, "t", capacity=float(c[i, 0]))
    for (u, v), wa, wb in zip(pairs, w_a, w_b):
        G.add_edge(int(u), int(v), capacity=float(wa + wb))
        G.add_edge(int(v), int(u), capacity=float(wa + wb))
    val, (S, T) = nx.minimum_cut(G, "s", "t")
    x = np.array([1 if i in T else 0 for i in range(n)])
    return val, x


def _pair_optimum_lp(c, pairs, w_a, w_b):
    """The same minimum as ``_pair_optimum_networkx`` from the min-cut LP (integral: the
    constraint matrix of y_e >= |x_u - x_v| is totally unimodular), solved by scipy's linprog:
    faster than networkx and independent of the module's max-flow code."""
    from scipy.optimize import linprog
    import scipy.sparse as sp
    n, p = len(c), len(pairs)
    e = np.arange(p)
    rows = np.concatenate([e, e, e, p + e, p + e, p + e])
    cols = np.concatenate([pairs[:, 0], pairs[:, 1], n + e, pairs[:, 1], pairs[:, 0], n + e])
    vals = np.concatenate([np.ones(p), -np.ones(p), -np.ones(p)] * 2)
    Aub = sp.csr_matrix((vals, (rows, cols)), shape=(2 * p, n + p))
    cost = np.concatenate([c[:, 1] - c[:, 0], w_a + w_b])
    res = linprog(cost, A_ub=Aub, b_ub=np.zeros(2 * p), bounds=[(0, 1)] * n + [(0, None)] * p,
                  method="highs")
    assert res.status == 0
    return res.fun + c[:, 0].sum(), np.rint(res.x[:n]).astype(int)


def test_label_weight_mu_by_hand():
    D = np.array([[0, 0, 1.0], [0, 0, -1.0]])
    m = np.array([[0.0, 2.0], [1.0, 0.0], [3.0, 0.5]])
    A = np.array([1.0, 2.0, 0.5])
    # mu_0 = 1*0 + 2*1 + 0.5*2.5 = 3.25; mu_1 = 1*2 + 0 + 0 = 2 -> mu = 1
    assert label_weight_mu(m, A, D) == pytest.approx(1.0)


def test_energy_by_hand_on_two_triangles():
    # a flat quad split into two triangles (not closed: the energy does not need closure)
    V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0.0]])
    F = np.array([[0, 1, 2], [0, 2, 3]])
    m = np.array([[0.0, 1.0, 4.0], [2.0, 0.0, 1.0]])
    # areas 0.5 each; labels: face0 -> dir 0, face1 -> dir 1
    dm2 = (m[0] - m[1]) ** 2              # one pair: N^j = 1 - dm2/max = 0 for every j
    assert np.all(dm2 > 0)
    e = energy(V, F, m, np.array([0, 1]), np.array([0, 1]), lam=0.1, mu=0.25)
    assert e == pytest.approx(0.5 * 0 + 0.5 * 0 + 0.1 * 0.0 + 2 * 0.25)
    e2 = energy(V, F, m, np.array([0, 0]), np.array([2]), lam=0.1, mu=0.25)
    assert e2 == pytest.approx(0.5 * 4 + 0.5 * 1 + 0.25)


def test_exact_equals_brute_force_and_energy():
    """≈500 faces, k = 20, T = 2: optimum of eq. (1) = brute force over all direction pairs
    (each pair's exact labeling optimum from the integral min-cut LP, scipy linprog)."""
    V, F, D, m, _ = _case("mushroom")
    mf = m.astype(np.float64)
    A = M.face_areas(V, F)
    mu = label_weight_mu(mf, A, D)
    pairs, _ = M.face_adjacency(F)
    S = 0.1 * _pair_areas_and_moldability(V, F, mf, pairs, np.arange(len(D)))
    best, arg = np.inf, None
    # all pairs, visited by their data-only lower bound (smoothing >= 0): once that bound
    # reaches the incumbent no later pair can be better
    combos = list(itertools.combinations(range(len(D)), 2))
    lb = [np.sum(A * mf[:, list(ab)].min(axis=1)) + 2 * mu for ab in combos]
    for t in np.argsort(lb):
        if lb[t] >= best:
            break
        a, b = combos[t]
        c = A[:, None] * mf[:, [a, b]]
        val, x = _pair_optimum_lp(c, pairs, S[:, a], S[:, b])
        used = len(np.unique(x))
        if val + 2 * mu < best:
            best, arg = val + 2 * mu, (a, b, used, x)
    assert arg[2] == 2            # relaxation optimum uses both labels, so it is the optimum
    r = segment(V, F, m, D, max_pieces=2, method="exact")
    assert r["ilp"]["objective"] == pytest.approx(best, rel=1e-4)
    assert r["ilp"]["bound"] <= best * (1 + 1e-9)
    assert r["ilp"]["gap"] <= 1e-3 and r["ilp"]["status"] == "optimal"
    e = energy(V, F, m, r["labels"], r["direction_index"], lam=0.1, D=D)
    assert e == pytest.approx(r["ilp"]["objective"], rel=1e-9)
    assert sorted(r["direction_index"]) == sorted(arg[:2])
    # the two-stage heuristic is never better than the optimum, and reports its own energy
    r2 = segment(V, F, m, D, max_pieces=2, clusters=200)
    e2 = energy(V, F, m, r2["labels"], r2["direction_index"], lam=0.1, D=D)
    assert e2 == pytest.approx(r2["ilp"]["objective"], rel=1e-9)
    assert e2 >= best * (1 - 1e-4)
    assert e2 <= 1.05 * best
    assert r2["ilp"]["bound"] <= e2


def test_exact_three_labels_small_brute_force():
    """80 faces, k = 8, T = 3: every pair by networkx min cut, every triple by a plain MILP."""
    from scipy.optimize import milp, LinearConstraint, Bounds
    import scipy.sparse as sp
    V, F, D, m, _ = _case("tiny")
    mf = m.astype(np.float64)
    A = M.face_areas(V, F)
    mu = 0.05 * label_weight_mu(mf, A, D)    # cheap labels so that 3 pieces can pay off
    pairs, _ = M.face_adjacency(F)
    S = 0.1 * _pair_areas_and_moldability(V, F, mf, pairs, np.arange(len(D)))
    n, p = len(F), len(pairs)
    L = 3
    bi = np.arange(n * L).reshape(n, L)
    yi = n * L + np.arange(p * L).reshape(p, L)
    u, v = pairs[:, 0], pairs[:, 1]
    e = np.arange(p * L)
    rows = np.concatenate([np.repeat(np.arange(n), L)] + [n + e] * 3 + [n + p * L + e] * 3)
    cols = np.concatenate([bi.ravel(), yi.ravel(), bi[u].ravel(), bi[v].ravel(),
                           yi.ravel(), bi[v].ravel(), bi[u].ravel()])
    vals = np.concatenate([np.ones(n * L)] + [np.ones(p * L), -np.ones(p * L),
                                              np.ones(p * L)] * 2)
    Am = sp.csr_matrix((vals, (rows, cols)), shape=(n + 2 * p * L, n * L + p * L))
    lo = np.concatenate([np.ones(n), np.zeros(2 * p * L)])
    hi = np.concatenate([np.ones(n), np.full(2 * p * L, np.inf)])
    integ = np.concatenate([np.ones(n * L), np.zeros(p * L)])
    ub = np.concatenate([np.ones(n * L), np.full(p * L, np.inf)])
    subsets = [list(c) for size in (2, 3) for c in itertools.combinations(range(len(D)), size)]
    lb = [np.sum(A * mf[:, sub].min(axis=1)) + mu * len(sub) for sub in subsets]
    best = np.inf
    for t in np.argsort(lb):
        if lb[t] >= best:
            break
        sub = subsets[t]
        if len(sub) == 2:
            a, b = sub
            val, _ = _pair_optimum_networkx(A[:, None] * mf[:, [a, b]], pairs, S[:, a], S[:, b])
            best = min(best, val + 2 * mu)
            continue
        c = np.concatenate([(A[:, None] * mf[:, sub]).ravel(), S[:, sub].ravel()])
        res = milp(c, constraints=LinearConstraint(Am, lo, hi), integrality=integ,
                   bounds=Bounds(0, ub))
        best = min(best, res.fun + 3 * mu)
    r = segment(V, F, m, D, max_pieces=3, method="exact", mu=mu)
    assert r["ilp"]["objective"] == pytest.approx(best, rel=1e-4)
    assert energy(V, F, m, r["labels"], r["direction_index"], mu=mu) == \
        pytest.approx(r["ilp"]["objective"], rel=1e-9)


def test_sphere_two_opposite_directions():
    V, F, D, m, _ = _case("sphere")
    r = segment(V, F, m, D, max_pieces=3, clusters=150)
    d = r["directions"]
    assert len(d) == 2
    assert d[0] @ d[1] < -0.97                 # the 40 Fibonacci points have no exact antipodes
    nlab, ncomp = _pieces(F, r["labels"])
    assert ncomp == 2
    # both halves about equal
    A = M.face_areas(V, F)
    share = np.bincount(r["labels"], weights=A) / A.sum()
    assert np.all(np.abs(share - 0.5) < 0.08)
    st1 = r["ilp"]["stage1"]
    assert st1["bound"] <= st1["objective"] + 1e-12 and st1["gap"] <= 0.01
    assert r["ilp"]["stage2"]["method"] == "min-cut"


def _c_profile():
    """A slab with a slot cut into its +x side (open on +x and +-y): the slot walls
    (normals -+z) are hidden from +-z, the pull a flat slab would get."""
    bot = P.box((4, 4, 0.6), n=8, center=(0, 0, -0.7))
    top = P.box((4, 4, 0.6), n=8, center=(0, 0, 0.7))
    blk = P.box((1.4, 3.8, 1.0), n=6, center=(-1.2, 0, 0))
    V, F = P.union(bot, top, blk)
    D = fibonacci_directions(40)
    m, vis = reference_moldability(V, F, D)
    return V, F, D, m, vis


def test_undercut_direction_set_clears_it():
    V, F, D, m, vis = _c_profile()
    A = M.face_areas(V, F)
    N = M.face_normals(V, F)
    C = M.face_centroids(V, F)
    slot = (np.abs(C[:, 2]) < 0.41) & (np.abs(N[:, 2]) > 0.9) & (C[:, 0] > -0.45)
    assert A[slot].sum() == pytest.approx(20.0, rel=1e-6)      # 2 walls of 2.5 x 4
    # the +-z pair leaves (almost) all of the slot walls occluded
    zpair = [int(np.argmax(D[:, 2])), int(np.argmin(D[:, 2]))]
    assert (A[slot] * np.all(~vis[slot][:, zpair], axis=1)).sum() / A[slot].sum() > 0.8
    r = segment(V, F, m, D, max_pieces=3, clusters=150)
    di = r["direction_index"][r["labels"]]
    occ = ~vis[np.arange(len(F)), di]
    assert (A * occ)[slot].sum() / A[slot].sum() < 0.02
    assert np.all(np.abs(D[di[slot], 2]) < 0.5)          # pulled out sideways
    assert (A * occ).sum() / A.sum() < 0.1


def test_fig7_smoothing_and_label_terms():
    """lam = 0 leaves fragments (more connected regions); mu = 0 uses more labels (Fig. 7c, d).

    A small additive noise (2% of the largest m, seeded) stands in for the rasterisation noise
    of real visibility, so that faces seen from several directions have near-ties."""
    V, F, D, m, _ = _case("mushroom40")
    rng = np.random.default_rng(0)
    mn = (m + 0.02 * m.max() * rng.random(m.shape)).astype(np.float32)
    base = segment(V, F, mn, D, max_pieces=5, clusters=100)
    nosmooth = segment(V, F, mn, D, max_pieces=5, clusters=100, lam=0.0)
    nolabel = segment(V, F, mn, D, max_pieces=5, clusters=100, mu=0.0)
    nl_b, nc_b = _pieces(F, base["labels"])
    nl_s, nc_s = _pieces(F, nosmooth["labels"])
    nl_l, nc_l = _pieces(F, nolabel["labels"])
    assert nc_b == nl_b == 2                   # with both terms: one region per piece
    assert nc_s >= nc_b + 5                    # fragments
    assert nl_l > nl_b                         # more pieces


def test_max_pieces_bound():
    """Two directions see all of a noiseless mushroom, so whether a third piece pays off
    there hung on the last digits of its mesh (manifold3d 4 meshes the cap-stem seam with 48
    more vertices than 3.x); with the rasterisation-like noise of the Fig. 7 test it does."""
    V, F, D, m, _ = _case("mushroom40")
    rng = np.random.default_rng(0)
    m = (m + 0.02 * m.max() * rng.random(m.shape)).astype(np.float32)
    r5 = segment(V, F, m, D, max_pieces=5, clusters=100, mu=0.0)
    r2 = segment(V, F, m, D, max_pieces=2, clusters=100, mu=0.0)
    assert 3 <= len(r5["directions"]) <= 5     # without label cost more pieces pay off ...
    assert len(r2["directions"]) == 2          # ... but T bounds them
    with pytest.raises(MetamoldError):
        segment(V, F, m, D, max_pieces=1)


def test_fixed_direction_is_used():
    V, F, D, m, _ = _case("sphere")
    free = segment(V, F, m, D, clusters=150)
    side = np.array([1.0, 0.0, 0.0])
    assert np.max(free["directions"] @ side) < 0.9
    r = segment(V, F, m, D, clusters=150, fixed_directions=[side])
    j = int(np.argmax(D @ side))
    assert j in r["direction_index"].tolist()
    p = r["direction_index"].tolist().index(j)
    assert np.count_nonzero(r["labels"] == p) > 100


def test_painted_faces_are_hard_constraints():
    """Repainting: faces a user assigns to a piece keep its direction, even where another
    direction is far more moldable; a painted new direction becomes a piece."""
    V, F, D, m, _ = _case("sphere")
    free = segment(V, F, m, D, clusters=150)
    d0, d1 = free["directions"]
    C = M.face_centroids(V, F)
    C = C / np.linalg.norm(C, axis=1, keepdims=True)
    cap = np.flatnonzero(C @ d0 > 0.9)                  # the pole of piece 0
    assert np.all(free["direction_index"][free["labels"][cap]] ==
                  free["direction_index"][0])
    r = segment(V, F, m, D, clusters=150, painted=[(d1, cap)])
    j1 = int(np.argmax(D @ d1))
    assert np.all(r["direction_index"][r["labels"][cap]] == j1)
    assert r["ilp"]["stage2"]["pins"] >= len(cap)
    assert r["energy"] > free["energy"]                  # the constraint costs something
    # elsewhere the two halves stay: faces far from the cap keep their free labels
    far = np.flatnonzero(C @ d0 < 0.5)
    same = (r["direction_index"][r["labels"][far]] ==
            free["direction_index"][free["labels"][far]])
    assert same.mean() > 0.95
    side = np.array([0.0, 0.0, 1.0]) - d0 * d0[2]
    side /= np.linalg.norm(side)
    patch = np.flatnonzero(C @ side > 0.95)
    r3 = segment(V, F, m, D, clusters=150, max_pieces=3, painted=[(side, patch)])
    js = int(np.argmax(D @ side))
    assert js in r3["direction_index"].tolist()
    assert np.all(r3["direction_index"][r3["labels"][patch]] == js)
    with pytest.raises(MetamoldError):                   # three painted pieces, T = 2
        segment(V, F, m, D, clusters=150, max_pieces=2,
                painted=[(d0, cap[:1]), (d1, far[:1]), (side, patch)])


def test_forbidden_cone_is_avoided():
    V, F, D, m, _ = _case("mushroom40")
    free = segment(V, F, m, D, clusters=100)
    ax = free["directions"][0]                      # forbid the cone around a chosen one
    r = segment(V, F, m, D, clusters=100, forbidden_cones=[(ax, 30.0)])
    assert np.all(r["directions"] @ ax < np.cos(np.radians(30)))
    assert r["forbidden"] == int(np.count_nonzero(D @ ax >= np.cos(np.radians(30))))
    assert r["forbidden"] >= 1 and len(r["directions"]) >= 2


def test_max_occluded_area_per_piece():
    V, F, D, m, vis = _case("mushroom40")
    A = M.face_areas(V, F)

    def occl(r):
        occ = ~vis[np.arange(len(F)), r["direction_index"][r["labels"]]]
        return np.bincount(r["labels"], weights=A * occ, minlength=len(r["direction_index"]))

    free = segment(V, F, m, D, max_pieces=3, clusters=60)
    worst = occl(free).max()
    assert worst > 0
    limit = 0.3 * worst
    r = segment(V, F, m, D, max_pieces=3, clusters=60, max_occluded_area=limit, visible=vis)
    assert occl(r).max() <= limit * (1 + 1e-9)


def test_clusters_follow_creases():
    """On a box, anisotropic cells stay on one side; isotropic ones straddle edges more."""
    V, F = P.box((3.0, 2.0, 1.0), n=16)
    N = M.face_normals(V, F)
    side = np.argmax(np.abs(N), axis=1) * 2 + (N[np.arange(len(F)), np.argmax(np.abs(N), 1)] > 0)

    def straddling(lab):
        q = lab.max() + 1
        counts = np.zeros((q, 6))
        np.add.at(counts, (lab, side), 1)
        return np.count_nonzero((counts > 0).sum(1) > 1) / q

    aniso = cluster_faces(V, F, q=150, anisotropy=1.0)
    iso = cluster_faces(V, F, q=150, anisotropy=0.0)
    assert 140 <= aniso.max() + 1 <= 150
    assert straddling(aniso) < 0.5 * straddling(iso)
    # every cluster connected
    assert all(_pieces(F[aniso == c], np.zeros(int((aniso == c).sum()), int))[1] == 1
               for c in range(0, aniso.max() + 1, 15))
    s = cluster_sums(aniso, np.ones(len(F)))
    assert s.sum() == len(F)


def test_transfer_follows_full_resolution_creases():
    V, F = P.box((1.0, 1.0, 1.0), n=4)
    N = M.face_normals(V, F)
    C = M.face_centroids(V, F)
    lab = (N[:, 2] < 0.5).astype(np.int64)
    rng = np.random.default_rng(1)
    rim = (N[:, 2] < 0.5) & (C[:, 2] > 0.25)
    lab[rim & (rng.random(len(F)) < 0.5)] = 0              # jagged coarse boundary
    top_rim = (N[:, 2] > 0.5) & (np.abs(C[:, 0]) > 0.3)
    lab[top_rim & (rng.random(len(F)) < 0.5)] = 1
    island = (N[:, 0] > 0.5) & (np.abs(C[:, 1]) < 0.15) & (np.abs(C[:, 2]) < 0.15)
    lab[island] = 0
    Vf, Ff = P.box((1.0, 1.0, 1.0), n=48)
    out = transfer_labels(V, F, lab, Vf, Ff)
    want = (M.face_normals(Vf, Ff)[:, 2] < 0.5).astype(np.int64)
    _, I, _ = igl.point_mesh_squared_distance(M.face_centroids(Vf, Ff), V, F)
    assert (lab[I] == want).mean() < 0.9                  # nearest-face transfer is jagged
    assert (out == want).mean() > 0.999
    assert _pieces(Ff, out) == (2, 2)


# ---- stage 1 (facility location over direction sets) against brute force and HiGHS


def _stage1_brute(C, mu, T, fixed=()):
    """min over direction sets S (fixed in S, 2 <= |S| <= T) of sum_c min_S C_cj + mu |S|,
    and per direction the best value of a set containing it."""
    k = C.shape[1]
    best, arg = np.inf, None
    best_with = np.full(k, np.inf)
    for size in range(2, T + 1):
        for S in itertools.combinations(range(k), size):
            if not set(fixed) <= set(S):
                continue
            v = C[:, list(S)].min(axis=1).sum() + mu * size
            best_with[list(S)] = np.minimum(best_with[list(S)], v)
            if v < best - 1e-12:
                best, arg = v, S
    return best, arg, best_with


def _random_ufl(seed, q=40, k=12):
    """Clusters that each see a few directions cheaply, noise elsewhere."""
    rng = np.random.default_rng(seed)
    C = rng.gamma(2.0, 1.0, size=(q, k)) * 5.0
    good = rng.integers(0, k, size=(q, 2))
    C[np.arange(q), good[:, 0]] *= 0.05
    C[np.arange(q), good[:, 1]] *= 0.2
    return C


@pytest.mark.parametrize("seed,mu_frac,T,fixed", [(0, 1.0, 3, ()), (1, 0.05, 3, ()),
                                                   (2, 0.02, 3, (4,)), (3, 0.02, 4, ()),
                                                   (4, 0.01, 3, (1, 7))])
def test_stage1_equals_brute_force(seed, mu_frac, T, fixed):
    """Pairs enumerated, triples by Lagrangian pruning, larger sets by HiGHS: the optimum and
    the proven bound match a brute force over all direction sets; removed labels are exactly
    never in an optimum."""
    C = _random_ufl(seed)
    k = C.shape[1]
    mu = mu_frac * C.sum() / k
    best, arg, best_with = _stage1_brute(C, mu, T, fixed)
    H, lab, rep = _stage1(C, mu, T, np.array(fixed, np.int64), np.ones(k, bool), None, None,
                          30.0, 1e-6, 0)
    val = C[np.arange(len(C)), H[lab]].sum() + mu * len(H)
    assert val == pytest.approx(rep["objective_scaled"], rel=1e-12)
    assert rep["objective_scaled"] == pytest.approx(best, rel=1e-9)
    assert rep["bound_scaled"] <= best * (1 + 1e-9)
    assert rep["gap"] <= 1e-6 and rep["status"] == "optimal"
    assert set(fixed) <= set(H.tolist())
    # a removed label is in no optimal set (its best set costs more than the optimum)
    rem = np.array(rep["removed_index"], np.int64)
    assert len(rem) == rep["removed_labels"]
    assert np.all(best_with[rem] > best * (1 + 1e-9))
    assert not set(rem.tolist()) & set(fixed)
    if mu_frac == 1.0:
        assert len(H) == 2 and rep["removed_labels"] >= 1 and rep["method"] == "enumeration"
    if mu_frac <= 0.05 and T == 3 and not fixed:
        assert len(arg) == 3                      # the case really needs a triple


def test_stage1_matches_highs_mip_over_all_directions():
    """The stage-1 optimum equals HiGHS's MIP of the full facility-location model."""
    C = _random_ufl(5, q=30, k=10)
    k = C.shape[1]
    mu = 0.03 * C.sum() / k
    H, lab, rep = _stage1(C, mu, 3, np.zeros(0, np.int64), np.ones(k, bool), None, None,
                          30.0, 1e-6, 0)
    cost, A, lo, hi, clo, chi, _ = _ufl_model(C, mu, np.arange(k), 3, np.zeros(0, np.int64))
    res = _highs_solve(cost, A, lo, hi, clo, chi, np.arange(30 * k, 30 * k + k), 30.0, 1e-9)
    assert res["optimal"]
    assert rep["objective_scaled"] == pytest.approx(res["objective"], rel=1e-7)


# ---- the exact binary min cut and the stage-2 bound


def test_binary_min_cut_bound_and_persistency_by_brute_force():
    rng = np.random.default_rng(3)
    n = 12
    pairs = np.array([(i, j) for i in range(n) for j in range(i + 1, n) if rng.random() < 0.3])
    U0, U1 = rng.random(n), rng.random(n)
    U1[0] += 50.0                                 # persistency: node 0 is fixed to 0 ...
    U0[1] += 1e6                                  # ... and node 1 to 1 (huge unary)
    w = rng.random(len(pairs))
    A = np.zeros(len(pairs))
    X = np.array(list(itertools.product([0, 1], repeat=n)))
    E = (U0 * (1 - X) + U1 * X).sum(1) + (w * (X[:, pairs[:, 0]] != X[:, pairs[:, 1]])).sum(1)
    x, lb = _binary_min_cut(U0, U1, pairs[:, 0], pairs[:, 1], A, w, w, A)
    ex = (U0 * (1 - x) + U1 * x).sum() + (w * (x[pairs[:, 0]] != x[pairs[:, 1]])).sum()
    assert lb <= E.min() + 1e-12
    assert ex == pytest.approx(E.min(), rel=1e-7, abs=1e-6)
    assert E.min() - lb <= 1e-5 * E.min()
    assert not x[0] and x[1]
    # hard constraints
    h1 = np.zeros(n, bool)
    h1[2] = True
    x2, lb2 = _binary_min_cut(U0, U1, pairs[:, 0], pairs[:, 1], A, w, w, A, hard1=h1)
    assert x2[2] and lb2 <= E[X[:, 2] == 1].min() + 1e-12


def test_stage2_bound_three_labels_by_brute_force():
    """The Lagrangian decomposition bound is a valid lower bound, above the data-only one."""
    rng = np.random.default_rng(4)
    n, P = 8, 3
    pairs = np.array([(i, i + 1) for i in range(n - 1)] + [(0, 4), (2, 6)])
    unary = rng.random((n, P))
    W = 0.3 * rng.random((len(pairs), P))
    best = min(_labeling_energy(unary, pairs, W, np.array(l))
               for l in itertools.product(range(P), repeat=n))
    b, src = _stage2_bound(unary, pairs, W, best * 1.1, 10.0, 0, lp_max=0)
    assert b <= best * (1 + 1e-9)
    assert b > unary.min(axis=1).sum() and src == "lagrangian decomposition"


def test_painted_brush_grows_over_the_surface_only():
    """A brush stroke takes the faces within its radius that are connected to the picked
    face through faces within the radius: not the facing side of a thin gap."""
    from MetamoldWorkbench.core.pipeline import painted_faces
    a = P.box((10.0, 10.0, 1.0), n=10, center=(0, 0, 0))
    b = P.box((10.0, 10.0, 1.0), n=10, center=(0, 0, 1.6))     # 0.6 mm gap above a
    V, F = P.union(a, b)
    C = M.face_centroids(V, F)
    (d, seeds), = painted_faces(V, F, [{"direction": [0, 0, 1], "points": [[0.2, 0.3, 0.5]]}])
    assert len(seeds) == 1 and C[seeds[0], 2] == pytest.approx(0.5)
    (d, faces), = painted_faces(V, F, [{"direction": [0, 0, 1], "points": [[0.2, 0.3, 0.5]],
                                        "radius": 3.0}])
    near = np.linalg.norm(C - [0.2, 0.3, 0.5], axis=1) <= 3.0
    top_of_a = np.abs(C[:, 2] - 0.5) < 1e-5
    assert set(faces) == set(np.flatnonzero(near & top_of_a))   # b's underside is within 3 mm
    assert np.any(near & (np.abs(C[:, 2] - 1.1) < 1e-5))          # ... but not reached
