"""The bodies mold.FCStd is built from: the metamold bases (with and without their dams)
and the silicone pieces, coarsened for FreeCAD.

OpenCASCADE's booleans with the dam and key features grow as the product of the faces they
meet, and its validity check with the faces; on a 130,000-triangle base the document took
over ten minutes (when FreeCAD still sewed the faces itself: core.io.brep now writes them).
The document is the editable design; metamold_<i>.stl and .step keep every triangle of the
exact body.

Approximation (README): the document's bodies are within ``TOLERANCE_MM`` of the exact
ones, then decimated (quadric edge collapse, topology kept) to at most ``MAX_FACES``; a
body of over ``COARSE_SHARE`` times that many triangles is collapsed within
``COARSE_TOLERANCE_MM`` instead (:func:`coarsened`).
"""
import time
from dataclasses import dataclass

from ..errors import MetamoldError
from .solids import from_manifold, pack_meshes, to_manifold, unpack_meshes

TOLERANCE_MM = 0.05
MAX_FACES = 8000
COARSE_SHARE, COARSE_TOLERANCE_MM = 10, 0.2


def coarsened(V, F):
    """A closed body simplified within TOLERANCE_MM (core.geometry.simplify's bounded
    collapse, which takes flat and gently curved regions down to few triangles), then
    decimated to MAX_FACES: the quadric collapse then starts from a third of the triangles
    and takes a third of the time.

    A body of over COARSE_SHARE times MAX_FACES triangles is decimated more than tenfold
    whatever the collapse leaves, and the decimation sets its distance to the exact body;
    its collapse is within COARSE_TOLERANCE_MM. Measured on armadillo's bases and pieces
    (133K-143K triangles), after the decimation: the same distance (largest 1.54-1.66 mm
    against 1.44-1.62, 99th percentile 0.35-0.39 mm against 0.37-0.41), in 1.1-1.2 s
    instead of 1.8-2.3 s."""
    from ..geometry.mesh import edge_connected_count
    from ..geometry.simplify import bounded_collapse
    tol = COARSE_TOLERANCE_MM if len(F) > COARSE_SHARE * MAX_FACES else TOLERANCE_MM
    body = bounded_collapse(V, F, tol)
    if body is None or edge_connected_count(body[1]) > edge_connected_count(F):
        body = from_manifold(to_manifold(V, F).simplify(tol))
    Vb, Fb = body
    if len(Fb) > MAX_FACES:
        Vb, Fb = _decimated_whole(Vb, Fb, MAX_FACES)
    return Vb, Fb


def _decimated_whole(V, F, budget):
    """(V, F) decimated to ``budget`` faces, or (V, F) itself where the decimation broke
    the solid or pinched it into shells that touch at a corner (OpenCASCADE finds such a
    B-rep invalid)."""
    from ..geometry.mesh import edge_connected_count
    from ..prepare import meshlab
    try:
        Vd, Fd = from_manifold(to_manifold(*meshlab.decimate(V, F, budget)))
    except MetamoldError:
        return V, F
    if edge_connected_count(Fd) != edge_connected_count(F):
        return V, F
    return Vd, Fd


@dataclass
class DocumentBodies:
    """The document stage.

    Attributes
    ----------
    bases : list of P (V (n, 3) float64, F (m, 3) int64), each metamold base coarsened.
    bases_with_dams : list of P (V, F) or None: the coarse base with its dam grooves and
        ridges (:func:`with_dams`; None where the metamold has no dam).
    pieces : list of P (V, F), the silicone pieces coarsened (the exploded view).
    seconds : float.
    """
    bases: list
    bases_with_dams: list
    pieces: list
    seconds: float = 0.0

    def to_cache(self):
        arrays = {}
        n = pack_meshes(arrays, "base", self.bases)
        pack_meshes(arrays, "dams", self.bases_with_dams)
        pack_meshes(arrays, "piece", self.pieces)
        return arrays, {"n": n, "seconds": self.seconds}

    @classmethod
    def from_cache(cls, arrays, meta):
        n = meta["n"]
        return cls(bases=unpack_meshes(arrays, "base", n),
                   bases_with_dams=unpack_meshes(arrays, "dams", n),
                   pieces=unpack_meshes(arrays, "piece", n), seconds=float(meta["seconds"]))


#: below this many faces in all, the bodies are coarsened in this process
PARALLEL_FACES = 100_000
#: ... and also above this many in one body (a scan at full detail): two such decimations
#: at once would about double the design's peak memory
PARALLEL_MAX_BODY_FACES = 400_000


def coarsened_all(bodies):
    """:func:`coarsened` of each (V, F) of ``bodies``, shared by worker processes
    (core.parallel) where they are large but none is a scan at full detail; the same bodies
    either way."""
    from .. import parallel
    workers = min(len(bodies), parallel.workers_for(sum(len(F) for _, F in bodies),
                                                    PARALLEL_FACES))
    if max(len(F) for _, F in bodies) > PARALLEL_MAX_BODY_FACES:
        workers = 0
    out = [None] * len(bodies)
    with parallel.Pool(workers, "MetamoldWorkbench.core.mold.document:coarsened", ()) as pool:
        for i, body in pool.map([(V, F) for V, F in bodies]):
            out[i] = body
    return out


def with_dams(coarse_base, dams):
    """The coarsened base with its sealing dams, made as FreeCAD makes it after a dam edit
    (objects.metamold.body_with_dams): the dams' tubes fused or cut into the coarse body,
    then decimated back to that body's number of faces. A third of the work of coarsening
    the exact base with its dams, and the same body a Re-solve or a dam edit gives."""
    from .metamold import apply_features
    Vd, Fd = apply_features(coarse_base, dams)
    budget = len(coarse_base[1])
    if len(Fd) > budget:
        Vd, Fd = _decimated_whole(Vd, Fd, budget)
    return Vd, Fd


def document_features(mold, i):
    """Metamold ``i``'s features for build.json: ``mold["features"][i]``, each peg of a
    printed pipe (``pipe`` True) with that pipe's ``channels.split_pipes`` dict as
    ``pipe_spec``, which make.make_feature_from_engine turns into the Vent's pipe."""
    pipe_of = {(int(p["piece"]), int(p["channel"])): p for p in mold.get("pipe_specs", [])}
    out = []
    for f in mold["features"][i]:
        pipe = pipe_of.get((i, int(f.get("channel", -1)))) if f.get("pipe") else None
        out.append(dict(f, pipe_spec=pipe) if pipe else f)
    return out


def document_bodies(mold, coarsen_all=None):
    """DocumentBodies of a mold (``metamold.build_mold``'s dict, ``Design.mold``);
    ``coarsen_all`` (default :func:`coarsened_all`) turns a list of bodies into their
    coarse copies."""
    t0 = time.perf_counter()
    P = len(mold["metamold_bases"])
    coarse = (coarsen_all or coarsened_all)(list(mold["metamold_bases"]) + list(mold["pieces"]))
    dammed = []
    for i, base in enumerate(coarse[:P]):
        dams = [f for f in mold["features"][i] if f["type"] == "dam"]
        dammed.append(with_dams(base, dams) if dams else None)
    return DocumentBodies(bases=coarse[:P], bases_with_dams=dammed, pieces=coarse[P:],
                          seconds=time.perf_counter() - t0)
