"""View providers: icons and colours per object type (GUI only)."""
from MetamoldWorkbench import paths

ICONS = {"MoldProject": "Metamold.svg", "Segmentation": "Metamold.svg",
         "Metamold": "Metamold.svg", "Vent": "Metamold.svg", "PourSpout": "Metamold.svg",
         "RegistrationKey": "Metamold.svg", "SealingDam": "Metamold.svg"}
COLORS = {"Metamold": (0.80, 0.25, 0.20), "Vent": (0.20, 0.40, 0.85),
          "PourSpout": (0.20, 0.40, 0.85), "RegistrationKey": (0.9, 0.8, 0.2),
          "SealingDam": (0.9, 0.8, 0.2)}


class ViewProvider:
    def __init__(self, vobj, kind):
        vobj.Proxy = self
        self.kind = kind

    def getIcon(self):
        return paths.icon(ICONS.get(self.kind, "Metamold.svg"))

    def attach(self, vobj):
        self.Object = vobj.Object

    def dumps(self):
        return {"kind": self.kind}

    def loads(self, state):
        self.kind = state.get("kind", "") if isinstance(state, dict) else ""
        return None

    __getstate__ = dumps
    __setstate__ = loads


def attach(obj, kind):
    vobj = obj.ViewObject
    if vobj is None:
        return
    ViewProvider(vobj, kind)
    if kind in COLORS and hasattr(vobj, "ShapeColor"):
        vobj.ShapeColor = COLORS[kind]
    if kind in ("Vent", "PourSpout", "RegistrationKey", "SealingDam"):
        vobj.Visibility = False
