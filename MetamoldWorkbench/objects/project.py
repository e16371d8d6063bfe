"""MoldProject and Segmentation: the design's inputs and the paper's labels (§4)."""
from MetamoldWorkbench.objects.base import BaseProxy, plain

from MetamoldWorkbench.core import params as _params

#: the engine's stages as they run (core.params.STAGE_PARENTS)
STAGES = tuple(_params.STAGE_PARENTS)
#: property -> first stage it changes; that stage and every stage that reads it become stale
FIRST_STALE = dict({"SourceMesh": "prepare"},
                   **{p.prop: p.stage for p in _params.PARAMS if p.prop})


def stale_stages(changed):
    """Stages a change of the properties ``changed`` invalidates, in run order."""
    return _params.stale_stages(changed)


def _parameter_properties():
    """MoldProject's properties of the design parameters, from core.params."""
    out = []
    for p in _params.PARAMS:
        if p.prop:
            out.append((p.prop_type, p.prop, p.group, _params.property_doc(p),
                        _params.property_value(p)))
    return tuple(out)


class MoldProject(BaseProxy):
    """The source mesh (embedded in the document) and the engine's parameters.

    ``StageStatus`` holds ``"<stage>: done|stale"`` per engine stage. A parameter that
    differs from ``BuiltWith`` (the values of the last build) makes its first stage and every
    stage that reads it stale (FIRST_STALE, from core.params); ``rebuild.rebuild`` re-runs
    the engine, whose stage cache recomputes exactly the stale stages. Comparing values, not
    edit events, keeps a restored or re-saved document done.
    """

    Type = "MoldProject"
    PROPERTIES = (
        ("App::PropertyFileIncluded", "SourceMesh", "Model", "The model mesh, embedded", None),
    ) + _parameter_properties() + (
        ("App::PropertyStringList", "StageStatus", "Engine", "State of each engine stage", None),
        ("App::PropertyString", "Result", "Engine", "The engine's result.json", None),
        ("App::PropertyString", "LastError", "Engine", "The engine's last error, if any", ""),
        ("App::PropertyString", "SourceDigest", "Engine", "SHA-1 of the embedded mesh", ""),
        ("App::PropertyString", "BuiltWith", "Engine", "Parameters of the last build (JSON)",
         ""),
    )

    def ensure_properties(self, obj):
        super().ensure_properties(obj)
        for name in ("StageStatus", "Result", "LastError"):
            obj.setEditorMode(name, 1)
        obj.setEditorMode("SourceDigest", 2)
        obj.setEditorMode("BuiltWith", 2)

    def onChanged(self, obj, prop):
        if prop not in FIRST_STALE or "Restore" in obj.State or obj.Document.Restoring:
            return
        if prop == "SourceMesh":
            digest = _file_digest(obj.SourceMesh)
            if not digest:
                return      # not there yet while the document is being saved
            if "SourceDigest" in obj.PropertiesList and digest != obj.SourceDigest:
                obj.SourceDigest = digest
        self.update_status(obj)

    def snapshot(self, obj):
        """The parameters that decide the design, as plain JSON values."""
        out = {}
        for name in FIRST_STALE:
            if name == "SourceMesh":
                out[name] = getattr(obj, "SourceDigest", "")
                continue
            out[name] = plain(getattr(obj, name, None), 9)
        return out

    def mark_built(self, obj):
        """Record the parameters of the design just built; every stage is done."""
        import json
        obj.BuiltWith = json.dumps(self.snapshot(obj), sort_keys=True)
        obj.StageStatus = [f"{s}: done" for s in STAGES]

    def changed(self, obj):
        """Parameters that differ from those of the last build."""
        import json
        if not getattr(obj, "BuiltWith", ""):
            return []
        built = json.loads(obj.BuiltWith)
        now = self.snapshot(obj)
        return [k for k in now if built.get(k) != now[k]]

    def update_status(self, obj):
        """StageStatus from the parameters changed since the last build (FIRST_STALE)."""
        if not getattr(obj, "BuiltWith", ""):
            return
        stale = set(stale_stages(self.changed(obj)))
        new = [f"{s}: stale" if s in stale else f"{s}: done" for s in STAGES]
        if list(obj.StageStatus) != new:
            obj.StageStatus = new

    def stale(self, obj):
        """The stages marked stale."""
        return [s.split(":")[0] for s in obj.StageStatus if s.endswith("stale")]


def _file_digest(path):
    import hashlib
    import os
    if not path or not os.path.isfile(path):
        return ""
    h = hashlib.sha1()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


class Segmentation(BaseProxy):
    """Per-face piece labels of the segmentation mesh and each piece's direction (§4.1)."""

    Type = "Segmentation"
    PROPERTIES = (
        ("App::PropertyFileIncluded", "SegmentationMesh", "Segmentation",
         "segmentation.ply: the segmented surface with a label per face", None),
        ("App::PropertyIntegerList", "Labels", "Segmentation", "Piece index of each face", None),
        ("App::PropertyVectorList", "Directions", "Segmentation",
         "Extraction direction of each piece", None),
        ("App::PropertyInteger", "Pieces", "Segmentation", "Number of pieces", 0),
        ("Mesh::PropertyMeshKernel", "SiliconePieces", "Silicone",
         "The silicone pieces, one after another (decimated; for the exploded view)", None),
        ("App::PropertyIntegerList", "PieceFaceCounts", "Silicone",
         "Faces of each piece in SiliconePieces, in piece order", None),
        ("App::PropertyFloatList", "PieceVolumes", "Silicone",
         "Silicone volume of each piece (mm3, full resolution)", None),
    )

    def ensure_properties(self, obj):
        super().ensure_properties(obj)
        for name in ("SiliconePieces", "PieceFaceCounts"):
            obj.setEditorMode(name, 2)
        obj.setEditorMode("PieceVolumes", 1)

    @staticmethod
    def piece_mesh(obj, i):
        """The silicone of piece ``i`` as a Mesh."""
        counts = list(obj.PieceFaceCounts)
        start = sum(counts[:i])
        return obj.SiliconePieces.meshFromSegment(list(range(start, start + counts[i])))
