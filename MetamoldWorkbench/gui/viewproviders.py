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

ICONS = {"MoldProject": "Metamold.svg", "Segmentation": "Metamold_ShowSegmentation.svg",
         "Metamold": "Metamold_Metamold.svg", "Vent": "Metamold_Vent.svg",
         "PourSpout": "Metamold_PourSpout.svg", "RegistrationKey": "Metamold_Key.svg",
         "SealingDam": "Metamold_Dam.svg", "PrintSplit": "Metamold_PrintSplit.svg",
         "ExplodedView": "Metamold_ExplodedView.svg"}
FEATURES = ("Vent", "PourSpout", "RegistrationKey", "SealingDam")
#: how see-through the model is drawn (percent)
MODEL_TRANSPARENCY = 0
#: ... and the metamolds around it
METAMOLD_TRANSPARENCY = 55
MODEL_RGB = (0.85, 0.85, 0.80)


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
        if self.kind == "Segmentation":
            return [obj.Model] if getattr(obj, "Model", None) is not None else []
        return []

    def dumps(self):
        return {"kind": self.kind}

    def loads(self, state):
        self.kind = state.get("kind", "") if isinstance(state, dict) else ""
        return None

    __getstate__ = dumps
    __setstate__ = loads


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
    if kind in FEATURES:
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
    if kind in FEATURES:
        vobj.Visibility = False
    if kind == "Segmentation":
        show_model(obj)


def show_model(seg):
    """The Segmentation's Model see-through and light, in the mold."""
    model = getattr(seg, "Model", None)
    vobj = getattr(model, "ViewObject", None)
    if vobj is None:
        return
    vobj.Visibility = True      # FreeCAD hides it when it opens a document without a view
    if hasattr(vobj, "Transparency"):
        vobj.Transparency = MODEL_TRANSPARENCY
    if hasattr(vobj, "ShapeColor"):
        vobj.ShapeColor = MODEL_RGB


def attach(obj, kind):
    """Our view provider and default look for ``obj`` (GUI up)."""
    vobj = obj.ViewObject
    if vobj is None:
        return
    ViewProvider(vobj, kind)
    style(obj)


def _refresh_tree(doc):
    """Make the tree ask claimChildren again: it does so when a link property of the object
    changes, so each one is set to its own value."""
    for obj in doc.Objects:
        kind = proxy_type(obj)
        if kind == "Metamold":
            obj.Features = list(obj.Features)
        elif kind == "Segmentation" and obj.Model is not None:
            obj.Model = obj.Model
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
