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
