"""mold.FCStd under freecadcmd: parametric Metamolds and features (CONTRACT's mold.FCStd).

setUpClass runs the real engine (`metamold design`) on a sphere, then the tests open the
document it wrote, edit features and check volumes against geometry computed here.
"""
import math
import os
import shutil
import subprocess
import tempfile
import unittest

import FreeCAD
import Mesh
import Part

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TYPES = {"MoldProject", "Segmentation", "Metamold", "Vent", "PourSpout", "SealingDam",
         "RegistrationKey"}


def _write_sphere_stl(path, r=25.0):
    sphere = Part.makeSphere(r)
    mesh = Mesh.Mesh(sphere.tessellate(0.4))
    mesh.write(path)


def _type(obj):
    return getattr(getattr(obj, "Proxy", None), "Type", None)


class TestMoldDocument(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.mkdtemp(prefix="metamold-fc-")
        model = os.path.join(cls.tmp, "sphere.stl")
        _write_sphere_stl(model)
        cls.out = os.path.join(cls.tmp, "out")
        r = subprocess.run([os.path.join(ROOT, "metamold"), "design", model, "-o", cls.out,
                            "--faces", "3000", "--directions", "40", "--grid-cells", "50",
                            "--work",
                            os.path.join(cls.tmp, "work"), "--progress", "quiet"],
                           capture_output=True, text=True, timeout=600)
        if r.returncode != 0:
            raise RuntimeError("engine failed: " + r.stderr[-2000:])

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.tmp, ignore_errors=True)

    def setUp(self):
        self.doc = FreeCAD.openDocument(os.path.join(self.out, "mold.FCStd"))

    def tearDown(self):
        FreeCAD.closeDocument(self.doc.Name)

    def metamolds(self):
        return sorted([o for o in self.doc.Objects if _type(o) == "Metamold"],
                      key=lambda o: o.PieceIndex)

    def test_types_and_valid_solids(self):
        types = {_type(o) for o in self.doc.Objects}
        self.assertTrue({"MoldProject", "Segmentation", "Metamold", "PourSpout"} <= types, types)
        self.assertTrue(types <= TYPES | {None}, types)
        mms = self.metamolds()
        self.assertEqual(len(mms), 2)
        for mm in mms:
            self.assertTrue(mm.Shape.isValid())
            self.assertEqual(len(mm.Shape.Solids), 1)
        for v in [o for o in self.doc.Objects if _type(o) in ("Vent", "PourSpout")]:
            self.assertEqual(v.getTypeIdOfProperty("Diameter"), "App::PropertyLength")

    def test_metamold_volume_matches_its_stl(self):
        for mm in self.metamolds():
            stl = Mesh.Mesh(os.path.join(self.out, f"metamold_{mm.PieceIndex}.stl"))
            self.assertAlmostEqual(mm.Shape.Volume / stl.Volume, 1.0, delta=0.01)

    def test_editing_the_spout_diameter_changes_the_volume_by_the_cylinder(self):
        spout = [o for o in self.doc.Objects if _type(o) == "PourSpout"][0]
        owner = [mm for mm in self.metamolds() if spout in mm.Features][0]
        other = [mm for mm in self.metamolds() if mm is not owner][0]
        v0, v_other = owner.Shape.Volume, other.Shape.Volume
        r1 = float(spout.Diameter) / 2.0
        spout.Diameter = 2.0 * r1 + 2.0
        self.doc.recompute()
        r2 = r1 + 1.0
        # The rod outside the base body grows by pi (r2^2 - r1^2) per unit length; the part
        # that runs from Position back into the body does not count. Measure the outside
        # length from the rod itself.
        outside = spout.Shape.cut(owner.BaseShape)
        expected = (outside.Volume / (math.pi * r2 ** 2)) * math.pi * (r2 ** 2 - r1 ** 2)
        self.assertTrue(owner.Shape.isValid() and len(owner.Shape.Solids) == 1)
        self.assertAlmostEqual((owner.Shape.Volume - v0) / expected, 1.0, delta=0.03)
        self.assertGreater(owner.Shape.Volume - v0, 0.5 * math.pi * (r2 ** 2 - r1 ** 2) * 10)
        self.assertAlmostEqual(other.Shape.Volume, v_other, places=6)  # only its metamold

    def test_save_close_reopen_recompute_keeps_volumes(self):
        vols = [mm.Shape.Volume for mm in self.metamolds()]
        path = os.path.join(self.tmp, "copy.FCStd")
        self.doc.saveAs(path)
        FreeCAD.closeDocument(self.doc.Name)
        self.doc = FreeCAD.openDocument(path)
        for o in self.doc.Objects:
            o.touch()
        self.doc.recompute()
        for v, mm in zip(vols, self.metamolds()):
            self.assertAlmostEqual(mm.Shape.Volume, v, delta=1e-6 * v)
            self.assertTrue(mm.Shape.isValid())

    def test_step_file_is_one_solid_with_the_stl_volume(self):
        for i in range(2):
            s = Part.Shape()
            s.read(os.path.join(self.out, f"metamold_{i}.step"))
            self.assertEqual(len(s.Solids), 1)
            self.assertTrue(s.Solids[0].isValid())
            stl = Mesh.Mesh(os.path.join(self.out, f"metamold_{i}.stl"))
            self.assertAlmostEqual(s.Solids[0].Volume / stl.Volume, 1.0, delta=0.001)

    def test_export_step_stl_and_3mf_after_an_edit(self):
        """`metamold export`: one file per Metamold, each the edited solid, in mm."""
        import re
        import xml.etree.ElementTree as ET
        import zipfile
        spout = [o for o in self.doc.Objects if _type(o) == "PourSpout"][0]
        spout.Diameter = float(spout.Diameter) + 2.0
        self.doc.recompute()
        edited = os.path.join(self.tmp, "edited.FCStd")
        self.doc.saveAs(edited)
        vols = {mm.Label: mm.Shape.Volume for mm in self.metamolds()}
        for fmt in ("step", "stl", "3mf"):
            folder = os.path.join(self.tmp, "export-" + fmt)
            r = subprocess.run([os.path.join(ROOT, "metamold"), "export", edited, "--format",
                                fmt, "-o", folder], capture_output=True, text=True, timeout=600)
            self.assertEqual(r.returncode, 0, r.stderr[-1500:])
            self.assertEqual(sorted(os.listdir(folder)), sorted(f"{k}.{fmt}" for k in vols))
            for label, v in vols.items():
                path = os.path.join(folder, f"{label}.{fmt}")
                if fmt == "step":
                    s = Part.Shape()
                    s.read(path)
                    self.assertEqual(len(s.Solids), 1)
                    got = s.Solids[0].Volume
                elif fmt == "stl":
                    got = Mesh.Mesh(path).Volume
                else:
                    with zipfile.ZipFile(path) as z:
                        root = ET.fromstring(z.read("3D/3dmodel.model"))
                    self.assertEqual(root.get("unit", "millimeter"), "millimeter")
                    ns = re.match(r"\{.*\}", root.tag).group(0)
                    pts = [tuple(float(p.get(c)) for c in "xyz") for p in root.iter(ns + "vertex")]
                    got = 0.0
                    for t in root.iter(ns + "triangle"):
                        a, b, c = (pts[int(t.get(k))] for k in ("v1", "v2", "v3"))
                        got += (a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] -
                                b[2] * c[0]) + a[2] * (b[0] * c[1] - b[1] * c[0])) / 6.0
                self.assertAlmostEqual(got / v, 1.0, delta=0.01, msg=f"{label}.{fmt}")


class TestPrintSplit(unittest.TestCase):
    """A 300 mm sphere designed for a 220 x 400 x 400 bed (one cut; the 220 x 220 x 250 case
    is tests/test_workshop.py's): a PrintSplit in mold.FCStd whose cut can be moved."""

    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.mkdtemp(prefix="metamold-split-")
        model = os.path.join(cls.tmp, "big.stl")
        _write_sphere_stl(model, r=150.0)
        cls.out = os.path.join(cls.tmp, "out")
        r = subprocess.run([os.path.join(ROOT, "metamold"), "design", model, "-o", cls.out,
                            "--faces", "2000", "--directions", "40", "--grid-cells", "50",
                            "--bed", "220,400,400", "--work", os.path.join(cls.tmp, "work"),
                            "--progress", "quiet"], capture_output=True, text=True, timeout=900)
        if r.returncode != 0:
            raise RuntimeError("engine failed: " + r.stderr[-2000:])

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.tmp, ignore_errors=True)

    def test_split_parts_fit_and_follow_an_edited_cut(self):
        doc = FreeCAD.openDocument(os.path.join(self.out, "mold.FCStd"))
        try:
            splits = [o for o in doc.Objects if _type(o) == "PrintSplit"]
            self.assertTrue(splits, "a 320 mm metamold needs a split on a 220 mm bed")
            sp = splits[0]
            solids = sp.Shape.Solids
            self.assertGreaterEqual(len(solids), 2)
            self.assertTrue(all(s.isValid() for s in solids))
            whole = sp.Source.Shape.Volume
            self.assertAlmostEqual(sum(s.Volume for s in solids) / whole, 1.0, delta=0.001)
            for s in solids:     # extents in the box frame, the parts' frame on the bed
                dims = sorted(max(v.Point.dot(a) for v in s.Vertexes) -
                              min(v.Point.dot(a) for v in s.Vertexes) for a in sp.Frame)
                self.assertTrue(all(a <= b for a, b in zip(dims, [220, 400, 400])), dims)
            # move the first cut by 5 mm: the parts change, the total stays
            before = sorted(s.Volume for s in solids)
            offs = list(sp.CutOffsets)
            offs[0] += 5.0
            sp.CutOffsets = offs
            doc.recompute()
            after = sorted(s.Volume for s in sp.Shape.Solids)
            self.assertEqual(len(after), len(before))
            self.assertNotAlmostEqual(after[0], before[0], delta=1.0)
            self.assertAlmostEqual(sum(after), sum(before), delta=1e-3 * whole)
        finally:
            FreeCAD.closeDocument(doc.Name)
