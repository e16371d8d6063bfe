"""The seals and features stages (§5.2, §5.3): dams and keys and the pieces they shape
(:func:`build_seals`), then the channels cut from those pieces (:func:`build_features`).
A vent or spout change recomputes the features and the metamolds, not the seals."""
import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import MetamoldError
from . import channels as _channels
from . import seals as _seals
from .solids import (feature_solid, from_manifold, largest_first, pack_meshes, to_manifold,
                     unpack_meshes)


@dataclass
class Features:
    """Channels, seals and the finished silicone pieces.

    Attributes
    ----------
    features : list of P lists of feature dicts, what each metamold carries
        (``metamold.apply_features``): channel rods and pegs, then dam and key grooves or
        ridges.
    channels : list of {type "spout"/"vent", vertex, diameter, position (3,), length,
        pipe (True where a printed pipe forms it)}.
    pipes : list of ``channels.split_pipes``' dicts, the separately printed pipes.
    dams, keys : int. skipped : list of {"kind", "reason"}, what was left out and why.
    unvented_pockets : list of {"position", "depth_mm", "reason", "tilt_up", "tilt_deg"},
        pockets no straight channel can leave without crossing the model (a bubble to
        expect, and the tilt that lets it out: ``channels.vent_pockets``).
    pieces : list of P (V (n, 3) float64, F (m, 3) int64), the silicone pieces as cast.
    featured : list of P (V, F): each piece with its dams and keys, before its channels are
        cut (what a plug of its own channels must stay within).
    linked : int or None, the first piece that is not a ball once its channels are plugged
        (set by the pipeline's check, ``linked_when_plugged``).
    volumes_mm3 : list of P floats, the pieces' silicone volumes. seconds : float.
    """
    features: list
    channels: list
    pieces: list
    featured: list
    dams: int = 0
    keys: int = 0
    skipped: list = field(default_factory=list)
    unvented_pockets: list = field(default_factory=list)
    volumes_mm3: list = field(default_factory=list)
    linked: object = None
    pipes: list = field(default_factory=list)
    seconds: float = 0.0

    def to_cache(self):
        arrays = {}
        n = pack_meshes(arrays, "piece", self.pieces)
        pack_meshes(arrays, "featured", self.featured)
        chans = [dict(c, position=np.asarray(c["position"]).tolist(),
                      length=float(c["length"])) for c in self.channels]
        return arrays, {"n": n, "features": self.features, "channels": chans,
                        "dams": self.dams, "keys": self.keys, "skipped": self.skipped,
                        "unvented": self.unvented_pockets,
                        "volumes": self.volumes_mm3, "linked": self.linked,
                        "pipes": self.pipes, "seconds": self.seconds}

    @classmethod
    def from_cache(cls, arrays, meta):
        n = meta["n"]
        chans = [dict(c, position=np.asarray(c["position"], np.float64))
                 for c in meta["channels"]]
        return cls(features=meta["features"], channels=chans,
                   pieces=unpack_meshes(arrays, "piece", n),
                   featured=unpack_meshes(arrays, "featured", n), dams=int(meta["dams"]),
                   keys=int(meta["keys"]), skipped=list(meta["skipped"]),
                   unvented_pockets=list(meta["unvented"]),
                   volumes_mm3=list(meta["volumes"]), linked=meta["linked"],
                   pipes=list(meta["pipes"]), seconds=float(meta["seconds"]))

    def vents(self):
        """result.json's ``vents``: [{position, diameter_mm}]."""
        return [dict(position=np.asarray(c["position"]).tolist(), diameter_mm=c["diameter"],
                     pipe=bool(c.get("pipe"))) for c in self.channels if c["type"] == "vent"]

    def spout(self):
        sp = self.channels[0]
        return dict(position=np.asarray(sp["position"]).tolist(), diameter_mm=sp["diameter"],
                    pipe=bool(sp.get("pipe")))


@dataclass
class Sealed:
    """The seals of every parting surface and the silicone pieces they shape, before the
    channels are cut (§5.2). Nothing here depends on the vents or the spout, so a change
    of those keeps it (the pipeline caches it as a stage of its own).

    Attributes
    ----------
    features : list of P lists of dam and key dicts for the metamolds (``seals.Seals``).
    featured : list of P (V, F): each piece with its dams and keys.
    dams, keys : int. skipped : list of {"kind", "reason"}. seconds : float.
    """
    features: list
    featured: list
    dams: int = 0
    keys: int = 0
    skipped: list = field(default_factory=list)
    seconds: float = 0.0

    def to_cache(self):
        arrays = {}
        n = pack_meshes(arrays, "featured", self.featured)
        return arrays, {"n": n, "features": self.features, "dams": self.dams,
                        "keys": self.keys, "skipped": self.skipped, "seconds": self.seconds}

    @classmethod
    def from_cache(cls, arrays, meta):
        return cls(features=meta["features"],
                   featured=unpack_meshes(arrays, "featured", meta["n"]),
                   dams=int(meta["dams"]), keys=int(meta["keys"]),
                   skipped=list(meta["skipped"]), seconds=float(meta["seconds"]))


def build_seals(V, F, M, Box, parting, pieces, clearance_mm=10.0, wall_thickness_mm=3.0,
                progress=None, sheets=None):
    """Dams and keys (``seals.place_seals``) and each piece with them: the ridges and pegs
    added to it are trimmed by the box, the cavity and its membrane blades, then fused;
    the grooves and holes are cut. Returns Sealed."""
    import manifold3d as m3
    t0 = time.perf_counter()
    if progress:
        progress(0.7, "sealing dams and registration keys")
    seals = _seals.place_seals(V, F, M, Box, parting, pieces, clearance_mm, wall_thickness_mm,
                               sheets=sheets)
    featured = []
    for i in range(parting.P):
        pm = pieces.solids[i]
        if seals.added[i]:
            # fused after trimming: cutting the piece itself again by a solid it already
            # excludes would leave zero-volume sheets and spurious handles on the
            # coincident faces
            extra = m3.Manifold.batch_boolean([feature_solid(f) for f in seals.added[i]],
                                              m3.OpType.Add) ^ Box
            blade = pieces.blades[i]
            extra = m3.Manifold.batch_boolean(
                [extra, M] + ([blade] if blade is not None else []), m3.OpType.Subtract)
            pm = pm + extra
        if seals.cut[i]:
            pm = m3.Manifold.batch_boolean([pm] + [feature_solid(f) for f in seals.cut[i]],
                                           m3.OpType.Subtract)
        featured.append(from_manifold(pm))
    return Sealed(features=seals.features, featured=featured, dams=seals.dams,
                  keys=seals.keys, skipped=seals.skipped, seconds=time.perf_counter() - t0)


def build_features(V, F, M, Box, parting, pieces, clearance_mm=10.0, vent_diameter_mm=3.0,
                   spout_diameter_mm=8.0, wall_thickness_mm=3.0, pocket_surface=None,
                   progress=None, sheets=None, sealed=None):
    """Channels, dams and keys, and the silicone pieces they shape.

    Parameters
    ----------
    V (n, 3) float64, F (m, 3) int64 : the model; M, Box : the model and the mold box as
    Manifolds. parting : parting.Parting; pieces : pieces.SiliconePieces (``linked`` None).
    clearance_mm, vent_diameter_mm, spout_diameter_mm, wall_thickness_mm : float.
    pocket_surface : (Vs, Fs) or None, where pockets are looked for (``channels``).
    sheets : (Vs, Fs, Ls) or None, the membranes' faces: keys across those that two pieces
        share (``seals.place_seals``).
    sealed : Sealed or None, :func:`build_seals` of the same pieces (made here if None).

    Returns
    -------
    Features
    """
    import manifold3d as m3
    t0 = time.perf_counter()
    prog = progress or (lambda f, msg: None)
    P = parting.P
    r = np.asarray(parting.box["resin"], np.float64)
    prog(0.6, "vents and spout")
    channels = _channels.place_channels(V, parting.box, spout_diameter_mm, vent_diameter_mm)
    channels, unvented = _channels.vent_pockets(V, F, parting.box, channels, vent_diameter_mm,
                                                surface=pocket_surface)
    _channels.limit_embeds((V, F), channels, r)
    protrude = max(2.0, wall_thickness_mm)
    step = max(0.2, 0.05 * vent_diameter_mm)
    features = _channels.channel_features(channels, r, pieces.meshes, wall_thickness_mm,
                                          protrude, step)
    pipes = _channels.split_pipes(features, channels, parting.box["pour"])
    across = [{"kind": "pipe", "reason": f"the {a['type']}'s stretch inside silicone piece "
               f"{a['piece']}, between two parting surfaces, runs {a['tilt_deg']:.0f} degrees "
               f"across the piece's pull and stays a rod of metamold {a['piece']}: ease the "
               "piece off it, or cut that stretch of the channel open after casting"}
              for a in _channels.rods_across(features, parting.box["pour"])]
    channel_solids = [_channels.channel_solid(ch, r, protrude) for ch in channels]
    if sealed is None:
        sealed = build_seals(V, F, M, Box, parting, pieces, clearance_mm, wall_thickness_mm,
                             progress=progress, sheets=sheets)
    for k in range(P):
        features[k] += sealed.features[k]
    prog(0.8, "booleans")
    out = []
    for i in range(P):
        pm = m3.Manifold.batch_boolean([to_manifold(*sealed.featured[i])] + channel_solids,
                                       m3.OpType.Subtract)
        bodies = largest_first(pm)
        if len(bodies) != 1:
            raise MetamoldError(f"silicone piece {i} falls apart when its channels and "
                                f"features are cut; try a smaller vent diameter", 3)
        out.append(bodies[0])
    return Features(features=features, channels=channels,
                    pieces=[from_manifold(p) for p in out],
                    featured=list(sealed.featured), dams=sealed.dams,
                    keys=sealed.keys, skipped=list(sealed.skipped) + across,
                    unvented_pockets=unvented,
                    volumes_mm3=[float(p.volume()) for p in out], pipes=pipes,
                    seconds=time.perf_counter() - t0)


def linked_when_plugged(feats, resin, model):
    """The first piece that is not a topological ball once its own channels are plugged
    (CONTRACT: such a piece would lock onto the cast), or None."""
    from ..verify import checks
    for i, piece in enumerate(feats.pieces):
        others = [q for j, q in enumerate(feats.pieces) if j != i]
        # a plug fills this piece's own channels: the cylinders within its region before
        # they were cut (a channel split by a parting surface is a groove in both pieces)
        if not checks.piece_is_ball_when_plugged(piece, feats.vents(), feats.spout(), resin,
                                                 model, others, region=feats.featured[i]):
            return i
    return None
