"""Toolbar commands (GUI only). Thin: each opens a transaction or starts the engine and
echoes the equivalent script line (STYLE.md example 5)."""
import os
import tempfile

import FreeCAD
import FreeCADGui
from PySide import QtCore, QtGui

from MetamoldWorkbench import client, paths

translate = FreeCAD.Qt.translate if hasattr(FreeCAD, "Qt") else (lambda ctx, txt: txt)
MESH_FILTER = "Meshes (*.stl *.obj *.off *.ply)"


class EngineJob(QtCore.QObject):
    """One engine process run without blocking the GUI.

    Progress comes from the client's reader thread into a list that a QTimer drains on the
    GUI thread (into ``progress(stage, fraction, message)`` and the optional dialog); Cancel
    ends the engine process. When it ends, ``done()`` runs on the GUI thread; any error
    (the engine's one-line message, or "cancelled") lands in ``error``; ``finished`` fires.
    """

    finished = QtCore.Signal(object)

    def __init__(self, args, dialog_text=None):
        super().__init__()
        self.events = []
        self.error = None
        self.progress = None
        self.run = client.EngineRun(args, on_progress=lambda s, f, m: self.events.append(
            (s, f, m)))
        self.dialog = None
        if dialog_text:
            self.dialog = QtGui.QProgressDialog(dialog_text, translate("Metamold", "Cancel"),
                                                0, 1000, FreeCADGui.getMainWindow())
            self.dialog.setWindowTitle(translate("Metamold", "Metamold"))
            self.dialog.setMinimumDuration(0)
            self.dialog.canceled.connect(self.cancel)
        self.timer = QtCore.QTimer()
        self.timer.setInterval(100)
        self.timer.timeout.connect(self._poll)

    def start(self):
        """Start the engine; when it cannot start (its environment missing or incomplete),
        ``error`` holds the one-line reason, the report view shows it, and ``finished``
        fires at once."""
        FreeCAD.Console.PrintMessage("metamold " + " ".join(self.run.args) + "\n")
        try:
            self.run.start()
        except (client.EngineError, OSError) as err:
            self.error = str(err)
            FreeCAD.Console.PrintError(f"Metamold: {err}\n")
            if self.dialog is not None:
                self.dialog.reset()
            self.finished.emit(self)
            return self
        self.timer.start()
        return self

    def cancel(self):
        self.run.cancel()

    def done(self):
        """Subclasses: use the engine's output (GUI thread)."""

    def _poll(self):
        while self.events:
            stage, frac, msg = self.events.pop(0)
            if self.dialog is not None:
                self.dialog.setLabelText(f"{stage}: {msg}")
                self.dialog.setValue(int(frac * 1000))
            if self.progress is not None:
                self.progress(stage, frac, msg)
        if self.run.running():
            return
        self.timer.stop()
        try:
            self.run.wait(timeout=5)
            self.done()
        except Exception as err:
            self.error = str(err)
            if self.error != "cancelled":
                FreeCAD.Console.PrintError(f"Metamold: {err}\n")
        if self.dialog is not None:
            self.dialog.reset()
        self.finished.emit(self)


class DesignJob(EngineJob):
    """`metamold design`; on success the result's mold.FCStd opens (``document``)."""

    def __init__(self, model, out, extra_args=(), show_dialog=True):
        super().__init__(["design", model, "-o", out] + list(extra_args),
                         translate("Metamold", "Designing the mold...") if show_dialog
                         else None)
        self.model, self.out = model, out
        self.document = None

    def done(self):
        self.document = FreeCAD.openDocument(os.path.join(self.out, "mold.FCStd"))


PIECE_COLORS = [(0.90, 0.30, 0.25), (0.25, 0.55, 0.90), (0.35, 0.75, 0.35),
                (0.95, 0.75, 0.20), (0.65, 0.40, 0.80), (0.30, 0.80, 0.80)]


def _doc_with(kind):
    """The active document when it holds an object of this Type, else None."""
    doc = FreeCAD.ActiveDocument
    if doc is None:
        return None
    from MetamoldWorkbench.rebuild import find
    return doc if find(doc, kind) else None


class DesignPanel:
    """Task panel of the Design command: the model, the main parameters, a progress bar fed
    by the engine's progress stream, Cancel, and the engine's one-line error."""

    def __init__(self, model=""):
        self.job = None
        self.last_progress = None
        self.form = QtGui.QWidget()
        self.form.setWindowTitle(translate("Metamold", "Design mold"))
        lay = QtGui.QFormLayout(self.form)
        self.model = QtGui.QLineEdit(model)
        browse = QtGui.QPushButton(translate("Metamold", "Browse..."))
        browse.clicked.connect(self._browse)
        row = QtGui.QHBoxLayout()
        row.addWidget(self.model)
        row.addWidget(browse)
        lay.addRow(translate("Metamold", "Model"), row)
        self.size = self._spin(lay, translate("Metamold", "Longest side (mm, 0: file units)"),
                               0, 5000, 0, double=True)
        from MetamoldWorkbench.gui import preferences as pref
        self.directions = self._spin(lay, translate("Metamold", "Candidate directions"), 6,
                                     10000, pref.get("Directions"))
        self.pieces = self._spin(lay, translate("Metamold", "Max pieces"), 2, 8,
                                 pref.get("MaxPieces"))
        self.faces = self._spin(lay, translate("Metamold", "Resolution (faces)"), 500, 500000,
                                pref.get("Faces"))
        self.clearance = self._spin(lay, translate("Metamold", "Clearance (mm)"), 1, 200,
                                    pref.get("Clearance"), double=True)
        self.bed, self.device = pref.bed(), pref.get("Device")
        self.fixed = QtGui.QLineEdit()
        self.fixed.setPlaceholderText("x,y,z")
        lay.addRow(translate("Metamold", "Fixed direction"), self.fixed)
        self.forbid = QtGui.QLineEdit()
        self.forbid.setPlaceholderText("x,y,z:degrees")
        lay.addRow(translate("Metamold", "Forbidden cone"), self.forbid)
        self.stage = QtGui.QLabel(translate("Metamold", "Ready"))
        self.bar = QtGui.QProgressBar()
        self.bar.setRange(0, 1000)
        self.error = QtGui.QLabel("")
        self.error.setWordWrap(True)
        self.error.setStyleSheet("color: #b00")
        lay.addRow(self.stage)
        lay.addRow(self.bar)
        lay.addRow(self.error)

    def _spin(self, lay, label, lo, hi, value, double=False):
        w = QtGui.QDoubleSpinBox() if double else QtGui.QSpinBox()
        w.setRange(lo, hi)
        w.setValue(value)
        lay.addRow(label, w)
        return w

    def _browse(self):
        path, _ = QtGui.QFileDialog.getOpenFileName(self.form, translate("Metamold",
                                                                         "Model to mold"),
                                                    "", MESH_FILTER)
        if path:
            self.model.setText(path)

    def arguments(self):
        args = ["--directions", str(self.directions.value()), "--max-pieces",
                str(self.pieces.value()), "--faces", str(self.faces.value()), "--clearance",
                repr(float(self.clearance.value()))]
        if self.size.value() > 0:
            args += ["--size", repr(float(self.size.value()))]
        # NAME=VALUE: a value starting with "-" would read as an option
        if self.fixed.text().strip():
            args.append(f"--fixed-direction={self.fixed.text().strip()}")
        if self.forbid.text().strip():
            args.append(f"--forbid-cone={self.forbid.text().strip()}")
        if self.bed:
            args += ["--bed", ",".join(f"{v:g}" for v in self.bed)]
        if self.device:
            args += ["--device", self.device]
        return args

    def getStandardButtons(self):
        buttons = QtGui.QDialogButtonBox.Ok | QtGui.QDialogButtonBox.Cancel
        try:
            return int(buttons)         # PySide2 (FreeCAD 0.20, 1.0 on Qt 5)
        except TypeError:
            return buttons.value        # PySide6: an enum.Flag, which int() refuses

    def accept(self, extra=()):
        """Start the engine (the panel stays open and shows its progress)."""
        if self.job is not None and self.job.run.running():
            return False
        model = self.model.text().strip()
        if not os.path.isfile(model):
            self.error.setText(translate("Metamold", "Choose a mesh file first."))
            return False
        self.error.setText("")
        out = os.path.join(tempfile.mkdtemp(prefix="metamold-"), "mold")
        self.job = DesignJob(model, out, self.arguments() + list(extra), show_dialog=False)
        self.job.progress = self._progress
        self.job.finished.connect(self._finished)
        self.job.start()
        return False

    def _progress(self, stage, fraction, message):
        self.last_progress = (stage, fraction)
        self.stage.setText(f"{stage}: {message}")
        self.bar.setValue(int(fraction * 1000))

    def _finished(self, job):
        if job.error:
            self.stage.setText(translate("Metamold", "Stopped"))
            if job.error != "cancelled":
                self.error.setText(job.error)
            return
        self.stage.setText(translate("Metamold", "Done"))
        self.bar.setValue(1000)
        self.last_progress = ("done", 1.0)
        _report_print_fit(job.document)
        FreeCADGui.Control.closeDialog()

    def reject(self):
        if self.job is not None and self.job.run.running():
            self.job.cancel()
            return False
        FreeCADGui.Control.closeDialog()
        return True


def _report_print_fit(doc):
    """Say in the report view which printed parts had to be turned or split for the bed."""
    import json
    from MetamoldWorkbench.rebuild import find
    projects = find(doc, "MoldProject") if doc else []
    if not projects or not projects[0].Result:
        return
    plan = json.loads(projects[0].Result).get("print")
    for part in (plan or {}).get("parts", []):
        if part["cuts"]:
            FreeCAD.Console.PrintWarning(
                f"Metamold: {part['part']} does not fit the printer's bed: split into "
                f"{len(part['files'])} parts with {part['dowels']} dowels (print/)\n")


def model_from_object(obj, folder):
    """A Mesh or Part object of the document written as an STL for the engine (Part shapes
    are tessellated within 0.05 mm); returns the path."""
    import Mesh
    path = os.path.join(folder, f"{obj.Name}.stl")
    if hasattr(obj, "Mesh"):
        mesh = obj.Mesh.copy()
    elif hasattr(obj, "Shape") and not obj.Shape.isNull():
        import MeshPart
        mesh = MeshPart.meshFromShape(Shape=obj.Shape, LinearDeflection=0.05,
                                      AngularDeflection=0.2618, Relative=False)
    else:
        raise ValueError(f"{obj.Label} is neither a mesh nor a solid")
    mesh.write(path)
    return path


def import_model(path, doc=None):
    """A mesh file into the document as a Mesh feature (the Import model command)."""
    import Mesh
    doc = doc or FreeCAD.ActiveDocument or FreeCAD.newDocument("Model")
    obj = doc.addObject("Mesh::Feature", os.path.splitext(os.path.basename(path))[0]
                        .replace("-", "_").replace(" ", "_") or "Model")
    obj.Mesh = Mesh.Mesh(path)
    doc.recompute()
    return obj


_LAST_PANEL = []   # the Design command's open panel (for scripts and tests)


class CommandImportModel:
    """Bring a mesh file into the document, to look at it before designing its mold."""

    def GetResources(self):
        return {"Pixmap": paths.icon("Metamold_Import.svg"),
                "MenuText": QtCore.QT_TRANSLATE_NOOP("Metamold_Import", "Import model..."),
                "ToolTip": QtCore.QT_TRANSLATE_NOOP(
                    "Metamold_Import", "Load an STL, OBJ, OFF or PLY mesh into the document; "
                    "select it and Design mold uses it")}

    def IsActive(self):
        return True

    def Activated(self):
        path, _ = QtGui.QFileDialog.getOpenFileName(FreeCADGui.getMainWindow(),
                                                    translate("Metamold", "Model to mold"),
                                                    "", MESH_FILTER)
        if path:
            import_model(path)
            FreeCADGui.SendMsgToActiveView("ViewFit")


class CommandDesignMold:
    """Design the mold of a mesh through the Design task panel."""

    def GetResources(self):
        return {"Pixmap": paths.icon("Metamold_Design.svg"),
                "MenuText": QtCore.QT_TRANSLATE_NOOP("Metamold_Design", "Design mold..."),
                "ToolTip": QtCore.QT_TRANSLATE_NOOP(
                    "Metamold_Design", "Segment a mesh into moldable pieces and build the "
                    "silicone pieces and 3D-printed metamolds")}

    def IsActive(self):
        return not FreeCADGui.Control.activeDialog()

    def Activated(self):
        model = ""
        sel = FreeCADGui.Selection.getSelection()
        if sel and (hasattr(sel[0], "Mesh") or hasattr(sel[0], "Shape")):
            try:
                model = model_from_object(sel[0], tempfile.mkdtemp(prefix="metamold-model-"))
            except Exception as exc:
                FreeCAD.Console.PrintError(f"Metamold: {exc}\n")
        self.panel = DesignPanel(model)
        _LAST_PANEL[:] = [self.panel]
        FreeCADGui.Control.showDialog(self.panel)


def face_graph(mesh):
    """(centroids (n, 3), edge-adjacent face pairs (p, 2)) of a FreeCAD mesh, for
    core.brush.stroke_faces (the engine grows painted strokes with the same code)."""
    import numpy as np
    from MetamoldWorkbench.core.brush import face_pairs
    pts, facets = mesh.Topology
    P = np.array([(p.x, p.y, p.z) for p in pts], np.float64)
    F = np.array(facets, np.int64).reshape(-1, 3)
    return P[F].mean(axis=1), face_pairs(F)


def painted_labels(seg, project):
    """Labels per face of the segmentation mesh with the project's painting applied, and
    the directions: the pieces' then any painted new ones (they get new labels)."""
    import json
    import Mesh
    from MetamoldWorkbench.core.brush import stroke_faces
    labels = list(seg.Labels)
    dirs = [FreeCAD.Vector(d) for d in seg.Directions]
    strokes = json.loads(project.Painted) if project is not None and project.Painted else []
    if strokes:
        C, pairs = face_graph(Mesh.Mesh(seg.SegmentationMesh))
        for st in strokes:
            u = FreeCAD.Vector(*st["direction"])
            u.normalize()
            lab = next((i for i, d in enumerate(dirs) if d.getAngle(u) < 0.02), None)
            if lab is None:
                dirs.append(u)
                lab = len(dirs) - 1
            for q in st["points"]:
                for f in stroke_faces(C, pairs, q, float(st.get("radius", 0.0))).tolist():
                    labels[f] = lab
    return labels, dirs


def show_segmentation(doc):
    """A mesh of the segmentation coloured by piece and an arrow per extraction direction
    (the paper's Fig. 14), painting (Paint piece) included; returns (mesh, arrows)."""
    import Mesh
    import Part
    from MetamoldWorkbench.rebuild import find
    seg = find(doc, "Segmentation")[0]
    projects = find(doc, "MoldProject")
    mesh = Mesh.Mesh(seg.SegmentationMesh)
    labels, directions = painted_labels(seg, projects[0] if projects else None)
    if mesh.CountFacets != len(labels):
        raise ValueError(f"{seg.Label}: {len(labels)} labels for {mesh.CountFacets} faces")
    for obj in [o for o in doc.Objects if o.Name.startswith(("SegmentationView",
                                                             "DirectionArrows"))]:
        doc.removeObject(obj.Name)
    for i in range(len(directions)):
        mesh.addSegment([f for f, lab in enumerate(labels) if lab == i])
    view = doc.addObject("Mesh::Feature", "SegmentationView")
    view.Mesh = mesh
    bb = mesh.BoundBox
    c, r = bb.Center, 0.75 * bb.DiagonalLength
    arrows = []
    for d in directions:
        d = FreeCAD.Vector(d)
        d.normalize()
        shaft = Part.makeCylinder(0.01 * r, 0.8 * r, c, d)
        head = Part.makeCone(0.04 * r, 0.0, 0.2 * r, c + d * (0.8 * r), d)
        arrows.append(shaft.fuse(head))
    arrow_obj = doc.addObject("Part::Feature", "DirectionArrows")
    arrow_obj.Shape = Part.makeCompound(arrows)
    doc.recompute()
    if FreeCAD.GuiUp:
        colors = [PIECE_COLORS[i % len(PIECE_COLORS)] for i in range(len(directions))]
        vo = view.ViewObject
        if hasattr(vo, "highlightSegments"):
            vo.highlightSegments(colors)
        face_colors = []
        for i, a in enumerate(arrows):
            face_colors += [colors[i]] * len(a.Faces)
        arrow_obj.ViewObject.DiffuseColor = face_colors
        for o in doc.Objects:
            if o not in (view, arrow_obj) and hasattr(o, "ViewObject") and o.ViewObject:
                o.ViewObject.Visibility = False
    return view, arrow_obj


def paint_piece(doc, points, direction, radius):
    """Assign the faces under brush strokes at ``points`` (radius mm) to the piece pulled
    along ``direction`` (one of the pieces' or a new one); Re-solve then keeps them there.
    ``direction`` None clears all painting. The segmentation view shows the result."""
    import json
    from MetamoldWorkbench.rebuild import project_of
    project = project_of(doc)
    strokes = json.loads(project.Painted) if project.Painted else []
    if direction is None:
        strokes = []
    else:
        u = FreeCAD.Vector(*direction)
        u.normalize()
        strokes.append({"direction": [u.x, u.y, u.z], "radius": float(radius),
                        "points": [[float(p[0]), float(p[1]), float(p[2])] for p in points]})
    project.Painted = json.dumps(strokes) if strokes else ""
    doc.recompute()
    return show_segmentation(doc)


class CommandShowSegmentation:
    """Show the segmentation coloured by piece, with its extraction directions (Fig. 14)."""

    def GetResources(self):
        return {"Pixmap": paths.icon("Metamold_ShowSegmentation.svg"),
                "MenuText": QtCore.QT_TRANSLATE_NOOP("Metamold_ShowSegmentation",
                                                     "Show segmentation"),
                "ToolTip": QtCore.QT_TRANSLATE_NOOP(
                    "Metamold_ShowSegmentation", "Colour the model by mold piece and draw "
                    "each piece's extraction direction")}

    def IsActive(self):
        return _doc_with("Segmentation") is not None

    def Activated(self):
        doc = _doc_with("Segmentation")
        FreeCAD.Console.PrintMessage("from MetamoldWorkbench.gui import commands; "
                                     "commands.show_segmentation(App.ActiveDocument)\n")
        try:
            show_segmentation(doc)
            FreeCADGui.SendMsgToActiveView("ViewFit")
        except Exception as exc:
            FreeCAD.Console.PrintError(f"Metamold: {exc}\n")


def _picked_points_on(names):
    """Points picked (Ctrl+click for several) on objects whose Name starts with ``names``;
    a facet selected without a point gives its centroid."""
    pts = []
    for sel in FreeCADGui.Selection.getSelectionEx():
        if not sel.Object.Name.startswith(names):
            continue
        picked = list(sel.PickedPoints)
        if picked:
            pts += [FreeCAD.Vector(p) for p in picked]
            continue
        for sub in sel.SubElementNames:
            if sub.startswith("Facet") and sub[5:].isdigit() and hasattr(sel.Object, "Mesh"):
                f = sel.Object.Mesh.Facets[int(sub[5:])]
                pts.append(sum((FreeCAD.Vector(*q) for q in f.Points), FreeCAD.Vector()) / 3)
    return pts


def _toward_viewer():
    """The unit direction from the model toward the viewer of the active 3D view."""
    try:
        d = FreeCADGui.ActiveDocument.ActiveView.getViewDirection()
    except Exception:
        return None
    d = FreeCAD.Vector(-d.x, -d.y, -d.z)
    if d.Length == 0:
        return None
    d.normalize()
    return d


class CommandPaintPiece:
    """Assign the faces under picked points to a piece before a Re-solve."""

    def GetResources(self):
        return {"Pixmap": paths.icon("Metamold_PaintPiece.svg"),
                "MenuText": QtCore.QT_TRANSLATE_NOOP("Metamold_PaintPiece", "Paint piece..."),
                "ToolTip": QtCore.QT_TRANSLATE_NOOP(
                    "Metamold_PaintPiece", "Assign the faces around the points picked on the "
                    "segmentation view (Ctrl+click for several) to a piece, or to a new piece "
                    "pulled toward you; Re-solve keeps them there")}

    def IsActive(self):
        return _doc_with("Segmentation") is not None

    def Activated(self):
        from MetamoldWorkbench.rebuild import find
        doc = _doc_with("Segmentation")
        seg = find(doc, "Segmentation")[0]
        points = _picked_points_on(("SegmentationView",))
        win = FreeCADGui.getMainWindow()
        items = [translate("Metamold", "Piece {0} (pulled along {1:.2f}, {2:.2f}, {3:.2f})")
                 .format(i + 1, d.x, d.y, d.z) for i, d in enumerate(seg.Directions)]
        new_piece = translate("Metamold", "A new piece pulled toward the viewer")
        clear = translate("Metamold", "Clear all painting")
        item, ok = QtGui.QInputDialog.getItem(win, translate("Metamold", "Paint piece"),
                                              translate("Metamold", "Faces go to"),
                                              items + [new_piece, clear], 0, False)
        if not ok:
            return
        if item == clear:
            FreeCAD.Console.PrintMessage("commands.paint_piece(App.ActiveDocument, [], None, 0)\n")
            paint_piece(doc, [], None, 0.0)
            return
        if not points:
            FreeCAD.Console.PrintError("Metamold: pick points on the segmentation view first "
                                       "(Show segmentation, then Ctrl+click)\n")
            return
        d = _toward_viewer() if item == new_piece else seg.Directions[items.index(item)]
        if d is None:
            FreeCAD.Console.PrintError("Metamold: no 3D view to take the direction from\n")
            return
        radius, ok = QtGui.QInputDialog.getDouble(
            win, translate("Metamold", "Paint piece"),
            translate("Metamold", "Brush radius (mm)"), 5.0, 0.0, 1e4, 1)
        if not ok:
            return
        FreeCAD.Console.PrintMessage(
            "commands.paint_piece(App.ActiveDocument, [%s], (%.4f, %.4f, %.4f), %g)\n"
            % (", ".join(f"({p.x:.3f}, {p.y:.3f}, {p.z:.3f})" for p in points),
               d.x, d.y, d.z, radius))
        try:
            paint_piece(doc, points, (d.x, d.y, d.z), radius)
        except Exception as exc:
            FreeCAD.Console.PrintError(f"Metamold: {exc}\n")


class RebuildJob(EngineJob):
    """`rebuild` without blocking the GUI: the engine for the stale stages, then the objects
    replaced on the GUI thread (rebuild.apply_result); a failure sets LastError."""

    def __init__(self, doc, work=None, dialog_text=None):
        from MetamoldWorkbench import rebuild
        self.doc = doc
        self.tmp = tempfile.mkdtemp(prefix="metamold-rebuild-")
        self.out = os.path.join(self.tmp, "out")
        self.project = rebuild.project_of(doc)
        super().__init__(rebuild.engine_args(self.project, self.out, work), dialog_text)
        self.finished.connect(self._cleanup)

    def done(self):
        from MetamoldWorkbench import rebuild
        rebuild.apply_result(self.doc, self.out)

    def _cleanup(self, job):
        import shutil
        if self.error and self.error != "cancelled":
            self.project.LastError = self.error
        shutil.rmtree(self.tmp, ignore_errors=True)


class CommandRebuild:
    """Re-run the engine's stale stages after a MoldProject parameter changed."""

    def GetResources(self):
        return {"Pixmap": paths.icon("Metamold_Rebuild.svg"),
                "MenuText": QtCore.QT_TRANSLATE_NOOP("Metamold_Rebuild", "Re-solve"),
                "ToolTip": QtCore.QT_TRANSLATE_NOOP(
                    "Metamold_Rebuild", "Run the engine again for the stages that a changed "
                    "parameter made stale, and replace the mold")}

    def IsActive(self):
        return _doc_with("MoldProject") is not None

    def Activated(self):
        try:
            self.job = RebuildJob(_doc_with("MoldProject"),
                                  dialog_text=translate("Metamold", "Re-solving...")).start()
        except Exception as err:    # e.g. the project's model file is gone
            FreeCAD.Console.PrintError(f"Metamold: {err}\n")


class FieldsJob(EngineJob):
    """`metamold fields` for one direction; on success ``pictures`` holds moldability.png
    (Fig. 4, with its colour bar), visibility.png and tubeness.png, and moldability.png
    opens in an image view."""

    def __init__(self, project, direction, work=None, open_view=True):
        self.tmp = tempfile.mkdtemp(prefix="metamold-fields-")
        d = ",".join(repr(float(c)) for c in direction)
        args = ["fields", project.SourceMesh, "-o", self.tmp, f"--direction={d}",
                "--faces", str(project.Faces), "--directions", str(project.Directions)]
        if float(project.Size) > 0:
            args += ["--size", repr(float(project.Size))]
        if work:
            args += ["--work", work]
        super().__init__(args)
        self.pictures, self.open_view = {}, open_view

    def done(self):
        self.pictures = {n: os.path.join(self.tmp, f"{n}.png")
                         for n in ("moldability", "visibility", "tubeness")}
        if self.open_view:
            path = self.pictures["moldability"]
            try:
                import ImageGui         # FreeCAD 0.20's Image module
            except ImportError:         # 0.21 and 1.x: the image viewer moved into the core
                QtGui.QDesktopServices.openUrl(QtCore.QUrl.fromLocalFile(path))
            else:
                ImageGui.open(path)


class CommandShowMoldability:
    """The moldability field of a chosen direction as a colour map with its legend (Fig. 4)."""

    def GetResources(self):
        return {"Pixmap": paths.icon("Metamold_ShowMoldability.svg"),
                "MenuText": QtCore.QT_TRANSLATE_NOOP("Metamold_ShowMoldability",
                                                     "Show moldability..."),
                "ToolTip": QtCore.QT_TRANSLATE_NOOP(
                    "Metamold_ShowMoldability", "Colour the model by how moldable each part "
                    "is from a direction you choose (default: the first piece's)")}

    def IsActive(self):
        return _doc_with("MoldProject") is not None

    def Activated(self):
        from MetamoldWorkbench.rebuild import find, project_of
        doc = _doc_with("MoldProject")
        segs = find(doc, "Segmentation")
        choices = [f"{d.x:.3f},{d.y:.3f},{d.z:.3f}  " + translate("Metamold", "piece {0}")
                   .format(i + 1) for i, d in enumerate(segs[0].Directions if segs else [])]
        view = _toward_viewer()
        if view is not None:       # orbit the view to pick a direction
            choices.append(f"{view.x:.3f},{view.y:.3f},{view.z:.3f}  " +
                           translate("Metamold", "toward the viewer"))
        text, ok = QtGui.QInputDialog.getItem(
            FreeCADGui.getMainWindow(), translate("Metamold", "Show moldability"),
            translate("Metamold", "Direction x,y,z (choose or type)"),
            choices or ["0,0,1"], 0, True)
        if not ok:
            return
        try:
            d = [float(c) for c in text.split()[0].split(",")]
            assert len(d) == 3 and any(d)
        except (ValueError, AssertionError, IndexError):
            FreeCAD.Console.PrintError("Metamold: give the direction as x,y,z\n")
            return
        try:
            self.job = FieldsJob(project_of(doc), d).start()
        except Exception as err:
            FreeCAD.Console.PrintError(f"Metamold: {err}\n")


def _picked_point_on_metamold():
    """(Metamold, FreeCAD.Vector) of the point picked on a Metamold, or (None, None)."""
    mm, pts = _picked_points_on_metamold()
    return (mm, pts[0]) if mm is not None else (None, None)


def add_feature_at(metamold, point, kind):
    """A Vent (along the resin pour direction, out past the metamold) or a RegistrationKey
    peg at ``point``, with the project's default sizes; returns the new feature."""
    import json
    from MetamoldWorkbench import make
    from MetamoldWorkbench.rebuild import find
    doc = metamold.Document
    project = find(doc, "MoldProject")
    result = json.loads(project[0].Result) if project and project[0].Result else {}
    if kind == "Vent":
        axis = FreeCAD.Vector(*result.get("resin_pour_direction", (0.0, 0.0, 1.0)))
        axis.normalize()
        bb = metamold.Shape.BoundBox
        length = max(abs((FreeCAD.Vector(x, y, z) - point).dot(axis))
                     for x in (bb.XMin, bb.XMax) for y in (bb.YMin, bb.YMax)
                     for z in (bb.ZMin, bb.ZMax)) + 5.0
        d = float(project[0].VentDiameter) if project else 3.0
        obj = make.make_vent(metamold, point, axis, d, length, 1.0)
    else:
        obj = make.make_registration_key(metamold, point, 6.0, "Add")
    doc.recompute()
    return obj


def _picked_points_on_metamold():
    """(Metamold, [FreeCAD.Vector]) of the points picked on one Metamold, or (None, [])."""
    from MetamoldWorkbench.rebuild import proxy_type
    for sel in FreeCADGui.Selection.getSelectionEx():
        if proxy_type(sel.Object) == "Metamold" and sel.PickedPoints:
            return sel.Object, [FreeCAD.Vector(p) for p in sel.PickedPoints]
    return None, []


def add_dam_through(metamold, points, width=None, touch_mm=1.0):
    """A sealing dam along the closed loop through ``points`` (picked on the metamold's
    parting face, in order): a ridge ("Add") on ``metamold`` and the matching groove
    ("Subtract") on every other Metamold that all the points touch (within ``touch_mm``),
    so the two still fit together. ``width`` defaults to the mold's dams'. Returns them."""
    from MetamoldWorkbench import make
    from MetamoldWorkbench.rebuild import find
    if len(points) < 3:
        raise ValueError("a dam needs at least 3 points for its loop")
    doc = metamold.Document
    dams = find(doc, "SealingDam")
    width = float(width or (dams[0].Width if dams else 3.0))
    pts = [FreeCAD.Vector(p) for p in points]
    made = [make.make_sealing_dam(metamold, pts, width, "Add")]
    for other in find(doc, "Metamold"):
        if other is not metamold and all(other.Shape.isInside(p, touch_mm, True) for p in pts):
            made.append(make.make_sealing_dam(other, pts, width, "Subtract"))
    doc.recompute()
    return made


class CommandAddDam:
    """A sealing dam through points picked on a metamold's parting face."""

    def GetResources(self):
        return {"Pixmap": paths.icon("Metamold_AddDam.svg"),
                "MenuText": QtCore.QT_TRANSLATE_NOOP("Metamold_AddDam", "Add dam"),
                "ToolTip": QtCore.QT_TRANSLATE_NOOP(
                    "Metamold_AddDam", "Add a sealing dam along the loop through the points "
                    "picked (Ctrl+click, in order, 3 or more) on a metamold's parting face: "
                    "a ridge there and the groove on the metamold it meets")}

    def IsActive(self):
        return len(_picked_points_on_metamold()[1]) >= 3

    def Activated(self):
        mm, pts = _picked_points_on_metamold()
        if mm is None or len(pts) < 3:
            FreeCAD.Console.PrintError("Metamold: pick 3 or more points on a Metamold's "
                                       "parting face first (Ctrl+click)\n")
            return
        FreeCAD.Console.PrintMessage(
            f"commands.add_dam_through(App.ActiveDocument.{mm.Name}, ["
            + ", ".join(f"App.Vector({p.x:.3f}, {p.y:.3f}, {p.z:.3f})" for p in pts) + "])\n")
        try:
            add_dam_through(mm, pts)
        except Exception as exc:
            FreeCAD.Console.PrintError(f"Metamold: {exc}\n")


class _CommandAddAtPoint:
    KIND = None

    def IsActive(self):
        return _picked_point_on_metamold()[0] is not None

    def Activated(self):
        mm, p = _picked_point_on_metamold()
        if mm is None:
            FreeCAD.Console.PrintError("Metamold: pick a point on a Metamold first\n")
            return
        FreeCAD.Console.PrintMessage(
            f"commands.add_feature_at(App.ActiveDocument.{mm.Name}, "
            f"App.Vector({p.x:.3f}, {p.y:.3f}, {p.z:.3f}), '{self.KIND}')\n")
        add_feature_at(mm, p, self.KIND)


class CommandAddVent(_CommandAddAtPoint):
    """An air vent at the point picked on a metamold, along the resin pour direction."""

    KIND = "Vent"

    def GetResources(self):
        return {"Pixmap": paths.icon("Metamold_AddVent.svg"),
                "MenuText": QtCore.QT_TRANSLATE_NOOP("Metamold_AddVent", "Add vent"),
                "ToolTip": QtCore.QT_TRANSLATE_NOOP(
                    "Metamold_AddVent", "Add an air vent at the point picked on a metamold")}


class CommandAddKey(_CommandAddAtPoint):
    """A registration peg at the point picked on a metamold's parting surface."""

    KIND = "RegistrationKey"

    def GetResources(self):
        return {"Pixmap": paths.icon("Metamold_AddKey.svg"),
                "MenuText": QtCore.QT_TRANSLATE_NOOP("Metamold_AddKey", "Add key"),
                "ToolTip": QtCore.QT_TRANSLATE_NOOP(
                    "Metamold_AddKey", "Add a registration key at the point picked on a "
                    "metamold's parting surface")}


class CommandExport:
    """Export every Metamold (and split part) as STEP, STL or 3MF into a folder."""

    def GetResources(self):
        return {"Pixmap": paths.icon("Metamold_Export.svg"),
                "MenuText": QtCore.QT_TRANSLATE_NOOP("Metamold_Export", "Export..."),
                "ToolTip": QtCore.QT_TRANSLATE_NOOP(
                    "Metamold_Export", "One STEP, STL or 3MF file per printable part, in mm")}

    def IsActive(self):
        return _doc_with("Metamold") is not None

    def Activated(self):
        from MetamoldWorkbench import rebuild
        doc = _doc_with("Metamold")
        win = FreeCADGui.getMainWindow()
        fmt, ok = QtGui.QInputDialog.getItem(win, translate("Metamold", "Export"),
                                             translate("Metamold", "Format"),
                                             ["step", "stl", "3mf"], 0, False)
        if not ok:
            return
        folder = QtGui.QFileDialog.getExistingDirectory(win, translate("Metamold",
                                                                       "Export folder"))
        if not folder:
            return
        try:
            for path in rebuild.export(doc, folder, fmt):
                FreeCAD.Console.PrintMessage(f"Metamold: wrote {path}\n")
        except Exception as exc:
            FreeCAD.Console.PrintError(f"Metamold: {exc}\n")


class CommandExplodedView:
    """The exploded assembly (Fig. 2) in the 3D view, or back to the assembled mold."""

    def GetResources(self):
        return {"Pixmap": paths.icon("Metamold_ExplodedView.svg"),
                "MenuText": QtCore.QT_TRANSLATE_NOOP("Metamold_ExplodedView", "Exploded view"),
                "ToolTip": QtCore.QT_TRANSLATE_NOOP(
                    "Metamold_ExplodedView", "Move the metamolds, walls and silicone pieces "
                    "off the model along their directions (again: back together); its "
                    "Distance property spreads them")}

    def IsActive(self):
        return _doc_with("Metamold") is not None

    def Activated(self):
        from MetamoldWorkbench import make, rebuild
        doc = _doc_with("Metamold")
        try:
            if rebuild.find(doc, "ExplodedView"):
                FreeCAD.Console.PrintMessage("rebuild.remove_exploded_views(App.ActiveDocument)\n")
                rebuild.remove_exploded_views(doc)
                for o in doc.Objects:
                    if o.ViewObject is not None:
                        o.ViewObject.Visibility = rebuild.proxy_type(o) == "Metamold"
            else:
                FreeCAD.Console.PrintMessage("make.make_exploded_view(App.ActiveDocument)\n")
                make.make_exploded_view(doc)
            FreeCADGui.SendMsgToActiveView("ViewFit")
        except Exception as exc:
            FreeCAD.Console.PrintError(f"Metamold: {exc}\n")


def write_casting_sheet(doc, folder):
    """casting_sheet.html (core.sheet) from the project's Result into ``folder``."""
    import json
    from MetamoldWorkbench.core.sheet import write_casting_sheet as write
    from MetamoldWorkbench.rebuild import project_of
    project = project_of(doc)
    if not project.Result:
        raise ValueError("the project has no result yet; design or re-solve it first")
    return write(folder, json.loads(project.Result))


class CommandCastingSheet:
    """The casting sheet of the active mold: volumes, grams, pour order, print list."""

    def GetResources(self):
        return {"Pixmap": paths.icon("Metamold_CastingSheet.svg"),
                "MenuText": QtCore.QT_TRANSLATE_NOOP("Metamold_CastingSheet",
                                                     "Casting sheet"),
                "ToolTip": QtCore.QT_TRANSLATE_NOOP(
                    "Metamold_CastingSheet", "A page with the silicone and resin to weigh "
                    "out, the pour order and the print list")}

    def IsActive(self):
        return _doc_with("MoldProject") is not None

    def Activated(self):
        doc = _doc_with("MoldProject")
        folder = os.path.dirname(doc.FileName) if doc.FileName else tempfile.mkdtemp()
        try:
            path = write_casting_sheet(doc, folder)
            QtGui.QDesktopServices.openUrl(QtCore.QUrl.fromLocalFile(path))
            FreeCAD.Console.PrintMessage(f"Metamold: wrote {path}\n")
        except Exception as exc:
            FreeCAD.Console.PrintError(f"Metamold: {exc}\n")


def register():
    cmds = [("Metamold_Import", CommandImportModel()),
            ("Metamold_Design", CommandDesignMold()),
            ("Metamold_ShowSegmentation", CommandShowSegmentation()),
            ("Metamold_ShowMoldability", CommandShowMoldability()),
            ("Metamold_PaintPiece", CommandPaintPiece()),
            ("Metamold_Rebuild", CommandRebuild()),
            ("Metamold_AddVent", CommandAddVent()),
            ("Metamold_AddKey", CommandAddKey()),
            ("Metamold_AddDam", CommandAddDam()),
            ("Metamold_ExplodedView", CommandExplodedView()),
            ("Metamold_Export", CommandExport()),
            ("Metamold_CastingSheet", CommandCastingSheet())]
    for name, cmd in cmds:
        FreeCADGui.addCommand(name, cmd)
    return [name for name, _ in cmds]
