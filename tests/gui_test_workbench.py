"""The workbench in the FreeCAD GUI (run under Xvfb by `make test-gui`)."""
import os
import unittest

import FreeCAD
import FreeCADGui

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ARTIFACTS = os.path.join(ROOT, "test-artifacts")
TEST_WORK = os.path.join(ROOT, ".test-work")      # tests/test_models.py's stage cache
BUNNY = os.path.join(os.path.dirname(ROOT), "shared", "models", "bunny.off")


def window_shot(path):
    """The whole main window (tree, property view, panels) with the 3D view drawn in: the
    window's grab() leaves the 3D view blank under Xvfb, so the view's own image is painted
    over it (STYLE.md)."""
    import tempfile
    import time
    from PySide import QtCore, QtGui
    for _ in range(25):      # the property view and the tree update on timers
        QtGui.QApplication.processEvents()
        time.sleep(0.02)
    mw = FreeCADGui.getMainWindow()
    docks = [d for d in mw.findChildren(QtGui.QDockWidget) if d.isVisible()
             and mw.dockWidgetArea(d) == QtCore.Qt.LeftDockWidgetArea]
    if docks:       # Xvfb's default leaves the combo view too narrow to read
        mw.resizeDocks(docks[:1], [380], QtCore.Qt.Horizontal)
        for _ in range(5):
            QtGui.QApplication.processEvents()
    shot = mw.grab()
    area = mw.findChild(QtGui.QMdiArea)
    view = FreeCADGui.activeDocument().activeView() if FreeCADGui.activeDocument() else None
    if area is not None and view is not None:
        rect = QtCore.QRect(area.mapTo(mw, QtCore.QPoint(0, 0)), area.size())
        tmp = os.path.join(tempfile.mkdtemp(), "view.png")
        view.saveImage(tmp, rect.width(), rect.height(), "White")
        painter = QtGui.QPainter(shot)
        painter.drawImage(rect.topLeft(), QtGui.QImage(tmp))
        painter.end()
    os.makedirs(os.path.dirname(path), exist_ok=True)
    shot.save(path)
    return path


class TestWorkbenchGui(unittest.TestCase):
    def test_listed_and_activates(self):
        self.assertIn("MetamoldWorkbench", FreeCADGui.listWorkbenches())
        FreeCADGui.activateWorkbench("MetamoldWorkbench")
        self.assertEqual(FreeCADGui.activeWorkbench().__class__.__name__, "MetamoldWorkbench")
        self.assertEqual(FreeCADGui.activeWorkbench().MenuText, "Metamold")

    def test_screenshot(self):
        FreeCADGui.activateWorkbench("MetamoldWorkbench")
        doc = FreeCAD.newDocument("MetamoldGuiTest")
        try:
            box = doc.addObject("Part::Box", "Box")
            doc.recompute()
            FreeCADGui.SendMsgToActiveView("ViewFit")
            os.makedirs(ARTIFACTS, exist_ok=True)
            path = os.path.join(ARTIFACTS, "workbench.png")
            FreeCADGui.activeDocument().activeView().saveImage(path, 640, 480, "White")
            self.assertGreater(os.path.getsize(path), 1000)
            self.assertIsNotNone(box.Shape)
        finally:
            FreeCAD.closeDocument(doc.Name)


class TestDesignFromTheGui(unittest.TestCase):
    """The Design command's job: runs the engine, keeps the GUI responsive, opens the result."""

    def _model(self, tmp):
        import Mesh
        import Part
        path = os.path.join(tmp, "sphere.stl")
        Mesh.Mesh(Part.makeSphere(25.0).tessellate(0.4)).write(path)
        return path

    def _wait(self, job, limit=600):
        import time
        from PySide import QtGui
        t0, ticks = time.time(), 0
        while job.timer.isActive() and time.time() - t0 < limit:
            QtGui.QApplication.processEvents()
            ticks += 1
            time.sleep(0.02)
        return ticks

    def test_design_opens_the_mold_document(self):
        import tempfile
        from MetamoldWorkbench.gui.commands import DesignJob
        FreeCADGui.activateWorkbench("MetamoldWorkbench")
        tmp = tempfile.mkdtemp()
        job = DesignJob(self._model(tmp), os.path.join(tmp, "out"),
                        ["--faces", "3000", "--directions", "40", "--grid-cells", "50", "--work",
                         os.path.join(tmp, "w")]).start()
        ticks = self._wait(job)
        self.assertIsNone(job.error)
        self.assertGreater(ticks, 20)  # the event loop kept running while the engine worked
        doc = job.document
        try:
            types = {getattr(getattr(o, "Proxy", None), "Type", None) for o in doc.Objects}
            self.assertIn("Metamold", types)
            self.check_looks(doc)
            FreeCADGui.SendMsgToActiveView("ViewFit")
            os.makedirs(ARTIFACTS, exist_ok=True)
            shot = os.path.join(ARTIFACTS, "design_result.png")
            FreeCADGui.activeDocument().activeView().saveImage(shot, 640, 480, "White")
            self.assertGreater(os.path.getsize(shot), 1000)
            self.assertGreater(os.path.getsize(window_shot(os.path.join(
                ARTIFACTS, "mold_document_window.png"))), 20000)
        finally:
            FreeCAD.closeDocument(doc.Name)

    def check_looks(self, doc):
        """A mold.FCStd built headless, as the GUI opens it: our view provider on every one
        of our objects with its type's own icon, each metamold's features nested under it
        and hidden, each metamold in its piece's colour (core.palette), the model
        see-through."""
        from PySide import QtGui
        from MetamoldWorkbench.core.palette import piece_color
        from MetamoldWorkbench.gui import viewproviders as vp
        from MetamoldWorkbench.objects.base import proxy_type
        for _ in range(5):      # the observer attaches on the event loop after the restore
            QtGui.QApplication.processEvents()
        icons = {}
        for o in doc.Objects:
            kind = proxy_type(o)
            if not kind:
                continue
            proxy = o.ViewObject.Proxy
            self.assertIsInstance(proxy, vp.ViewProvider, o.Label)
            icons.setdefault(kind, set()).add(os.path.basename(proxy.getIcon()))
            self.assertTrue(os.path.isfile(proxy.getIcon()), proxy.getIcon())
        self.assertTrue(all(len(v) == 1 for v in icons.values()), icons)
        per_kind = [next(iter(v)) for v in icons.values()]
        self.assertEqual(len(per_kind), len(set(per_kind)), icons)   # one icon per type
        mms = [o for o in doc.Objects if proxy_type(o) == "Metamold"]
        self.assertEqual(len(mms), 2)
        for mm in mms:
            self.assertEqual(mm.ViewObject.Proxy.claimChildren(), list(mm.Features))
            self.assertTrue(mm.Features)
            want = piece_color(mm.PieceIndex)
            self.assertEqual([round(c, 2) for c in mm.ViewObject.ShapeColor[:3]],
                             [round(c, 2) for c in want])
            self.assertTrue(mm.ViewObject.Visibility)
            for f in mm.Features:
                self.assertFalse(f.ViewObject.Visibility, f.Label)
                self.assertFalse(f.Visibility, f.Label)
        self.assertNotEqual(mms[0].ViewObject.ShapeColor, mms[1].ViewObject.ShapeColor)
        seg = [o for o in doc.Objects if proxy_type(o) == "Segmentation"][0]
        # the model, drawn by the Segmentation (mold.FCStd keeps the CONTRACT's types only)
        self.assertEqual(seg.ViewObject.DisplayMode, "Model")
        self.assertTrue(seg.ViewObject.Visibility)
        self.assertEqual(seg.ViewObject.Proxy.model.count, len(seg.Labels))
        self.assertTrue(all(proxy_type(o) for o in doc.Objects))
        project = [o for o in doc.Objects if proxy_type(o) == "MoldProject"][0]
        self.assertEqual(project.ViewObject.Proxy.claimChildren(), [seg])

    def test_cancel_leaves_no_document_and_no_result(self):
        import tempfile
        import time
        from PySide import QtGui
        from MetamoldWorkbench.gui.commands import DesignJob
        tmp = tempfile.mkdtemp()
        before = set(FreeCAD.listDocuments())
        job = DesignJob(self._model(tmp), os.path.join(tmp, "out"),
                        ["--faces", "30000", "--work", os.path.join(tmp, "w")]).start()
        t0 = time.time()
        while not job.run.running() and time.time() - t0 < 10:
            QtGui.QApplication.processEvents()
        time.sleep(1.0)
        job.cancel()
        self._wait(job, 60)
        self.assertEqual(job.error, "cancelled")
        self.assertEqual(set(FreeCAD.listDocuments()), before)
        self.assertFalse([f for f in os.listdir(tmp) if f.startswith("out")])


def _count_hues(path):
    """Pixels of the screenshot that are clearly red-ish and clearly blue-ish (the first two
    piece colours, shaded)."""
    from PySide import QtGui
    img = QtGui.QImage(path)
    red = blue = 0
    for y in range(0, img.height(), 2):
        for x in range(0, img.width(), 2):
            c = QtGui.QColor(img.pixel(x, y))
            r, g, b = c.red(), c.green(), c.blue()
            if r > 90 and r > 1.6 * b and r > 1.4 * g:
                red += 1
            elif b > 90 and b > 1.4 * r and b > 1.1 * g:
                blue += 1
    return red, blue


class TestCommandsOnAMold(unittest.TestCase):
    """Every command of the toolbar on a designed mold, through its panel or function."""

    @classmethod
    def setUpClass(cls):
        import tempfile
        cls.tmp = tempfile.mkdtemp()
        FreeCADGui.activateWorkbench("MetamoldWorkbench")

    def tearDown(self):
        if FreeCADGui.Control.activeDialog():    # a failed test must not block the next
            FreeCADGui.Control.closeDialog()

    def _model(self):
        import Mesh
        import Part
        path = os.path.join(self.tmp, "sphere.stl")
        Mesh.Mesh(Part.makeSphere(25.0).tessellate(0.4)).write(path)
        return path

    def _wait(self, job, limit=600):
        import time
        from PySide import QtGui
        t0 = time.time()
        while job.timer.isActive() and time.time() - t0 < limit:
            QtGui.QApplication.processEvents()
            time.sleep(0.02)

    def _lap(self, step):
        """Print how long ``step`` took since the previous lap (where the test's time goes)."""
        import time
        now = time.perf_counter()
        print(f"  {step}: {now - getattr(self, '_lap_t', now):.1f} s", flush=True)
        self._lap_t = now

    def _shot(self, name):
        from PySide import QtGui
        QtGui.QApplication.processEvents()
        FreeCADGui.SendMsgToActiveView("ViewFit")
        os.makedirs(ARTIFACTS, exist_ok=True)
        path = os.path.join(ARTIFACTS, name)
        FreeCADGui.activeDocument().activeView().saveImage(path, 640, 480, "White")
        return path

    def test_every_command_has_its_own_icon(self):
        from MetamoldWorkbench.gui import commands
        icons = [os.path.basename(c.GetResources()["Pixmap"]) for c in (
            commands.CommandImportModel(), commands.CommandDesignMold(), commands.CommandShowSegmentation(),
            commands.CommandShowMoldability(), commands.CommandRebuild(),
            commands.CommandPaintPiece(), commands.CommandExplodedView(),
            commands.CommandAddDam(),
            commands.CommandAddVent(), commands.CommandAddKey(), commands.CommandExport(),
            commands.CommandCastingSheet())]
        self.assertEqual(len(set(icons)), len(icons))
        for name in icons:
            self.assertTrue(os.path.isfile(os.path.join(ROOT, "Resources", "icons", name)))

    def test_preferences_are_saved_and_used_by_the_design_panel(self):
        from MetamoldWorkbench.gui import commands, preferences
        page = preferences.PreferencePage()
        page.loadSettings()
        self.assertTrue(page.status.text().startswith("ready: Python"), page.status.text())
        self.assertIn("manifold3d", page.status.text())        # this checkout's .venv
        self.assertTrue(page.setup.isEnabled())                 # it can always be made again
        old = {n: preferences.get(n) for n in ("Faces", "BedX", "BedY", "BedZ")}
        try:
            page.ints["Faces"].setValue(12345)
            for n, v in (("BedX", 220.0), ("BedY", 220.0), ("BedZ", 250.0)):
                page.floats[n].setValue(v)
            page.saveSettings()
            self.assertEqual(preferences.get("Faces"), 12345)
            panel = commands.DesignPanel("x.stl")
            self.assertEqual(panel.faces.value(), 12345)
            args = panel.arguments()
            self.assertIn("--bed=220,220,250", args)
            self.assertIn("--faces=12345", args)
            os.makedirs(ARTIFACTS, exist_ok=True)
            page.form.grab().save(os.path.join(ARTIFACTS, "preferences.png"))
        finally:
            for n, v in old.items():
                preferences.put(n, v)

    def test_design_panel_fields_come_from_the_parameter_table(self):
        from PySide import QtCore
        from MetamoldWorkbench.core import params
        from MetamoldWorkbench.gui import commands
        panel = commands.DesignPanel("x.stl")
        self.assertEqual(set(panel.fields), {p.name for p in params.PARAMS if p.panel})
        for name, w in panel.fields.items():
            p = params.BY_NAME[name]
            self.assertEqual(w.toolTip(), p.help)
            if hasattr(w, "minimum"):
                self.assertEqual((w.minimum(), w.maximum()), tuple(p.panel[1:]))
        panel.fields["max_pieces"].setValue(2)
        panel.fields["fixed_directions"].setText("0,-1,0")
        args = panel.arguments()
        self.assertIn("--max-pieces=2", args)
        self.assertIn("--fixed-direction=0,-1,0", args)
        # lengths are quantities in the user's unit schema, read back in mm
        clearance = panel.fields["clearance_mm"]
        self.assertEqual(clearance.widget.metaObject().className(), "Gui::QuantitySpinBox")
        clearance.setValue(12.5)
        self.assertIn("--clearance=12.5", panel.arguments())
        # the less used fields are folded away until Advanced is ticked
        f = panel.form
        self.assertFalse(f.advancedGroup.isChecked())
        self.assertIs(panel.faces.parent(), f.advancedBody)
        # presets: materials.json's silicones and resins, printers.json's beds
        from MetamoldWorkbench.core.workshop import materials
        data = materials.load()
        self.assertEqual([f.siliconeBox.itemData(i) for i in range(f.siliconeBox.count())],
                         list(data["silicones"]))
        self.assertEqual(f.siliconeBox.currentData(), materials.DEFAULT_SILICONE)
        f.resinBox.setCurrentIndex(f.resinBox.findData("epoxy"))
        f.printerBox.setCurrentIndex(f.printerBox.findText("Prusa MK4", QtCore.Qt.MatchStartsWith))
        args = panel.arguments()
        self.assertIn("--resin=epoxy", args)
        self.assertIn("--bed=250,210,220", args)
        self.assertFalse([a for a in args if a.startswith("--silicone")])   # the default
        # an output folder with the user's files in it is refused before the engine runs
        import tempfile
        mine = tempfile.mkdtemp()
        with open(os.path.join(mine, "notes.txt"), "w") as fh:
            fh.write("mine")
        model = os.path.join(mine, "ball.stl")
        import Mesh
        Mesh.createSphere(10.0, 20).write(model)
        panel.model.setText(model)
        panel.output.setText(mine)
        self.assertFalse(panel.accept())
        self.assertIsNone(panel.job)
        self.assertIn("not empty", panel.error.text())
        self.assertEqual(sorted(os.listdir(mine)), ["ball.stl", "notes.txt"])

    def test_toolbar_has_every_command(self):
        cmds = FreeCADGui.listCommands()
        for name in ("Metamold_Import", "Metamold_Design", "Metamold_ShowSegmentation", "Metamold_ShowMoldability",
                     "Metamold_Rebuild", "Metamold_PaintPiece", "Metamold_AddVent",
                     "Metamold_AddKey", "Metamold_AddDam", "Metamold_ExplodedView",
                     "Metamold_Export", "Metamold_CastingSheet"):
            self.assertIn(name, cmds)

    def test_bunny_through_every_command(self):
        """Import, Design (panel), Show segmentation, Show moldability, Export, Casting
        sheet, a vent edit in the property editor, Add vent, Paint piece, Re-solve: on
        bunny."""
        from PySide import QtGui
        from MetamoldWorkbench.gui import commands
        from MetamoldWorkbench import make, rebuild
        # Import model, select it, Design mold: the panel starts with the selected object
        self._lap("start")
        src = make.import_model(self._model())
        self.assertGreater(src.Mesh.CountFacets, 1000)
        FreeCADGui.Selection.clearSelection()
        FreeCADGui.Selection.addSelection(src)
        FreeCADGui.runCommand("Metamold_Design")
        panel = FreeCADGui.Control.activeDialog() and commands._LAST_PANEL[0]
        self.assertTrue(panel.model.text().endswith(".stl"))
        FreeCADGui.Selection.clearSelection()
        src_doc = src.Document
        # then bunny, with test_models' settings and stage cache (after make test-core only
        # the export runs)
        panel.model.setText(BUNNY)
        panel.size.setValue(100.0)
        panel.faces.setValue(8000)
        panel.directions.setValue(120)
        os.makedirs(ARTIFACTS, exist_ok=True)
        panel.form.grab().save(os.path.join(ARTIFACTS, "design_panel.png"))
        window_shot(os.path.join(ARTIFACTS, "gs-1-design.png"))     # docs/getting-started.md
        panel.accept(extra=["--grid-cells", "80", "--work", TEST_WORK])
        self._wait(panel.job)
        self._lap("Design")
        self.assertIsNone(panel.job.error)
        self.assertEqual(panel.last_progress, ("done", 1.0))    # the bar reached the end
        doc = panel.job.document
        try:
            self.assertFalse(FreeCADGui.Control.activeDialog())   # the panel closed
            for _ in range(5):
                QtGui.QApplication.processEvents()
            FreeCADGui.Selection.addSelection(rebuild.find(doc, "Metamold")[0])
            window_shot(os.path.join(ARTIFACTS, "gs-2-document.png"))
            FreeCADGui.Selection.clearSelection()
            view, arrows = make.show_segmentation(doc)
            self.assertEqual(view.Mesh.CountFacets,
                             len(rebuild.find(doc, "Segmentation")[0].Labels))
            self.assertEqual(len(arrows.Shape.Solids), 2)
            red, blue = _count_hues(self._shot("segmentation.png"))
            self.assertGreater(red, 200, "piece 0's colour is not on screen")
            self.assertGreater(blue, 200, "piece 1's colour is not on screen")
            n_walls = sum(len(m.WallIndices) for m in rebuild.find(doc, "Metamold"))
            self.assertEqual(n_walls, 8)
            # the toolbar's Export, its format and folder dialogs answered: a progress
            # dialog steps through the files (metamolds and their side walls) and closes
            # (freecad_test_objects exports each format and checks the files' volumes)
            gui_folder = os.path.join(self.tmp, "export-gui")
            asked = (QtGui.QInputDialog.getItem, QtGui.QFileDialog.getExistingDirectory)
            QtGui.QInputDialog.getItem = staticmethod(lambda *a, **k: ("stl", True))
            QtGui.QFileDialog.getExistingDirectory = staticmethod(lambda *a, **k: gui_folder)
            try:
                FreeCAD.setActiveDocument(doc.Name)
                commands.CommandExport().Activated()
            finally:
                QtGui.QInputDialog.getItem, QtGui.QFileDialog.getExistingDirectory = asked
            self.assertEqual(len(os.listdir(gui_folder)), 2 + n_walls)
            self._lap("toolbar Export stl")
            self.assertFalse([w for w in QtGui.QApplication.topLevelWidgets()
                              if isinstance(w, QtGui.QProgressDialog) and w.isVisible()])
            # Exploded view (Fig. 2): on, a screenshot with both pieces' colours, off again
            FreeCADGui.runCommand("Metamold_ExplodedView")
            ev = rebuild.find(doc, "ExplodedView")
            self.assertEqual(len(ev), 1)
            self.assertEqual(len(ev[0].Group), 2 + n_walls + 2 + 1)
            red, blue = _count_hues(self._shot("exploded.png"))
            window_shot(os.path.join(ARTIFACTS, "gs-4-exploded.png"))
            self.assertGreater(red, 200, "piece 0's metamold is not on screen")
            self.assertGreater(blue, 200, "piece 1's metamold is not on screen")
            FreeCADGui.runCommand("Metamold_ExplodedView")
            self.assertFalse(rebuild.find(doc, "ExplodedView"))
            self.assertFalse([o for o in doc.Objects if o.Name.startswith("Exploded")])
            self._lap("exploded view")
            project = rebuild.project_of(doc)
            seg = rebuild.find(doc, "Segmentation")[0]
            n_views = len(FreeCADGui.getMainWindow().findChildren(QtGui.QMdiSubWindow))
            job = commands.FieldsJob(project, tuple(seg.Directions[0]),
                                     work=TEST_WORK).start()
            self._wait(job)
            self.assertIsNone(job.error)
            img = QtGui.QImage(job.pictures["moldability"])
            self.assertGreater(img.width(), 100)
            cols = {img.pixel(img.width() - 22, y) for y in range(0, img.height(), 4)}
            self.assertGreater(len(cols), 10, "the colour bar at the right edge is missing")
            self.assertGreater(
                len(FreeCADGui.getMainWindow().findChildren(QtGui.QMdiSubWindow)), n_views)
            import shutil
            shutil.copyfile(job.pictures["moldability"], os.path.join(ARTIFACTS,
                                                                       "moldability.png"))
            sheet = make.write_casting_sheet(doc, self.tmp)
            with open(sheet) as fh:
                text = fh.read()
            self.assertIn("Pour order", text)
            self.assertIn("Piece 1", text)
            self._lap("moldability and casting sheet")
            # a vent edited as in the property editor: only its metamold changes
            rod = (rebuild.find(doc, "Vent") + rebuild.find(doc, "PourSpout"))[0]
            mm = [m for m in rebuild.find(doc, "Metamold") if rod in m.Features][0]
            v0 = mm.Shape.Volume
            rod.Diameter = float(rod.Diameter) + 1.0
            doc.recompute()
            FreeCADGui.Selection.addSelection(rod)        # its properties in the editor
            window_shot(os.path.join(ARTIFACTS, "gs-3-vent.png"))
            FreeCADGui.Selection.clearSelection()
            self.assertTrue(mm.Shape.isValid())
            self.assertGreater(mm.Shape.Volume, v0)
            self._lap("vent edit")
            # a vent added at a picked point, through the command
            top = max(mm.Shape.Faces, key=lambda f: f.CenterOfMass.z)
            c = top.CenterOfMass
            FreeCADGui.Selection.clearSelection()
            FreeCADGui.Selection.addSelection(doc.Name, mm.Name, "Face1", c.x, c.y, c.z)
            n_feat, v1 = len(mm.Features), mm.Shape.Volume
            FreeCADGui.runCommand("Metamold_AddVent")
            FreeCADGui.Selection.clearSelection()
            self.assertEqual(len(mm.Features), n_feat + 1)
            self.assertEqual(rebuild.proxy_type(mm.Features[-1]), "Vent")
            self.assertTrue(mm.Shape.isValid() and len(mm.Shape.Solids) == 1)
            self.assertNotAlmostEqual(mm.Shape.Volume, v1, delta=1.0)
            self.assertUndoes(doc, "Add vent", lambda: (len(mm.Features), mm.Shape.Volume),
                              (n_feat, v1))
            self._lap("Add vent")
            # Add key at a point of the parting surface the two metamolds share: a peg on
            # the picked one, the hole on the other; one undo takes both away
            from freecad_helpers import shared_parting_point
            other = [m for m in rebuild.find(doc, "Metamold") if m is not mm][0]
            k = shared_parting_point(mm, other)
            self.assertIsNotNone(k)
            FreeCADGui.Selection.clearSelection()
            FreeCADGui.Selection.addSelection(doc.Name, mm.Name, "Face1", k.x, k.y, k.z)
            n_keys = len(rebuild.find(doc, "RegistrationKey"))
            FreeCADGui.runCommand("Metamold_AddKey")
            FreeCADGui.Selection.clearSelection()
            self.assertEqual(len(rebuild.find(doc, "RegistrationKey")), n_keys + 2)
            self.assertUndoes(doc, "Add key", lambda: len(rebuild.find(doc, "RegistrationKey")),
                              n_keys)
            self._lap("Add key")
            # Add dam through points picked on the parting face (along the engine's dam)
            old = rebuild.find(doc, "SealingDam")[0]
            ridge_mm = [m for m in rebuild.find(doc, "Metamold") if old in m.Features][0]
            path = list(old.Path)
            pts = [FreeCAD.Vector(path[i]) for i in range(0, len(path), len(path) // 10)]
            FreeCADGui.Selection.clearSelection()
            for k, p in enumerate(pts):       # one sub-element per pick, as clicks give
                FreeCADGui.Selection.addSelection(doc.Name, ridge_mm.Name, f"Face{k + 1}",
                                                  p.x, p.y, p.z)
            n_dams = len(rebuild.find(doc, "SealingDam"))
            FreeCADGui.runCommand("Metamold_AddDam")
            FreeCADGui.Selection.clearSelection()
            self.assertEqual(len(rebuild.find(doc, "SealingDam")), n_dams + 2)
            # it showed its progress per metamold, and the dialog is gone
            self.assertFalse([w for w in QtGui.QApplication.topLevelWidgets()
                              if isinstance(w, QtGui.QProgressDialog) and w.isVisible()])
            self.assertUndoes(doc, "Add dam", lambda: len(rebuild.find(doc, "SealingDam")),
                              n_dams)
            doc.redo()
            new = rebuild.find(doc, "SealingDam")[n_dams:]
            self.assertEqual(sorted(d.Operation for d in new), ["Add", "Subtract"])
            groove_mm = [m for m in rebuild.find(doc, "Metamold") if m is not ridge_mm][0]
            self.assertIn([d for d in new if d.Operation == "Add"][0], ridge_mm.Features)
            self.assertIn([d for d in new if d.Operation == "Subtract"][0], groove_mm.Features)
            self._lap("Add dam")
            # Paint piece: a brush stroke on piece 0 next to piece 1, given to piece 1
            import numpy as np
            view, _ = make.show_segmentation(doc)
            C, pairs = make.face_graph(view.Mesh)
            labels = np.array(seg.Labels)
            e = pairs[labels[pairs[:, 0]] != labels[pairs[:, 1]]][len(pairs) % 7]
            f = int(e[0] if labels[e[0]] == 0 else e[1])
            q = [float(c) for c in C[f]]
            FreeCADGui.Selection.clearSelection()
            FreeCADGui.Selection.addSelection(doc.Name, view.Name, f"Facet{f}", *q)
            dialogs = QtGui.QInputDialog.getItem, QtGui.QInputDialog.getDouble
            QtGui.QInputDialog.getItem = staticmethod(lambda *a, **k: (a[3][1], True))
            QtGui.QInputDialog.getDouble = staticmethod(lambda *a, **k: (4.0, True))
            try:
                FreeCADGui.runCommand("Metamold_PaintPiece")
            finally:
                QtGui.QInputDialog.getItem, QtGui.QInputDialog.getDouble = dialogs
                FreeCADGui.Selection.clearSelection()
            from MetamoldWorkbench.core.segmentation.brush import stroke_faces
            brush = stroke_faces(C, pairs, q, 4.0).tolist()
            self.assertGreater(len(brush), 3)
            self.assertIn("segmentation: stale", project.StageStatus)
            shown, _ = make.painted_labels(seg, project)
            self.assertTrue(all(shown[i] == 1 for i in brush))       # the preview
            self._shot("painted.png")
            self._lap("Paint piece")
            d1 = FreeCAD.Vector(seg.Directions[1])
            # Re-solve after the painting and a clearance change, through the GUI's job
            project.Clearance = float(project.Clearance) + 2.0
            names = sorted(o.Name for o in doc.Objects)
            mm_volumes = sorted(m.Shape.Volume for m in rebuild.find(doc, "Metamold"))
            job = commands.RebuildJob(doc, work=TEST_WORK).start()
            self._wait(job)
            self.assertIsNone(job.error)
            self.assertEqual(doc.UndoNames[0], "Re-solve")
            self._lap("Re-solve")
            after = sorted(o.Name for o in doc.Objects)
            self.assertNotEqual(after, names)
            doc.undo()      # the mold as before the Re-solve, then again as after it
            self.assertEqual(sorted(o.Name for o in doc.Objects), names)
            self.assertEqual(sorted(m.Shape.Volume for m in rebuild.find(doc, "Metamold")),
                             mm_volumes)
            doc.redo()
            self.assertEqual(sorted(o.Name for o in doc.Objects), after)
            self._lap("undo, redo")
            self.assertTrue(all(x.endswith(": done") for x in project.StageStatus))
            seg = rebuild.find(doc, "Segmentation")[0]
            piece = max(range(seg.Pieces), key=lambda i: FreeCAD.Vector(
                seg.Directions[i]).dot(d1))
            self.assertGreater(FreeCAD.Vector(seg.Directions[piece]).getAngle(d1), -1e-9)
            self.assertLess(FreeCAD.Vector(seg.Directions[piece]).getAngle(d1), 1e-3)
            self.assertEqual({seg.Labels[i] for i in brush}, {piece})   # kept by the solve
            mm = rebuild.find(doc, "Metamold")[0]
            self.assertTrue(mm.Shape.isValid())
            for o in doc.Objects:
                if o.ViewObject and o.TypeId != "Mesh::Feature":
                    o.ViewObject.Visibility = rebuild.proxy_type(o) == "Metamold"
            self._shot("metamolds.png")
        finally:
            FreeCAD.closeDocument(doc.Name)
            FreeCAD.closeDocument(src_doc.Name)

    def assertUndoes(self, doc, name, state, before):
        """The last step of ``doc`` is the transaction ``name`` and undoing it brings
        ``state()`` back to ``before`` (volumes to 1e-6)."""
        self.assertEqual(doc.UndoNames[0], name)
        doc.undo()
        got = state()
        if isinstance(before, tuple):
            for g, b in zip(got, before):
                self.assertAlmostEqual(g, b, delta=1e-6 * max(1.0, abs(b)))
        else:
            self.assertEqual(got, before)

    def test_panel_cancel_leaves_no_document_and_freecad_responds(self):
        import time
        from PySide import QtGui
        from MetamoldWorkbench.gui import commands
        before = set(FreeCAD.listDocuments())
        panel = commands.DesignPanel(self._model())
        panel.faces.setValue(30000)
        FreeCADGui.Control.showDialog(panel)
        panel.accept(extra=["--work", os.path.join(self.tmp, "w2")])
        t0 = time.time()
        while time.time() - t0 < 2.0:
            QtGui.QApplication.processEvents()
            time.sleep(0.02)
        self.assertFalse(panel.reject())        # first Cancel ends the engine, panel stays
        self._wait(panel.job, 60)
        self.assertEqual(panel.job.error, "cancelled")
        self.assertEqual(panel.error.text(), "")
        self.assertEqual(set(FreeCAD.listDocuments()), before)
        doc = FreeCAD.newDocument("StillResponds")     # FreeCAD still works
        doc.addObject("Part::Box", "Box")
        doc.recompute()
        self.assertAlmostEqual(doc.Box.Shape.Volume, 1000.0)
        FreeCAD.closeDocument(doc.Name)
        self.assertTrue(panel.reject())        # second Cancel closes the panel
        self.assertFalse(FreeCADGui.Control.activeDialog())


def _report_view_text():
    """The text of FreeCAD's report view (empty when there is none)."""
    from PySide import QtGui
    mw = FreeCADGui.getMainWindow()
    for dock in mw.findChildren(QtGui.QDockWidget):
        if dock.objectName() in ("Report view", "ReportView"):
            w = dock.widget()
            edit = w if hasattr(w, "toPlainText") else w.findChild(QtGui.QTextEdit)
            if edit is not None:
                return edit.toPlainText()
    return ""


class TestEngineMissing(unittest.TestCase):
    """A missing or broken engine environment reaches the user as its one-line message in
    the Design panel and the report view, never as a traceback (issue 17)."""

    PARAMS = "User parameter:BaseApp/Preferences/Mod/Metamold"

    def setUp(self):
        import tempfile
        self.tmp = tempfile.mkdtemp()
        self.prefs = FreeCAD.ParamGet(self.PARAMS)
        self.saved = self.prefs.GetString("EnginePython", "")
        self.env = os.environ.pop("METAMOLD_PYTHON", None)
        import Mesh
        import Part
        self.model = os.path.join(self.tmp, "sphere.stl")
        Mesh.Mesh(Part.makeSphere(20.0).tessellate(0.5)).write(self.model)

    def tearDown(self):
        self.prefs.SetString("EnginePython", self.saved)
        if self.env is not None:
            os.environ["METAMOLD_PYTHON"] = self.env
        if FreeCADGui.Control.activeDialog():
            FreeCADGui.Control.closeDialog()

    def _design(self):
        import time
        from PySide import QtGui
        from MetamoldWorkbench.gui import commands
        before = _report_view_text()
        panel = commands.DesignPanel(self.model)
        FreeCADGui.Control.showDialog(panel)
        self.assertFalse(panel.accept(extra=["--work", os.path.join(self.tmp, "w")]))
        t0 = time.time()
        while panel.job.timer.isActive() and time.time() - t0 < 120:
            QtGui.QApplication.processEvents()
            time.sleep(0.02)
        QtGui.QApplication.processEvents()
        new = _report_view_text()[len(before):]
        return panel, new

    def test_preference_page_offers_to_make_an_incomplete_environment_again(self):
        """A set-up that stopped half-way shows as incomplete, with the button enabled, and
        the button runs engine_env.py (no apt, no sudo) with a Python of FreeCAD's version."""
        import sys
        from MetamoldWorkbench.gui import preferences
        venv = os.path.join(self.tmp, "half")
        os.makedirs(os.path.join(venv, "bin"))
        with open(os.path.join(venv, "pyvenv.cfg"), "w") as fh:
            fh.write("home = /usr/bin\n")
        os.symlink(sys.executable, os.path.join(venv, "bin", "python"))
        self.prefs.SetString("EnginePython", os.path.join(venv, "bin", "python"))
        page = preferences.PreferencePage()
        page.loadSettings()
        self.assertIn("incomplete", page.status.text())
        self.assertTrue(page.setup.isEnabled())
        program, args = page.command()
        self.assertTrue(args[0].endswith(os.path.join("MetamoldWorkbench", "engine_env.py")))
        self.assertNotIn("--force", args)
        self.assertTrue(os.access(program, os.X_OK), program)
        self.assertNotIn("sudo", program + " ".join(args))

    def test_missing_engine_python(self):
        self.prefs.SetString("EnginePython", os.path.join(self.tmp, "nowhere", "bin", "python"))
        panel, report = self._design()
        msg = panel.error.text()
        self.assertIn("is missing", msg)
        self.assertIn("Preferences > Metamold", msg)
        self.assertNotIn("\n", msg)
        self.assertIn(msg, report)
        self.assertNotIn("Traceback", report)
        self.assertEqual(panel.stage.text(), "Stopped")

    def test_engine_without_its_packages(self):
        """A Python that runs but lacks the engine's packages (a set-up that broke)."""
        import shutil
        base = shutil.which("python3") or "/usr/bin/python3"
        venv = os.path.join(self.tmp, "bare")
        import subprocess
        subprocess.run([base, "-m", "venv", "--without-pip", venv], check=True)
        self.prefs.SetString("EnginePython", os.path.join(venv, "bin", "python"))
        panel, report = self._design()
        msg = panel.error.text()
        self.assertIn("cannot import", msg)
        self.assertIn("Preferences > Metamold", msg)
        self.assertNotIn("\n", msg)
        self.assertIn(msg, report)
        self.assertNotIn("Traceback", report)
