"""Closed triangle meshes with known answers: for tests, and for mold features (pegs, pipes).

Every function returns ``(V (n,3) float64, F (m,3) int64)``, closed, manifold and
outward-oriented, in millimetres.
"""
import numpy as np


def icosphere(radius=1.0, subdivisions=3, center=(0.0, 0.0, 0.0)):
    """Subdivided icosahedron; 20 * 4**subdivisions faces."""
    t = (1.0 + 5.0 ** 0.5) / 2.0
    V = np.array([[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t],
                  [0, -1, -t], [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]],
                 dtype=np.float64)
    F = np.array([[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9],
                  [5, 11, 4], [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2],
                  [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10],
                  [8, 6, 7], [9, 8, 1]], dtype=np.int64)
    V /= np.linalg.norm(V, axis=1, keepdims=True)
    for _ in range(int(subdivisions)):
        E = np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
        uE, inv = np.unique(E, axis=0, return_inverse=True)
        inv = inv.reshape(-1)
        mid = V[uE].mean(axis=1)
        mid /= np.linalg.norm(mid, axis=1, keepdims=True)
        base = len(V)
        V = np.vstack([V, mid])
        m = len(F)
        a, b, c = base + inv[:m], base + inv[m:2 * m], base + inv[2 * m:]
        F = np.concatenate([np.stack([F[:, 0], a, c], 1), np.stack([F[:, 1], b, a], 1),
                            np.stack([F[:, 2], c, b], 1), np.stack([a, b, c], 1)])
    return V * radius + np.asarray(center, dtype=np.float64), F


def _grid_faces(nu, nv, wrap_u, wrap_v):
    """Quads of a (nu x nv) vertex grid split into triangles."""
    iu = np.arange(nu if wrap_u else nu - 1)
    iv = np.arange(nv if wrap_v else nv - 1)
    U, W = np.meshgrid(iu, iv, indexing="ij")
    U, W = U.ravel(), W.ravel()
    a = U * nv + W
    b = ((U + 1) % nu) * nv + W
    c = ((U + 1) % nu) * nv + (W + 1) % nv
    d = U * nv + (W + 1) % nv
    return np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)]).astype(np.int64)


def torus(R=2.0, r=0.75, nu=64, nv=32, axis="z", center=(0.0, 0.0, 0.0)):
    """Torus with its hole along ``axis`` ('z': lying flat on the xy plane; 'x' or 'y': standing).

    Genus 1; area 4 pi^2 R r, volume 2 pi^2 R r^2 (approached as nu, nv grow).
    """
    u = np.linspace(0, 2 * np.pi, nu, endpoint=False)
    v = np.linspace(0, 2 * np.pi, nv, endpoint=False)
    U, W = np.meshgrid(u, v, indexing="ij")
    x = (R + r * np.cos(W)) * np.cos(U)
    y = (R + r * np.cos(W)) * np.sin(U)
    z = r * np.sin(W)
    V = np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1)
    F = _grid_faces(nu, nv, True, True)
    V = _orient_axis(V, axis)
    return V + np.asarray(center, dtype=np.float64), F


def _orient_axis(V, axis):
    if axis == "z":
        return V
    if axis == "x":
        return V[:, [2, 1, 0]] * np.array([1.0, 1.0, -1.0])
    if axis == "y":
        return V[:, [0, 2, 1]] * np.array([1.0, -1.0, 1.0])
    raise ValueError("axis must be 'x', 'y' or 'z'")


def box(size=(1.0, 1.0, 1.0), n=8, center=(0.0, 0.0, 0.0)):
    """Axis-aligned box, each side an n x n grid of quads (12 n^2 triangles)."""
    sx, sy, sz = (np.asarray(size, dtype=np.float64) / 2.0)
    Vs, Fs, off = [], [], 0
    g = np.linspace(-1.0, 1.0, n + 1)
    A, B = np.meshgrid(g, g, indexing="ij")
    A, B = A.ravel(), B.ravel()
    Fq = _grid_faces(n + 1, n + 1, False, False)
    for ax in range(3):
        for s in (-1.0, 1.0):
            P = np.zeros((len(A), 3))
            u, w = (ax + 1) % 3, (ax + 2) % 3
            P[:, ax] = s
            P[:, u] = A
            P[:, w] = B
            F = Fq if s > 0 else Fq[:, ::-1]
            Vs.append(P)
            Fs.append(F + off)
            off += len(P)
    V = np.vstack(Vs) * np.array([sx, sy, sz])
    F = np.vstack(Fs)
    return _weld_exact(V + np.asarray(center, dtype=np.float64), F)


def cylinder(radius=1.0, height=2.0, segments=48, rings=8, center=(0.0, 0.0, 0.0), axis="z"):
    """Closed cylinder along ``axis`` through ``center`` (caps are fans)."""
    u = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    z = np.linspace(-height / 2, height / 2, rings + 1)
    U, Z = np.meshgrid(u, z, indexing="ij")
    side = np.stack([radius * np.cos(U).ravel(), radius * np.sin(U).ravel(), Z.ravel()], 1)
    nz = rings + 1
    F = _grid_faces(segments, nz, True, False)
    bot, top = len(side), len(side) + 1
    V = np.vstack([side, [[0, 0, -height / 2], [0, 0, height / 2]]])
    i = np.arange(segments)
    j = (i + 1) % segments
    Fb = np.stack([np.full(segments, bot), j * nz, i * nz], 1)
    Ft = np.stack([np.full(segments, top), i * nz + rings, j * nz + rings], 1)
    F = np.vstack([F, Fb, Ft]).astype(np.int64)
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    if np.einsum("ij,ij->i", a, np.cross(b, c)).sum() < 0:
        F = F[:, ::-1].copy()
    V = _orient_axis(V, axis)
    return V + np.asarray(center, dtype=np.float64), F


def _weld_exact(V, F, decimals=9):
    key = np.round(V, decimals)
    _, first, inv = np.unique(key, axis=0, return_index=True, return_inverse=True)
    return V[first], inv.reshape(-1)[F].astype(np.int64)


def _manifold(V, F):
    from .booleans import to_manifold
    return to_manifold(V, F)


def _from_manifold(M):
    mesh = M.to_mesh64()
    V = np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3]
    F = np.asarray(mesh.tri_verts, dtype=np.int64)
    return V, F


def union(*meshes):
    """Boolean union of closed meshes (manifold3d); returns (V, F)."""
    M = _manifold(*meshes[0])
    for m in meshes[1:]:
        M = M + _manifold(*m)
    return _from_manifold(M)


def multi_torus(g=2, R=2.0, r=0.7, nu=72, nv=28):
    """Genus-g chain of lying tori, each overlapping the next (double torus, pretzel)."""
    step = 2.0 * R + 0.6 * r
    parts = [torus(R, r, nu, nv, center=(i * step, 0.0, 0.0)) for i in range(int(g))]
    return union(*parts)


def mushroom(cap_radius=2.0, cap_height=1.0, stem_radius=0.6, stem_height=2.0, n=3):
    """A stem under a wider flattened cap: the cap's underside is hidden from +z."""
    Vc, Fc = icosphere(1.0, n + 1)
    Vc = Vc * np.array([cap_radius, cap_radius, cap_height]) + np.array([0, 0, stem_height])
    Vs, Fs = cylinder(stem_radius, stem_height + cap_height * 0.5, 48, 8,
                      center=(0, 0, (stem_height + cap_height * 0.5) / 2.0))
    return union((Vc, Fc), (Vs, Fs))


def _tube_rings(path, T, diameter, segments):
    """(k, segments, 3): a ring of ``segments`` points of ``diameter`` round each point of
    ``path`` (k, 3), perpendicular to its tangent T (k, 3)."""
    T = T / np.linalg.norm(T, axis=1, keepdims=True)
    ref = np.array([0, 0, 1.0])
    ref = ref if np.all(np.abs(T @ ref) < 0.95) else np.array([1.0, 0, 0])
    B = np.cross(T, ref)
    B /= np.linalg.norm(B, axis=1, keepdims=True)
    N = np.cross(B, T)
    a = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    return path[:, None, :] + diameter / 2.0 * (np.cos(a)[None, :, None] * N[:, None, :] +
                                                np.sin(a)[None, :, None] * B[:, None, :])


def _outward(V, F):
    """F turned round when the closed mesh's signed volume is negative."""
    e1, e2 = V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]
    if np.einsum("ij,ij->i", np.cross(e1, e2), V[F[:, 0]]).sum() < 0:
        return F[:, ::-1].copy()
    return F


def closed_tube(path, diameter, segments=12):
    """Closed tube (a torus-like ring) of ``diameter`` around the closed polyline ``path``
    (k, 3): rings of ``segments`` points perpendicular to the central-difference tangent.
    The sealing dam of paper §5.2 (Fig. 12a), in the engine and in the FreeCAD layer.
    """
    path = np.asarray(path, np.float64)
    k = len(path)
    if k < 3:
        raise ValueError("a closed tube needs a path of at least 3 points")
    T = np.roll(path, -1, axis=0) - np.roll(path, 1, axis=0)
    V = _tube_rings(path, T, diameter, segments).reshape(-1, 3)
    i = np.arange(k)[:, None]
    j = np.arange(segments)[None, :]
    i2, j2 = (i + 1) % k, (j + 1) % segments
    a0 = (i * segments + j).ravel()
    a1 = (i2 * segments + j).ravel()
    a2 = (i2 * segments + j2).ravel()
    a3 = (i * segments + j2).ravel()
    F = np.vstack([np.stack([a0, a1, a2], 1), np.stack([a0, a2, a3], 1)]).astype(np.int64)
    return V, _outward(V, F)


def open_tube(path, diameter, segments=12):
    """Closed solid of a tube of ``diameter`` along the open polyline ``path`` (k, 3), k >= 2,
    with flat end caps: a sealing dam that runs between two pieces only part of the way
    round (paper §5.2, Fig. 12a), in the engine and in the FreeCAD layer."""
    path = np.asarray(path, np.float64)
    k = len(path)
    if k < 2:
        raise ValueError("an open tube needs a path of at least 2 points")
    P = _tube_rings(path, np.gradient(path, axis=0), diameter, segments)
    V = np.vstack([P.reshape(-1, 3), path[[0, -1]]])
    i = np.arange(k - 1)[:, None]
    j = np.arange(segments)[None, :]
    j2 = (j + 1) % segments
    a0, a1 = (i * segments + j).ravel(), ((i + 1) * segments + j).ravel()
    a2, a3 = ((i + 1) * segments + j2).ravel(), (i * segments + j2).ravel()
    c0, c1 = k * segments, k * segments + 1
    js, js2 = np.arange(segments), (np.arange(segments) + 1) % segments
    caps = np.vstack([np.stack([np.full(segments, c0), js, js2], 1),
                      np.stack([np.full(segments, c1), (k - 1) * segments + js2,
                                (k - 1) * segments + js], 1)])
    F = np.vstack([np.stack([a0, a1, a2], 1), np.stack([a0, a2, a3], 1), caps]).astype(np.int64)
    return V, _outward(V, F)
