"""A polyline picked on a triangle surface, laid onto that surface.

A sealing dam the user draws through points picked on a metamold's parting face (§5.2,
Fig. 12a) must follow that face as the engine's dams do: straight chords between the picks
leave the face wherever it curves, so the ridge floats above it on one side and sinks into
the metamold on the other. Here the loop is sampled finely and each sample moved to the
closest point of the faces that look the way the picked face does (normals within
``max_angle_deg`` of the normal interpolated between the picks), so that a sample never lands
on the far side of a thin part, nor on the cavity or a box side beside the parting face.

numpy only: it runs in FreeCAD's interpreter, where the engine's packages are not.
"""
import numpy as np

from .mesh import face_normals

CHUNK = 64      # samples per block: a block holds (CHUNK, faces, 3) arrays
ROUNDS = 6      # halvings of the gaps that laying the samples stretched past ``step``


def closest_on_triangles(P, A, B, C):
    """The closest point of each triangle (A[j], B[j], C[j]) to each point P[i] (Ericson,
    Real-Time Collision Detection, 5.1.5): (s, m, 3) for P (s, 3) and A, B, C (m, 3)."""
    P = P[:, None, :]
    A, B, C = A[None], B[None], C[None]
    ab, ac = B - A, C - A
    ap, bp, cp = P - A, P - B, P - C
    d1, d2 = (ab * ap).sum(-1), (ac * ap).sum(-1)
    d3, d4 = (ab * bp).sum(-1), (ac * bp).sum(-1)
    d5, d6 = (ab * cp).sum(-1), (ac * cp).sum(-1)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2

    def ratio(num, den):
        return np.divide(num, den, out=np.zeros_like(num), where=np.abs(den) > 1e-300)
    den = va + vb + vc
    Q = A + ab * ratio(vb, den)[..., None] + ac * ratio(vc, den)[..., None]
    # the regions from the last tested to the first, so that the first that holds wins
    e43, e56 = d4 - d3, d5 - d6
    regions = [
        ((va <= 0) & (e43 >= 0) & (e56 >= 0), B + (C - B) * ratio(e43, e43 + e56)[..., None]),
        ((vb <= 0) & (d2 >= 0) & (d6 <= 0), A + ac * ratio(d2, d2 - d6)[..., None]),
        ((d6 >= 0) & (d5 <= d6), np.broadcast_to(C, Q.shape)),
        ((vc <= 0) & (d1 >= 0) & (d3 <= 0), A + ab * ratio(d1, d1 - d3)[..., None]),
        ((d3 >= 0) & (d4 <= d3), np.broadcast_to(B, Q.shape)),
        ((d1 <= 0) & (d2 <= 0), np.broadcast_to(A, Q.shape)),
    ]
    for where, point in regions:
        Q = np.where(where[..., None], point, Q)
    return Q


def closest_points(P, V, F, allowed=None):
    """(point (s, 3), face (s,)) of (V, F) closest to each of P; ``allowed`` (s, m) bool
    restricts each sample to some faces (a sample with none keeps itself, face -1)."""
    A, B, C = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    out, face = P.copy(), np.full(len(P), -1)
    for a in range(0, len(P), CHUNK):
        Q = closest_on_triangles(P[a:a + CHUNK], A, B, C)
        d = ((Q - P[a:a + CHUNK, None, :]) ** 2).sum(-1)
        if allowed is not None:
            d = np.where(allowed[a:a + CHUNK], d, np.inf)
        j = np.argmin(d, axis=1)
        rows = np.arange(len(j))
        ok = np.isfinite(d[rows, j])
        out[a:a + CHUNK][ok] = Q[rows, j][ok]
        face[a:a + CHUNK][ok] = j[ok]
    return out, face


def path_on_surface(points, V, F, step, closed=True, max_angle_deg=60.0):
    """The loop (``closed``) or run through ``points`` laid onto the surface (V, F).

    Parameters
    ----------
    points : (k, 3) the picks, in order, on (or within a pick's accuracy of) the surface.
    V : (n, 3), F : (m, 3) the surface (a metamold's base body), outward oriented.
    step : float, the longest distance (mm) between two samples of a segment.
    max_angle_deg : a sample is laid onto the faces whose normal is within this angle of the
        normal interpolated between its segment's picks.

    Returns
    -------
    (s, 3) float64: the picks moved onto the surface with, between each two, the samples of
    their segment moved onto it, in order (for a loop, the closing segment too), no two
    consecutive ones more than ``step`` apart (after ``ROUNDS`` halvings at most).
    """
    P = np.asarray(points, np.float64)
    V = np.asarray(V, np.float64)
    F = np.asarray(F, np.int64)
    N = face_normals(V, F)
    picks, at = closest_points(P, V, F)
    ref = N[at]
    segments = len(P) if closed else len(P) - 1
    samples, normals = [], []
    for i in range(segments):
        j = (i + 1) % len(P)
        n = max(1, int(np.ceil(np.linalg.norm(picks[j] - picks[i]) / step)))
        t = (np.arange(n) / n)[:, None]
        samples.append(picks[i] + t * (picks[j] - picks[i]))
        normals.append((1 - t) * ref[i] + t * ref[j])
    if not closed:
        samples.append(picks[-1:])
        normals.append(ref[-1:])
    S, R = np.vstack(samples), np.vstack(normals)
    cos = np.cos(np.radians(max_angle_deg))

    def lay(S, R):
        R = R / np.maximum(np.linalg.norm(R, axis=1, keepdims=True), 1e-300)
        return closest_points(S, V, F, allowed=(R @ N.T) >= cos)[0], R
    S, R = lay(S, R)
    for _ in range(ROUNDS):
        # laying a chord's samples on a curved face spreads them: halve the long gaps
        nxt = np.roll(np.arange(len(S)), -1) if closed else np.arange(1, len(S))
        long = np.flatnonzero(np.linalg.norm(S[nxt] - S[:len(nxt)], axis=1) > step)
        if not len(long):
            break
        M, RM = lay(0.5 * (S[long] + S[nxt[long]]), R[long] + R[nxt[long]])
        S, R = np.insert(S, long + 1, M, axis=0), np.insert(R, long + 1, RM, axis=0)
    return S
