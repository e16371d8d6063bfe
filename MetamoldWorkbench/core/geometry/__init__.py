"""Geometry shared by every section: meshes and their adjacency, candidate directions
and frames, closed primitives, and the one manifold3d adapter."""
