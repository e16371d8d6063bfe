"""The design pipeline: the paper's stages in order, each cached by its inputs.

Stage order (names are the CONTRACT's ``timings_s`` keys):

    prepare -> topology (membranes, §4.5) -> visibility (§4.2.1) -> tubeness (§4.2.2)
    -> moldability (§4.2.2) -> segmentation (§4.1, §4.3, §4.4)
    -> parting, pieces, features, metamolds (§5; timed as parting and metamold) -> export

Every stage result is stored in the work folder under a key that hashes the stage's version,
its parameters and the keys of the stages it reads, written to a temporary file and renamed,
so a killed run never leaves a half-written entry and changing a late parameter (a vent
diameter) never recomputes an early stage (visibility).
"""
import dataclasses
import hashlib
import json
import os
import time
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from . import parallel
from .errors import LinkedPiece, MetamoldError, ShutInPiece
from .params import BY_NAME

#: the model's longest side is at least this many pour-spout diameters: a smaller model is
#: dwarfed by its own channels and keys (and usually is a file in metres or unit-less)
SPOUTS_PER_SIDE = 2.0
#: segmentations solved again at most, each time a piece is held by a region hidden from
#: its direction (``segmentation.occlusion``), before the design is refused
OCCLUSION_RESOLVES = 2
#: HiGHS seconds for such a solve: on a goblet stage 1's MIP has its solution within 0.5%
#: early and spends the rest of a 60 s budget on the bound (10 s: the same pieces)
RESOLVE_TIME_LIMIT_S = 10.0
#: what the export's workers (document bodies, STEP) import while they wait
EXPORT_WARM = ("manifold3d", "pymeshlab", "scipy.spatial",
               "MetamoldWorkbench.core.geometry.simplify", "MetamoldWorkbench.core.prepare.meshlab")

STAGES = ("prepare", "visibility", "tubeness", "moldability", "segmentation", "topology",
          "parting", "metamold", "export")


def _default(name):
    d = BY_NAME[name].default
    return field(default_factory=list) if isinstance(d, tuple) else d


@dataclass
class DesignParams:
    """Everything that decides a design. The user's parameters and their defaults (the
    paper's, §4, §6) come from core.params; the rest are the paper's fixed constants."""
    size: float = _default("size")
    directions: int = _default("directions")
    max_pieces: int = _default("max_pieces")
    faces: int = _default("faces")
    largest: bool = _default("largest")
    lam: float = _default("lam")
    device: str = _default("device")
    clearance_mm: float = _default("clearance_mm")
    vent_diameter_mm: float = _default("vent_diameter_mm")
    spout_diameter_mm: float = _default("spout_diameter_mm")
    blade_mm: float = _default("blade_mm")
    grid_cells: int = _default("grid_cells")
    fixed_directions: list = _default("fixed_directions")
    forbidden_cones: list = _default("forbidden_cones")
    max_occluded_area: float = _default("max_occluded_area")
    shrinkage: float = 0.0          # a fraction here (0.02 = 2%); --shrinkage is in percent
    bed: list = _default("bed")
    step_tolerance_mm: float = _default("step_tolerance_mm")
    painted: list = _default("painted")      # the --paint file's strokes
    silicone: str = _default("silicone")     # materials.json preset names
    resin: str = _default("resin")
    cap_deg: float = 5.0            # §4.2.1: the relaxed visibility cap
    phi_deg: float = 7.0            # §4.2.1: the Lipschitz depth threshold
    time_limit_s: float = 60.0      # HiGHS, per solve


_CODE_DIGEST = []


def source_digest(root):
    """Digest of every .py file under ``root`` (subpackages included), by relative path."""
    h = hashlib.sha256()
    for dirpath, dirs, files in os.walk(root):     # top-down, dirs pruned and sorted in place
        dirs[:] = sorted(d for d in dirs if d != "__pycache__")
        for name in sorted(files):
            if name.endswith(".py"):
                rel = os.path.relpath(os.path.join(dirpath, name), root)
                with open(os.path.join(dirpath, name), "rb") as fh:
                    h.update(rel.encode() + b"\0" + fh.read())
    return h.hexdigest()


def code_digest():
    """Digest of the engine's source (all of core/) and of its libraries' versions: an
    updated engine, or one that runs on other releases (manifold3d 4 meshes booleans
    differently from 3.x), never reuses an old cache entry."""
    if not _CODE_DIGEST:
        from .libraries import versions
        h = hashlib.sha256(source_digest(os.path.dirname(os.path.abspath(__file__))).encode())
        h.update(json.dumps(versions(), sort_keys=True).encode())
        _CODE_DIGEST.append(h.hexdigest()[:16])
    return _CODE_DIGEST[0]


def file_digest(path):
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


class _CachedArrays(Mapping):
    """A cached stage's arrays, read from its npz when one is first asked for: a re-run
    whose later stages are cached never reads the faces x k fields."""

    def __init__(self, path, names):
        self._path, self._names, self._read = path, tuple(names), None

    def __getitem__(self, name):
        if self._read is None:
            try:
                with np.load(self._path, allow_pickle=False) as z:
                    self._read = {k: z[k] for k in z.files}
            except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
                raise MetamoldError(f"the stage cache file {self._path} is damaged ({exc}); "
                                    "run again with --no-cache, or with another --work "
                                    "folder", MetamoldError.RESOURCES) from None
        return self._read[name]

    def __contains__(self, name):
        return name in self._names

    def __iter__(self):
        return iter(self._names)

    def __len__(self):
        return len(self._names)


class StageCache:
    """npz + json entries under ``root/<stage>/<key>``, written atomically."""

    def __init__(self, root, enabled=True):
        self.root = root
        self.enabled = enabled

    @staticmethod
    def key(stage, params, parents=()):
        blob = json.dumps({"stage": stage, "code": code_digest(), "params": params, "parents": list(parents)},
                          sort_keys=True, default=str)
        return hashlib.sha256(blob.encode()).hexdigest()[:24]

    def _path(self, stage, key):
        return os.path.join(self.root, stage, key)

    def get(self, stage, key):
        if not self.enabled:
            return None
        base = self._path(stage, key)
        if not (os.path.isfile(base + ".npz") and os.path.isfile(base + ".json")):
            return None
        try:
            with np.load(base + ".npz", allow_pickle=False) as z:
                names = list(z.files)
            with open(base + ".json") as fh:
                meta = json.load(fh)
        except (OSError, ValueError, EOFError):
            return None
        return _CachedArrays(base + ".npz", names), meta

    def put(self, stage, key, arrays, meta):
        if not self.enabled:
            return
        base = self._path(stage, key)
        os.makedirs(os.path.dirname(base), exist_ok=True)
        tag = f".part{os.getpid()}"
        with open(base + ".npz" + tag, "wb") as fh:
            np.savez(fh, **arrays)
        with open(base + ".json" + tag, "w") as fh:
            json.dump(meta, fh, sort_keys=True)
        # json last: an entry counts only when both files exist.
        os.replace(base + ".npz" + tag, base + ".npz")
        os.replace(base + ".json" + tag, base + ".json")


class Design:
    """One run of the pipeline on one model; holds every stage's result.

    Parameters
    ----------
    path : str
        The model file.
    params : DesignParams
    work : str
        The stage cache folder.
    reporter : progress.Reporter
    use_cache : bool
    """

    def __init__(self, path, params, work, reporter, use_cache=True):
        self.path = path
        self.params = params
        self.cache = StageCache(work, enabled=use_cache)
        self.report = reporter
        self.timings = {s: 0.0 for s in STAGES}
        self.keys = {}
        self.r = {}
        self.last_hit = False
        self.ran = []       # (stage, "cached" or "computed", seconds), in order
        self._visible, self._packed_visibility = None, None

    @property
    def visible(self):
        """(faces, k) bool, §4.2.1, unpacked from the visibility stage when first read (a
        re-run from a cached segmentation never reads it)."""
        if self._visible is None and self._packed_visibility is not None:
            a, meta = self._packed_visibility
            self._visible = np.unpackbits(a["visible"], axis=1, count=meta["k"]).astype(bool)
        return self._visible

    @visible.setter
    def visible(self, value):
        self._visible, self._packed_visibility = value, None

    def _run(self, stage, timing, params, parents, compute):
        """Fetch a stage from the cache or compute it; returns (arrays, meta)."""
        key = self.cache.key(stage, params, [self.keys[p] for p in parents])
        self.keys[stage] = key
        self.report.stage(stage)
        t0 = time.perf_counter()
        hit = self.cache.get(stage, key)
        self.last_hit = hit is not None
        if hit is None:
            arrays, meta = compute(self.report.callback())
            self.cache.put(stage, key, arrays, meta)
        else:
            arrays, meta = hit
        self.timings[timing] += time.perf_counter() - t0
        self.report.update(1.0, "cached" if hit is not None else "done")
        self.r[stage] = (arrays, meta)
        self.ran.append((stage, "cached" if hit is not None else "computed",
                         time.perf_counter() - t0))
        return arrays, meta

    # -- stages ---------------------------------------------------------------------------
    def prepare(self):
        p = self.params
        params = {"file": file_digest(self.path), "size": p.size, "faces": p.faces,
                  "largest": p.largest}
        if p.shrinkage:
            params["shrinkage"] = p.shrinkage

        def compute(progress):
            from .prepare.model import prepare_model
            # the fields' workers start beside the remeshing, which leaves a CPU idle
            parallel.prestart("MetamoldWorkbench.core.fields.tubeness:_sweep")
            parallel.prestart("MetamoldWorkbench.core.fields.moldability:_block")
            P = prepare_model(self.path, size=p.size, faces=p.faces, largest=p.largest,
                              log=self.report.info, shrinkage=p.shrinkage)
            return ({"V_full": P.V_full, "F_full": P.F_full, "V": P.V, "F": P.F},
                    {"scale": P.scale, "genus": P.genus, "repairs": P.repairs,
                     "input_faces": P.input_faces})

        arrays, meta = self._run("prepare", "prepare", params, [], compute)
        side = float(np.ptp(arrays["V_full"], axis=0).max())
        if side < SPOUTS_PER_SIDE * p.spout_diameter_mm:
            raise MetamoldError(
                f"{os.path.basename(self.path)} is {side:.3g} mm long, too small for a "
                f"{p.spout_diameter_mm:g} mm pour spout (the model must be at least "
                f"{SPOUTS_PER_SIDE:g} times as long); pass --size MM for its longest side "
                "in millimetres, or a smaller --spout-diameter")
        if self.last_hit:
            for line in meta["repairs"]:
                self.report.info(line + " (cached)")
        return arrays, meta

    def run(self, until=None):
        """Run the stages in order (``until``: stop after that one)."""
        self.prepare()
        if until == "prepare":
            return
        for name in ("topology", "visibility", "tubeness", "moldability", "segmentation",
                     "mold"):
            if name == "mold":
                self._mold_with_fewer_pieces_if_shut_in()
            else:
                getattr(self, f"stage_{name}")()
            if until == name:
                return

    def _mold_with_fewer_pieces_if_shut_in(self):
        """The mold stage; where a piece is shut in (a container's inside split between
        pieces, one capped by another over the opening), the segmentation again with at
        most one piece fewer, down to two (the CONTRACT's T bounds the pieces)."""
        while True:
            try:
                return self.stage_mold()
            except ShutInPiece as exc:
                pieces = len(self.r["segmentation"][0]["directions"])
                if pieces <= 2:
                    raise
                self.report.info(f"silicone piece {exc.index} is shut in by the model and "
                                 "the other pieces; segmenting again with at most "
                                 f"{pieces - 1} pieces")
                self.params = dataclasses.replace(self.params, max_pieces=pieces - 1)
                # the mold stage let go of the fields; the stage cache has them
                for name in ("visibility", "tubeness", "moldability", "segmentation"):
                    getattr(self, f"stage_{name}")()

    def stage_topology(self):
        arrays, meta = self.r["prepare"]
        if meta["genus"] == 0:
            self.keys["topology"] = self.keys["prepare"]
            self.r["topology"] = ({"V": arrays["V"], "F": arrays["F"],
                                   "membrane_id": np.full(len(arrays["F"]), -1, np.int64)},
                                  {"loops": 0})
            return
        from . import topology as topo

        def compute(progress):
            V, F = arrays["V"], arrays["F"]
            loops = topo.tunnel_loops(V, F)
            V2, F2, mid = topo.add_membranes(V, F, loops)
            return ({"V": V2, "F": F2, "membrane_id": np.asarray(mid, np.int64)},
                    {"loops": len(loops)})

        self._run("topology", "topology", {}, ["prepare"], compute)

    def stage_visibility(self):
        from .fields import visibility as vis
        from .geometry.directions import fibonacci_directions
        p = self.params
        D = fibonacci_directions(p.directions)
        self.D = D
        arrays, _ = self.r["topology"]

        def compute(progress):
            visible = vis.compute_visibility(arrays["V"], arrays["F"], D, cap_deg=p.cap_deg,
                                             phi_deg=p.phi_deg, device=p.device,
                                             progress=progress)
            return {"visible": np.packbits(visible, axis=1)}, {"k": len(D),
                                                               "device": vis.device_description()}

        a, meta = self._run("visibility", "visibility",
                            {"k": p.directions, "cap": p.cap_deg, "phi": p.phi_deg},
                            ["topology"], compute)
        self._visible, self._packed_visibility = None, (a, meta)

    def stage_tubeness(self):
        from .fields import tubeness as tub
        arrays, _ = self.r["topology"]

        def compute(progress):
            # Membranes cut handles open; tubeness is measured on the model's own faces.
            t = tub.compute_tubeness(arrays["V"], arrays["F"], progress=progress,
                                     surface=arrays["membrane_id"] < 0)
            return {"t": t}, {}

        self._run("tubeness", "tubeness", {}, ["topology"], compute)

    def stage_moldability(self):
        from .fields import moldability as mold
        arrays, _ = self.r["topology"]

        def compute(progress):
            m = mold.compute_moldability(arrays["V"], arrays["F"], self.visible,
                                         self.r["tubeness"][0]["t"], progress=progress)
            return {"m": np.asarray(m, np.float32)}, {}

        self._run("moldability", "moldability", {}, ["visibility", "tubeness"], compute)

    def stage_segmentation(self):
        from . import segmentation as seg
        from .segmentation import occlusion as occl
        p = self.params
        arrays, _ = self.r["topology"]
        prep = self.r["prepare"][0]

        def compute(progress):
            m = self.r["moldability"][0]["m"]
            painted = painted_faces(prep["V"], prep["F"], p.painted)
            nmodel = len(prep["F"])

            def solve(costs, time_limit, **kw):
                return seg.segment(arrays["V"], arrays["F"], costs, self.D,
                                   max_pieces=p.max_pieces, lam=p.lam,
                                   fixed_directions=p.fixed_directions or None,
                                   forbidden_cones=p.forbidden_cones or None,
                                   max_occluded_area=p.max_occluded_area,
                                   visible=self.visible, time_limit=time_limit,
                                   progress=progress, painted=painted or None, **kw)
            res, costs = solve(m, p.time_limit_s), m
            mu = res["mu"]
            # a piece gripped by a large region hidden from its direction cannot come off:
            # solve again with those faces priced as unreachable wherever they are hidden
            # (the label weight and the smoothing from the moldability itself)
            for _ in range(OCCLUSION_RESOLVES):
                held = occl.held_regions(arrays["V"], arrays["F"][:nmodel],
                                         np.asarray(res["labels"])[:nmodel],
                                         self.visible[:nmodel], res["direction_index"])
                if not held or not occl.seen_somewhere(arrays["V"], arrays["F"], held,
                                                       self.visible):
                    break       # a closed bottle's inside: no piece could take it
                self.report.info(f"{len(held)} piece(s) would be held by the cast; "
                                 "segmenting again with those faces given to pieces that "
                                 "see them")
                costs = occl.forbid_hidden(costs, self.visible, held, occl.HELD_PRICE)
                res = solve(costs, min(p.time_limit_s, RESOLVE_TIME_LIMIT_S), mu=mu,
                            smoothing_m=m)
            labels = np.asarray(res["labels"], np.int64)
            # before any mold is built: a piece that cannot come off its cast is refused
            # (so a cached segmentation is one that passed)
            occl.refuse_what_cannot_be_pulled(arrays["V"], arrays["F"][:nmodel],
                                              labels[:nmodel], self.visible[:nmodel],
                                              np.asarray(res["direction_index"], np.int64))
            labels_full = seg.transfer_labels(prep["V"], prep["F"], labels[:nmodel],
                                              prep["V_full"], prep["F_full"])
            meta = {"ilp": _jsonable(res["ilp"]), "removed_labels": int(res.get("removed_labels", 0))}
            hidden = occl.hidden_shares(arrays["V"], arrays["F"][:nmodel], labels[:nmodel],
                                        self.visible[:nmodel])
            return ({"labels": labels, "labels_full": np.asarray(labels_full, np.int64),
                     "directions": np.asarray(res["directions"], np.float64),
                     "direction_index": np.asarray(res["direction_index"], np.int64),
                     "hidden_share": hidden}, meta)

        self._run("segmentation", "segmentation",
                  {"T": p.max_pieces, "lam": p.lam, "fixed": p.fixed_directions,
                   "forbidden": p.forbidden_cones, "occl": p.max_occluded_area,
                   "tl": p.time_limit_s, "painted": p.painted or [],
                   "resolves": [OCCLUSION_RESOLVES, RESOLVE_TIME_LIMIT_S, occl.HELD_PRICE,
                                occl.SEEN_SHARE, occl.MAX_HIDDEN_REGION]},
                  ["moldability"],
                  compute)

    def _typed(self, stage, timing, params, parents, compute, result_type):
        """:meth:`_run` for a stage whose result is a dataclass with ``to_cache`` /
        ``from_cache`` (the §5 stages); returns that result."""
        def wrapped(progress):
            arrays, meta = compute(progress).to_cache()
            return arrays, _jsonable(meta)
        arrays, meta = self._run(stage, timing, params, parents, wrapped)
        result = result_type.from_cache(arrays, meta)
        self.r[stage] = ({}, meta)      # the packed meshes are in ``result`` now
        return result

    def stage_mold(self):
        """§5 as five cached stages (``mold.metamold``'s module doc): parting, pieces,
        seals, features, metamolds. A vent or spout change recomputes the last two only."""
        from .mold import features as mf, metamold as mm, parting as mp, pieces as mpc
        from .mold.box import box_mesh_manifold
        from .mold.solids import to_manifold
        p = self.params
        # the faces x k fields (visibility, moldability) end with the segmentation; at full
        # detail they were 0.2 GB of the metamolds stage's 3 GB peak
        for stage in ("visibility", "moldability"):
            self.r[stage] = ({}, self.r[stage][1])
        self.visible = None
        prep = self.r["prepare"][0]
        seg = self.r["segmentation"][0]
        topo_a, topo_m = self.r["topology"]
        V, F = prep["V_full"], prep["F_full"]
        membranes = sheets = None
        if topo_m.get("loops", 0):
            sel = topo_a["membrane_id"] >= 0
            from .geometry.mesh import compact
            Vs, Fs, _ = compact(topo_a["V"], topo_a["F"][sel])
            sheets = (Vs, Fs, np.asarray(seg["labels"], np.int64)[sel])
            from . import topology as topo
            cuts = topo.membrane_cuts(topo_a["V"], topo_a["F"], topo_a["membrane_id"],
                                      seg["labels"])
            membranes = cuts or None
        model = []

        def M():
            if not model:
                model.append(to_manifold(V, F))
            return model[0]
        directions = seg["directions"]
        # a level set can close a handle at the scale of its grid: if a piece comes out
        # linked, the parting surfaces are rebuilt with a harmonic far field instead of the
        # plane's (the surface turns onto its plane within a few cells), then on a finer
        # grid (twice at most)
        cells, far = p.grid_cells, True
        for attempt in range(4):
            parting = self._typed(
                "parting", "parting", {"clearance": p.clearance_mm, "grid": cells,
                                       "far": far},
                ["segmentation"], lambda progress: mp.solve_parting(
                    V, F, seg["labels_full"], directions,
                    label_surface=(prep["V"], prep["F"], seg["labels"][:len(prep["F"])]),
                    sheets=sheets, clearance_mm=p.clearance_mm, grid_cells=cells,
                    model_manifold=M(), progress=progress, far_field=far,
                    hidden=(self.D, seg["hidden_share"])), mp.Parting)
            pieces = self._typed(
                "pieces", "parting", {"blade": p.blade_mm}, ["parting"],
                lambda progress: mpc.build_pieces(
                    V, F, directions, parting, membranes=membranes, blade_mm=p.blade_mm,
                    M=M(), progress=progress), mpc.SiliconePieces)
            linked, where = pieces.linked, pieces.linked_box
            if linked is None:
                sealed = self._typed(
                    "seals", "metamold", {"clearance": p.clearance_mm}, ["pieces"],
                    lambda progress: mf.build_seals(
                        V, F, M(), box_mesh_manifold(parting.box), parting, pieces,
                        clearance_mm=p.clearance_mm, progress=progress, sheets=sheets),
                    mf.Sealed)

                def features(progress):
                    # the export's workers start beside the single-threaded booleans
                    parallel.prestart("MetamoldWorkbench.core.mold.document:coarsened",
                                      EXPORT_WARM)
                    if not getattr(self, "document_only", False):
                        parallel.prestart("MetamoldWorkbench.core.io.step:write_step",
                                          EXPORT_WARM + ("igl",))
                    res = mf.build_features(V, F, M(), box_mesh_manifold(parting.box),
                                            parting, pieces, clearance_mm=p.clearance_mm,
                                            vent_diameter_mm=p.vent_diameter_mm,
                                            spout_diameter_mm=p.spout_diameter_mm,
                                            pocket_surface=(prep["V"], prep["F"]),
                                            progress=progress, sheets=sheets, sealed=sealed)
                    res.linked = mf.linked_when_plugged(res, parting.box["resin"], (V, F))
                    return res
                feats = self._typed("features", "metamold",
                                    {"vent": p.vent_diameter_mm, "spout": p.spout_diameter_mm},
                                    ["seals"], features, mf.Features)
                linked, where = feats.linked, None
            if linked is None:
                break
            if attempt == 3:
                raise LinkedPiece(linked, where, cells)
            if far and parting.field.far_plane is not None:
                far = False
                self.report.info("a silicone piece came out with a handle; rebuilding the "
                                 "parting surfaces without their far-field plane")
                continue
            far = False
            cells = int(round(cells * 1.3))
            self.report.info("a silicone piece came out with a handle; rebuilding the "
                             f"parting surfaces on a finer grid ({cells} cells)")
        mms = self._typed("metamolds", "metamold", {}, ["features"],
                          lambda progress: mm.build_metamolds(V, parting, pieces, feats,
                                                              progress=progress),
                          mm.Metamolds)
        self.mold = mm.assemble(V, M(), parting, pieces, feats, mms)
        for s in self.mold["skipped_features"]:
            self.report.info(s["reason"])
        for pk in self.mold["unvented_pockets"]:
            tilt = (f"; tilting the mold {pk['tilt_deg']:g} degrees, "
                    f"{_fmt_point(pk['tilt_up'])} up, lets it out" if pk.get("tilt_up") else "")
            self.report.info(f"expect a bubble at {_fmt_point(pk['position'])} "
                             f"({pk['depth_mm']:.1f} mm deep): {pk['reason']}{tilt}")
        if self.mold["repaired_handles"]:
            self.report.info(f"{self.mold['repaired_handles']} handle(s) smaller than the "
                             "label grid removed by moving a few cells of silicone between "
                             "pieces")

    def document_bodies(self):
        """The coarsened bodies mold.FCStd is built from (``mold.document``), timed as
        export. Each body is cached by its own content, so after a vent change only the
        silicone pieces (their channels changed) are coarsened again, not the bases."""
        from .mold import document as md
        prev = self.report.stage_name

        def key(V, F):
            h = hashlib.sha256(np.ascontiguousarray(V, np.float64).tobytes())
            h.update(np.ascontiguousarray(F, np.int64).tobytes())
            return self.cache.key("coarsened", {"mesh": h.hexdigest(),
                                                "tol": md.TOLERANCE_MM, "faces": md.MAX_FACES,
                                                "coarse": md.COARSE_TOLERANCE_MM})

        def coarsened_all(bodies):
            keys = [key(V, F) for V, F in bodies]
            out = [self.cache.get("coarsened", k) for k in keys]
            out = [None if hit is None else (hit[0]["V"], hit[0]["F"]) for hit in out]
            todo = [i for i, body in enumerate(out) if body is None]
            for i, (Vc, Fc) in zip(todo, md.coarsened_all([bodies[i] for i in todo])):
                self.cache.put("coarsened", keys[i], {"V": Vc, "F": Fc}, {})
                out[i] = (Vc, Fc)
            return out
        bodies = self._typed("document", "export", {"tol": md.TOLERANCE_MM,
                                                    "faces": md.MAX_FACES,
                                                    "coarse": md.COARSE_TOLERANCE_MM,
                                                    "dams_on": "the coarse base"},
                             ["metamolds"],
                             lambda progress: md.document_bodies(self.mold, coarsened_all),
                             md.DocumentBodies)
        if prev:
            self.report.stage(prev, "writing files")
        return bodies


def painted_faces(V, F, painted):
    """Painted strokes (mm, the prepared model's frame) to faces of the model mesh, each
    point grown by its stroke's ``radius`` (core.segmentation.brush, the GUI preview's code too).
    Returns [(direction, faces), ...]."""
    if not painted:
        return []
    from .segmentation.brush import face_pairs, stroke_faces
    C = V[F].mean(axis=1)
    pairs = face_pairs(F)
    out = []
    for entry in painted:
        radius = float(entry.get("radius", 0.0) or 0.0)
        faces = [stroke_faces(C, pairs, q, radius)
                 for q in np.asarray(entry["points"], np.float64).reshape(-1, 3)]
        out.append((np.asarray(entry["direction"], np.float64),
                    np.unique(np.concatenate(faces)).astype(np.int64) if faces
                    else np.zeros(0, np.int64)))
    return out


def _fmt_point(p):
    return "(" + ", ".join(f"{x:.1f}" for x in p) + ")"


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    return obj
