"""The bodies mold.FCStd is built from: the metamold bases (with and without their dams)
and the silicone pieces, coarsened for FreeCAD.

FreeCAD's mesh-to-B-rep step grows as n^1.75 and its booleans with the dam and key features
as the product of the faces they meet; on a 130,000-triangle base the document took over
ten minutes. The document is the editable design; metamold_<i>.stl and .step keep every
triangle of the exact body.

Approximation (README): the document's bodies are within ``TOLERANCE_MM`` of the exact
ones, then decimated (quadric edge collapse, topology kept) to at most ``MAX_FACES``.
"""
import time
from dataclasses import dataclass

from ..errors import MetamoldError
from .solids import from_manifold, pack_meshes, to_manifold, unpack_meshes

TOLERANCE_MM = 0.05
MAX_FACES = 8000


def coarsened(V, F):
    """A closed body simplified within TOLERANCE_MM, then decimated to MAX_FACES."""
    Vb, Fb = from_manifold(to_manifold(V, F).simplify(TOLERANCE_MM))
    if len(Fb) > MAX_FACES:
        from ..prepare import meshlab
        try:
            Vd, Fd = meshlab.decimate(Vb, Fb, MAX_FACES)
            Vb, Fb = from_manifold(to_manifold(Vd, Fd))
        except MetamoldError:
            pass    # decimation broke the solid: keep the finer body
    return Vb, Fb


@dataclass
class DocumentBodies:
    """The document stage.

    Attributes
    ----------
    bases : list of P (V (n, 3) float64, F (m, 3) int64), each metamold base coarsened.
    bases_with_dams : list of P (V, F) or None: the base with its dam grooves and ridges
        applied before coarsening (None where the metamold has no dam).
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


def document_bodies(mold, coarsen=None):
    """DocumentBodies of a mold (``metamold.build_mold``'s dict, ``Design.mold``);
    ``coarsen`` (default :func:`coarsened`) turns one body into its coarse copy."""
    from .metamold import apply_features
    coarsened_ = coarsen or coarsened
    t0 = time.perf_counter()
    bases, with_dams = [], []
    for i, (V, F) in enumerate(mold["metamold_bases"]):
        bases.append(coarsened_(V, F))
        dams = [f for f in mold["features"][i] if f["type"] == "dam"]
        with_dams.append(coarsened_(*apply_features((V, F), dams)) if dams else None)
    pieces = [coarsened_(V, F) for V, F in mold["pieces"]]
    return DocumentBodies(bases=bases, bases_with_dams=with_dams, pieces=pieces,
                          seconds=time.perf_counter() - t0)
