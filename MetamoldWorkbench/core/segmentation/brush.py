"""Brush strokes of Paint piece (issue 8): the faces one stroke covers.

numpy only (with geometry.mesh), so the FreeCAD layer (its preview, gui.commands) and the engine
(pipeline.painted_faces) run the same code. A stroke at a point with a radius takes the face
whose centroid is nearest the point and, of the faces whose centroids lie within the
radius, those connected to it through such faces (a brush that does not jump across a thin
gap).
"""
import numpy as np

from ..geometry.mesh import face_adjacency


def face_pairs(F):
    """Edge-adjacent face pairs (p, 2) int64 (``geometry.mesh.face_adjacency``)."""
    return face_adjacency(np.asarray(F, np.int64).reshape(-1, 3))[0]


def stroke_faces(centroids, pairs, point, radius):
    """Sorted face indices (k,) int64 of one stroke (see the module docstring)."""
    d = np.linalg.norm(np.asarray(centroids) - np.asarray(point, np.float64), axis=1)
    seed = int(np.argmin(d))
    reached = np.zeros(len(d), bool)
    reached[seed] = True
    if radius > 0:
        inside = d <= radius
        inside[seed] = True
        e = pairs[inside[pairs[:, 0]] & inside[pairs[:, 1]]]
        while True:                          # breadth-first, one ring per pass
            grow = reached[e[:, 0]] != reached[e[:, 1]]
            if not grow.any():
                break
            reached[e[grow].ravel()] = True
    return np.flatnonzero(reached)
