"""The workbench under freecadcmd: it is installed, loads, and its manifest is valid."""
import os
import unittest
import xml.etree.ElementTree as ET

import FreeCAD

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
NS = {"p": "https://wiki.freecad.org/Package_Metadata"}


class TestInstalled(unittest.TestCase):
    def test_mod_link_points_here(self):
        link = os.path.join(FreeCAD.getUserAppDataDir(), "Mod", "MetamoldWorkbench")
        self.assertTrue(os.path.isdir(link), link)
        self.assertEqual(os.path.realpath(link), os.path.realpath(ROOT))

    def test_freecad_put_the_mod_on_sys_path(self):
        import sys
        self.assertTrue(any(os.path.realpath(p) == os.path.realpath(ROOT) for p in sys.path
                            if os.path.isdir(p)), "FreeCAD did not load the Mod folder")
        import MetamoldWorkbench
        self.assertEqual(os.path.realpath(os.path.dirname(MetamoldWorkbench.__file__)),
                         os.path.realpath(os.path.join(ROOT, "MetamoldWorkbench")))

    def test_engine_python_exists(self):
        from MetamoldWorkbench import paths
        self.assertTrue(os.access(paths.engine_python(), os.X_OK), paths.engine_python())


class TestManifest(unittest.TestCase):
    def setUp(self):
        self.root = ET.parse(os.path.join(ROOT, "package.xml")).getroot()

    def text(self, path):
        el = self.root.find(path, NS)
        self.assertIsNotNone(el, path)
        return el.text.strip()

    def test_fields(self):
        for tag in ("name", "description", "version", "license", "maintainer", "url", "icon"):
            self.assertTrue(self.text(f"p:{tag}"), tag)
        self.assertTrue(os.path.isfile(os.path.join(ROOT, self.text("p:icon"))))

    def test_workbench_entry(self):
        wb = self.root.find("p:content/p:workbench", NS)
        self.assertEqual(wb.find("p:classname", NS).text, "MetamoldWorkbench")
        self.assertEqual(wb.find("p:subdirectory", NS).text, "./")
        self.assertEqual(wb.find("p:freecadmin", NS).text, "0.20.2")
        self.assertTrue(os.path.isfile(os.path.join(ROOT, wb.find("p:icon", NS).text)))

    def test_python_dependencies_are_only_what_freecad_needs(self):
        """package.xml and the root requirements.txt (read by the Addon Manager) declare
        only what FreeCAD's own Python needs, which it has; never an engine package."""
        deps = {d.text for d in self.root.findall("p:depend", NS) if d.get("type") == "python"}
        with open(os.path.join(ROOT, "requirements.txt")) as fh:
            reqs = {line.split(">")[0].split("=")[0].split("<")[0].strip() for line in fh
                    if line.strip() and not line.startswith("#")}
        self.assertEqual(deps, reqs)
        with open(os.path.join(ROOT, "requirements", "engine.txt")) as fh:
            engine = {line.split(">")[0].strip() for line in fh
                      if line.strip() and not line.startswith("#")}
        self.assertIn("pymeshlab", engine)
        self.assertFalse(deps & (engine - {"numpy"}))
        import importlib
        for name in deps:              # FreeCAD's Python has each of them
            importlib.import_module(name)
