"""View providers (GUI only): an icon per object type, features nested under their Metamold,
each piece's metamold and features in that piece's colour (core.palette, as the engine's
pictures), the model translucent, the feature solids hidden.

A document built headless (``metamold design``) has no view providers saved with it:
:func:`attach_missing` gives its objects theirs when it is opened in the GUI (gui.observer
calls it after every restore), and sets the default view.
"""
from MetamoldWorkbench import paths
from MetamoldWorkbench.core.palette import PIECE_RGB8, piece_color
from MetamoldWorkbench.objects.base import proxy_type
from MetamoldWorkbench.objects.metamold import FEATURE_TYPES

ICONS = {"MoldProject": "Metamold.svg", "Segmentation": "Metamold_ShowSegmentation.svg",
         "Metamold": "Metamold_Metamold.svg", "Vent": "Metamold_Vent.svg",
         "PourSpout": "Metamold_PourSpout.svg", "RegistrationKey": "Metamold_Key.svg",
         "SealingDam": "Metamold_Dam.svg", "PrintSplit": "Metamold_PrintSplit.svg",
         "ExplodedView": "Metamold_ExplodedView.svg"}
#: how see-through the model is drawn (percent)
MODEL_TRANSPARENCY = 0
MODEL_RGB = (0.85, 0.85, 0.80)
#: ... and the metamolds around it
METAMOLD_TRANSPARENCY = 55


def _piece_rgb(i):
    return piece_color(int(i) % len(PIECE_RGB8))


class ViewProvider:
    """The one view provider class; ``kind`` is the proxy Type of its object."""

    def __init__(self, vobj, kind):
        self.kind = kind
        self.Object = vobj.Object    # attach() is not called for a Proxy set afterwards
        vobj.Proxy = self

    def getIcon(self):
        return paths.icon(ICONS.get(self.kind, "Metamold.svg"))

    def attach(self, vobj):
        self.Object = vobj.Object

    def claimChildren(self):
        obj = getattr(self, "Object", None)
        if obj is None:
            return []
        if self.kind == "Metamold":
            return list(obj.Features)
        if self.kind == "MoldProject":
            return [o for o in obj.Document.Objects if proxy_type(o) == "Segmentation"]
        return []

    def dumps(self):
        return {"kind": self.kind}

    def loads(self, state):
        self.kind = state.get("kind", "") if isinstance(state, dict) else ""
        return None

    __getstate__ = dumps
    __setstate__ = loads


class SegmentationViewProvider(ViewProvider):
    """The Segmentation draws its mesh, the model (``ModelNode``), in display mode "Model"."""

    def __init__(self, vobj, kind="Segmentation"):
        super().__init__(vobj, kind)
        self.attach(vobj)

    def attach(self, vobj):
        super().attach(vobj)
        self.model = ModelNode()
        vobj.addDisplayMode(self.model.root, "Model")
        self.model.load(getattr(vobj.Object, "SegmentationMesh", ""))

    def getDisplayModes(self, vobj):
        return ["Model"]

    def getDefaultDisplayMode(self):
        return "Model"

    def updateData(self, obj, prop):
        if prop == "SegmentationMesh" and getattr(self, "model", None) is not None:
            self.model.load(obj.SegmentationMesh)


def owner_of(feature):
    """The Metamold whose Features list ``feature`` (None if none does)."""
    for o in feature.InList:
        if proxy_type(o) == "Metamold" and feature in o.Features:
            return o
    return None


def color_of(obj):
    """The 3D view colour of one of our objects: its piece's (features a shade darker)."""
    kind = proxy_type(obj)
    if kind == "Metamold":
        return _piece_rgb(obj.PieceIndex)
    if kind in FEATURE_TYPES:
        mm = owner_of(obj)
        if mm is not None:
            return tuple(0.7 * c for c in _piece_rgb(mm.PieceIndex))
    if kind == "PrintSplit" and obj.Source is not None:
        return _piece_rgb(obj.Source.PieceIndex)
    return None


def style(obj):
    """Colours, display mode and visibility of one object as a fresh document shows it."""
    vobj = obj.ViewObject
    kind = proxy_type(obj)
    c = color_of(obj)
    if c is not None and hasattr(vobj, "ShapeColor"):
        vobj.ShapeColor = c
        # faceted bodies: edges of every facet would hide the shape
        if kind in ("Metamold", "PrintSplit") and "Shaded" in vobj.getEnumerationsOfProperty(
                "DisplayMode"):
            vobj.DisplayMode = "Shaded"
        if kind == "Metamold":
            vobj.Transparency = METAMOLD_TRANSPARENCY     # the model shows through
    if kind in FEATURE_TYPES:
        vobj.Visibility = False
    if kind == "Segmentation" and "Model" in vobj.listDisplayModes():
        modes = vobj.getEnumerationsOfProperty("DisplayMode") or []
        if "Model" not in modes:    # a Proxy set after creation: its mode is not listed yet
            vobj.DisplayMode = list(modes) + ["Model"]
        vobj.DisplayMode = "Model"
        vobj.Visibility = True


class ModelNode:
    """The Segmentation's mesh (the model) as a Coin scene: light and see-through
    (``MODEL_TRANSPARENCY``) inside the metamolds. Drawn by the Segmentation's view
    provider, so mold.FCStd keeps only the CONTRACT's object types."""

    def __init__(self):
        from pivy import coin
        self.root = coin.SoSeparator()
        self.material = coin.SoMaterial()
        self.material.diffuseColor.setValue(*MODEL_RGB)
        self.material.transparency.setValue(MODEL_TRANSPARENCY / 100.0)
        hints = coin.SoShapeHints()
        hints.vertexOrdering = coin.SoShapeHints.COUNTERCLOCKWISE
        hints.creaseAngle = 0.6
        # the metamolds' cavity faces lie on the model: drawn a little nearer, the model
        # hides them evenly instead of showing through them in specks (z-fighting)
        nearer = coin.SoPolygonOffset()
        nearer.factor.setValue(-1.0)
        nearer.units.setValue(-2.0)
        self.coords = coin.SoCoordinate3()
        self.faces = coin.SoIndexedFaceSet()
        for node in (self.material, hints, nearer, self.coords, self.faces):
            self.root.addChild(node)
        self.count = 0

    def load(self, path):
        """Read the mesh file (any FreeCAD mesh format); a missing file draws nothing."""
        import os
        if not path or not os.path.isfile(path):
            return
        import Mesh
        pts, tris = Mesh.Mesh(path).Topology
        self.coords.point.setValues(0, len(pts), [(p.x, p.y, p.z) for p in pts])
        self.coords.point.setNum(len(pts))
        idx = [i for t in tris for i in (t[0], t[1], t[2], -1)]
        self.faces.coordIndex.setValues(0, len(idx), idx)
        self.faces.coordIndex.setNum(len(idx))
        self.count = len(tris)


def attach(obj, kind):
    """Our view provider and default look for ``obj`` (GUI up)."""
    vobj = obj.ViewObject
    if vobj is None:
        return
    (SegmentationViewProvider if kind == "Segmentation" else ViewProvider)(vobj, kind)
    style(obj)
    # the tree keeps the icon it drew before the Proxy was set until told
    if hasattr(vobj, "signalChangeIcon"):
        vobj.signalChangeIcon()


def _refresh_tree(doc):
    """Make the tree ask claimChildren again: it does so when a link property of the object
    changes, so each one is set to its own value."""
    for obj in doc.Objects:
        kind = proxy_type(obj)
        if kind == "Metamold":
            obj.Features = list(obj.Features)
        elif kind == "MoldProject":
            obj.touch()
        obj.purgeTouched()


def attach_missing(doc):
    """View providers for those of our objects in ``doc`` that have none (a document built
    headless); then an isometric view of the whole mold. Returns how many were attached."""
    done = 0
    for obj in doc.Objects:
        kind = proxy_type(obj)
        vobj = getattr(obj, "ViewObject", None)
        # without a saved view provider FreeCAD gives the Proxy a placeholder (0)
        if kind in ICONS and vobj is not None and not isinstance(
                getattr(vobj, "Proxy", None), ViewProvider):
            attach(obj, kind)
            done += 1
    if done:
        _refresh_tree(doc)
        import FreeCADGui
        gdoc = FreeCADGui.getDocument(doc.Name)
        view = gdoc.activeView() if gdoc is not None else None
        if view is not None and hasattr(view, "viewIsometric"):
            view.viewIsometric()
            view.fitAll()
    return done
