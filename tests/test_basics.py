"""Shared basics: Fibonacci directions (§4.1, Fig. 3), mesh measures, primitives, pictures."""
import numpy as np
import pytest

from MetamoldWorkbench.core.geometry import directions, mesh as M, primitives

from MetamoldWorkbench.core.io import render


def test_fibonacci_directions_are_unit_uniform_and_deterministic():
    D = directions.fibonacci_directions(650)
    assert D.shape == (650, 3)
    assert np.allclose(np.linalg.norm(D, axis=1), 1.0)
    assert np.linalg.norm(D.mean(axis=0)) < 1e-2
    G = np.clip(D @ D.T, -1, 1)
    np.fill_diagonal(G, -1)
    nn = np.degrees(np.arccos(G.max(axis=1)))
    # Uniform: every nearest neighbour is between 5 and 10 degrees away (area per point ~7.9 deg).
    assert 5.0 < nn.min() and nn.max() < 10.0
    assert np.array_equal(D, directions.fibonacci_directions(650))
    opp = directions.opposite_index(D)
    assert np.degrees(np.arccos(np.clip(-(D * D[opp]).sum(1), -1, 1))).max() < 6.0


@pytest.mark.parametrize("make,genus,volume", [
    (lambda: primitives.icosphere(1.0, 4), 0, 4 / 3 * np.pi),
    (lambda: primitives.torus(2.0, 0.5, 128, 64), 1, 2 * np.pi ** 2 * 2.0 * 0.25),
    (lambda: primitives.torus(2.0, 0.5, 128, 64, axis="x"), 1, 2 * np.pi ** 2 * 2.0 * 0.25),
    (lambda: primitives.box((1, 2, 3), 4), 0, 6.0),
    (lambda: primitives.cylinder(1.0, 3.0, 256), 0, np.pi * 3.0),
    (lambda: primitives.multi_torus(2), 2, None),
    (lambda: primitives.multi_torus(3), 3, None),
])
def test_primitives_have_known_genus_and_volume(make, genus, volume):
    V, F = make()
    assert M.is_closed_manifold(F) and M.face_components(F)[0] == 1
    assert M.genus(V, F) == genus
    if volume is not None:
        assert M.signed_volume(V, F) == pytest.approx(volume, rel=0.01)
    else:
        assert M.signed_volume(V, F) > 0


@pytest.mark.parametrize("scipy_there", [True, False])
def test_shells_that_touch_at_a_corner_are_two_edge_connected_components(monkeypatch,
                                                                          scipy_there):
    """edge_connected_count (with scipy, and numpy only as in FreeCAD's interpreter) counts
    shells as OpenCASCADE's shell check does: two boxes sharing one corner vertex are two."""
    if not scipy_there:
        import sys
        monkeypatch.setitem(sys.modules, "scipy.sparse.csgraph", None)   # import fails
    V, F = primitives.box((1, 1, 1), 1)
    assert M.edge_connected_count(F) == 1
    W = V.copy()
    W[:, 0] += 1.0 - V[:, 0].min() + V[:, 0].max()      # a second box beside the first
    pinch = int(np.argmax(V @ [1, 1, 1]))               # the first box's far corner ...
    far = int(np.argmin(W @ [1, 1, 1]))
    W[far] = V[pinch]                                    # ... is the second's near corner
    G = F + len(V)
    G[G == far + len(V)] = pinch                         # the same vertex index
    both = np.vstack([F, G])
    assert M.edge_connected_count(both) == 2
    assert len(np.intersect1d(F, G)) == 1                   # one vertex in common
    assert M.edge_connected_count(np.vstack([F, F + len(V), F + 2 * len(V)])) == 3
    assert M.edge_connected_count(F[:0]) == 0


def test_face_adjacency_of_a_closed_mesh():
    V, F = primitives.icosphere(1.0, 2)
    pairs, shared = M.face_adjacency(F)
    assert len(pairs) == len(F) * 3 // 2
    for (u, v), e in zip(pairs[:50], shared[:50]):
        assert set(e) <= set(F[u]) and set(e) <= set(F[v])


def test_render_shows_each_piece_color_and_round_trips(tmp_path):
    V, F = primitives.icosphere(1.0, 3)
    labels = (M.face_centroids(V, F)[:, 2] > 0).astype(int)
    img = render.render_image(V, F, render.PIECE_COLORS[labels], view_dir=(1, 0, 0),
                              arrows=[{"origin": (0, 0, 1), "direction": (0, 0, 1),
                                       "length": 0.8, "color": (255, 0, 0)}])
    p = str(tmp_path / "x.png")
    render.write_png(p, img)
    back = render.read_png(p)
    assert np.array_equal(back, img)
    top, bottom = back[150, 400].astype(int), back[450, 400].astype(int)
    # Upper half orange-ish (piece 1 colour), lower half purple-ish (piece 0), distinct.
    assert np.abs(top - bottom).sum() > 100
    assert (back == [255, 0, 0]).all(axis=2).sum() > 200  # the arrow
    assert (back == 255).all(axis=2).sum() > 0.3 * back.shape[0] * back.shape[1]  # background


def test_render_of_a_closed_mesh_skips_only_hidden_faces():
    """Two spheres, one behind the other: drawing only the faces turned to the camera gives
    the same picture, but for a few pixels on outlines that only a hidden face's samples
    reached."""
    A, FA = primitives.icosphere(1.0, 3)
    V = np.vstack([A, A + [0.0, 0.8, 0.3]])
    F = np.vstack([FA, FA + len(A)])
    colors = np.repeat(render.PIECE_COLORS[:2], len(FA), axis=0)
    kw = dict(view_dir=(1.0, -0.4, 0.3), size=(300, 200))
    full = render.render_image(V, F, colors, **kw)
    culled = render.render_image(V, F, colors, closed=True, **kw)
    differ = (culled != full).any(axis=2)
    assert differ.sum() < 1e-3 * differ.size
    # a triangle turned away from the camera is not drawn, turned to it it is
    T = np.array([[0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    away, facing = np.array([[0, 2, 1]]), np.array([[0, 1, 2]])       # normal -x, +x
    kw = dict(view_dir=(1.0, 0.0, 0.0), size=(300, 200), bounds=[[-1, -1, -1], [1, 1, 1]])
    assert (render.render_image(T, away, closed=True, **kw) == 255).all()
    assert (render.render_image(T, away, **kw) != 255).any()
    assert (render.render_image(T, facing, closed=True, **kw) != 255).any()


def test_colormap_endpoints():
    c = render.colormap(np.array([0.0, 0.5, 1.0, np.nan]))
    assert c.shape == (4, 3) and c.dtype == np.uint8
    assert tuple(c[0]) == (68, 1, 84) and tuple(c[2]) == (253, 231, 37)


def test_legend_text_is_drawn_glyph_by_glyph():
    """draw_text puts exactly the font's pixels, scaled; the colour bar's values, title and
    end labels are on the picture (the same ink as drawing them alone)."""
    from MetamoldWorkbench.core.io import render
    blank = np.full((40, 200, 3), 255, np.uint8)
    for text in ("8", "1", "0.25", "MOLDS WELL"):
        img = blank.copy()
        render.draw_text(img, 3, 4, text, scale=2)
        ink = int((img[..., 0] == 0).sum())
        want = 4 * sum(row.count("1") for c in text for row in render.FONT[c])
        assert ink == want, text
        w, h = render.text_size(text, 2)
        ys, xs = np.nonzero(img[..., 0] == 0)
        assert xs.max() - xs.min() < w and ys.max() - ys.min() < h and xs.min() >= 3
    V, F = primitives.icosphere(20.0, 2)
    plain = render.render_image(V, F, size=(800, 600))
    legend = render.render_image(V, F, size=(800, 600),
                                 colorbar=(0.0, 3.7, "MOLDABILITY", "0: MOLDS WELL", "HARD"))
    changed = np.any(plain != legend, axis=2)
    # the legend sits in the right-hand strip, its words as wide as drawn alone
    assert not changed[:, :560].any()
    strip = changed[:, 560:]
    rows = np.flatnonzero(strip.any(axis=1))
    assert rows.min() < 0.15 * 600 and rows.max() > 0.85 * 600
    other = render.render_image(V, F, size=(800, 600),
                                colorbar=(0.0, 2.5, "MOLDABILITY", "0: MOLDS WELL", "HARD"))
    assert np.any(other != legend)          # the values are printed


def test_pictures_get_a_legend_band_with_each_piece_colour(tmp_path):
    """preview.png: a band above the unchanged picture names each piece with a swatch of
    its colour, its share of the area and its direction."""
    from MetamoldWorkbench.core.io import render
    from MetamoldWorkbench.core.segmentation import render_segmentation_png
    V, F = primitives.icosphere(20.0, 3)
    labels = (M.face_centroids(V, F)[:, 2] < 0).astype(np.int64)
    img = render_segmentation_png(str(tmp_path / "p.png"), V, F, labels,
                                  [[0, 0, 1.0], [0, 0, -1.0]])
    assert img.shape == (600 + 4 * 22 + 12, 800, 3)
    band, picture = img[:100], img[100:]
    for c in render.PIECE_COLORS[:2]:
        swatch = np.all(band == c, axis=2)
        assert swatch.sum() == 12 * 12 and np.all(picture == c, axis=2).sum() > 1000
    assert np.array_equal(render.read_png(str(tmp_path / "p.png")), img)
    plain = render.with_legend(np.full((10, 800, 3), 7, np.uint8), [((1, 2, 3), "50%, +0.5")])
    assert plain.shape == (22 + 12 + 10, 800, 3) and (plain[-10:] == 7).all()
    assert np.all(plain[:-10] == (1, 2, 3), axis=2).sum() == 12 * 12


def test_step_streamed_in_blocks_is_the_same_file(monkeypatch):
    """write_step streams blocks of rows (memory of a 1M-face metamold); the bytes do not
    depend on the block size, including reference lines split across blocks."""
    import hashlib
    from MetamoldWorkbench.core.geometry import primitives
    from MetamoldWorkbench.core.io import step
    V, F = primitives.icosphere(20.0, 4)
    whole = step.step_text(V, F, "x")
    monkeypatch.setattr(step, "CHUNK", 100)
    parts = list(step.step_chunks(V, F, "x"))
    assert len(parts) > len(F) // 100
    assert hashlib.sha1("".join(parts).encode()).digest() == hashlib.sha1(whole.encode()).digest()
    assert whole.count("=FACE_SURFACE(") == len(F) and whole.endswith("END-ISO-10303-21;\n")


def test_step_merges_coplanar_triangles_into_faces_with_holes():
    """A finely triangulated box is six STEP faces; a box with a square hole through it is
    ten, two of them with a hole (FACE_BOUND), over the same points: nothing moves."""
    import re
    import numpy as np
    from MetamoldWorkbench.core.geometry import primitives
    from MetamoldWorkbench.core.io import step
    from MetamoldWorkbench.core.mold.solids import cube, from_manifold, to_manifold
    V, F = primitives.box((30.0, 20.0, 10.0), n=12)
    text = step.step_text(V, F, "box")
    assert text.count("=FACE_SURFACE(") == 6 and "FACE_BOUND(" not in text
    assert text.count("=CARTESIAN_POINT(") - 1 == len(V)     # one is the placement origin
    frame = to_manifold(V, F) - cube((-5.0, -5.0, -20.0), (5.0, 5.0, 20.0))
    Vh, Fh = from_manifold(frame)
    single, polygons = step.planar_faces(Vh, Fh)
    assert len(single) == 0 and len(polygons) == 10
    holed = [loops for _, loops in polygons if len(loops) == 2]
    assert len(holed) == 2
    for loops in holed:    # outer 30 x 20, hole 10 x 10, both in the z planes
        outer, hole = (Vh[lp] for lp in loops)
        assert np.ptp(outer[:, 0]) == pytest.approx(30.0)
        assert np.ptp(hole[:, 0]) == pytest.approx(10.0)
    text = step.step_text(Vh, Fh, "frame")
    assert text.count("=FACE_SURFACE(") == 10 and len(re.findall(r"=FACE_BOUND\(", text)) == 2


def _shell_faces_edges(text):
    """The STEP file's faces in its CLOSED_SHELL's order, each as its set of edges
    (sorted pairs of point ids)."""
    import re
    rows = dict(re.findall(r"^#(\d+)=(.*?);$", text, re.M | re.S))
    refs = lambda body: [int(x) for x in re.findall(r"#(\d+)", body)]
    shell = next(v for v in rows.values() if v.startswith("CLOSED_SHELL("))
    faces = []
    for f in refs(shell):
        edges = set()
        for bound in refs(rows[str(f)])[:-1]:           # the last reference is the plane
            loop = refs(rows[str(refs(rows[str(bound)])[0])])
            edges |= {tuple(sorted(e)) for e in zip(loop, loop[1:] + loop[:1])}
        faces.append(edges)
    return faces


def test_step_shell_lists_each_face_beside_one_before_it():
    """The reader heals a shell by growing it from the start of its face list
    (step.shell_order): each face must share an edge with a face listed before it. A box
    with a hole (polygons) fused with a sphere (triangles) whose triangles are shuffled."""
    import numpy as np
    from MetamoldWorkbench.core.geometry import primitives
    from MetamoldWorkbench.core.io import step
    from MetamoldWorkbench.core.mold.solids import cube, from_manifold, to_manifold
    Vb, Fb = primitives.box((30.0, 20.0, 10.0), n=6)
    Vs, Fs = primitives.icosphere(8.0, 3)
    body = (to_manifold(Vb, Fb) - cube((-5.0, -5.0, -20.0), (5.0, 5.0, 20.0))
            + to_manifold(Vs + [15.0, 10.0, 5.0], Fs))
    V, F = from_manifold(body)
    F = F[np.random.default_rng(1).permutation(len(F))]
    single, polygons = step.planar_faces(V, F)
    assert len(single) > 100 and len(polygons) >= 6
    faces = _shell_faces_edges(step.step_text(V, F, "x"))
    assert len(faces) == len(single) + len(polygons)
    seen = set(faces[0])
    for k, edges in enumerate(faces[1:], 1):
        assert edges & seen, f"face {k} of the shell touches none before it"
        seen |= edges


def test_step_simplified_within_its_tolerance(monkeypatch):
    """A sphere of radius 20 mm in 20,480 triangles is written in far fewer within 0.05 mm:
    every point of the file lies within 0.05 mm of the sphere (chords of the exact mesh
    are within 0.01 mm of it) and the volume is the exact mesh's to 0.1%."""
    import re
    import numpy as np
    from MetamoldWorkbench.core.geometry import primitives
    from MetamoldWorkbench.core.geometry.mesh import signed_volume
    from MetamoldWorkbench.core.geometry.simplify import simplified_within
    from MetamoldWorkbench.core.io import step
    V, F = primitives.icosphere(20.0, 5)
    body = simplified_within(V, F, 0.05)
    assert len(body.F) <= 0.6 * len(F) and 0.0 < body.deviation_mm <= 0.05
    assert np.abs(np.linalg.norm(body.V, axis=1) - 20.0).max() <= 0.05 + 1e-9
    assert signed_volume(body.V, body.F) == pytest.approx(signed_volume(V, F), rel=1e-3)
    exact = simplified_within(V, F, 0.0)
    assert exact.deviation_mm == 0.0 and len(exact.F) == len(F)
    from MetamoldWorkbench.core.geometry import simplify   # above MAX_FACES: kept exact
    monkeypatch.setattr(simplify, "MAX_FACES", len(F) - 1)
    big = simplified_within(V, F, 0.05)
    assert big.deviation_mm == 0.0 and len(big.F) == len(F)
    monkeypatch.undo()
    text = step.step_text(body.V, body.F, "sphere")
    pts = np.array([[float(x) for x in m.split(",")] for m in
                    re.findall(r"CARTESIAN_POINT\('',\(([^)]*)\)\)", text)][:-1])
    assert len(pts) == len(body.V)
    assert np.abs(np.linalg.norm(pts, axis=1) - 20.0).max() <= 0.05 + 1e-6


def test_step_quadric_collapse_is_not_tried_where_the_bounded_one_used_the_tolerance(
        monkeypatch):
    """Step 2 (quadric collapse) runs only where step 1 measured within QUADRIC_MARGIN of
    the tolerance: the sphere's step 1 measures 55% of 0.05 mm, so with a margin of a half
    the body is step 1's and pymeshlab is never called."""
    from MetamoldWorkbench.core.geometry import primitives, simplify
    from MetamoldWorkbench.core.prepare import meshlab
    V, F = primitives.icosphere(20.0, 5)
    calls = []
    real = meshlab.decimate
    monkeypatch.setattr(meshlab, "decimate", lambda *a, **k: calls.append(1) or real(*a, **k))
    tried = simplify.simplified_within(V, F, 0.05)
    assert calls and tried.deviation_mm <= 0.05
    monkeypatch.setattr(simplify, "QUADRIC_MARGIN", 0.5)
    calls.clear()
    step1 = simplify.simplified_within(V, F, 0.05)
    assert not calls and 0.5 * 0.05 < step1.deviation_mm <= 0.05
    assert len(tried.F) < len(step1.F) < len(F)


def test_step_simplification_collapses_flat_faces_and_keeps_curved_detail():
    """A box 40 x 30 x 20 mm in 19,200 triangles with a sphere of radius 8 mm on its top
    (29,400 triangles): the bounded collapse leaves the flat sides a few triangles each, so
    the body is written in under 5% of its triangles (quadric collapse alone, at a quarter
    of them, measured 0.009 mm), every point of it within 0.05 mm of the analytic union,
    the volume the exact mesh's to 0.1%. A speck the booleans leave (an inverted
    tetrahedron of 1e-13 of the volume pinched to a corner) goes, the body stays."""
    import numpy as np
    from MetamoldWorkbench.core.geometry import primitives, simplify
    from MetamoldWorkbench.core.geometry.mesh import signed_volume
    V, F = primitives.union(primitives.box((40, 30, 20), n=40),
                            primitives.icosphere(8.0, 5, center=(0, 0, 10)))
    body = simplify.simplified_within(V, F, 0.05)
    assert len(body.F) <= 0.05 * len(F) and 0.0 < body.deviation_mm <= 0.05
    q = np.abs(body.V) - [20.0, 15.0, 10.0]
    box_sd = np.linalg.norm(np.maximum(q, 0), axis=1) + np.minimum(q.max(axis=1), 0)
    sphere_sd = np.linalg.norm(body.V - [0, 0, 10], axis=1) - 8.0
    assert np.abs(np.minimum(box_sd, sphere_sd)).max() <= 0.05 + 0.005   # + chords
    assert signed_volume(body.V, body.F) == pytest.approx(signed_volume(V, F), rel=1e-3)
    from MetamoldWorkbench.core.geometry.mesh import edge_connected_count, without_specks
    Vb, Fb = primitives.box((40, 30, 20), n=4)
    corner = int(np.argmax(Vb @ [1, 1, 1]))         # an inverted tetrahedron pinched there
    Vs = np.vstack([Vb, Vb[corner] + [[0.001, 0, 0], [0, 0.001, 0], [0, 0, 0.001]]])
    t = [corner, len(Vb), len(Vb) + 1, len(Vb) + 2]
    Fs = np.vstack([Fb, np.array(t)[[[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]]]])
    assert signed_volume(Vs, Fs) < signed_volume(Vb, Fb) and edge_connected_count(Fs) == 2
    V2, F2 = without_specks(Vs, Fs)
    assert len(F2) == len(Fb) and len(V2) == len(Vb)
    assert signed_volume(V2, F2) == pytest.approx(24000.0)


def test_handles_count_a_torus_handle_that_a_pinched_speck_hides_from_genus():
    """manifold3d's genus() is 1 - chi / 2 of the whole mesh: a torus with an inverted
    tetrahedron pinched to one of its vertices (what a boolean leaves) reads as genus 0,
    two tori as genus 1. Counted shell by shell, specks left out, they have 1 and 2."""
    from MetamoldWorkbench.core.geometry import booleans, primitives
    from MetamoldWorkbench.core.geometry.mesh import handles
    Vt, Ft = primitives.torus(30.0, 10.0, nu=48, nv=24)
    top = int(np.argmax(Vt[:, 2]))
    Vs = np.vstack([Vt, Vt[top] + [[0.001, 0, 0], [0, 0.001, 0], [0, 0, 0.001]]])
    t = [top, len(Vt), len(Vt) + 1, len(Vt) + 2]
    Fs = np.vstack([Ft, np.array(t)[[[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]]]])
    M = booleans.to_manifold(Vs, Fs)
    assert M.genus() == 0                                     # the handle hidden
    assert handles(Vs, Fs) == 1 and booleans.handles(M) == 1
    assert handles(Vt, Ft) == 1
    two = (np.vstack([Vt, Vt + [100.0, 0, 0]]), np.vstack([Ft, Ft + len(Vt)]))
    assert booleans.to_manifold(*two).genus() == 1 and handles(*two) == 2
    Vb, Fb = primitives.box((40, 30, 20), n=4)
    assert handles(Vb, Fb) == 0
    Vi = np.vstack([Vb, 0.5 * Vb])                           # a box with a box-shaped void
    Fi = np.vstack([Fb, Fb[:, ::-1] + len(Vb)])
    assert handles(Vi, Fi) == 0
    # booleans.handles counts manifold3d's shells the same way, on each of these
    assert booleans.handles(booleans.to_manifold(*two)) == 2
    assert booleans.handles(booleans.to_manifold(Vi, Fi)) == 0
    assert booleans.handles(booleans.to_manifold(Vt, Ft)) == 1
    assert booleans.handles(booleans.to_manifold(Vb, Fb)) == 0
    # thin rings 50 mm apart cross twice, apart: one body whose core is a graph of cycle
    # rank 3; thick ones (10 mm tubes) meet in one lens: two handles
    Vr, Fr = primitives.torus(30.0, 3.0, nu=96, nv=16)
    thin = booleans.to_manifold(Vr, Fr) + booleans.to_manifold(Vr + [50.0, 0, 0], Fr)
    assert booleans.handles(thin) == 3
    crossed = booleans.to_manifold(Vt, Ft) + booleans.to_manifold(Vt + [50.0, 0, 0], Ft)
    mesh = crossed.to_mesh64()
    assert booleans.handles(crossed) == 2 == handles(
        np.asarray(mesh.vert_properties)[:, :3], np.asarray(mesh.tri_verts, np.int64))


def test_dam_path_picked_on_a_curved_face_follows_it_not_the_far_side():
    """A loop picked at four points round a tube wall 1 mm thick (outer radius 20, inner 19,
    48 sides) is laid on the outer face: the chords between the picks pass 14.1 mm from the
    axis, nearer the inner face, yet every sample ends on the outer face (within the polygon's
    0.043 mm sagitta of radius 20), at most 1 mm from the next, in the picks' order; the
    same loop laid on every face regardless of normals falls on the inner face."""
    import numpy as np
    from MetamoldWorkbench.core.geometry import primitives, surface_path
    Vo, Fo = primitives.cylinder(20.0, 30.0, segments=48, rings=6)
    Vi, Fi = primitives.cylinder(19.0, 40.0, segments=48, rings=6)
    V = np.vstack([Vo, Vi])
    F = np.vstack([Fo, Fi[:, ::-1] + len(Vo)])       # the inner wall faces the axis
    picks = [(20.0 * np.cos(a), 20.0 * np.sin(a), 3.0) for a in np.radians([10, 100, 190, 280])]
    path = surface_path.path_on_surface(picks, V, F, step=1.0)
    r = np.hypot(path[:, 0], path[:, 1])
    assert r.min() >= 20.0 - 0.044 and r.max() <= 20.0 + 1e-9
    assert np.allclose(path[:, 2], 3.0)
    gaps = np.linalg.norm(np.roll(path, -1, axis=0) - path, axis=1)
    assert gaps.max() <= 1.0 + 1e-9 and len(path) >= 2 * np.pi * 20.0
    angle = np.unwrap(np.arctan2(path[:, 1], path[:, 0]))
    assert (np.diff(angle) > 0).all() and np.radians(355) < angle[-1] - angle[0] < 2 * np.pi
    anywhere = surface_path.path_on_surface(picks, V, F, step=1.0, max_angle_deg=180.0)
    assert np.hypot(anywhere[:, 0], anywhere[:, 1]).min() < 19.1


def test_closest_point_on_triangle_in_each_region():
    """Ericson's seven regions of the triangle (0,0,0), (4,0,0), (0,4,0): inside (lifted),
    past each corner, beyond each edge."""
    import numpy as np
    from MetamoldWorkbench.core.geometry.surface_path import closest_on_triangles
    A, B, C = (np.array([[0.0, 0, 0]]), np.array([[4.0, 0, 0]]), np.array([[0.0, 4, 0]]))
    P = np.array([[1, 1, 5], [-1, -1, 0], [6, -1, 2], [-1, 6, 0], [2, -3, 0], [-2, 2, 1],
                  [3, 3, 0]], float)
    want = np.array([[1, 1, 0], [0, 0, 0], [4, 0, 0], [0, 4, 0], [2, 0, 0], [0, 2, 0],
                     [2, 2, 0]], float)
    assert np.allclose(closest_on_triangles(P, A, B, C)[:, 0], want)


def test_maxima_finder_large_scan_path_finds_the_same_maxima(monkeypatch):
    """The candidate path (1-ring maxima checked against their balls, for scans whose balls
    do not fit in memory) gives exactly the maxima of the sparse ball graph."""
    import numpy as np
    from MetamoldWorkbench.core.mold import box
    from MetamoldWorkbench.core.geometry import primitives
    V, F = primitives.icosphere(20.0, 4)
    rng = np.random.default_rng(3)
    V = V * (1.0 + 0.04 * rng.standard_normal(len(V)))[:, None]      # bumps: many maxima
    graph = box.MaximaFinder(V, F, 3.0)
    assert graph.A is not None
    monkeypatch.setattr(box, "BALL_PAIRS", 0)
    scan = box.MaximaFinder(V, F, 3.0)
    assert scan.A is None
    for up in ([0, 0, 1], [1, 0, 0], [0.3, -0.5, 0.8]):
        a, b = graph.maxima(up), scan.maxima(up)
        assert len(a) > 3 and np.array_equal(a, b)
        assert np.array_equal(graph.tilt_tolerant(up), scan.tilt_tolerant(up))


def _box_with_a_sliver(t):
    """A 20 x 10 x 6 mm box (12 triangles) whose triangle (a, b, c) is split at m = a + t (b - a)
    into (a, m, c), (m, b, c) and the zero-area (a, b, m) that closes it against its
    neighbour across a-b: a cap for t = 0.5, a needle for t = 1e-5, corners that float32
    makes one for t = 1e-9."""
    V, F = primitives.box((20.0, 10.0, 6.0), 1)
    a, b, c = F[0]
    m = len(V)
    V = np.vstack([V, V[a] + t * (V[b] - V[a])])
    F = np.vstack([F[1:], [[a, m, c], [m, b, c], [a, b, m]]])
    return V, F


@pytest.mark.parametrize("t", [0.5, 1e-5, 1e-9])
def test_stl_ready_removes_a_sliver_and_keeps_the_solid(t):
    from MetamoldWorkbench.core.io import meshio
    from MetamoldWorkbench.core.verify import checks as ck
    V, F = _box_with_a_sliver(t)
    before = ck.stl_defects(V[F])
    assert before["slivers"] >= 1 and before["open_edges"] == before["nonmanifold_edges"] == 0
    V2, F2 = meshio.stl_ready(V, F)
    assert ck.stl_defects(V2[F2]) == {"slivers": 0, "nonmanifold_edges": 0, "open_edges": 0,
                                      "misoriented_edges": 0}
    assert np.array_equal(V2, V2.astype(np.float32))           # what the STL stores
    # what result.json reports per file: the slivers left, by the checker's own count
    assert meshio.slivers_left(V2, F2) == 0
    V3, F3 = meshio.stl_ready(V, F, rounds=0)      # nothing mended (at 1e-9 float32 did)
    assert meshio.slivers_left(V3, F3) == ck.stl_defects(V3[F3])["slivers"] == (t > 1e-9)
    # a collapse moves a corner by the needle's short edge (0.2 um at t = 1e-5)
    assert M.signed_volume(V2, F2) == pytest.approx(20.0 * 10.0 * 6.0, abs=60.0 * 2.1e-4)
    assert np.abs(V2).max(axis=0) == pytest.approx([10.0, 5.0, 3.0], abs=2.1e-4)
    assert M.genus(V2, F2) == 0
    # a cap is flipped (the split box keeps its 14 triangles), a needle collapsed (the box)
    assert len(F2) == {0.5: 14, 1e-5: 12, 1e-9: 12}[t]


def _box_with_four_corners_in_a_row(row, under):
    """The 20 x 10 x 6 mm box whose top face is split round four corners in a row along
    y = 0 (``row``: their (x, y), mm), with o = (0, 1) above them and w = (0, -1) below. Above
    the row, the triangles (row[k], row[k + 1], o); below it the two triangles ``under``
    (corner numbers into ``row``), then (row[3], row[0], w): caps whose flips make caps."""
    V, F = primitives.box((20.0, 10.0, 6.0), 1)
    top = np.flatnonzero(np.all(V[F][:, :, 2] == 3.0, axis=1))
    c0, c1, c2, c3 = (int(np.flatnonzero(np.all(V == (x, y, 3.0), axis=1))[0])
                      for x, y in ((-10, -5), (10, -5), (10, 5), (-10, 5)))
    r = len(V) + np.arange(4)
    o, w = len(V) + 4, len(V) + 5
    V = np.vstack([V, np.column_stack([row, np.full(4, 3.0)]), [[0.0, 1.0, 3.0],
                                                                  [0.0, -1.0, 3.0]]])
    a, d = r[0], r[3]
    T = [(r[0], r[1], o), (r[1], r[2], o), (r[2], r[3], o)] + [tuple(r[list(u)]) for u in under]
    T += [(d, a, w), (w, a, c0), (d, w, c1), (w, c0, c1), (o, d, c2), (d, c1, c2), (a, o, c3),
          (o, c2, c3), (a, c3, c0)]
    return V, np.vstack([np.delete(F, top, axis=0), T])


@pytest.mark.parametrize("row, under", [
    # the cap (p, a, q) flips into the cap (d, q, p) and back (armadillo at --size 150):
    # its 2 um edge p-q is collapsed
    ([(-1.0, 0.0), (0.0, 0.0), (0.002, 0.0), (1.0, -4e-9)], [(1, 0, 2), (2, 0, 3)]),
    # two caps on one edge, whose flip makes two caps again (the goblet): an edge longer
    # than a crumb (7-12 um) is collapsed, since it moves nothing
    ([(-0.02, 0.0), (-0.008, 0.0), (0.004, 0.0), (0.011, 0.0)], [(1, 0, 2), (0, 3, 2)])])
def test_stl_ready_collapses_an_edge_where_flips_would_go_round_in_a_circle(row, under):
    from MetamoldWorkbench.core.io import meshio
    from MetamoldWorkbench.core.verify import checks as ck
    V, F = _box_with_four_corners_in_a_row(np.array(row), under)
    assert ck.stl_defects(V[F])["slivers"] >= 1
    assert M.signed_volume(V, F) == pytest.approx(1200.0, abs=1e-9) and M.genus(V, F) == 0
    V2, F2 = meshio.stl_ready(V, F)
    assert ck.stl_defects(V2[F2]) == {"slivers": 0, "nonmanifold_edges": 0, "open_edges": 0,
                                      "misoriented_edges": 0}
    assert len(V2) < len(V) and len(F2) == len(F) - 2 * (len(V) - len(V2))
    assert M.signed_volume(V2, F2) == pytest.approx(1200.0, abs=1e-9)
    assert M.genus(V2, F2) == 0
    assert np.abs(V2).max(axis=0) == pytest.approx([10.0, 5.0, 3.0], abs=1e-12)


def test_stl_ready_mends_a_cluster_of_slivers_pass_after_pass():
    """The box's top face holds 80 corners in a row (2 um apart, then 0.84 mm to the
    last), joined above to o = (0, 1) and below in a fan from the first corner: 78 slivers,
    each sharing faces with the next. A pass mends about every other one; the passes go on
    until none is left (six were not enough), and the box is unchanged."""
    from MetamoldWorkbench.core.io import meshio
    from MetamoldWorkbench.core.verify import checks as ck
    n = 80
    V, F = primitives.box((20.0, 10.0, 6.0), 1)
    top = np.flatnonzero(np.all(V[F][:, :, 2] == 3.0, axis=1))
    c0, c1, c2, c3 = (int(np.flatnonzero(np.all(V == (x, y, 3.0), axis=1))[0])
                      for x, y in ((-10, -5), (10, -5), (10, 5), (-10, 5)))
    xs = np.r_[-1.0 + 0.002 * np.arange(n - 1), 1.0]
    r = len(V) + np.arange(n)
    o, w = len(V) + n, len(V) + n + 1
    V = np.vstack([V, np.column_stack([xs, np.zeros(n), np.full(n, 3.0)]),
                   [[0.0, 1.0, 3.0], [0.0, -1.0, 3.0]]])
    a, d = r[0], r[-1]
    T = [(r[k], r[k + 1], o) for k in range(n - 1)] + \
        [(a, r[k + 1], r[k]) for k in range(1, n - 1)] + \
        [(d, a, w), (w, a, c0), (d, w, c1), (w, c0, c1), (o, d, c2), (d, c1, c2), (a, o, c3),
         (o, c2, c3), (a, c3, c0)]
    F = np.vstack([np.delete(F, top, axis=0), T])
    assert ck.stl_defects(V[F])["slivers"] == n - 2
    V2, F2 = meshio.stl_ready(V, F)
    assert ck.stl_defects(V2[F2]) == {"slivers": 0, "nonmanifold_edges": 0, "open_edges": 0,
                                      "misoriented_edges": 0}
    assert M.signed_volume(V2, F2) == pytest.approx(1200.0, abs=1e-9)
    assert M.genus(V2, F2) == 0
    assert np.abs(V2).max(axis=0) == pytest.approx([10.0, 5.0, 3.0], abs=1e-12)
    V6, F6 = meshio.stl_ready(V, F, rounds=6)
    assert ck.stl_defects(V6[F6])["slivers"] > 0


def _box_with_a_pleat(levels=(3.0,)):
    """The 20 x 10 x 6 mm box whose top face (and bottom face, for level -3) holds a rhombus
    u-w-v-x 12 um long at its middle, split along w-x, with u then merged into v: the faces
    (v, w, x) and (v, x, w) lie on each other and the edges v-w and v-x have four faces
    each, as where a booleans' output folds back over itself (armadillo at --size 150)."""
    from scipy.spatial import Delaunay
    V, F = primitives.box((20.0, 10.0, 6.0), 1)
    for z in levels:
        face = np.flatnonzero(np.all(V[F][:, :, 2] == z, axis=1))
        corners = np.flatnonzero(V[:, 2] == z)
        rhombus = np.array([[-0.006, 0.0, z], [0.006, 0.0, z], [0.0, -0.004, z],
                            [0.0, 0.004, z]])
        u, v, w, x = len(V) + np.arange(4)
        V = np.vstack([V, rhombus])
        pts = np.concatenate([corners, [u, v, w, x]])
        T = pts[Delaunay(V[pts, :2]).simplices]
        out = np.cross(V[T[:, 1]] - V[T[:, 0]], V[T[:, 2]] - V[T[:, 0]])[:, 2] * z > 0
        T = np.where(out[:, None], T, T[:, ::-1])
        assert any({w, x} <= set(t) for t in T.tolist())
        F = np.vstack([np.delete(F, face, axis=0), T])
        F[F == u] = v
    return V, F


def test_stl_ready_undoes_a_pleat_and_leaves_a_pinch_it_cannot_mend():
    """An edge of four faces where the surface folds back within 0.02 mm is mended by merging
    the fold's corners; two boxes that touch along a 6 mm edge are not (the fold radii are
    under 0.1 mm), and stay reported."""
    from MetamoldWorkbench.core.io import meshio
    from MetamoldWorkbench.core.verify import checks as ck
    V, F = _box_with_a_pleat()
    assert ck.stl_defects(V[F])["nonmanifold_edges"] == 2
    V2, F2 = meshio.stl_ready(V, F)
    assert ck.stl_defects(V2[F2]) == {"slivers": 0, "nonmanifold_edges": 0, "open_edges": 0,
                                      "misoriented_edges": 0}
    assert M.signed_volume(V2, F2) == pytest.approx(20.0 * 10.0 * 6.0, abs=1e-9)
    assert M.genus(V2, F2) == 0
    assert np.abs(V2).max(axis=0) == pytest.approx([10.0, 5.0, 3.0], abs=1e-12)
    assert len(V2) == 8 + 1                                    # the pleat is one vertex
    # a pleat in a mesh that also holds the pinch below: mended all the same (each fold is
    # judged on its own edges, not on the whole mesh)
    P, FP = _box_with_a_pleat()
    A, FA = primitives.box((10.0, 10.0, 6.0), 1, center=(-5.0, -5.0, 50.0))
    B, FB = primitives.box((10.0, 10.0, 6.0), 1, center=(5.0, 5.0, 50.0))
    V = np.vstack([P, A, B])
    F = np.vstack([FP, FA + len(P), FB + len(P) + len(A)])
    before = ck.stl_defects(V[F])["nonmanifold_edges"]
    V2, F2 = meshio.stl_ready(V, F)
    pinch = ck.stl_defects(V2[F2])["nonmanifold_edges"]
    assert 1 <= pinch == before - 2
    assert int((np.abs(V2[:, 2] - 3.0) < 1e-9).sum()) == 4 + 1     # the pleat: one vertex
    assert M.signed_volume(V2, F2) == pytest.approx(1200.0 + 2 * 600.0, abs=1e-9)
    A, FA = primitives.box((10.0, 10.0, 6.0), 1, center=(-5.0, -5.0, 0.0))
    B, FB = primitives.box((10.0, 10.0, 6.0), 1, center=(5.0, 5.0, 0.0))
    V, F = np.vstack([A, B]), np.vstack([FA, FB + len(A)])
    V2, F2 = meshio.stl_ready(V, F)
    assert ck.stl_defects(V2[F2])["nonmanifold_edges"] >= 1
    assert M.signed_volume(V2, F2) == pytest.approx(2 * 600.0)


def test_brep_of_a_mesh_shares_each_edge_between_its_two_faces():
    """core.io.brep: an icosphere's B-rep lists each vertex, edge and triangle once (a face
    and its wire each), every edge on two wires, once forward and once reversed; the mesh
    turned inside out gives the same solid; an open mesh, a zero-area triangle and a sheet
    enclosing nothing are refused (freecad_test_objects reads the text back as one valid solid)."""
    import re
    from MetamoldWorkbench.core.io import brep
    V, F = primitives.icosphere(10.0, 2)
    E, _ = M.edges(F)
    text = brep.faceted_solid(V, F)
    assert f"TShapes {len(V) + len(E) + 2 * len(F) + 2}" in text
    assert f"Curves {len(E)}" in text and f"Surfaces {len(F)}" in text
    blocks = text.split("\nWi\n\n0101100\n")[1:]
    assert len(blocks) == len(F)
    uses = [m for b in blocks for m in re.findall(r"([+-])(\d+) 0", b.split(" *")[0])]
    assert len(uses) == 3 * len(F)
    by_edge = {}
    for sign, idx in uses:
        by_edge.setdefault(idx, []).append(sign)
    assert len(by_edge) == len(E) and all(sorted(v) == ["+", "-"] for v in by_edge.values())
    assert brep.faceted_solid(V, F[:, ::-1]) == text
    with pytest.raises(ValueError, match="closed"):
        brep.faceted_solid(V, F[1:])
    W = np.vstack([V, V[F[0, 0]]])
    G = np.vstack([F[1:], [[F[0, 0], F[0, 1], len(V)], [len(V), F[0, 1], F[0, 2]]]])
    with pytest.raises(ValueError, match="zero area"):
        brep.faceted_solid(W, G)
    # a closed sheet of two triangles back to back: no volume, so no solid
    with pytest.raises(ValueError, match="no volume"):
        brep.faceted_solid(V[:3], np.array([[0, 1, 2], [0, 2, 1]]))


def test_worker_pool_reports_errors_in_one_line_and_stops_at_once():
    """core.parallel: a task's MetamoldError comes back with its message and exit code;
    leaving ``map`` with tasks pending ends the workers at once, not after their tasks."""
    import time
    from MetamoldWorkbench.core import parallel
    from MetamoldWorkbench.core.errors import MetamoldError
    with parallel.Pool(2, "MetamoldWorkbench.core.io.meshio:read_mesh", ()) as pool:
        with pytest.raises(MetamoldError) as err:
            list(pool.map([("/nonexistent/model.stl",)]))
    assert "model file not found: /nonexistent/model.stl" in str(err.value)
    assert err.value.exit_code == MetamoldError("x").exit_code
    pool = parallel.Pool(2, "time:sleep", ())
    t0 = time.perf_counter()
    results = pool.map([(0.0,), (0.0,), (30.0,), (30.0,)])
    first = next(results)
    pool.close()
    assert first[0] in (0, 1) and time.perf_counter() - t0 < 4.0
    assert all(p.poll() is not None for p in pool.procs)


def test_a_pool_takes_the_workers_started_ahead_for_its_function(monkeypatch):
    """parallel.prestart starts a function's workers now; the next Pool of that function
    uses those very processes (and its results are right), a Pool of another function
    starts its own, and spares no Pool takes are ended, not left running."""
    import os
    from MetamoldWorkbench.core import parallel
    monkeypatch.setattr(parallel, "workers_for", lambda tasks, minimum: 2)
    parallel.prestart("os.path:join", ("json",))
    spare = list(parallel._SPARE["os.path:join"])
    assert len(spare) == 2 and all(p.poll() is None for p in spare)
    with parallel.Pool(2, "os.path:join", ("a",)) as pool:
        assert pool.procs == spare
        assert sorted(pool.map([("b",), ("c",), ("d",)])) == [
            (0, os.path.join("a", "b")), (1, os.path.join("a", "c")),
            (2, os.path.join("a", "d"))]
    assert "os.path:join" not in parallel._SPARE
    assert all(p.poll() is not None for p in spare)        # ended with the pool
    parallel.prestart("os.path:basename")
    left = list(parallel._SPARE["os.path:basename"])
    with parallel.Pool(0, "os.path:basename", ()) as pool:  # runs here: spares ended
        assert list(pool.map([("/x/y",)])) == [(0, "y")]
    assert all(p.wait(timeout=5) is not None for p in left)
    parallel.prestart("os.path:dirname")
    left = list(parallel._SPARE["os.path:dirname"])
    parallel._end_spares()                                  # at exit
    assert all(p.poll() is not None for p in left) and not parallel._SPARE


def test_step_pairs_of_coplanar_triangles_are_merged_as_one_by_one(monkeypatch):
    """planar_faces merges the regions of two coplanar triangles (what a split edge leaves)
    all at once; the file is the one the region-by-region path writes, and each pair is one
    quadrilateral face."""
    from MetamoldWorkbench.core.io import step
    from MetamoldWorkbench.core.prepare import meshlab
    V, F = primitives.icosphere(20.0, 3)
    edge = np.linalg.norm(V[F[:, 0]] - V[F[:, 1]], axis=1)
    V, F = meshlab.split_long_edges(V, F, np.quantile(edge, 0.8))   # 480 pairs here
    for Vm, Fm in [(V, F), primitives.box((10.0, 10.0, 10.0), n=4)]:
        fast = step.step_text(Vm, Fm, "m")
        monkeypatch.setattr(step, "_pair_loops", lambda *a: {})
        slow = step.step_text(Vm, Fm, "m")
        monkeypatch.undo()
        assert fast == slow
    single, polys = step.planar_faces(*step.clean_for_step(V, F))
    quads = [p for p in polys if len(p[1]) == 1 and len(p[1][0]) == 4]
    assert len(quads) > 100 and len(single) + 2 * len(quads) <= len(F)


def test_step_simplification_drops_a_hair_of_the_booleans():
    """A sphere of radius 20 mm (20,480 triangles) with a needle 2 um thick standing 1.6 mm
    out of it, as armadillo's cavities have where the parting surface meets the model: the
    needle is no part of the body a printer or silicone sees, so the body is still
    simplified within 0.05 mm (it was kept exact, every triangle, before), the needle is
    gone, and the rest of the sphere is within 0.05 mm. The same needle 0.1 mm thick is
    measured: the bound then keeps it."""
    import numpy as np
    from MetamoldWorkbench.core.geometry import primitives, simplify
    from MetamoldWorkbench.core.geometry.mesh import signed_volume
    from MetamoldWorkbench.core.mold.solids import from_manifold, to_manifold
    import manifold3d as m3
    Vs, Fs = primitives.icosphere(20.0, 5)
    for width, kept in ((0.002, False), (0.1, True)):
        needle = m3.Manifold.cube([width, width, 21.6 - 19.0], False).translate(
            [-width / 2, -width / 2, 19.0])
        V, F = from_manifold(to_manifold(Vs, Fs) + needle)
        assert np.max(V[:, 2]) == pytest.approx(21.6)
        body = simplify.simplified_within(V, F, 0.05)
        assert len(body.F) <= 0.6 * len(F) and 0.0 < body.deviation_mm <= 0.05
        assert (np.max(body.V[:, 2]) > 21.5) == kept
        rest = body.V[body.V[:, 2] < 19.9]
        assert np.abs(np.linalg.norm(rest, axis=1) - 20.0).max() <= 0.05 + 1e-9
        assert signed_volume(body.V, body.F) == pytest.approx(signed_volume(V, F), rel=1e-3)


def test_step_deviation_skips_only_samples_that_lie_on_the_exact_body():
    """deviation() leaves out the samples of the simplified body that lie on the exact one
    by construction (shared vertices, edges and triangles). On a box with a sphere on it,
    collapsed within 0.05 mm with the sphere's cap kept as it is (as step 1 keeps the
    faces round a thin feature), many samples are left out, and the distances are the
    same as measuring every sample."""
    import numpy as np
    from MetamoldWorkbench.core.geometry import primitives, simplify
    V, F = primitives.union(primitives.box((40, 30, 20), n=40),
                            primitives.icosphere(8.0, 5, center=(0, 0, 10)))
    cap = V[F].mean(axis=1)[:, 2] > 12.0
    V1, F1 = simplify.bounded_collapse(V, F, 0.05, kept=cap)
    assert len(F1) < 0.5 * len(F)
    S, E = simplify._samples(V1, F1, edges=True)
    skipped = simplify._on_exact(simplify._Exact(V, F), V1, F1, E)
    assert 0.3 * len(S) < skipped.sum() < len(S)
    every = simplify._distances(S, V, F)
    assert every[skipped].max() < 1e-9                  # they do lie on the exact body
    d0, d1 = simplify.deviation(V, F, V1, F1)
    assert np.allclose(d1, every, atol=1e-9) and d1.max() > 1e-4


def test_a_second_try_reuses_the_first_measurement_and_finds_the_same_distances():
    """Step 1's second try (the cap of a sphere on a box kept exact) measured with what the
    first try (nothing kept) measured: the samples it shares with the first keep their
    distances, so fewer points are queried, and the largest distance, each sample's
    distance and the exact vertices beyond a tolerance are those of measuring all again."""
    import numpy as np
    from MetamoldWorkbench.core.geometry import primitives, simplify
    V, F = primitives.union(primitives.box((40, 30, 20), n=40),
                            primitives.icosphere(8.0, 5, center=(0, 0, 10)))
    exact = simplify._Exact(V, F)
    first = simplify._measured(exact, *simplify.bounded_collapse(V, F, 0.05))
    cap = V[F].mean(axis=1)[:, 2] > 12.0
    V2, F2 = simplify.bounded_collapse(V, F, 0.05, kept=cap)
    calls = []
    real = simplify._distances

    def counted(P, *a, **k):
        calls.append(len(P))
        return real(P, *a, **k)
    simplify._distances = counted
    try:
        again = simplify._measured(exact, V2, F2, prev=first, tolerance_mm=0.01)
        reused = sum(calls)
        calls.clear()
        whole = simplify._measured(exact, V2, F2, tolerance_mm=0.01)
    finally:
        simplify._distances = real
    assert reused < 0.8 * sum(calls)
    assert np.array_equal(again.d1, whole.d1)
    assert max(again.d0.max(), again.d1.max()) == max(whole.d0.max(), whole.d1.max()) > 0
    assert np.array_equal(again.d0 > 0.01, whole.d0 > 0.01) and (whole.d0 > 0.01).any()
    assert np.all(again.d0 >= whole.d0 - 1e-12)     # a bound stands in only from above


def test_unique_rows_is_numpys_row_unique():
    """mesh.unique_rows gives np.unique(axis=0)'s rows, first indices, inverse and counts:
    on float rows (lexsort), on integer rows packed into one key, and on integer rows too
    wide to pack (lexsort again)."""
    import numpy as np
    from MetamoldWorkbench.core.geometry.mesh import unique_rows
    rng = np.random.default_rng(3)
    for A in (np.round(rng.random((3000, 3)) * 10, 1), rng.integers(-50, 50, (5000, 2)),
              np.sort(rng.integers(0, 2 ** 40, (500, 3)), axis=1)):
        A = np.vstack([A, A[::3]])
        ref = np.unique(A, axis=0, return_index=True, return_inverse=True, return_counts=True)
        got = unique_rows(A, return_index=True, return_inverse=True, return_counts=True)
        assert np.array_equal(ref[0], got[0]) and np.array_equal(ref[1], got[1])
        assert np.array_equal(ref[2].reshape(-1), got[2]) and np.array_equal(ref[3], got[3])


def test_a_sliver_hole_of_a_b_rep_mesh_is_closed_by_splitting_its_neighbour():
    """A cube whose face across an edge was split at the edge's midpoint on one side only
    (what BRepMesh leaves where it gave a sliver face no triangle): the triangle on the
    other side is split there, so the mesh is closed, of the cube's volume, and holds no
    triangle of zero area. A missing ordinary triangle is put back."""
    import numpy as np
    from MetamoldWorkbench.core.geometry import mesh as M, primitives
    V, F = primitives.box((10.0, 10.0, 10.0), 1)
    E, fe = M.edges(F)
    a, b = (int(v) for v in E[0])
    faces = [f for f in range(len(F)) if {a, b} <= set(F[f].tolist())]
    f = faces[1]
    w = [v for v in F[f] if v not in (a, b)][0]
    i = list(F[f]).index(w)
    x, y = F[f][(i + 1) % 3], F[f][(i + 2) % 3]          # face f is (w, x, y): x -> y
    V2 = np.vstack([V, 0.5 * (V[a] + V[b])])
    c = len(V)
    F2 = np.vstack([np.delete(F, f, axis=0), [[w, x, c], [w, c, y]]])
    assert M.bad_half_edges(F2) == 3
    G = M.fill_sliver_holes(V2, F2)
    assert M.bad_half_edges(G) == 0 and M.is_closed_manifold(G) and len(G) == len(F2) + 1
    assert M.signed_volume(V2, G) == pytest.approx(1000.0)
    assert M.face_areas(V2, G).min() > 1.0
    H = M.fill_sliver_holes(V, np.delete(F, 3, axis=0))
    assert M.is_closed_manifold(H) and M.signed_volume(V, H) == pytest.approx(1000.0)
    assert M.fill_sliver_holes(V, F) is not None and len(M.fill_sliver_holes(V, F)) == len(F)


def test_inside_with_built_trees_answers_as_inside_does(monkeypatch):
    """solids.Inside (each mesh's winding-number tree built once, for many queries) gives
    inside()'s answers: points in a ball, in a box with a spherical hole, and in neither;
    the same again where this libigl has no tree class to keep."""
    import igl
    import numpy as np
    from MetamoldWorkbench.core.geometry import primitives
    from MetamoldWorkbench.core.mold.solids import Inside, from_manifold, inside, to_manifold
    ball = primitives.icosphere(5.0, 3)
    Vb, Fb = primitives.box((30, 30, 30), n=4)
    holed = from_manifold(to_manifold(Vb, Fb) - to_manifold(*primitives.icosphere(8.0, 3)))
    Q = np.array([[0, 0, 0], [4.0, 0, 0], [6.0, 0, 0], [10.0, 0, 0], [20.0, 0, 0]])
    want = np.array([[True, True, False, False, False], [False, False, False, True, False]])
    meshes = [ball, holed]
    assert np.array_equal(inside(meshes, Q), want)
    assert np.array_equal(Inside(meshes)(Q), want)
    assert Inside(meshes).trees is not None       # libigl 2.6.3 has the class
    monkeypatch.delattr(igl, "FastWindingNumberBVH")
    assert np.array_equal(Inside(meshes)(Q), want)
