"""mold.FCStd under freecadcmd: a metamold split to fit the printer's bed (PrintSplit).

Apart from freecad_test_objects so that `make test` can run it in the other freecadcmd
half: the two halves then take about the same time.
"""
import os
import shutil
import subprocess
import tempfile
import unittest

import FreeCAD

from freecad_test_objects import ROOT, _type, _write_sphere_stl


class TestPrintSplit(unittest.TestCase):
    """A 300 mm sphere designed for a 160 x 400 x 400 bed (a cut: each metamold holds half
    the sphere or more, so it is over 160 mm every way; the 220 x 220 x 250 case is
    tests/test_workshop.py's): a PrintSplit in mold.FCStd whose cut can be moved."""

    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.mkdtemp(prefix="metamold-split-")
        model = os.path.join(cls.tmp, "big.stl")
        _write_sphere_stl(model, r=150.0)
        cls.out = os.path.join(cls.tmp, "out")
        r = subprocess.run([os.path.join(ROOT, "metamold"), "design", model, "-o", cls.out,
                            "--faces", "2000", "--directions", "40", "--grid-cells", "50",
                            "--bed", "160,400,400", "--work", os.path.join(cls.tmp, "work"),
                            "--progress", "quiet"], capture_output=True, text=True, timeout=900)
        if r.returncode != 0:
            raise RuntimeError("engine failed: " + r.stderr[-2000:])

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.tmp, ignore_errors=True)

    def test_split_parts_fit_and_follow_an_edited_cut(self):
        doc = FreeCAD.openDocument(os.path.join(self.out, "mold.FCStd"))
        try:
            splits = [o for o in doc.Objects if _type(o) == "PrintSplit" and o.Wall < 0]
            self.assertTrue(splits, "a metamold over 160 mm every way needs a split on a 160 mm bed")
            walls = [o for o in doc.Objects if _type(o) == "PrintSplit" and o.Wall >= 0]
            import json
            plan = json.load(open(os.path.join(self.out, "print", "print.json")))
            split_walls = [e for e in plan["parts"] if e["part"].startswith("wall_")
                           and e["cuts"]]
            self.assertEqual(len(walls), len(split_walls))
            for w in walls:       # a split wall: its parts add up to the wall and fit
                from MetamoldWorkbench.objects.metamold import wall_solid
                whole = wall_solid(w.Source, w.Wall).Volume
                self.assertGreaterEqual(len(w.Shape.Solids), 2)
                self.assertAlmostEqual(sum(s.Volume for s in w.Shape.Solids) / whole, 1.0,
                                       delta=0.001)
                for s in w.Shape.Solids:
                    dims = sorted(max(v.Point.dot(a) for v in s.Vertexes) -
                                  min(v.Point.dot(a) for v in s.Vertexes) for a in w.Frame)
                    self.assertTrue(all(a <= b for a, b in zip(dims, [160, 400, 400])), dims)
            sp = splits[0]
            solids = sp.Shape.Solids
            self.assertGreaterEqual(len(solids), 2)
            self.assertTrue(all(s.isValid() for s in solids))
            whole = sp.Source.Shape.Volume
            self.assertAlmostEqual(sum(s.Volume for s in solids) / whole, 1.0, delta=0.001)
            for s in solids:     # extents in the box frame, the parts' frame on the bed
                dims = sorted(max(v.Point.dot(a) for v in s.Vertexes) -
                              min(v.Point.dot(a) for v in s.Vertexes) for a in sp.Frame)
                self.assertTrue(all(a <= b for a, b in zip(dims, [160, 400, 400])), dims)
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
