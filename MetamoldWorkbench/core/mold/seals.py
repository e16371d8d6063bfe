"""Sealing dams and registration keys on each parting surface (§5.3).

A dam is a round ridge of piece i's silicone along a closed loop on parting surface i (the
convex hull of the model's footprint offset into the clearance, lifted onto the surface),
with the matching groove in the neighbouring piece j; a key is a sphere, a peg of piece i
in a hole of piece j, between the dam and the box walls. Each is kept only when both pieces
stay one body of the same genus.

Approximations (README): dams are round tubes (width = diameter, height = radius above the
surface) along one loop at mid clearance, tried only where one neighbouring piece lies
under the whole loop; keys are spheres at the footprint's corners and side middles.
"""
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from ..geometry.directions import orthonormal_frame
from .solids import box_frame, feature_solid, inside, largest_first, tube


@dataclass
class Seals:
    """Dams and keys of every parting surface.

    Attributes
    ----------
    features : list of P lists of feature dicts (``metamold.apply_features``) for the
        metamolds: piece i's metamold gets a groove (sign -1) where its silicone has a
        ridge or peg, piece j's a ridge (sign +1) where its silicone has the groove or hole.
    added, cut : list of P lists of feature dicts: the solids fused to / cut from piece k.
    dams, keys : int. skipped : list of {"kind": "dam" or "key", "reason": str}.
    """
    features: list
    added: list
    cut: list
    dams: int = 0
    keys: int = 0
    skipped: list = field(default_factory=list)


def place_seals(V, M, Box, parting, pieces, clearance_mm, wall_thickness_mm):
    """Dams and keys on the P-1 parting surfaces.

    Parameters
    ----------
    V (n, 3) float64 : the model; M, Box : the model and the mold box as Manifolds.
    parting : parting.Parting (its planes, box and label fields, for ``field.lift``).
    pieces : pieces.SiliconePieces. clearance_mm, wall_thickness_mm : float.

    Returns
    -------
    Seals
    """
    import manifold3d as m3
    P = parting.P
    R, bmin, bmax = box_frame(parting.box)
    fld = parting.field
    base_pieces, bp_meshes = pieces.solids, pieces.meshes
    features = [[] for _ in range(P)]
    added = [[] for _ in range(P)]
    cut = [[] for _ in range(P)]
    n_dams = n_keys = 0
    skipped = []
    dam_w = min(3.0, wall_thickness_mm)
    key_d = min(6.0, 0.5 * clearance_mm + 1.0)
    reach = 0.5 * float(np.max(bmax - bmin))
    for i in range(P - 1):
        n = parting.plane_normals[i]
        fr = orthonormal_frame(n)
        c = parting.centers[i]
        mxy = np.stack([(V - c) @ fr[0], (V - c) @ fr[1]], 1)

        def lift(xy):
            pts = c + xy[:, 0:1] * fr[0] + xy[:, 1:2] * fr[1]
            return fld.lift(i, pts, n, reach)

        def keeps_topology(i, j, S):
            """A ridge/peg S fused to piece i and cut from piece j leaves both one body of
            the same genus (a feature that leaves the parting surface would not)."""
            add = (S ^ Box) - M
            for k, q in ((i, base_pieces[i] + add), (j, base_pieces[j] - S)):
                b = largest_first(q)
                if len(b) != 1 or b[0].genus() != base_pieces[k].genus():
                    return False
            return True

        def sides_ok(pts, dist):
            up = inside(bp_meshes, pts + dist * n)
            dn = inside(bp_meshes, pts - dist * n)
            j = np.argmax(dn, axis=0)
            ok = up[i].all() and dn.any(axis=0).all() and np.all(j == j[0]) and j[0] != i
            return ok, int(j[0])

        def place(i, j, fd):
            features[i].append(dict(fd, sign=-1))
            features[j].append(dict(fd, sign=1))
            added[i].append(fd)
            cut[j].append(fd)
        # dam: convex hull of the model footprint offset into the clearance, lifted onto the
        # parting surface; the first offset whose loop stays on the surface is used
        path = None
        for frac in (0.5, 0.35, 0.65, 0.25, 0.8):
            hull = m3.CrossSection([mxy[_hull2(mxy)]]).offset(frac * clearance_mm,
                                                               m3.JoinType.Round, 2.0, 0)
            loop2 = np.asarray(max(hull.to_polygons(), key=lambda q: abs(_area(q))))
            loop2 = resample_closed(loop2, max(1.0, dam_w))
            cand = lift(loop2)
            if not np.all(np.isfinite(cand)):
                continue
            ok, j = sides_ok(cand, 0.75 * dam_w)
            seg = np.linalg.norm(np.roll(cand, -1, axis=0) - cand, axis=1)
            clear = np.min(cKDTree(V).query(cand)[0]) > 0.5 * dam_w + 1.0
            D = tube(cand, dam_w) if ok and clear and seg.max() < 3.0 * dam_w else None
            if D is not None and keeps_topology(i, j, D):
                path = cand
                place(i, j, dict(type="dam", path=path.tolist(), width=dam_w,
                                 height=dam_w / 2))
                n_dams += 1
                break
        if path is None:
            skipped.append({"kind": "dam", "reason": f"no sealing dam on parting surface {i}: "
                            "no loop around the model stays on it"})
        # keys between the dam and the box walls: the footprint's corners, then the
        # middles of its sides, at most four, each on the surface with one piece either side
        ax = int(np.argmax(np.abs(R @ n)))
        o1, o2 = [a for a in range(3) if a != ax]
        inset = max(0.25 * clearance_mm, key_d)
        spots = [(s1, s2) for s1 in (0.0, 1.0) for s2 in (0.0, 1.0)] + \
            [(0.5, 0.0), (0.5, 1.0), (0.0, 0.5), (1.0, 0.5)]
        placed_keys = []
        for s1, s2 in spots:
            if len(placed_keys) == 4:
                break
            qv = np.zeros(3)
            qv[o1] = bmin[o1] + inset + s1 * (bmax[o1] - bmin[o1] - 2 * inset)
            qv[o2] = bmin[o2] + inset + s2 * (bmax[o2] - bmin[o2] - 2 * inset)
            qv[ax] = 0.5 * (bmin[ax] + bmax[ax])
            w = qv @ R
            kp = fld.lift(i, w[None, :], R[ax] * np.sign(R[ax] @ n), reach)[0]
            if not np.all(np.isfinite(kp)):
                continue
            qk = R @ kp
            wall = 0.5 * key_d + 1.5            # the key's radius and a rim of silicone
            if np.any(qk < bmin + wall) or np.any(qk > bmax - wall):
                continue
            if np.min(np.linalg.norm(V - kp, axis=1)) < key_d + 1.0:
                continue
            if path is not None and np.min(np.linalg.norm(path - kp, axis=1)) < key_d / 2 + dam_w:
                continue
            if any(np.linalg.norm(kp - q) < 2.5 * key_d for q in placed_keys):
                continue
            ok, j = sides_ok(kp[None, :], 0.6 * key_d)
            if not ok:
                continue
            fk = dict(type="key", position=kp.tolist(), diameter=key_d)
            if not keeps_topology(i, j, feature_solid(fk)):
                continue
            place(i, j, fk)
            placed_keys.append(kp)
            n_keys += 1
        if len(placed_keys) < 2:
            skipped.append({"kind": "key", "reason": f"only {len(placed_keys)} registration "
                            f"keys on parting surface {i}: the surface is too steep or too "
                            "close to the model at the others"})
    return Seals(features=features, added=added, cut=cut, dams=n_dams, keys=n_keys,
                 skipped=skipped)


def _area(q):
    q = np.asarray(q)
    return 0.5 * np.sum(q[:, 0] * np.roll(q[:, 1], -1) - np.roll(q[:, 0], -1) * q[:, 1])


def _hull2(xy):
    from scipy.spatial import ConvexHull
    return ConvexHull(xy).vertices


def resample_closed(P, step):
    """A closed 2-D polyline (k, 2) resampled at about ``step`` (at least 8 points)."""
    P = np.asarray(P, np.float64)
    Q = np.vstack([P, P[:1]])
    seg = np.linalg.norm(np.diff(Q, axis=0), axis=1)
    s = np.r_[0, np.cumsum(seg)]
    n = max(8, int(s[-1] / step))
    t = np.linspace(0, s[-1], n, endpoint=False)
    return np.stack([np.interp(t, s, Q[:, 0]), np.interp(t, s, Q[:, 1])], 1)
