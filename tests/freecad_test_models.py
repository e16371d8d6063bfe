"""mold.FCStd of bunny and fertility under freecadcmd (issue 7's checks, CONTRACT's FCStd).

setUpClass runs the real engine on the shared model at the reduced test resolution of
tests/test_models.py (8,000 faces, k = 120, 80-cell grid) with the same stage cache, so after
`make test-core` only the export runs here. The tests then edit each feature type's main
dimension and compare the metamold's volume change with geometry computed here, reopen the
saved document, rebuild after a parameter change and make the engine fail.
"""
import json
import math
import os
import shutil
import subprocess
import tempfile
import unittest

import FreeCAD
from freecad_helpers import base_shape
import Part

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SHARED_MODELS = os.path.join(os.path.dirname(ROOT), "shared", "models")
TEST_WORK = os.path.join(ROOT, ".test-work")
ENGINE = ["--faces", "8000", "--directions", "120", "--grid-cells", "80"]


def _type(obj):
    return getattr(getattr(obj, "Proxy", None), "Type", None)


def _design(model, size, out):
    r = subprocess.run([os.path.join(ROOT, "metamold"), "design",
                        os.path.join(SHARED_MODELS, model), "-o", out, "--size", str(size),
                        "--work", TEST_WORK, "--progress", "quiet"] + ENGINE,
                       capture_output=True, text=True, timeout=1200)
    if r.returncode != 0:
        raise RuntimeError(f"engine failed on {model}: " + r.stderr[-2000:])


def _path_length(path):
    pts = [FreeCAD.Vector(p) for p in path]
    return sum((pts[i] - pts[i - 1]).Length for i in range(len(pts)))


class _ModelDocument:
    MODEL, SIZE = None, None

    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.mkdtemp(prefix="metamold-fcm-")
        cls.out = os.path.join(cls.tmp, "out")
        _design(cls.MODEL, cls.SIZE, cls.out)
        with open(os.path.join(cls.out, "result.json")) as fh:
            cls.result = json.load(fh)

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.tmp, ignore_errors=True)

    def setUp(self):
        self.doc = FreeCAD.openDocument(os.path.join(self.out, "mold.FCStd"))

    def tearDown(self):
        FreeCAD.closeDocument(self.doc.Name)

    def objects(self, kind):
        return [o for o in self.doc.Objects if _type(o) == kind]

    def metamolds(self):
        return sorted(self.objects("Metamold"), key=lambda o: o.PieceIndex)

    def owner(self, feature):
        return [mm for mm in self.metamolds() if feature in mm.Features][0]

    def assertValidSolid(self, mm):
        self.assertFalse(mm.Shape.isNull(), mm.Label)
        self.assertTrue(mm.Shape.isValid(), mm.Label)
        self.assertEqual(len(mm.Shape.Solids), 1, mm.Label)

    def edit(self, feature, prop, value):
        """Set ``feature.prop``, recompute; (owner, its volume change, other volumes same)."""
        owner = self.owner(feature)
        before = {mm.Name: mm.Shape.Volume for mm in self.metamolds()}
        setattr(feature, prop, value)
        self.doc.recompute()
        self.assertValidSolid(owner)
        for mm in self.metamolds():
            if mm is not owner:
                self.assertAlmostEqual(mm.Shape.Volume, before[mm.Name], places=6)
        return owner, owner.Shape.Volume - before[owner.Name]

    # -- the document -------------------------------------------------------------------
    def test_contract_types_and_valid_solids(self):
        types = {_type(o) for o in self.doc.Objects}
        self.assertLessEqual({"MoldProject", "Segmentation", "Metamold", "PourSpout",
                              "SealingDam", "RegistrationKey"}, types)
        self.assertLessEqual(types, {None, "MoldProject", "Segmentation", "Metamold", "Vent",
                                     "PourSpout", "SealingDam", "RegistrationKey"})
        mms = self.metamolds()
        self.assertEqual(len(mms), len(self.result["pieces"]))
        for mm in mms:
            self.assertValidSolid(mm)
        # one Vent per stretch of a vent inside a piece: a vent that runs along a parting
        # surface is a groove in both pieces, so each vent's line holds one Vent or more
        axis = FreeCAD.Vector(*self.result["resin_pour_direction"])
        axis.normalize()

        def on_line(p, q):
            d = p - q
            return (d - axis * d.dot(axis)).Length < 1e-3
        starts = [FreeCAD.Vector(*v["position"]) for v in self.result["vents"]]
        vents = [v.Position for v in self.objects("Vent")]
        self.assertTrue(all(any(on_line(p, q) for q in starts) for p in vents))
        self.assertTrue(all(any(on_line(p, q) for p in vents) for q in starts))
        self.assertEqual(len(self.objects("SealingDam")), 2 * self.result["dams"])
        for v in self.objects("Vent") + self.objects("PourSpout"):
            self.assertEqual(v.getTypeIdOfProperty("Diameter"), "App::PropertyLength")
        project = self.objects("MoldProject")[0]
        self.assertTrue(all(s.endswith(": done") for s in project.StageStatus))

    def test_metamolds_carry_their_dams_and_match_the_stl_volume(self):
        import Mesh
        for mm in self.metamolds():
            self.assertTrue(any(_type(f) == "SealingDam" for f in mm.Features), mm.Label)
            stl = Mesh.Mesh(os.path.join(self.out, f"metamold_{mm.PieceIndex}.stl"))
            # the document's base is decimated to 8,000 triangles (core.mold.document)
            self.assertAlmostEqual(mm.Shape.Volume / stl.Volume, 1.0, delta=0.005)

    # -- each feature type's main dimension ------------------------------------------------
    def test_vent_diameter_changes_the_volume_by_the_cylinder(self):
        vent = (self.objects("Vent") + self.objects("PourSpout"))[0]  # bunny: spout only
        owner = self.owner(vent)
        r1 = float(vent.Diameter) / 2.0
        r2 = r1 + 0.5
        _, dv = self.edit(vent, "Diameter", 2.0 * r2)
        outside = vent.Shape.cut(base_shape(owner))   # the rod's length outside the body
        expected = outside.Volume / (math.pi * r2 ** 2) * math.pi * (r2 ** 2 - r1 ** 2)
        self.assertGreater(expected, 0.0)
        self.assertAlmostEqual(dv / expected, 1.0, delta=0.03)

    def test_key_diameter_changes_the_volume_by_the_sphere_caps(self):
        for op in ("Add", "Subtract"):
            key = [k for k in self.objects("RegistrationKey") if k.Operation == op][0]
            owner = self.owner(key)
            base = base_shape(owner)
            old = key.Shape.copy()
            _, dv = self.edit(key, "Diameter", float(key.Diameter) + 2.0)
            if op == "Add":     # the peg outside the body grows
                expected = key.Shape.cut(base).Volume - old.cut(base).Volume
            else:               # the hole inside the body grows
                expected = -(key.Shape.common(base).Volume - old.common(base).Volume)
            self.assertGreater(abs(expected), 1.0, op)
            # measured on the true spheres; the metamold's key is the engine's 24-segment
            # polyhedron (objects.metamold.feature_manifold), 3.9% less in volume
            from MetamoldWorkbench.paths import import_manifold3d
            from MetamoldWorkbench.objects.metamold import ROUND_SEGMENTS
            expected *= import_manifold3d().Manifold.sphere(1.0, ROUND_SEGMENTS).volume() / (
                4.0 * math.pi / 3.0)
            self.assertAlmostEqual(dv / expected, 1.0, delta=0.02, msg=op)

    def test_dam_width_changes_the_volume_by_half_the_tube(self):
        for op, sign in (("Add", 1.0), ("Subtract", -1.0)):
            dam = [d for d in self.objects("SealingDam") if d.Operation == op][0]
            w1 = float(dam.Width)
            w2 = w1 + 1.0
            _, dv = self.edit(dam, "Width", w2)
            # the dam is centred on the parting surface: half the tube is outside (ridge)
            # or inside (groove) the metamold
            expected = sign * 0.5 * math.pi * (w2 ** 2 - w1 ** 2) / 4.0 * \
                _path_length(dam.Path)
            self.assertAlmostEqual(dv / expected, 1.0, delta=0.15, msg=op)

    def test_spout_length_changes_the_volume_by_the_cylinder(self):
        spout = self.objects("PourSpout")[0]
        r = float(spout.Diameter) / 2.0
        _, dv = self.edit(spout, "Length", float(spout.Length) + 5.0)
        self.assertAlmostEqual(dv / (math.pi * r * r * 5.0), 1.0, delta=0.03)

    # -- persistence, failure -------------------------------------------------------------
    def test_save_close_reopen_recompute_keeps_volumes(self):
        vent = (self.objects("Vent") + self.objects("PourSpout"))[0]
        vent.Diameter = float(vent.Diameter) + 1.0
        self.doc.recompute()
        vols = [mm.Shape.Volume for mm in self.metamolds()]
        path = os.path.join(self.tmp, f"reopen-{self.MODEL}.FCStd")
        self.doc.saveAs(path)
        FreeCAD.closeDocument(self.doc.Name)
        self.doc = FreeCAD.openDocument(path)
        for o in self.doc.Objects:
            o.touch()
        self.doc.recompute()
        for v, mm in zip(vols, self.metamolds()):
            self.assertValidSolid(mm)
            self.assertAlmostEqual(mm.Shape.Volume, v, delta=1e-6 * v)

    def test_engine_failure_leaves_the_document_as_it_was(self):
        from MetamoldWorkbench import client, rebuild
        bad = os.path.join(self.tmp, "corrupt.stl")
        with open(bad, "wb") as fh:
            fh.write(b"solid x\n facet normal 0 0 1\n  outer loop\n   vertex 0 0 nan\n")
        project = self.objects("MoldProject")[0]
        names = sorted(o.Name for o in self.doc.Objects)
        vols = [mm.Shape.Volume for mm in self.metamolds()]
        project.SourceMesh = bad
        self.assertIn("prepare: stale", project.StageStatus)
        with self.assertRaises(client.EngineError):
            rebuild.rebuild(self.doc, work=TEST_WORK)
        self.assertTrue(project.LastError, "the error is in the project's status")
        self.assertEqual(sorted(o.Name for o in self.doc.Objects), names)
        for v, mm in zip(vols, self.metamolds()):
            self.assertAlmostEqual(mm.Shape.Volume, v, delta=1e-9 * v)


class TestBunnyDocument(_ModelDocument, unittest.TestCase):
    MODEL, SIZE = "bunny.off", 100

    def test_rebuild_after_a_clearance_change(self):
        """`metamold rebuild --set Clearance=14`: parting onward recomputed, box 4 mm wider;
        the document's exploded view is made again, of the new objects, at its Distance."""
        from MetamoldWorkbench import make
        path = os.path.join(self.tmp, "rebuild.FCStd")
        shutil.copyfile(os.path.join(self.out, "mold.FCStd"), path)
        before = [mm.Shape.BoundBox for mm in self.metamolds()]
        doc = FreeCAD.openDocument(path)
        try:
            make.make_exploded_view(doc, 77.0)
            # the user's changes since the build: a key added, a vent made wider
            from freecad_helpers import shared_parting_point
            mms = sorted([o for o in doc.Objects if _type(o) == "Metamold"],
                         key=lambda o: o.PieceIndex)
            point = shared_parting_point(mms[0], mms[1])
            self.assertIsNotNone(point)
            make.add_feature_at(mms[0], point, "Key")
            vent = [o for o in doc.Objects if _type(o) == "Vent"][0]
            vent_piece = [m for m in mms if vent in m.Features][0].PieceIndex
            vent_at, wider = FreeCAD.Vector(vent.Position), float(vent.Diameter) + 0.5
            vent.Diameter = wider
            doc.recompute()
            doc.save()
        finally:
            FreeCAD.closeDocument(doc.Name)
        r = subprocess.run([os.path.join(ROOT, "metamold"), "rebuild", path, "--set",
                            "Clearance=14", "--work", TEST_WORK, "--progress", "quiet"],
                           capture_output=True, text=True, timeout=1200)
        self.assertEqual(r.returncode, 0, r.stderr[-1500:])
        doc = FreeCAD.openDocument(path)
        try:
            project = [o for o in doc.Objects if _type(o) == "MoldProject"][0]
            self.assertAlmostEqual(float(project.Clearance), 14.0)
            self.assertTrue(all(s.endswith(": done") for s in project.StageStatus))
            self.assertEqual(project.LastError, "")
            mms = sorted([o for o in doc.Objects if _type(o) == "Metamold"],
                         key=lambda o: o.PieceIndex)
            self.assertEqual([m.Label for m in mms],
                             [f"Metamold{i}" for i in range(len(mms))])
            # the box grows by 4 mm on each side: each metamold spans 8 mm more along its
            # two widest axes, up to 8 * sqrt(2) where the box is turned about an axis
            for b0, mm in zip(before, mms):
                self.assertTrue(mm.Shape.isValid())
                spans0 = sorted([b0.XLength, b0.YLength, b0.ZLength])[1:]
                b1 = mm.Shape.BoundBox
                spans1 = sorted([b1.XLength, b1.YLength, b1.ZLength])[1:]
                for s0, s1 in zip(spans0, spans1):
                    self.assertTrue(7.5 <= s1 - s0 <= 8.0 * 2 ** 0.5 + 0.5, (s0, s1))
            # Result holds the new design's result.json
            self.assertEqual(len(json.loads(project.Result)["pieces"]), len(mms))
            # the user's key pair and wider vent came through the Re-solve, not doubled
            keys = [o for o in doc.Objects if _type(o) == "RegistrationKey"
                    and (o.Position - point).Length < 1e-6]
            self.assertEqual(sorted((k.Operation, [m.PieceIndex for m in mms
                                                   if k in m.Features][0]) for k in keys),
                             [("Add", 0), ("Subtract", 1)])
            self.assertTrue(all(k.EngineState == "" for k in keys))
            # the edited vent is the only one of its metamold there: it took the place of the
            # engine's new vent within 2 mm, or stands alone where the engine put none
            near = [v for v in mms[vent_piece].Features if _type(v) == "Vent"
                    and (v.Position - vent_at).Length < 2.0]
            self.assertEqual(len(near), 1)
            self.assertAlmostEqual(float(near[0].Diameter), wider)
            self.assertEqual(near[0].EngineState, "")
            self.assertEqual(len([v for v in doc.Objects if _type(v) == "Vent"
                                  and v.EngineState == ""]), 1)
            evs = [o for o in doc.Objects if _type(o) == "ExplodedView"]
            self.assertEqual(len(evs), 1)
            self.assertAlmostEqual(float(evs[0].Distance), 77.0)
            links = [o for o in evs[0].Group if o.TypeId == "App::Link"]
            self.assertEqual(sorted(o.LinkedObject.Name for o in links),
                             sorted(m.Name for m in mms))
            walls = sum(len(m.WallIndices) for m in mms)
            self.assertEqual(len(evs[0].Group), 2 * len(mms) + walls + 1)
            for link in links:
                d = FreeCAD.Vector(link.LinkedObject.Direction)
                d.normalize()
                shift = Part.getShape(link).BoundBox.Center - \
                    link.LinkedObject.Shape.BoundBox.Center
                self.assertTrue(shift.isEqual(d * 77.0, 1e-3), shift)
        finally:
            FreeCAD.closeDocument(doc.Name)


class TestFertilityDocument(_ModelDocument, unittest.TestCase):
    MODEL, SIZE = "fertility.off", 120
