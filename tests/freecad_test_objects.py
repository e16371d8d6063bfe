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
from freecad_helpers import base_shape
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

    def test_a_faceted_metamold_is_valid_as_claimed(self):
        """A Metamold recomputed through the mesh path is taken as one valid solid without
        OpenCASCADE's check (objects.metamold.faceted); the check agrees. One whose Shape
        did not come that way (a document just opened) is checked."""
        from MetamoldWorkbench.objects.metamold import is_one_valid_solid
        for mm in self.metamolds():
            self.assertFalse(getattr(mm.Proxy, "valid_by_construction", False))
            mm.touch()
        self.doc.recompute()
        for mm in self.metamolds():
            self.assertTrue(mm.Proxy.valid_by_construction, mm.Label)
            self.assertTrue(is_one_valid_solid(mm))
            self.assertTrue(mm.Shape.isValid() and len(mm.Shape.Solids) == 1)

    def test_walls_and_silicone_pieces_are_in_the_document(self):
        """Each metamold carries its four printable side walls (the engine's wall_<n>.stl);
        the Segmentation carries the silicone pieces with their volumes."""
        import json
        result = json.load(open(os.path.join(self.out, "result.json")))
        seen = []
        for mm in self.metamolds():
            self.assertEqual(len(mm.Walls.Solids), 4)
            self.assertEqual(len(mm.WallIndices), 4)
            for n, solid in zip(mm.WallIndices, mm.Walls.Solids):
                self.assertTrue(solid.isValid())
                stl = Mesh.Mesh(os.path.join(self.out, f"wall_{n}.stl"))
                self.assertAlmostEqual(solid.Volume / stl.Volume, 1.0, delta=1e-3)
            seen += list(mm.WallIndices)
        walls = [f for f in os.listdir(self.out) if f.startswith("wall_")]
        self.assertEqual(sorted(seen), list(range(len(walls))))
        seg = [o for o in self.doc.Objects if _type(o) == "Segmentation"][0]
        self.assertEqual(sum(seg.PieceFaceCounts), seg.SiliconePieces.CountFacets)
        for i, p in enumerate(result["pieces"]):
            self.assertAlmostEqual(seg.PieceVolumes[i] / p["silicone_volume_mm3"], 1.0,
                                   delta=1e-6)
            piece = seg.Proxy.piece_mesh(seg, i)
            self.assertTrue(piece.isSolid() and piece.CountFacets == seg.PieceFaceCounts[i])
            # decimated for display: still the piece's volume within 2%
            self.assertAlmostEqual(piece.Volume / p["silicone_volume_mm3"], 1.0, delta=0.02)

    def test_exploded_view_moves_parts_along_their_directions(self):
        """Fig. 2: metamolds (links), walls, silicone pieces and the model; each moved along
        its piece's direction; Distance spreads them; links follow a spout edit."""
        from MetamoldWorkbench import make, rebuild
        from MetamoldWorkbench.objects import assembly
        ev = make.make_exploded_view(self.doc)
        dist = float(ev.Distance)
        self.assertGreater(dist, 10.0)
        members = {o.Name: o for o in ev.Group}
        mms = self.metamolds()
        n_walls = sum(len(mm.WallIndices) for mm in mms)
        self.assertEqual(len(members), 2 * len(mms) + n_walls + 1)
        shapes = []
        for mm in mms:
            d = FreeCAD.Vector(mm.Direction)
            d.normalize()
            link = members["Exploded" + mm.Name]
            self.assertTrue(link.LinkPlacement.Base.isEqual(d * (assembly.METAMOLD * dist),
                                                            1e-6))
            s = Part.getShape(link)
            shift = s.BoundBox.Center - mm.Shape.BoundBox.Center
            self.assertTrue(shift.isEqual(d * dist, 1e-3), shift)
            shapes.append(s)
            piece = members[f"ExplodedPiece{mm.PieceIndex}"]
            self.assertTrue(piece.Placement.Base.isEqual(d * (assembly.SILICONE * dist),
                                                         1e-6))
            for n in mm.WallIndices:
                w = members[f"ExplodedWall{n}"].Placement.Base
                self.assertAlmostEqual(w.dot(d), assembly.METAMOLD * dist, delta=1e-6)
                side = w - d * w.dot(d)          # and outwards, away from the model
                self.assertAlmostEqual(side.Length, assembly.WALL_OUT * dist, delta=1e-6)
        self.assertTrue(members["ExplodedModel"].Placement.Base.isEqual(FreeCAD.Vector(),
                                                                        1e-9))
        # the two metamolds (opposite directions on a sphere) come apart
        self.assertLess(shapes[0].common(shapes[1]).Volume, 1e-6)
        ev.Distance = 2 * dist
        self.doc.recompute()
        link = members["Exploded" + mms[0].Name]
        self.assertAlmostEqual(link.LinkPlacement.Base.Length, 2 * dist, delta=1e-6)
        spout = [o for o in self.doc.Objects if _type(o) == "PourSpout"][0]
        owner = [mm for mm in mms if spout in mm.Features][0]
        spout.Diameter = float(spout.Diameter) + 2.0
        self.doc.recompute()
        self.assertAlmostEqual(Part.getShape(members["Exploded" + owner.Name]).Volume,
                               owner.Shape.Volume, delta=1e-6 * owner.Shape.Volume)
        rebuild.remove_exploded_views(self.doc)
        self.assertFalse([o for o in self.doc.Objects if o.Name.startswith("Exploded")])

    def test_a_side_wall_splits_like_a_metamold(self):
        """A PrintSplit of a side wall (Wall = its number): two parts that add up to it."""
        from MetamoldWorkbench import make, rebuild
        from MetamoldWorkbench.objects.metamold import wall_solid
        mm = self.metamolds()[0]
        n = mm.WallIndices[0]
        wall = wall_solid(mm, n)
        bb = wall.BoundBox
        k = max(range(3), key=lambda i: (bb.XLength, bb.YLength, bb.ZLength)[i])
        axis = [0.0, 0.0, 0.0]
        axis[k] = 1.0
        cut = {"normal": axis, "offset_mm": bb.Center[k], "dowels": []}
        sp = make.make_print_split(mm, [cut], [(1, 0, 0), (0, 1, 0), (0, 0, 1)], wall=n)
        self.doc.recompute()
        parts = sp.Shape.Solids
        self.assertEqual(len(parts), 2)
        self.assertAlmostEqual(sum(s.Volume for s in parts) / wall.Volume, 1.0, delta=1e-6)
        length = (bb.XLength, bb.YLength, bb.ZLength)[k]
        for s in parts:
            self.assertAlmostEqual((s.BoundBox.XLength, s.BoundBox.YLength,
                                    s.BoundBox.ZLength)[k], length / 2, delta=1e-3 * length)
        names = [os.path.basename(p) for p in rebuild.export(self.doc, os.path.join(
            self.tmp, "wall-split"), "stl")]
        self.assertIn(f"Wall{n}_part0.stl", names)
        self.assertIn(f"Wall{n}_part1.stl", names)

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
        outside = spout.Shape.cut(base_shape(owner))
        expected = (outside.Volume / (math.pi * r2 ** 2)) * math.pi * (r2 ** 2 - r1 ** 2)
        self.assertTrue(owner.Shape.isValid() and len(owner.Shape.Solids) == 1)
        self.assertAlmostEqual((owner.Shape.Volume - v0) / expected, 1.0, delta=0.03)
        self.assertGreater(owner.Shape.Volume - v0, 0.5 * math.pi * (r2 ** 2 - r1 ** 2) * 10)
        self.assertAlmostEqual(other.Shape.Volume, v_other, places=6)  # only its metamold

    def test_add_key_makes_the_peg_and_the_hole_on_the_two_metamolds_that_meet_there(self):
        from MetamoldWorkbench import make
        mm0, mm1 = self.metamolds()[:2]
        from freecad_helpers import shared_parting_point
        point = shared_parting_point(mm0, mm1)
        self.assertIsNotNone(point, "no shared parting-face point clear of the features")
        v0, v1 = mm0.Shape.Volume, mm1.Shape.Volume
        seen = []
        peg = make.add_feature_at(mm0, point, "Key", progress=lambda *step: seen.append(step))
        # the GUI's progress: each metamold the key changes, one step before its recompute
        self.assertEqual(sorted(seen), [(0, 2, mm0.Label), (1, 2, mm1.Label)])
        new = [f for f in self.doc.Objects if _type(f) == "RegistrationKey"
               and (f.Position - point).Length < 1e-9]
        self.assertEqual(len(new), 2)
        self.assertIn(peg, mm0.Features)
        self.assertEqual(peg.Operation, "Add")
        hole = [f for f in new if f is not peg][0]
        self.assertIn(hole, mm1.Features)
        self.assertEqual(hole.Operation, "Subtract")
        for mm in (mm0, mm1):
            self.assertTrue(mm.Shape.isValid() and len(mm.Shape.Solids) == 1)
        # the peg adds to one metamold and the hole takes from the other (how much depends
        # on the face there: the point may lie where the parting face meets the box or the
        # cavity)
        half = 0.5 * 4.0 / 3.0 * math.pi * (float(peg.Diameter) / 2.0) ** 3
        added, taken = (mm0.Shape.Volume - v0) / half, (v1 - mm1.Shape.Volume) / half
        self.assertTrue(0.1 < added < 2.0 and 0.1 < taken < 2.0, (added, taken, point))

    def test_a_feature_cancelled_at_its_progress_leaves_the_document_as_before(self):
        """Cancel in the GUI's progress dialog (the step function returns False) inside the
        command's transaction: no new object, the same features, the same shapes."""
        from MetamoldWorkbench import make
        from freecad_helpers import shared_parting_point
        mm0, mm1 = self.metamolds()[:2]
        point = shared_parting_point(mm0, mm1)
        names = sorted(o.Name for o in self.doc.Objects)
        features = [[f.Name for f in mm.Features] for mm in (mm0, mm1)]
        volumes = [mm.Shape.Volume for mm in (mm0, mm1)]
        undo = self.doc.UndoMode
        self.doc.UndoMode = 1           # as in the GUI; freecadcmd's documents keep no undo
        try:
            with self.assertRaises(make.Cancelled):
                with make.transaction(self.doc, "Add key"):
                    make.add_feature_at(mm0, point, "Key", progress=lambda *step: False)
        finally:
            self.doc.UndoMode = undo
        self.assertEqual(sorted(o.Name for o in self.doc.Objects), names)
        self.assertEqual([[f.Name for f in mm.Features] for mm in (mm0, mm1)], features)
        self.doc.recompute()
        for mm, v in zip((mm0, mm1), volumes):
            self.assertAlmostEqual(mm.Shape.Volume, v, delta=1e-9 * v)

    def test_a_dam_opened_into_a_run_is_a_capped_tube_and_its_metamolds_stay_solid(self):
        dams = [o for o in self.doc.Objects if _type(o) == "SealingDam"]
        self.assertEqual(len(dams), 2)      # the ridge and its groove
        self.assertTrue(all(d.Closed for d in dams))
        ring = dams[0].Shape.Volume
        pts = list(dams[0].Path)
        loop = sum((pts[k] - pts[k - 1]).Length for k in range(len(pts)))
        half = pts[:len(pts) // 2]
        run = sum((half[k] - half[k - 1]).Length for k in range(1, len(half)))
        for d in dams:
            d.Path, d.Closed = half, False
        self.doc.recompute()
        # a tube's volume is its cross-section times its length; the caps are flat
        self.assertAlmostEqual(dams[0].Shape.Volume / ring, run / loop, delta=0.03)
        for mm in self.metamolds():
            self.assertTrue(mm.Shape.isValid() and len(mm.Shape.Solids) == 1)

    def test_a_dam_picked_at_four_points_is_laid_on_the_parting_face(self):
        """Four points picked on a metamold's parting face, 3 mm outside the engine's ridge:
        Add dam's path runs through them on that metamold's base body (every sample within
        0.01 mm of it, at most one width apart), and both metamolds count as touched there,
        so the ridge gets its groove. (The dam's recompute is the GUI test's Add dam and
        test_a_dam_opened_into_a_run's.)"""
        import numpy as np
        from MetamoldWorkbench import make
        from MetamoldWorkbench.core.geometry import surface_path
        ridge = [o for o in self.doc.Objects if _type(o) == "SealingDam"
                 and o.Operation == "Add"][0]
        mm = [m for m in self.metamolds() if ridge in m.Features][0]
        V, F = make.mesh_arrays(mm.BaseMesh)
        path = np.array([[p.x, p.y, p.z] for p in ridge.Path])
        c = path.mean(axis=0)
        out = [path[k * len(path) // 4] for k in range(4)]
        out = [p + 3.0 * (p - c) / np.linalg.norm(p - c) for p in out]
        on, _ = surface_path.closest_points(np.array(out), V, F)
        picks = [FreeCAD.Vector(*p) for p in on.tolist()]
        width = float(ridge.Width)
        laid = make._laid_on_base(mm, picks, step=width)
        new = np.array([[p.x, p.y, p.z] for p in laid])
        self.assertGreater(len(new), 20)
        back, _ = surface_path.closest_points(new, V, F)
        self.assertLess(float(np.linalg.norm(back - new, axis=1).max()), 0.01)
        gaps = np.linalg.norm(np.roll(new, -1, axis=0) - new, axis=1)
        self.assertLessEqual(float(gaps.max()), width + 1e-6)
        for p in picks:
            self.assertLess(float(np.linalg.norm(new - [p.x, p.y, p.z], axis=1).min()), 0.01)
        self.assertTrue(all(make._touches(m, picks, 1.0) for m in self.metamolds()))
        # a pick 2 mm beyond the corner of both bases' bounding box touches no metamold
        top = np.max([make.mesh_arrays(m.BaseMesh)[0].max(axis=0) for m in self.metamolds()], axis=0)
        corner = FreeCAD.Vector(*(top + 2.0 / np.sqrt(3.0)))
        self.assertFalse(any(make._touches(m, picks + [corner], 1.0) for m in self.metamolds()))

    def test_add_vent_runs_through_every_piece_its_channel_crosses(self):
        """A vent picked on the parting face of the lower metamold rises through the upper
        piece's silicone: the upper metamold gets the same rod from where it enters."""
        import json
        from MetamoldWorkbench import make
        from freecad_helpers import shared_parting_point
        result = json.load(open(os.path.join(self.out, "result.json")))
        up = FreeCAD.Vector(*result["resin_pour_direction"])
        low, high = sorted(self.metamolds()[:2], key=lambda mm: mm.Direction.dot(up))
        point = shared_parting_point(low, high)
        self.assertIsNotNone(point)
        v_high = high.Shape.Volume
        before = list(high.Features)
        vent = make.add_feature_at(low, point, "Vent")
        self.assertIn(vent, low.Features)
        (twin,) = [f for f in high.Features if f not in before]
        self.assertEqual(_type(twin), "Vent")
        # on the same axis, starting where the channel enters the upper piece: on that
        # piece's boundary, which its metamold's base mesh carries (within the decimation
        # of the piece mesh and of the body)
        from freecad_helpers import point_mesh_distance
        off = (twin.Position - point) - up * (twin.Position - point).dot(up)
        self.assertLess(off.Length, 1e-6)
        self.assertGreater((twin.Position - point).dot(up), -1.5)
        pts, tris = high.BaseMesh.Topology
        self.assertLess(point_mesh_distance(tuple(twin.Position), [tuple(q) for q in pts],
                                            tris), 1.5)
        self.assertAlmostEqual(float(twin.Diameter), float(vent.Diameter))
        for mm in (low, high):
            self.assertTrue(mm.Shape.isValid() and len(mm.Shape.Solids) == 1)
        self.assertGreater(high.Shape.Volume, v_high)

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
        # OpenCASCADE reads a faceted STEP in about a minute here, so one of the two (the
        # writer is the same; tests/test_design.py parses both with its own reader)
        for i in range(1):
            s = Part.Shape()
            s.read(os.path.join(self.out, f"metamold_{i}.step"))
            self.assertEqual(len(s.Solids), 1)
            self.assertTrue(s.Solids[0].isValid())
            stl = Mesh.Mesh(os.path.join(self.out, f"metamold_{i}.stl"))
            self.assertAlmostEqual(s.Solids[0].Volume / stl.Volume, 1.0, delta=0.001)

    def test_export_step_stl_and_3mf_after_an_edit(self):
        """`metamold export`: one file per Metamold and side wall in each format asked (three
        from one opening of the document), each the edited solid, in mm."""
        import re
        import xml.etree.ElementTree as ET
        import zipfile
        spout = [o for o in self.doc.Objects if _type(o) == "PourSpout"][0]
        spout.Diameter = float(spout.Diameter) + 2.0
        self.doc.recompute()
        edited = os.path.join(self.tmp, "edited.FCStd")
        self.doc.saveAs(edited)
        vols = {mm.Label: mm.Shape.Volume for mm in self.metamolds()}
        vols.update({f"Wall{n}": s.Volume for mm in self.metamolds()
                     for n, s in zip(mm.WallIndices, mm.Walls.Solids)})
        self.assertEqual(len(vols), 2 + 8)
        folder = os.path.join(self.tmp, "export")       # three formats, one opening
        r = subprocess.run([os.path.join(ROOT, "metamold"), "export", edited, "--format",
                            "step,STL,3mf,stl", "-o", folder], capture_output=True, text=True,
                           timeout=600)
        self.assertEqual(r.returncode, 0, r.stderr[-1500:])
        self.assertEqual(sorted(os.listdir(folder)),
                         sorted(f"{k}.{fmt}" for k in vols for fmt in ("step", "stl", "3mf")))
        self.assertEqual(r.stderr.count("  wrote "), 3 * len(vols))
        got_of = {}
        for fmt in ("step", "stl", "3mf"):
            for label, v in vols.items():
                path = os.path.join(folder, f"{label}.{fmt}")
                if fmt == "step":     # the command line's kind: the engine's faceted solid
                    with open(path) as fh:
                        self.assertIn("=FACETED_BREP(", fh.read())
                    s = Part.Shape()
                    s.read(path)
                    self.assertEqual(len(s.Solids), 1)
                    self.assertTrue(s.Solids[0].isValid())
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
                got_of[label, fmt] = got
        for label in vols:      # STL and STEP of the same body (CONTRACT), 0.1%
            self.assertAlmostEqual(got_of[label, "step"] / got_of[label, "stl"], 1.0,
                                   delta=0.001, msg=label)


    def test_export_step_without_the_engine_falls_back_to_opencascade(self):
        """Without the engine's Python, Export's STEP is OpenCASCADE's of the shape (not the
        engine's faceted kind), still one valid solid of the metamold's volume."""
        from MetamoldWorkbench import paths, rebuild
        from MetamoldWorkbench.objects.base import find
        first = find(self.doc, "Metamold")[0]
        folder = os.path.join(self.tmp, "export-no-engine")
        saved = paths.engine_python
        paths.engine_python = lambda: os.path.join(self.tmp, "no-such-python")
        try:
            written = rebuild.export(self.doc, folder, "step",
                                     progress=lambda done, total, label: done < 1)
        finally:
            paths.engine_python = saved
        self.assertEqual([os.path.basename(p) for p in written], [f"{first.Label}.step"])
        self.assertEqual(os.listdir(folder), [f"{first.Label}.step"])   # no STL left over
        with open(written[0]) as fh:
            self.assertNotIn("=FACETED_BREP(", fh.read())
        s = Part.Shape()
        s.read(written[0])
        self.assertTrue(s.Solids[0].isValid())
        self.assertAlmostEqual(s.Solids[0].Volume / first.Shape.Volume, 1.0, delta=1e-6)

    def test_export_reports_each_file_and_stops_when_asked(self):
        """The GUI's Export shows a step per file: ``progress`` sees (done, total, label)
        before each, in order; returning False after two files leaves exactly those two,
        whole (each reads back as one mesh of its solid's volume)."""
        from MetamoldWorkbench import rebuild
        seen = []

        def progress(done, total, label):
            seen.append((done, total, label))
            return done < 2
        folder = os.path.join(self.tmp, "export-progress")
        written = rebuild.export(self.doc, folder, "stl", progress=progress)
        self.assertEqual([d for d, _, _ in seen], [0, 1, 2])
        self.assertEqual({t for _, t, _ in seen}, {2 + 8})
        self.assertEqual([os.path.basename(p) for p in written],
                         [f"{label}.stl" for _, _, label in seen[:2]])
        self.assertEqual(sorted(os.listdir(folder)), sorted(os.path.basename(p) for p in written))
        from MetamoldWorkbench.objects.base import find
        first = find(self.doc, "Metamold")[0]
        self.assertEqual(seen[0][2], first.Label)
        self.assertAlmostEqual(Mesh.Mesh(written[0]).Volume / first.Shape.Volume, 1.0,
                               delta=0.01)


class TestParameterTable(unittest.TestCase):
    """MoldProject's properties and a rebuild's engine arguments come from core.params."""

    def setUp(self):
        self.doc = FreeCAD.newDocument("ParamTable")
        self.tmp = tempfile.mkdtemp(prefix="metamold-params-")
        self.model = os.path.join(self.tmp, "s.stl")
        _write_sphere_stl(self.model, 10.0)

    def tearDown(self):
        FreeCAD.closeDocument(self.doc.Name)
        shutil.rmtree(self.tmp, ignore_errors=True)

    def test_every_project_parameter_is_a_property_with_its_default(self):
        from MetamoldWorkbench import make
        from MetamoldWorkbench.core import params
        from MetamoldWorkbench.objects.project import FIRST_STALE
        pr = make.make_project(self.doc, self.model)
        for p in params.PARAMS:
            if not p.prop:
                continue
            self.assertEqual(pr.getTypeIdOfProperty(p.prop), p.prop_type, p.name)
            v = getattr(pr, p.prop)
            v = float(v.Value) if hasattr(v, "Value") else v
            want = params.property_value(p)
            self.assertEqual(list(v) if isinstance(v, (list, tuple)) else v,
                             want if want is not None else [], p.name)
            self.assertEqual(FIRST_STALE[p.prop], p.stage)

    def test_engine_arguments_reproduce_the_project(self):
        from MetamoldWorkbench import make, rebuild
        from MetamoldWorkbench.core import cli
        pr = make.make_project(self.doc, self.model, size=60.0, directions=162,
                               clearance_mm=12.5, fixed_directions=[(0, 0, 1)],
                               forbidden_cones=[((1, 0, 0), 25.0)], shrinkage=1.2,
                               largest=True)
        args = rebuild.engine_args(pr, os.path.join(self.tmp, "out"))
        p = cli._params(cli.build_parser().parse_args(args))
        self.assertEqual((p.size, p.directions, p.clearance_mm, p.largest),
                         (60.0, 162, 12.5, True))
        self.assertEqual(p.fixed_directions, [[0.0, 0.0, 1.0]])
        self.assertEqual(p.forbidden_cones, [[[1.0, 0.0, 0.0], 25.0]])
        self.assertAlmostEqual(p.shrinkage, 0.012)
        self.assertEqual((p.max_pieces, p.faces, p.vent_diameter_mm), (3, 60000, 3.0))



class TestPrintedPipe(unittest.TestCase):
    """A Vent with a PipeDiameter is a peg, and its Metamold makes the printed pipe that
    stands on it (§5.2, Fig. 12), as the engine's channels.pipe_solid; Export writes it."""

    def test_a_pipe_stands_on_its_peg_and_is_exported(self):
        from MetamoldWorkbench import make, rebuild
        from MetamoldWorkbench.core.mold.channels import SOCKET_CLEARANCE_MM as c
        tmp = tempfile.mkdtemp(prefix="metamold-pipe-")
        self.addCleanup(shutil.rmtree, tmp, True)
        doc = FreeCAD.newDocument("PipeTest")
        self.addCleanup(FreeCAD.closeDocument, doc.Name)
        base = os.path.join(tmp, "base.stl")
        Mesh.Mesh(Part.makeBox(40, 30, 20).tessellate(0.1)).write(base)
        mm = make.make_metamold(doc, base, 0, (0, 0, 1))
        # on the box's side face x = 40, across the piece's pull (z): a peg and a pipe
        peg_d, peg_l, embed, pipe_d, pipe_l = 2.0, 3.0, 1.0, 4.0, 20.0
        vent = make.make_feature_from_engine(mm, {      # as build.json lists a peg
            "type": "vent", "sign": 1, "position": [40, 15, 10], "axis": [1, 0, 0],
            "diameter": peg_d, "length": peg_l, "extra": 0.0, "embed": embed, "pipe": True,
            "pipe_spec": {"diameter": pipe_d, "length": pipe_l}})
        doc.recompute()
        self.assertTrue(mm.Shape.isValid())
        self.assertAlmostEqual(mm.Shape.Volume, 40 * 30 * 20 + math.pi * peg_l,
                               delta=0.02 * math.pi * peg_l)     # the peg, 1 mm in radius
        pipes = mm.Pipes.Solids
        self.assertEqual(len(pipes), 1)
        pipe = pipes[0]
        self.assertTrue(pipe.isValid())
        want = math.pi * ((pipe_d / 2) ** 2 * pipe_l - ((peg_d + c) / 2) ** 2 * (peg_l + c))
        self.assertAlmostEqual(pipe.Volume, want, delta=1e-6 * want)
        self.assertLess(pipe.common(mm.Shape).Volume, 1e-6)     # it stands on the face
        V3 = FreeCAD.Vector
        mid = V3(40 + peg_l / 2, 15, 10)        # half way up the peg: metamold, in the socket
        ring = mid + V3(0, 0.5 * ((peg_d + c) / 2 + pipe_d / 2), 0)
        self.assertTrue(mm.Shape.isInside(mid, 1e-6, True))
        self.assertFalse(pipe.isInside(mid, 1e-6, True))
        self.assertTrue(pipe.isInside(ring, 1e-6, True))
        self.assertLess(pipe.BoundBox.XMin, 40 + 1e-6 + 1e-3)
        self.assertAlmostEqual(pipe.BoundBox.XMax, 40 + pipe_l, delta=1e-6)
        # Re-solve carries the pipe with the vent; Export writes it beside the metamold
        self.assertEqual((vent.Proxy.state(vent)["PipeDiameter"],
                          vent.Proxy.state(vent)["PipeLength"]), (pipe_d, pipe_l))
        out = os.path.join(tmp, "export")
        written = rebuild.export(doc, out, ["stl"])
        self.assertEqual(sorted(os.path.basename(f) for f in written),
                         ["Metamold0.stl", "Pipe0.stl"])
        m = Mesh.Mesh(os.path.join(out, "Pipe0.stl"))
        self.assertTrue(m.isSolid())
        self.assertAlmostEqual(m.Volume, want, delta=0.01 * want)
        # the exploded view pulls it off its peg along its own axis, beyond its metamold
        from MetamoldWorkbench.objects import assembly
        ev = make.make_exploded_view(doc, 50.0)
        doc.recompute()
        moved = [o for o in ev.Group if o.Name.startswith("ExplodedPipe")]
        self.assertEqual(len(moved), 1)
        self.assertAlmostEqual(moved[0].Shape.Volume, want, delta=1e-6 * want)
        move = moved[0].Placement.Base
        self.assertAlmostEqual((move - V3(assembly.WALL_OUT * 50.0, 0,
                                          assembly.METAMOLD * 50.0)).Length, 0.0, delta=1e-9)
        # a vent without a pipe makes none; a pipe no wider than its peg's socket is
        # refused, and Export then refuses the document
        vent.PipeDiameter = 0
        doc.recompute()
        self.assertTrue(mm.Pipes.isNull() or not mm.Pipes.Solids)
        vent.PipeDiameter = peg_d + 0.2      # wider than the peg, not than its socket
        doc.recompute()
        self.assertIn("Invalid", mm.State)
        with self.assertRaises(ValueError):    # no stale metamold or pipe goes out
            rebuild.export(doc, out, ["stl"])

    def test_add_vent_across_the_pull_is_a_peg_with_a_pipe_through_a_hole_in_the_wall(self):
        """Add vent where the resin direction (x) runs across the piece's silicone pouring
        direction (z): a rod there would hold the silicone, so it is split_pipes' peg and
        pipe; the side wall in its way gets a hole round the pipe, which follows the peg."""
        import json
        from MetamoldWorkbench import make, rebuild
        from MetamoldWorkbench.core.mold import channels
        from MetamoldWorkbench.objects.metamold import wall_solid
        tmp = tempfile.mkdtemp(prefix="metamold-addpipe-")
        self.addCleanup(shutil.rmtree, tmp, True)
        doc = FreeCAD.newDocument("AddPipeTest")
        self.addCleanup(FreeCAD.closeDocument, doc.Name)
        base, wall = os.path.join(tmp, "base.stl"), os.path.join(tmp, "wall.stl")
        Mesh.Mesh(Part.makeBox(40, 30, 20).tessellate(0.1)).write(base)
        t = 3.0     # a side wall beyond the box's face x = 40
        Mesh.Mesh(Part.makeBox(t, 36, 20, FreeCAD.Vector(40, -3, 0)).tessellate(0.1)).write(wall)
        mm = make.make_metamold(doc, base, 0, (0, 0, 1))
        make.set_walls(mm, [wall], [0], [wall])
        project = make.make_project(doc, "")
        project.Result = json.dumps({"resin_pour_direction": [1, 0, 0], "pieces": [
            {"index": 0, "silicone_pour_direction": [0, 0, 1]}]})
        d = float(project.VentDiameter)
        doc.recompute()
        wall_volume = wall_solid(mm, 0).Volume
        self.assertAlmostEqual(wall_volume, t * 36 * 20, delta=1e-6)
        vent = make.add_feature_at(mm, FreeCAD.Vector(40, 15, 10), "Vent")
        self.assertEqual(float(vent.PipeDiameter), d)
        self.assertAlmostEqual(float(vent.Diameter), channels.PEG_SHARE * d)
        self.assertAlmostEqual(float(vent.Length), channels.PEG_MM)
        # the pipe runs out past the wall (5 mm) and grip (PIPE_GRIP_MM) beyond
        self.assertAlmostEqual(float(vent.PipeLength), t + 5.0 + channels.PIPE_GRIP_MM)
        (pipe,) = mm.Pipes.Solids
        self.assertAlmostEqual(pipe.BoundBox.XMax, 40 + t + 5.0 + channels.PIPE_GRIP_MM,
                               delta=1e-6)
        # the wall as printed has a hole the pipe passes with WALL_CLEARANCE_MM of play
        printed = wall_solid(mm, 0)
        r_hole = (d + channels.WALL_CLEARANCE_MM) / 2.0
        self.assertAlmostEqual(wall_volume - printed.Volume, math.pi * r_hole ** 2 * t,
                               delta=1e-6 * wall_volume)
        self.assertLess(printed.common(pipe).Volume, 1e-9)
        # moved along the face, the hole goes with it, and Export writes that wall
        vent.Position = FreeCAD.Vector(40, 8, 6)
        doc.recompute()
        printed = wall_solid(mm, 0)
        self.assertTrue(printed.isInside(FreeCAD.Vector(41.5, 15, 10), 1e-6, True))
        self.assertFalse(printed.isInside(FreeCAD.Vector(41.5, 8, 6), 1e-6, True))
        out = os.path.join(tmp, "export")
        names = sorted(os.path.basename(f) for f in rebuild.export(doc, out, ["stl"]))
        self.assertEqual(names, ["Metamold0.stl", "Pipe0.stl", "Wall0.stl"])
        m = Mesh.Mesh(os.path.join(out, "Wall0.stl"))
        self.assertAlmostEqual(m.Volume, printed.Volume, delta=0.01 * printed.Volume)
        # along the pull the same pick is a plain rod, through no wall
        project.Result = json.dumps({"resin_pour_direction": [0, 0, 1], "pieces": [
            {"index": 0, "silicone_pour_direction": [0, 0, 1]}]})
        rod = make.add_feature_at(mm, FreeCAD.Vector(20, 15, 20), "Vent")
        self.assertEqual((float(rod.PipeDiameter), float(rod.Diameter)), (0.0, d))
        self.assertEqual(len(mm.Pipes.Solids), 1)


class TestMeshSolid(unittest.TestCase):
    """objects.metamold.mesh_solid reads a closed mesh as B-rep text (core.io.brep)."""

    def test_a_closed_mesh_is_the_solid_that_sewing_gives(self):
        import Mesh
        from MetamoldWorkbench.objects.metamold import mesh_solid
        m = Mesh.createSphere(20.0, 30)
        pts, tris = m.Topology
        solid = mesh_solid((pts, tris))
        self.assertEqual(solid.ShapeType, "Solid")
        self.assertTrue(solid.isValid())
        self.assertEqual((len(solid.Faces), len(solid.Edges), len(solid.Vertexes)),
                         (m.CountFacets, m.CountFacets * 3 // 2, m.CountPoints))
        self.assertAlmostEqual(solid.Volume, m.Volume, delta=1e-5 * m.Volume)  # float32
        shell = Part.Shape()
        shell.makeShapeFromMesh((pts, tris), 0.01)
        sewn = Part.makeSolid(shell)
        self.assertAlmostEqual(solid.Volume, abs(sewn.Volume), delta=1e-9 * m.Volume)
        self.assertAlmostEqual(solid.Area, sewn.Area, delta=1e-9 * solid.Area)
        cut = solid.cut(Part.makeBox(40, 40, 40, FreeCAD.Vector(0, -20, -20)))
        self.assertTrue(cut.isValid())
        self.assertAlmostEqual(cut.Volume, solid.Volume / 2.0, delta=1e-2 * solid.Volume)
        inside_out = mesh_solid((pts, [t[::-1] for t in tris]))
        self.assertAlmostEqual(inside_out.Volume, solid.Volume, delta=1e-9 * m.Volume)

    def test_a_saved_metamold_keeps_its_base_body_in_the_file_or_in_its_mesh(self):
        """A Metamold built from a mesh file saves no BaseShape (its DammedMesh holds the
        body, read back on demand); one built from a Part shape has nothing else, and
        saves it. Both recompute to their 40 x 30 x 20 mm box after reopening."""
        from MetamoldWorkbench import make
        from MetamoldWorkbench.objects.metamold import base_shape
        tmp = tempfile.mkdtemp(prefix="metamold-base-")
        self.addCleanup(shutil.rmtree, tmp, True)
        box = Part.makeBox(40, 30, 20)
        stl = os.path.join(tmp, "base.stl")
        Mesh.Mesh(box.tessellate(0.1)).write(stl)
        doc = FreeCAD.newDocument("BaseBodies")
        from_mesh = make.make_metamold(doc, stl, 0, (0, 0, 1)).Name
        from_shape = make.make_metamold(doc, box, 1, (0, 0, -1)).Name
        doc.recompute()
        path = os.path.join(tmp, "bases.FCStd")
        doc.saveAs(path)
        FreeCAD.closeDocument(doc.Name)
        doc = FreeCAD.openDocument(path)
        self.addCleanup(FreeCAD.closeDocument, doc.Name)
        meshed, shaped = doc.getObject(from_mesh), doc.getObject(from_shape)
        self.assertTrue(meshed.BaseShape.isNull())
        self.assertAlmostEqual(shaped.BaseShape.Volume, 24000.0, delta=1e-6)
        self.assertAlmostEqual(base_shape(meshed).Volume, 24000.0, delta=0.5)
        for mm in (meshed, shaped):
            mm.touch()
        doc.recompute()
        for mm in (meshed, shaped):
            self.assertEqual(len(mm.Shape.Solids), 1, mm.Label)
            self.assertAlmostEqual(mm.Shape.Volume, 24000.0, delta=0.5)


class TestDocumentOfTheVersionBefore(unittest.TestCase):
    """tests/data/mold-0.2.FCStd was saved by version 0.2.0 (before core/ became packages
    and the FreeCAD layer's helpers moved): it must open with every proxy, and recompute to
    the same solid."""

    def test_it_opens_and_recomputes_the_same(self):
        path = os.path.join(self.tmp, "old.FCStd")
        shutil.copy(os.path.join(ROOT, "tests", "data", "mold-0.2.FCStd"), path)
        doc = FreeCAD.openDocument(path)
        try:
            types = sorted(_type(o) for o in doc.Objects if _type(o))
            self.assertEqual(types, ["Metamold", "MoldProject", "RegistrationKey", "Vent"])
            project = [o for o in doc.Objects if _type(o) == "MoldProject"][0]
            self.assertTrue(all(s.endswith(": done") for s in project.StageStatus))
            self.assertEqual((project.Directions, float(project.Clearance)), (40, 8.0))
            mm = [o for o in doc.Objects if _type(o) == "Metamold"][0]
            for o in doc.Objects:
                o.touch()
            doc.recompute()
            self.assertTrue(mm.Shape.isValid())
            # 0.2.0 fused a true cylinder (176.7146 mm3 of it outside the 32,000 mm3 box)
            # and cut a true half sphere (32.7249 mm3) into the box: 32,143.98966 mm3. The
            # features are the engine's polyhedra now (objects.metamold.feature_manifold):
            # a 24-sided prism and manifold3d's 24-segment sphere
            from MetamoldWorkbench.paths import import_manifold3d
            from MetamoldWorkbench.objects.metamold import ROUND_SEGMENTS as n
            prism = n * math.sin(2 * math.pi / n) / (2 * math.pi)
            sphere = import_manifold3d().Manifold.sphere(1.0, n).volume() / (4 * math.pi / 3)
            want = 32143.98966 - (1 - prism) * 176.7146 + (1 - sphere) * 32.7249
            self.assertAlmostEqual(mm.Shape.Volume, want, delta=0.05)
            project.Clearance = 9.0          # the staleness of today's parameter table
            self.assertIn("parting: stale", project.StageStatus)
            self.assertIn("tubeness: done", project.StageStatus)
        finally:
            FreeCAD.closeDocument(doc.Name)

    def setUp(self):
        self.tmp = tempfile.mkdtemp(prefix="metamold-old-")

    def tearDown(self):
        shutil.rmtree(self.tmp, ignore_errors=True)
