"""Mesh preparation (paper §6): readers, repairs, refusals, remeshing, genus."""
import os
import struct

import numpy as np
import pytest
from conftest import SHARED_MODELS

from MetamoldWorkbench.core.geometry import mesh as M
from MetamoldWorkbench.core.io import meshio
from MetamoldWorkbench.core.prepare import model as prepare
from MetamoldWorkbench.core.geometry import primitives
from MetamoldWorkbench.core.errors import MetamoldError


def write_obj(path, V, F):
    with open(path, "w") as fh:
        for v in V:
            fh.write("v %.17g %.17g %.17g\n" % tuple(v))
        for f in F:
            fh.write("f %d %d %d\n" % tuple(np.asarray(f) + 1))
    return str(path)


def write_ascii_stl(path, V, F, drop_tail=0):
    lines = ["solid test"]
    for f in F:
        lines.append(" facet normal 0 0 0\n  outer loop")
        for i in f:
            lines.append("   vertex %.9g %.9g %.9g" % tuple(V[i]))
        lines.append("  endloop\n endfacet")
    lines.append("endsolid test")
    txt = "\n".join(lines)
    with open(path, "w") as fh:
        fh.write(txt[:len(txt) - drop_tail] if drop_tail else txt)
    return str(path)


def sphere_mm(r=20.0, sub=3):
    return primitives.icosphere(r, sub)


def repair_of(V, F, **kw):
    return prepare.repair(np.asarray(V, float), np.asarray(F, np.int64), **kw)


# -- readers ---------------------------------------------------------------------------------

@pytest.mark.parametrize("ext", [".stl", ".obj", ".off", ".ply"])
def test_every_format_reads_the_same_closed_sphere(tmp_path, ext):
    V, F = sphere_mm()
    p = str(tmp_path / f"s{ext}")
    if ext == ".stl":
        meshio.write_stl(p, V, F)
    elif ext == ".obj":
        write_obj(p, V, F)
    elif ext == ".ply":
        meshio.write_ply(p, V, F)
    else:
        with open(p, "w") as fh:
            fh.write(f"OFF\n{len(V)} {len(F)} 0\n")
            fh.writelines("%.17g %.17g %.17g\n" % tuple(v) for v in V)
            fh.writelines("3 %d %d %d\n" % tuple(f) for f in F)
    V2, F2 = meshio.read_mesh(p)
    V3, F3, _ = repair_of(V2, F2)
    assert len(F3) == len(F)
    assert M.signed_volume(V3, F3) == pytest.approx(M.signed_volume(V, F), rel=1e-5)


def test_ascii_stl_and_ascii_ply(tmp_path):
    V, F = sphere_mm(sub=2)
    p = write_ascii_stl(tmp_path / "a.stl", V, F)
    V2, F2 = meshio.read_mesh(p)
    assert len(F2) == len(F)
    q = tmp_path / "a.ply"
    with open(q, "w") as fh:
        fh.write(f"ply\nformat ascii 1.0\nelement vertex {len(V)}\nproperty float x\n"
                 f"property float y\nproperty float z\nelement face {len(F)}\n"
                 "property list uchar int vertex_indices\nend_header\n")
        fh.writelines("%.9g %.9g %.9g\n" % tuple(v) for v in V)
        fh.writelines("3 %d %d %d\n" % tuple(f) for f in F)
    V3, F3 = meshio.read_mesh(str(q))
    assert F3.shape == F.shape and np.allclose(V3, V, atol=1e-4)


def test_ply_labels_round_trip(tmp_path):
    V, F = sphere_mm(sub=2)
    lab = np.arange(len(F)) % 3
    p = str(tmp_path / "l.ply")
    meshio.write_ply(p, V, F, {"label": lab})
    V2, F2, lab2 = meshio.read_ply_labels(p)
    assert np.array_equal(F2, F) and np.array_equal(lab2, lab) and np.allclose(V2, V)


BAD_FILES = {
    "empty.stl": (b"", "empty"),
    "random.stl": (bytes(np.random.default_rng(1).integers(0, 256, 3000, dtype=np.uint8)),
                   "truncated binary STL"),
    "short.stl": (b"\x00" * 40, "truncated"),
    "blank.obj": (b"\n\n  \n", "empty"),
    "nofaces.obj": (b"v 0 0 0\nv 1 0 0\nv 0 1 0\n", "no faces"),
    "badindex.obj": (b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n", "do not exist"),
    "trunc.off": (b"OFF\n8 12 0\n0 0 0\n1 0 0\n", "truncated OFF"),
    "noheader.ply": (b"plyx\nformat ascii 1.0\n", "header"),
    "model.xyz": (b"1 2 3\n", "unsupported model format"),
}


@pytest.mark.parametrize("name", sorted(BAD_FILES))
def test_bad_files_give_one_line_errors(tmp_path, name):
    data, words = BAD_FILES[name]
    p = tmp_path / name
    p.write_bytes(data)
    with pytest.raises(MetamoldError) as e:
        meshio.read_mesh(str(p))
    msg = str(e.value)
    assert words in msg and "\n" not in msg


def test_stl_header_claiming_more_triangles_than_it_holds(tmp_path):
    V, F = sphere_mm(sub=1)
    p = str(tmp_path / "s.stl")
    meshio.write_stl(p, V, F)
    data = bytearray(open(p, "rb").read())
    data[80:84] = struct.pack("<I", len(F) + 25)
    open(p, "wb").write(bytes(data))
    with pytest.raises(MetamoldError, match=f"says {len(F) + 25} triangles but the file holds "
                       f"{len(F)}"):
        meshio.read_mesh(p)


def test_truncated_ascii_stl(tmp_path):
    V, F = sphere_mm(sub=1)
    p = write_ascii_stl(tmp_path / "t.stl", V, F, drop_tail=120)
    with pytest.raises(MetamoldError, match="truncated ASCII STL"):
        meshio.read_mesh(p)


def test_nan_coordinates_are_refused(tmp_path):
    V, F = sphere_mm(sub=1)
    V = V.copy()
    V[3] = np.nan
    V[7, 1] = np.inf
    with pytest.raises(MetamoldError, match="2 vertices have NaN or infinite"):
        meshio.read_mesh(write_obj(tmp_path / "n.obj", V, F))


# -- repairs ---------------------------------------------------------------------------------

def test_unwelded_triangle_soup_is_welded():
    V, F = sphere_mm(sub=2)
    soup = V[F].reshape(-1, 3)
    V2, F2, rep = repair_of(soup, np.arange(len(soup)).reshape(-1, 3))
    assert len(V2) == len(V) and M.is_closed_manifold(F2)
    assert any("welded" in r for r in rep)


def test_degenerate_and_duplicate_faces_are_removed():
    V, F = sphere_mm(sub=2)
    F2 = np.vstack([F, F[:5], [[0, 0, 1], [2, 3, 3]]])
    V3, F3, rep = repair_of(V, F2)
    assert len(F3) == len(F)
    assert "removed 2 degenerate faces" in rep and "removed 5 duplicate faces" in rep


def test_flipped_faces_are_reoriented_outward():
    V, F = sphere_mm(sub=2)
    F2 = F.copy()
    F2[::7] = F2[::7, ::-1]
    V3, F3, rep = repair_of(V, F2)
    assert M.signed_volume(V3, F3) == pytest.approx(M.signed_volume(V, F), rel=1e-9)
    assert any("re-oriented" in r for r in rep)
    V4, F4, rep4 = repair_of(V, F[:, ::-1])
    assert M.signed_volume(V4, F4) > 0 and any("flipped all" in r for r in rep4)


def _open_sphere(n_remove):
    V, F = sphere_mm(r=20.0, sub=4)
    top = np.argsort(-V[F].mean(axis=1)[:, 2])[:n_remove]
    return V, np.delete(F, top, axis=0)


def test_small_hole_is_closed_and_faired():
    V, F = sphere_mm(r=20.0, sub=4)
    Vh, Fh = _open_sphere(6)
    V2, F2, rep = repair_of(Vh, Fh)
    assert M.is_closed_manifold(F2) and M.genus(V2, F2) == 0
    assert M.signed_volume(V2, F2) == pytest.approx(M.signed_volume(V, F), rel=2e-3)
    assert any("closed 1 hole" in r for r in rep)


def test_large_hole_is_refused():
    Vh, Fh = _open_sphere(800)
    with pytest.raises(MetamoldError, match="too large to close"):
        repair_of(Vh, Fh)


def test_two_bodies_refused_unless_largest():
    V1, F1 = sphere_mm(r=20.0, sub=2)
    V2, F2 = primitives.icosphere(10.0, 2, center=(60, 0, 0))
    V = np.vstack([V1, V2])
    F = np.vstack([F1, F2 + len(V1)])
    with pytest.raises(MetamoldError, match="has 2 separate bodies.*--largest"):
        repair_of(V, F)
    V3, F3, rep = repair_of(V, F, largest=True)
    assert len(F3) == len(F1) and abs(V3[:, 0].max()) < 21


def test_bottle_with_an_inner_void_is_explained():
    # A hollow ball: the outer sphere and an inward-facing inner sphere, two closed shells.
    Vo, Fo = sphere_mm(r=20.0, sub=2)
    Vi, Fi = primitives.icosphere(15.0, 2)
    V = np.vstack([Vo, Vi])
    F = np.vstack([Fo, Fi[:, ::-1] + len(Vo)])
    with pytest.raises(MetamoldError, match="1 closed void inside it.*§6.2"):
        repair_of(V, F, largest=True)


def test_many_bodies_counted():
    parts = [primitives.icosphere(5.0, 1, center=(20 * i, 0, 0)) for i in range(7)]
    V = np.vstack([p[0] for p in parts])
    F = np.vstack([p[1] + 42 * i for i, p in enumerate(parts)])
    with pytest.raises(MetamoldError, match="has 7 separate bodies"):
        repair_of(V, F)


def test_non_manifold_edge_fin_is_repaired():
    V, F = primitives.box((20, 20, 20), n=4)
    # A fin: one extra triangle on an existing edge makes it non-manifold.
    e = F[0, :2]
    V2 = np.vstack([V, V[e].mean(axis=0) + [0, 0, 30]])
    F2 = np.vstack([F, [[e[0], e[1], len(V)]]])
    V3, F3, rep = repair_of(V2, F2)
    assert M.is_closed_manifold(F3)
    assert any("non-manifold edge" in r for r in rep)
    assert M.signed_volume(V3, F3) == pytest.approx(8000.0, rel=0.02)


def test_non_manifold_vertex_two_tetrahedra_touching():
    # Two boxes sharing one corner vertex: a non-manifold vertex, two bodies.
    V1, F1 = primitives.box((10, 10, 10), n=1, center=(5, 5, 5))
    V2, F2 = primitives.box((10, 10, 10), n=1, center=(-5, -5, -5))
    V = np.vstack([V1, V2])
    F = np.vstack([F1, F2 + len(V1)])
    with pytest.raises(MetamoldError, match="2 separate bodies"):
        repair_of(V, F)  # welding joins them at the corner; the split reveals two bodies
    V3, F3, rep = repair_of(V, F, largest=True)
    assert M.is_closed_manifold(F3) and any("non-manifold vertex" in r for r in rep)


def test_zero_volume_refused():
    V = np.array([[0, 0, 0], [10, 0, 0], [0, 10, 0], [3, 3, 0]], float)
    F = np.array([[0, 2, 1], [0, 1, 3], [1, 2, 3], [2, 0, 3]])
    with pytest.raises(MetamoldError, match="zero volume"):
        repair_of(V, F)


# -- units -----------------------------------------------------------------------------------

# spot.obj is 1.7 units long: a mold for a 1.7 mm model is not what its user wants
@pytest.mark.parametrize("scale,ok", [(0.01 / 40, False), (1.7 / 40, False), (50000.0 / 40, False),
                                      (12.0 / 40, True), (1.0, True)])
def test_size_must_be_plausible_without_size(scale, ok):
    V, _ = sphere_mm(r=20.0)
    if ok:
        assert prepare.scale_to_mm(V * scale)[1] == 1.0
    else:
        with pytest.raises(MetamoldError, match="pass --size MM"):
            prepare.scale_to_mm(V * scale)
    V2, s = prepare.scale_to_mm(V * scale, size=120.0)
    assert (V2.max(axis=0) - V2.min(axis=0)).max() == pytest.approx(120.0)


# -- the whole stage on the shared models ----------------------------------------------------

@pytest.mark.parametrize("name,genus", [("bunny.off", 0), ("spot.obj", 0), ("fertility.off", 4),
                                        ("armadillo.obj", 0)])
def test_shared_models_prepare_to_one_closed_body(name, genus):
    N = 12000
    P = prepare.prepare_model(os.path.join(SHARED_MODELS, name), size=100.0, faces=N)
    for V, F in ((P.V, P.F), (P.V_full, P.F_full)):
        assert M.is_closed_manifold(F)
        assert M.face_components(F)[0] == 1
        assert M.genus(V, F) == genus
        assert M.signed_volume(V, F) > 0
    assert P.genus == genus
    assert abs(len(P.F) - N) <= 0.05 * N
    assert (P.V_full.max(0) - P.V_full.min(0)).max() == pytest.approx(100.0)
    vol_full, vol_seg = M.signed_volume(P.V_full, P.F_full), M.signed_volume(P.V, P.F)
    assert vol_seg == pytest.approx(vol_full, rel=0.02)  # remeshing to 12K smooths slightly


def _sphere_with_spikes():
    """A sphere of radius 20 mm with three cones 25 mm long, 1.5 mm across at the base,
    their tips 25 mm from the centre along x, y and z."""
    import manifold3d as m3
    from MetamoldWorkbench.core.mold.solids import from_manifold
    body = m3.Manifold.sphere(20.0, 96)
    cone = m3.Manifold.cylinder(25.0, 1.5, 0.05, 24)
    for turn in ((0.0, 0.0, 0.0), (0.0, 90.0, 0.0), (-90.0, 0.0, 0.0)):
        body = body + cone.rotate(turn)
    return from_manifold(body)


def test_remeshing_stays_within_half_an_edge_of_the_model_and_keeps_thin_tips():
    """The remeshing that prepare uses (unchecked first, pymeshlab's distance check only
    where needed) leaves the surface within half an edge length of the input at every
    sample, and the three cones' tips where they were (25 mm out)."""
    V, F = _sphere_with_spikes()
    L = np.sqrt(4.0 * M.face_areas(V, F).sum() / (np.sqrt(3.0) * 4000))
    V2, F2 = prepare.remeshed_within(V, F, L, prepare.ITERATIONS)
    assert M.is_closed_manifold(F2) and M.genus(V2, F2) == 0
    assert prepare.farthest_apart(V, F, V2, F2) <= 0.5 * L
    assert V2.max(axis=0) == pytest.approx([25.0, 25.0, 25.0], abs=0.05)


def test_a_remeshing_that_strays_is_done_again_with_the_distance_check(monkeypatch):
    """Where the unchecked remeshing moves the surface more than half an edge (here made
    to shrink the body by 10%), the checked one is what prepare keeps."""
    from MetamoldWorkbench.core.prepare import meshlab
    V, F = primitives.icosphere(20.0, 4)
    real = meshlab.isotropic_remesh
    checked = []

    def shrunk_unchecked(V, F, L, iterations=6, check_distance=True, **kw):
        V2, F2 = real(V, F, L, iterations=iterations, check_distance=check_distance, **kw)
        checked.append(check_distance)
        return (V2, F2) if check_distance else (0.9 * V2, F2)
    monkeypatch.setattr(meshlab, "isotropic_remesh", shrunk_unchecked)
    L = 2.0
    V2, F2 = prepare.remeshed_within(V, F, L, 4)
    assert checked == [False, True]
    assert prepare.farthest_apart(V, F, V2, F2) <= 0.5 * L
    assert np.linalg.norm(V2, axis=1).min() > 19.0


def test_remesh_hits_requested_count_on_a_torus():
    V, F = primitives.torus(20.0, 7.0, 48, 24)
    V2, F2 = prepare.remesh_to_faces(V, F, 5000)
    assert abs(len(F2) - 5000) <= 250 and M.genus(V2, F2) == 1


def test_a_coarse_model_is_split_to_carry_the_segmentations_parting_lines(tmp_path):
    """A 12-triangle box (a CAD part's facets) is split until no edge is longer than three
    of the segmentation mesh's: the same closed surface (every vertex on a face of the box,
    the volume exact), and a fine model is kept as it is."""
    V, F = primitives.box((60.0, 30.0, 20.0), 1)
    assert len(F) == 12
    path = str(tmp_path / "box.stl")
    meshio.write_stl(path, V, F)
    P = prepare.prepare_model(path, faces=3000)
    Vf, Ff = P.V_full, P.F_full
    L = np.linalg.norm(P.V[P.F] - P.V[np.roll(P.F, -1, axis=1)], axis=2).mean()
    longest = np.linalg.norm(Vf[Ff] - Vf[np.roll(Ff, -1, axis=1)], axis=2).max()
    assert len(Ff) > 100 and longest <= prepare.FULL_EDGE_FACTOR * L
    assert M.is_closed_manifold(Ff) and M.genus(Vf, Ff) == 0
    assert M.signed_volume(Vf, Ff) == pytest.approx(60.0 * 30.0 * 20.0, rel=1e-12)
    # on the box: each vertex on one of its six planes, within the box
    half = np.array([30.0, 15.0, 10.0])
    assert np.all(np.abs(Vf) <= half + 1e-9)
    assert np.all(np.min(np.abs(np.abs(Vf) - half), axis=1) < 1e-9)
    # an icosphere finer than its segmentation mesh: not touched
    Vs, Fs = primitives.icosphere(20.0, 5)
    Vk, Fk = prepare.refine_full_mesh(Vs, Fs, *primitives.icosphere(20.0, 3), genus=0)
    assert Vk is Vs and Fk is Fs
