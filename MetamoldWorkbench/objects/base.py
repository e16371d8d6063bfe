"""The base of every Metamold proxy (STYLE.md examples 2-4).

- ``Type`` tags the proxy; the CONTRACT's checker reads it.
- ``dumps``/``loads`` return plain JSON-able state, aliased to ``__getstate__``/``__setstate__``
  (FreeCAD 0.20 calls only the old names, 0.21.2+ only the new), so a document from someone
  else is data: restoring it runs nothing but these classes.
- ``ensure_properties`` adds properties idempotently, from ``__init__`` and from
  ``onDocumentRestored``, so older documents gain new properties.
"""
try:
    from PySide.QtCore import QT_TRANSLATE_NOOP
except ImportError:  # freecadcmd without PySide
    def QT_TRANSLATE_NOOP(context, text):
        return text


class BaseProxy:
    """A FeaturePython proxy with a Type tag and plain-JSON state."""

    Type = "Base"
    #: (type, name, group, description, default) for ensure_properties
    PROPERTIES = ()

    def __init__(self, obj):
        obj.Proxy = self
        self.Type = self.__class__.Type
        self.ensure_properties(obj)

    def ensure_properties(self, obj):
        for prop_type, name, group, doc, default in self.PROPERTIES:
            if name not in obj.PropertiesList:
                obj.addProperty(prop_type, name, group, QT_TRANSLATE_NOOP("App::Property", doc))
                if default is not None:
                    setattr(obj, name, default)

    def onDocumentRestored(self, obj):
        self.Type = self.__class__.Type
        self.ensure_properties(obj)

    def dumps(self):
        return {"Type": self.Type}

    def loads(self, state):
        if isinstance(state, dict) and isinstance(state.get("Type"), str):
            self.Type = state["Type"]
        else:
            self.Type = self.__class__.Type
        return None

    __getstate__ = dumps
    __setstate__ = loads

    def execute(self, obj):
        pass


def plain(v, digits):
    """A property's value as plain JSON, numbers rounded to ``digits``: a vector as [x, y, z],
    a quantity as its value in internal units (mm), a list element by element."""
    if isinstance(v, (list, tuple)):
        return [plain(x, digits) for x in v]
    if hasattr(v, "x"):
        return [round(v.x, digits), round(v.y, digits), round(v.z, digits)]
    if hasattr(v, "Value"):
        return round(float(v.Value), digits)
    if isinstance(v, float):
        return round(v, digits)
    return v


def proxy_type(obj):
    """The ``Type`` tag of an object's proxy ("" for objects that are not ours)."""
    return getattr(getattr(obj, "Proxy", None), "Type", "")


def find(doc, kind):
    """The objects of ``doc`` whose proxy Type is ``kind``, in document order."""
    return [o for o in doc.Objects if proxy_type(o) == kind]


def project_of(doc):
    """The document's MoldProject; ValueError with what to do when it has none."""
    projects = find(doc, "MoldProject")
    if not projects:
        raise ValueError(f"{doc.Label} has no MoldProject; open a document made by "
                         "'metamold design' or the Design command")
    return projects[0]
