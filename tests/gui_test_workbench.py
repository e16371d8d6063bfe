"""The workbench in the FreeCAD GUI (run under Xvfb by `make test-gui`)."""
import os
import unittest

import FreeCAD
import FreeCADGui

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ARTIFACTS = os.path.join(ROOT, "test-artifacts")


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
            FreeCADGui.SendMsgToActiveView("ViewFit")
            os.makedirs(ARTIFACTS, exist_ok=True)
            shot = os.path.join(ARTIFACTS, "design_result.png")
            FreeCADGui.activeDocument().activeView().saveImage(shot, 640, 480, "White")
            self.assertGreater(os.path.getsize(shot), 1000)
        finally:
            FreeCAD.closeDocument(doc.Name)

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
