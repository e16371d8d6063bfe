"""Channels (§5.2): the pour spout at the cavity's highest point along the resin direction
and air vents at the retained maxima (``box.MaximaFinder``), each a straight rod to the box;
then every pocket of the CONTRACT's definition (``verify.checks.pockets``: prominence along
the surface, not within a Euclidean ball) that no channel opens into gets a vent at its peak,
unless a straight channel from there meets the model again: that pocket is listed as
unvented (a bubble to expect), and no channel is ever built through the model.

A channel is cut from every silicone piece it crosses; the metamold of each piece it
crosses carries the rod over that stretch as a feature (``metamold.apply_features``).

A piece slides off a rod of its metamold only along the rod: a stretch that runs more than
``PIPE_DEG`` from its piece's silicone pouring axis is a peg on the metamold and a separately
printed pipe (§5.2, Fig. 12; :func:`split_pipes`) that stands on the peg while the silicone
cures and is pulled out along its own axis before the piece comes off.

Approximation (README): only a channel's outer stretch, the one that leaves the mold box,
becomes a pipe (an inner stretch, between two parting surfaces, has no end to pull a pipe
out by); an inner stretch across the pull stays a rod.
"""
import numpy as np

from .solids import box_exit, cylinder, inside, runs

#: a fused rod runs within this angle of its piece's silicone pouring axis (CONTRACT)
PIPE_DEG = 10.0
#: the peg a pipe stands on: its length (mm) and its diameter as a share of the channel's
PEG_MM = 3.0
PEG_SHARE = 0.5
#: play between a peg and its pipe's socket, and round a pipe where it passes a wall (mm)
SOCKET_CLEARANCE_MM = 0.3
WALL_CLEARANCE_MM = 0.4
#: how far a pipe reaches past the rod it replaces, to be gripped and pulled out (mm)
PIPE_GRIP_MM = 10.0


def place_channels(V, box, spout_diameter_mm, vent_diameter_mm):
    """The spout and the vents: list of {type, vertex, diameter, position (3,), length}.

    The spout sits at the model's highest vertex along ``box["resin"]``; a vent at each
    retained maximum not within reach of the spout or of another vent.
    """
    r = np.asarray(box["resin"], np.float64)
    h = V @ r
    top = int(np.argmax(h))
    channels = [dict(type="spout", vertex=top, diameter=float(spout_diameter_mm))]
    for v in box["maxima"]:
        if np.linalg.norm(V[v] - V[top]) < 0.5 * spout_diameter_mm + vent_diameter_mm:
            continue
        if any(np.linalg.norm(V[v] - V[c["vertex"]]) < 2 * vent_diameter_mm for c in channels):
            continue
        channels.append(dict(type="vent", vertex=int(v), diameter=float(vent_diameter_mm)))
    for ch in channels:
        p = V[ch["vertex"]]
        ch["position"] = p
        ch["length"] = box_exit(box, p, r)
    return channels


def meets_model_again(model, p, r, length, diameter, step=0.5):
    """Whether a channel of ``diameter`` from p (on the model) along r for ``length`` runs
    through the model again: its axis and four lines at 0.45 diameter, sampled every ``step``
    mm past the first diameter (fast winding number of the model)."""
    return paths_meet_model_again(model, [(p, length, diameter)], r, step)[0]


def paths_meet_model_again(model, channels, r, step=0.5):
    """:func:`meets_model_again` of each (p, length, diameter) of ``channels``, all with
    one winding-number tree of the model (building it is most of the work: 0.3 s on a
    86K-face scan, each query a few microseconds). Returns a list of bool."""
    import igl
    from ..geometry.directions import orthonormal_frame
    V, F = model
    r = np.asarray(r, np.float64)
    e1, e2, _ = orthonormal_frame(r)
    offs = np.vstack([np.zeros(3)] + [0.45 * s * e for e in (e1, e2) for s in (1, -1)])
    lines = []
    for p, length, diameter in channels:
        ts = np.arange(diameter, length, step)
        lines.append((np.asarray(p, np.float64)[None, None, :] + diameter * offs[:, None, :]
                      + ts[None, :, None] * r[None, None, :]).reshape(-1, 3))
    n = [len(q) for q in lines]
    if not sum(n):
        return [False] * len(channels)
    w = np.asarray(igl.fast_winding_number(np.ascontiguousarray(V, np.float64),
                                           np.ascontiguousarray(F, np.int64),
                                           np.vstack(lines))) > 0.5
    ends = np.cumsum(n)
    return [bool(w[e - k:e].any()) for e, k in zip(ends, n)]


def vent_pockets(V, F, box, channels, vent_diameter_mm, surface=None):
    """Vents for the pockets no channel opens into; returns (channels, unvented pockets).

    Parameters
    ----------
    V (n, 3) float64, F (m, 3) int64 : the model (channel positions are its vertices).
    box : ``box.choose_box``'s dict; channels : :func:`place_channels`'s list.
    surface : (Vs, Fs) or None, where pockets are found (the segmentation mesh: the same
        surface, lighter; default the model).

    Returns
    -------
    channels : the list, vents through the model removed and pocket vents added.
    unvented : list of {"position": [x, y, z], "depth_mm": float, "reason": str,
        "tilt_up": [x, y, z] or None, "tilt_deg": float or None}: the direction to turn up
        (that many degrees from the resin direction) for the pocket's air to rise out while
        the resin is liquid (``checks.freeing_tilt``), None where no tilt tried does.
    """
    from scipy.spatial import cKDTree
    from ..verify import checks
    r = np.asarray(box["resin"], np.float64)
    Vs, Fs = surface if surface is not None else (V, F)
    tree = cKDTree(V)
    found = checks.pockets((Vs, Fs), r)
    # each pocket's vent would start at the model's vertex nearest it
    starts = [int(tree.query(pk["position"])[1]) for pk in found]
    lengths = [box_exit(box, V[v], r) for v in starts]
    # every channel's and every pocket vent's path through one winding-number tree
    again = paths_meet_model_again(
        (V, F), [(c["position"], c["length"], c["diameter"]) for c in channels] +
        [(V[v], L, vent_diameter_mm) for v, L in zip(starts, lengths)], r)
    kept = [c for c, hit in zip(channels, again) if c["type"] == "spout" or not hit]
    unvented = []

    def listed(chs):
        return [dict(position=np.asarray(c["position"]).tolist(), diameter_mm=c["diameter"])
                for c in chs]
    for pk, v, length, hit in zip(found, starts, lengths, again[len(channels):]):
        if checks.pocket_vented(pk, (Vs, Fs), listed(kept[1:]), listed(kept[:1])[0]):
            continue
        p = V[v]
        if hit:
            unvented.append((pk, {"position": p.tolist(), "depth_mm": round(pk["depth_mm"], 2),
                                  "reason": "a straight channel along the resin pouring "
                                            "direction from here would pass through the "
                                            "model again"}))
            continue
        kept.append(dict(type="vent", vertex=v, diameter=float(vent_diameter_mm), position=p,
                         length=length, pocket_depth_mm=float(pk["depth_mm"])))
    for pk, entry in unvented:      # through the vents and spout the mold ends up with
        tilt = checks.freeing_tilt((Vs, Fs), r, pk, listed(kept[1:]), listed(kept[:1])[0])
        entry["tilt_up"] = None if tilt is None else [round(float(x), 4) for x in tilt[0]]
        entry["tilt_deg"] = None if tilt is None else tilt[1]
    return kept, [entry for _, entry in unvented]


def full_embed(diameter):
    """How far a channel's rod reaches back into the model at most (mm), so that it opens
    the cavity where the surface curves away under its footprint: ``max(diameter, 2)``."""
    return max(float(diameter), 2.0)


def embed_depth(ch):
    """How far a channel's rod reaches back into the model (mm): it opens the cavity.
    ``ch["embed"]`` where :func:`limit_embeds` set it, else :func:`full_embed`."""
    return float(ch.get("embed", full_embed(ch["diameter"])))


def limit_embeds(model, channels, r, step=0.2):
    """Set each channel's ``embed`` so its rod stops inside the model (mm, changed in place).

    The rod reaches back ``max(diameter, 2)`` mm below its start so that it opens the cavity
    where the surface curves away under its footprint. Where the model is thinner than that
    (a spout on a thin arm), the rod would come out of the model's far side: it would cut a
    hole the printed metamolds never make into the silicone below (a handle in that piece),
    and its own metamold's rod would cast a resin spike there. So the rod stops at least a
    ``step`` short of where its axis, or one of eight lines at 0.45 of its diameter, first
    leaves the model again (fast winding number, every ``step`` mm)."""
    import igl
    from ..geometry.directions import orthonormal_frame
    if not channels:
        return channels
    V, F = model
    e1, e2, _ = orthonormal_frame(r)
    angles = np.arange(8) * np.pi / 4
    ring = np.cos(angles)[:, None] * e1 + np.sin(angles)[:, None] * e2
    lines, depths = [], []
    for ch in channels:
        d, E = ch["diameter"], full_embed(ch["diameter"])
        ts = np.arange(step, E + step, step)
        offs = np.vstack([np.zeros(3), 0.45 * d * ring])
        p = np.asarray(ch["position"], np.float64)
        lines.append((p[None, None, :] + offs[:, None, :]
                      - ts[None, :, None] * r[None, None, :]).reshape(-1, 3))
        depths.append((len(offs), ts, E))
    w = np.asarray(igl.fast_winding_number(np.ascontiguousarray(V, np.float64),
                                           np.ascontiguousarray(F, np.int64),
                                           np.vstack(lines))) > 0.5
    at = 0
    for ch, (n, ts, E) in zip(channels, depths):
        ins = w[at:at + n * len(ts)].reshape(n, len(ts))
        at += n * len(ts)
        embed = E
        for row in ins:
            entered = np.cumsum(row) > 0
            out = np.flatnonzero(entered & ~row)
            if len(out):
                embed = min(embed, ts[out[0]] - 2.0 * step)
        ch["embed"] = float(max(embed, 0.0))
    return channels


def channel_solid(ch, r, protrude):
    """The channel's cylinder: from inside the model out past the box by ``protrude``."""
    embed = embed_depth(ch)
    p = np.asarray(ch["position"], np.float64)
    return cylinder(p - embed * r, r, embed + ch["length"] + protrude, ch["diameter"])


def channel_features(channels, r, piece_meshes, wall_thickness_mm, protrude, step):
    """Rod features per metamold: one rod per stretch of a channel inside piece k.

    Returns
    -------
    list of P lists of feature dicts (``metamold.apply_features``: type vent/spout,
    sign +1, channel index, position, axis, diameter, length, embed, extra).
    """
    P = len(piece_meshes)
    features = [[] for _ in range(P)]
    if not channels:
        return features
    samples = [np.arange(step / 2, ch["length"], step) for ch in channels]
    # every channel's samples in one query: a winding-number tree per piece, not per channel
    ins_all = inside(piece_meshes, np.vstack([
        np.asarray(ch["position"], np.float64)[None, :] + ts[:, None] * r[None, :]
        for ch, ts in zip(channels, samples)]))
    starts = np.cumsum([0] + [len(ts) for ts in samples])
    for ci, ch in enumerate(channels):
        p = np.asarray(ch["position"], np.float64)
        embed = embed_depth(ch)
        L = ch["length"]
        ts = samples[ci]
        ins = ins_all[:, starts[ci]:starts[ci + 1]]
        for k in range(P):
            for a, b in runs(ins[k]):
                t0 = 0.0 if a == 0 else ts[a] - step / 2
                t1 = L if b == len(ts) else ts[b - 1] + step / 2
                extra = protrude if b == len(ts) else min(embed, wall_thickness_mm)
                e0 = embed if a == 0 else min(embed, wall_thickness_mm)
                features[k].append(dict(type=ch["type"], sign=1, channel=ci,
                                        position=(p + t0 * r).tolist(), axis=r.tolist(),
                                        diameter=ch["diameter"], length=float(t1 - t0),
                                        embed=float(e0), extra=float(extra),
                                        outer=bool(b == len(ts))))
    return features


def _across(axis, pour, max_deg):
    """Whether a rod along ``axis`` runs more than ``max_deg`` from the pull ``pour``."""
    return abs(np.asarray(axis, np.float64) @ np.asarray(pour, np.float64)) < \
        np.cos(np.radians(max_deg))


def split_pipes(features, channels, pour, max_deg=PIPE_DEG):
    """Pegs and pipes for the outer rod stretches that run across their piece's pull.

    Parameters
    ----------
    features : :func:`channel_features`' lists, changed in place: such a rod becomes a peg
        (``PEG_SHARE`` of its diameter, ``PEG_MM`` long, ``pipe`` True).
    channels : the channels; each with a pipe gets ``pipe`` True.
    pour : (P, 3) the pieces' silicone pouring directions.

    Returns
    -------
    list of {channel, piece, position, axis, embed, diameter, length (from position to past
    the box), peg_diameter, peg_length}: the pipes (``metamold.pipe_solid`` makes them).
    """
    pipes = []
    for k, fs in enumerate(features):
        for j, f in enumerate(fs):
            if f["type"] not in ("vent", "spout") or not f.get("outer"):
                continue
            if not _across(f["axis"], pour[k], max_deg):
                continue
            peg = dict(f, diameter=PEG_SHARE * f["diameter"],
                       length=min(PEG_MM, f["length"]), extra=0.0, pipe=True)
            fs[j] = peg
            channels[f["channel"]]["pipe"] = True
            pipes.append(dict(channel=f["channel"], piece=k, position=list(f["position"]),
                              axis=list(f["axis"]), embed=f["embed"],
                              diameter=f["diameter"],
                              length=f["length"] + f["extra"] + PIPE_GRIP_MM,
                              peg_diameter=peg["diameter"], peg_length=peg["length"]))
    return pipes


def rods_across(features, pour, max_deg=PIPE_DEG):
    """The rod stretches :func:`split_pipes` leaves across their piece's pull: inner ones
    (module docstring), which a piece must be eased off. [{piece, channel, type, tilt_deg}]."""
    out = []
    for k, fs in enumerate(features):
        for f in fs:
            if f["type"] in ("vent", "spout") and not f.get("pipe") and \
                    _across(f["axis"], pour[k], max_deg):
                cos = abs(np.asarray(f["axis"], np.float64) @ np.asarray(pour[k], np.float64))
                out.append(dict(piece=k, channel=f["channel"], type=f["type"],
                                tilt_deg=float(np.degrees(np.arccos(min(1.0, cos))))))
    return out


def _pipe_start(pipe):
    """(unit axis, where a pipe's cylinder starts: ``embed`` back into the metamold)."""
    a = np.asarray(pipe["axis"], np.float64)
    return a, np.asarray(pipe["position"], np.float64) - pipe["embed"] * a


def pipe_solid(pipe, metamold):
    """A pipe as printed: the channel's cylinder from the metamold's surface out past the
    box, less the metamold (so its base follows the surface it stands on) and a socket that
    fits over its peg with ``SOCKET_CLEARANCE_MM`` of play. ``metamold``: the Manifold of
    its piece's metamold, the peg included. Returns a Manifold (its largest body)."""
    from .solids import largest_first
    a, p0 = _pipe_start(pipe)
    body = cylinder(p0, a, pipe["embed"] + pipe["length"], pipe["diameter"])
    socket = cylinder(p0, a, pipe["embed"] + pipe["peg_length"] + SOCKET_CLEARANCE_MM,
                      pipe["peg_diameter"] + SOCKET_CLEARANCE_MM)
    parts = largest_first(body - metamold - socket)
    return parts[0] if parts else None


def pipe_clearance(pipe):
    """What a side wall leaves free round a pipe: its cylinder ``WALL_CLEARANCE_MM`` wider
    and a little longer (a Manifold)."""
    a, p0 = _pipe_start(pipe)
    return cylinder(p0, a, pipe["embed"] + pipe["length"] + 1.0,
                    pipe["diameter"] + WALL_CLEARANCE_MM)
