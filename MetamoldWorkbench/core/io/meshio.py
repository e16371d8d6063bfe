"""Reading and writing triangle meshes: STL (ASCII and binary), OBJ, OFF, PLY.

The readers are written here rather than borrowed so that every malformed file ends in a
one-line ``MetamoldError`` that names the file and what is wrong, never a crash or a hang.
Polygons are fan-triangulated. Vertices are returned as read (no welding): see
``prepare.weld``.
"""
import os
import re
import struct

import numpy as np

from ..errors import MetamoldError
from ..geometry import mesh as _mesh

FORMATS = (".stl", ".obj", ".off", ".ply")


def _bad(path, what, fix="export it again from your modelling program"):
    return MetamoldError(f"cannot read {os.path.basename(path)}: {what}; {fix}")


def read_mesh(path):
    """Read a triangle mesh.

    Parameters
    ----------
    path : str
        A .stl, .obj, .off or .ply file.

    Returns
    -------
    V : (n, 3) float64
    F : (m, 3) int64
    """
    if not os.path.isfile(path):
        raise MetamoldError(f"model file not found: {path}; check the path")
    ext = os.path.splitext(path)[1].lower()
    if ext not in FORMATS:
        raise MetamoldError(f"unsupported model format '{ext or path}'; use STL, OBJ, OFF or PLY")
    with open(path, "rb") as fh:
        data = fh.read()
    if not data.strip():
        raise _bad(path, "the file is empty")
    reader = {".stl": _read_stl, ".obj": _read_obj, ".off": _read_off, ".ply": _read_ply}[ext]
    try:
        V, F = reader(path, data)
    except MetamoldError:
        raise
    except (ValueError, IndexError, struct.error, UnicodeDecodeError, OverflowError) as exc:
        raise _bad(path, f"malformed {ext[1:].upper()} data ({exc.__class__.__name__})") from None
    V = np.asarray(V, dtype=np.float64).reshape(-1, 3)
    F = np.asarray(F, dtype=np.int64).reshape(-1, 3)
    if len(F) == 0 or len(V) == 0:
        raise _bad(path, "it contains no triangles")
    if F.min() < 0 or F.max() >= len(V):
        raise _bad(path, "faces refer to vertices that do not exist")
    if not np.all(np.isfinite(V)):
        raise _bad(path, f"{int((~np.isfinite(V)).any(axis=1).sum())} vertices have NaN or "
                   "infinite coordinates", "fix or remove them in your modelling program")
    return V, F


def _text(data):
    return data.decode("utf-8", errors="replace")


def _read_stl(path, data):
    if len(data) >= 84:
        n = struct.unpack("<I", data[80:84])[0]
        if len(data) == 84 + 50 * n and n > 0:
            return _stl_binary(data, n)
    head = data[:512].lstrip().lower()
    if head.startswith(b"solid") and b"facet" in data[:4096].lower():
        return _stl_ascii(path, data)
    if len(data) < 84:
        raise _bad(path, "the binary STL header is truncated")
    n = struct.unpack("<I", data[80:84])[0]
    held = (len(data) - 84) // 50
    if n == 0:
        raise _bad(path, "it contains no triangles")
    if held < n:
        raise _bad(path, f"truncated binary STL: the header says {n} triangles but the file "
                   f"holds {held}")
    # Trailing bytes after the declared triangles: tolerate, read what the header says.
    return _stl_binary(data, n)


def _stl_binary(data, n):
    rec = np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
    tri = np.frombuffer(data, dtype=rec, count=n, offset=84)
    V = tri["v"].reshape(-1, 3).astype(np.float64)
    return V, np.arange(len(V)).reshape(-1, 3)


_FLOAT = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?|[-+]?(?:nan|inf(?:inity)?)"


def _stl_ascii(path, data):
    txt = _text(data)
    nums = re.findall(r"vertex\s+(" + _FLOAT + r")\s+(" + _FLOAT + r")\s+(" + _FLOAT + r")",
                      txt, flags=re.IGNORECASE)
    if len(nums) == 0 or len(nums) % 3:
        raise _bad(path, "truncated ASCII STL: a facet does not have three vertices")
    facets = len(re.findall(r"\bendfacet\b", txt, flags=re.IGNORECASE))
    opened = len(re.findall(r"\bfacet\s+normal\b", txt, flags=re.IGNORECASE))
    if facets * 3 != len(nums) or opened != facets or not re.search(r"\bendsolid\b", txt[-4096:]):
        raise _bad(path, f"truncated ASCII STL: {len(nums)} vertices for {facets} complete facets")
    V = np.array(nums, dtype=np.float64)
    return V, np.arange(len(V)).reshape(-1, 3)


def _fan(polys):
    tris = []
    for p in polys:
        for k in range(1, len(p) - 1):
            tris.append((p[0], p[k], p[k + 1]))
    return tris


def _read_obj(path, data):
    V, polys = [], []
    for line in _text(data).splitlines():
        if line.startswith("v "):
            parts = line.split()
            if len(parts) < 4:
                raise _bad(path, "a vertex line has fewer than three coordinates")
            V.append([float(x) for x in parts[1:4]])
        elif line.startswith("f "):
            idx = []
            for tok in line.split()[1:]:
                i = int(tok.split("/")[0])
                idx.append(i - 1 if i > 0 else len(V) + i)
            if len(idx) < 3:
                raise _bad(path, "a face has fewer than three vertices")
            polys.append(idx)
    if not polys:
        raise _bad(path, "it contains no faces")
    return np.array(V, dtype=np.float64), np.array(_fan(polys), dtype=np.int64)


def _read_off(path, data):
    toks = []
    for line in _text(data).splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            toks.extend(line.split())
    if not toks or not toks[0].upper().endswith("OFF"):
        raise _bad(path, "the OFF header is missing")
    pos = 1
    if toks[0].upper() != "OFF":
        raise _bad(path, f"OFF variant '{toks[0]}' is not supported", "save it as plain OFF")
    nv, nf = int(toks[pos]), int(toks[pos + 1])
    pos += 3
    if len(toks) < pos + 3 * nv:
        raise _bad(path, f"truncated OFF: the header says {nv} vertices")
    V = np.array(toks[pos:pos + 3 * nv], dtype=np.float64).reshape(nv, 3)
    pos += 3 * nv
    polys = []
    for _ in range(nf):
        if pos >= len(toks):
            raise _bad(path, f"truncated OFF: the header says {nf} faces, the file holds "
                       f"{len(polys)}")
        k = int(toks[pos])
        polys.append([int(t) for t in toks[pos + 1:pos + 1 + k]])
        if len(polys[-1]) != k:
            raise _bad(path, "truncated OFF: the last face is incomplete")
        pos += 1 + k + 0
        # colour values after the indices are not supported on face lines of length k
    return V, np.array(_fan(polys), dtype=np.int64)


_PLY_TYPES = {"char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2",
              "int16": "i2", "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4",
              "uint": "u4", "uint32": "u4", "float": "f4", "float32": "f4", "double": "f8",
              "float64": "f8"}


def _read_ply(path, data):
    end = data.find(b"end_header")
    if not data.startswith(b"ply") or end < 0:
        raise _bad(path, "the PLY header is missing or incomplete")
    nl = data.find(b"\n", end)
    body = data[nl + 1:] if nl >= 0 else b""
    header = _text(data[:end]).splitlines()
    fmt, elements = None, []
    for line in header:
        p = line.split()
        if not p:
            continue
        if p[0] == "format":
            fmt = p[1]
        elif p[0] == "element":
            elements.append({"name": p[1], "count": int(p[2]), "props": []})
        elif p[0] == "property" and elements:
            if p[1] == "list":
                elements[-1]["props"].append(("list", p[-1], _PLY_TYPES[p[2]], _PLY_TYPES[p[3]]))
            else:
                elements[-1]["props"].append(("scalar", p[-1], _PLY_TYPES[p[1]]))
    if fmt not in ("ascii", "binary_little_endian", "binary_big_endian"):
        raise _bad(path, f"unknown PLY format '{fmt}'")
    V, F = None, None
    if fmt == "ascii":
        toks = _text(body).split()
        pos = 0
        for el in elements:
            rows = []
            for _ in range(el["count"]):
                row = {}
                for prop in el["props"]:
                    if prop[0] == "list":
                        k = int(toks[pos])
                        row[prop[1]] = [int(t) for t in toks[pos + 1:pos + 1 + k]]
                        if len(row[prop[1]]) != k:
                            raise _bad(path, "truncated PLY data")
                        pos += 1 + k
                    else:
                        if pos >= len(toks):
                            raise _bad(path, f"truncated PLY: the header says {el['count']} "
                                       f"{el['name']} elements")
                        row[prop[1]] = float(toks[pos])
                        pos += 1
                rows.append(row)
            V, F = _ply_collect(path, el, rows, V, F)
    else:
        bo = "<" if fmt == "binary_little_endian" else ">"
        pos = 0
        for el in elements:
            if all(p[0] == "scalar" for p in el["props"]):
                dt = np.dtype([(p[1], bo + p[2]) for p in el["props"]])
                need = dt.itemsize * el["count"]
                if len(body) < pos + need:
                    raise _bad(path, f"truncated PLY: the header says {el['count']} "
                               f"{el['name']} elements")
                arr = np.frombuffer(body, dtype=dt, count=el["count"], offset=pos)
                pos += need
                if el["name"] == "vertex":
                    V = np.stack([arr["x"], arr["y"], arr["z"]], axis=1).astype(np.float64)
            else:
                polys = []
                for _ in range(el["count"]):
                    for prop in el["props"]:
                        if prop[0] == "list":
                            ct, it = np.dtype(bo + prop[2]), np.dtype(bo + prop[3])
                            if len(body) < pos + ct.itemsize:
                                raise _bad(path, "truncated PLY face data")
                            k = int(np.frombuffer(body, ct, 1, pos)[0])
                            pos += ct.itemsize
                            if len(body) < pos + k * it.itemsize:
                                raise _bad(path, "truncated PLY face data")
                            idx = np.frombuffer(body, it, k, pos)
                            pos += k * it.itemsize
                            if prop[1] in ("vertex_indices", "vertex_index"):
                                polys.append(idx.astype(np.int64).tolist())
                        else:
                            pos += np.dtype(prop[2]).itemsize
                if el["name"] == "face":
                    F = np.array(_fan(polys), dtype=np.int64)
    if V is None or F is None:
        raise _bad(path, "the PLY file has no vertex or no face element")
    return V, F


def _ply_collect(path, el, rows, V, F):
    if el["name"] == "vertex":
        V = np.array([[r["x"], r["y"], r["z"]] for r in rows], dtype=np.float64)
    elif el["name"] == "face":
        key = next((p[1] for p in el["props"] if p[0] == "list"), None)
        if key is None:
            raise _bad(path, "the PLY face element has no vertex index list")
        F = np.array(_fan([r[key] for r in rows]), dtype=np.int64)
    return V, F


def write_stl(path, V, F):
    """Write a binary STL (float32), atomically."""
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    T = V[F]
    n = np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0])
    L = np.linalg.norm(n, axis=1, keepdims=True)
    n = np.divide(n, L, out=np.zeros_like(n), where=L > 0)
    rec = np.zeros(len(F), dtype=np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")]))
    rec["n"] = n
    rec["v"] = T
    header = b"metamold binary STL, units: mm".ljust(80, b" ")
    _atomic_write(path, header + struct.pack("<I", len(F)) + rec.tobytes())


def slivers_left(V, F, rel_area=1e-12):
    """How many triangles of (V, F) are slivers by :func:`stl_ready`'s measure (area at
    most ``rel_area`` times the squared bounding-box diagonal): on its output, the ones it
    could not mend."""
    V, F = np.asarray(V, np.float64), np.asarray(F, np.int64)
    if not len(F):
        return 0
    return int(np.count_nonzero(_mesh.face_areas(V, F) <= rel_area * _mesh.bbox_diagonal(V) ** 2))


def stl_ready(V, F, rel_area=1e-12, rounds=30):
    """(V, F) as an STL will store it, with no zero-area triangle (CONTRACT: every STL is a
    closed oriented 2-manifold as written, without slivers).

    The corners are rounded to float32 and those that coincide become one vertex. A triangle
    whose area is at most ``rel_area`` times the squared bounding-box diagonal is a sliver.
    Its shortest edge is collapsed where the link condition keeps the surface a 2-manifold,
    if that edge is short: under 100 times the sliver's side (0.01 mm on a 100 mm mold),
    or a thousandth of the longest (a needle); the next shortest where that one fails. An
    edge up to ten times that is collapsed, either way, where the surface moves by a tenth
    of the short length at most. Otherwise it is a cap (a corner on its longest edge) and
    that edge is flipped, which splits the neighbour across it at the corner, unless the flip
    makes a sliver again (four corners in a row). A pass skips a sliver that shares a face
    with one mended before it, so a cluster of them takes a pass per layer: passes go on
    while they change something, ``rounds`` at most (a 100 mm jack's booleans left clusters
    of 370 slivers, mended in 7). Slivers that none of these fixes are left as they are
    (:func:`slivers_left` counts them; OUTDIR's result.json names such files).

    Returns
    -------
    V (n, 3) float64 holding float32 values, F (m, 3) int64.
    """
    V = np.asarray(V, np.float64).astype(np.float32).astype(np.float64)
    F = np.asarray(F, np.int64)
    V, inv = _mesh.unique_rows(V, return_inverse=True)
    F = inv.reshape(-1)[F]
    # a triangle whose corners float32 made one: its two remaining edges twin each other
    F = F[(F[:, 0] != F[:, 1]) & (F[:, 1] != F[:, 2]) & (F[:, 2] != F[:, 0])]
    diag2 = _mesh.bbox_diagonal(V) ** 2 if len(V) else 0.0
    for _ in range(rounds):
        bad = np.flatnonzero(_mesh.face_areas(V, F) <= rel_area * diag2)
        if not len(bad):
            break
        F, changed = _fix_slivers(V, F, bad, crumb=100.0 * np.sqrt(rel_area * diag2),
                                  sliver_area=rel_area * diag2)
        if not changed:
            break
    F = _mend_folds(V, F)
    V, F, _ = _mesh.compact(V, F)
    return V, F


FOLD_RADII_MM = (0.02, 0.05, 0.1)


def _mend_folds(V, F, radii=FOLD_RADII_MM):
    """Undo the folds of a booleans' output that leave an edge on more than two faces.

    Such a fold is a pleat a few micrometres wide: the surface doubles back over itself, so
    two sheets meet along one edge. The vertices within ``radii[k]`` mm of that edge's middle
    become the one nearest it; the faces that collapse and the pairs of opposite faces left
    on the same corners go. The first radius after which the surface has fewer bad edges,
    every edge at the merged vertex has two faces, used once in each direction, and that
    vertex has one fan of faces, is kept: each fold on its own, the others do not stop it.
    The largest radius, 0.1 mm, is below a printer's resolution. A fold no radius mends is
    left as it is, and the CONTRACT check reports it.
    """
    E, counts = _mesh.edge_face_counts(F)
    folds = E[counts > 2].tolist()
    if not folds:           # most meshes
        return F
    bad = _mesh.bad_half_edges(F)
    for a, b in folds:
        if (np.isin(F, [a, b]).sum(axis=1) == 2).sum() <= 2:
            continue                                          # mended with an earlier edge
        mid = 0.5 * (V[a] + V[b])
        dist = np.linalg.norm(V - mid, axis=1)
        for r in radii:
            near = np.flatnonzero(dist <= r)
            if dist[a] > r:
                continue                                      # the edge itself is longer
            keep = near[np.argmin(dist[near])]
            # only the faces at a merged vertex change, and each then holds ``keep``: the
            # collapsed faces and the pairs on the same corners are among them
            at = np.flatnonzero(np.isin(F, near).any(axis=1))
            H = np.where(np.isin(F[at], near), keep, F[at])
            gone = (H[:, 0] == H[:, 1]) | (H[:, 1] == H[:, 2]) | (H[:, 2] == H[:, 0])
            _, inv, many = _mesh.unique_rows(np.sort(H, axis=1), return_inverse=True,
                                             return_counts=True)
            gone |= many[inv] > 1
            if _mesh.bad_half_edges(H[~gone], at=keep) == 0 and _one_fan(H[~gone], keep):
                G = F.copy()
                G[at] = H
                G = np.delete(G, at[gone], axis=0)
                fewer = _mesh.bad_half_edges(G)
                if fewer < bad:
                    F, bad = G, fewer
                    break
    return F


def _one_fan(F, v):
    """The faces round vertex ``v`` close one fan (``v`` is no pinch of two cones)."""
    ring = F[(F == v).any(axis=1)]
    nxt = {}
    for f in ring.tolist():
        k = f.index(v)
        nxt[f[(k + 1) % 3]] = f[(k + 2) % 3]
    start = next(iter(nxt))
    u, steps = start, 0
    while True:
        u = nxt.get(u)
        steps += 1
        if u is None or steps > len(nxt):
            return False
        if u == start:
            return steps == len(nxt)


def _collapse_keeps_surface(V, F, fan, p, q, tol, sliver_area):
    """Moving q to p changes the faces ``fan`` (q's, less the two that vanish) by at most
    ``tol`` mm: q lies within ``tol`` of the moved faces, and none of those that had an
    area turns over."""
    import igl
    G = np.asarray(F[fan])
    H = np.where(G == q, p, G)
    if not len(H):
        return False
    d2 = igl.point_mesh_squared_distance(V[q][None, :], V, H)[0]
    if float(np.sqrt(max(float(np.ravel(d2)[0]), 0.0))) > tol:
        return False
    n0, n1 = _mesh.face_normals_raw(V, G), _mesh.face_normals_raw(V, H)
    had_area = 0.5 * np.linalg.norm(n0, axis=1) > sliver_area
    return bool(np.all(np.sum(n0 * n1, axis=1)[had_area] > 0.0))


def _fix_slivers(V, F, bad, crumb, sliver_area):
    """One pass of ``stl_ready`` over the slivers ``bad``, each unless a sliver fixed before
    it in this pass shares a face with it. ``crumb`` (mm): an edge this short may be
    collapsed whatever the sliver's shape; ``sliver_area`` (mm^2): what counts as one."""
    F = F.copy()
    # every query below names a corner of a sliver, and a face only ever takes the corners
    # of a sliver: scanning the faces round the slivers' corners is scanning all of them
    # (scans of the whole mesh cost 40 s on an 800,000-face scan's piece)
    near = np.flatnonzero(np.isin(F, np.unique(F[bad])).any(axis=1))
    # those faces by corner, kept up to date as faces change (a scan of all of them per
    # query took 13 s on a 1.4M-face design's pieces)
    around = {}
    for f, row in zip(near.tolist(), F[near].tolist()):
        for v in row:
            around.setdefault(v, set()).add(f)

    def faces_of(v):
        return set(around.get(v, ()))

    def face_with_edge(a, b):
        hit = []
        for f in around.get(a, ()):
            x, y, z = F[f].tolist()
            if (x, y) == (a, b) or (y, z) == (a, b) or (z, x) == (a, b):
                hit.append(f)
        return min(hit) if hit else None

    def reset(f, row):
        for v in F[f].tolist():
            around.get(v, set()).discard(f)
        F[f] = row
        for v in row:
            around.setdefault(v, set()).add(f)

    dead, touched, changed = set(), set(), False

    def collapse(t, tri, k, p, q, short):
        """Collapse q onto p, the edge k of sliver t, if the link condition and (for an
        edge that is not short) the surface allow; whether it was done."""
        nonlocal changed
        t2 = face_with_edge(tri[(k + 1) % 3], tri[k])
        if t2 is None or t2 in touched:
            return False
        fp, fq = faces_of(p), faces_of(q)
        ring_p = {u for f in fp for u in F[f].tolist()} - {p}
        ring_q = {u for f in fq for u in F[f].tolist()} - {q}
        opposite = {tri[(k + 2) % 3]} | (set(F[t2].tolist()) - {p, q})
        if ring_p & ring_q != opposite or (fp | fq) & touched:
            return False
        if not short and not _collapse_keeps_surface(V, F, sorted(fq - {t, t2}), p, q,
                                                     0.1 * crumb, sliver_area):
            return False
        for f in fq:
            reset(f, [p if u == q else u for u in F[f].tolist()])
        dead.update((t, t2))
        touched.update(fp | fq)
        changed = True
        return True

    for t in bad.tolist():
        if t in touched:
            continue
        tri = F[t].tolist()
        lens = [float(np.linalg.norm(V[tri[(k + 1) % 3]] - V[tri[k]])) for k in range(3)]
        k_long = int(np.argmax(lens))
        # needle or crumb: collapse a short edge p-q onto p, the shortest first; a longer
        # edge (up to ten crumbs) either way where the surface moves by a tenth of a crumb
        # at most (four corners in a row, whichever way the quad is split)
        tries = []
        for k in sorted(range(3), key=lambda k: lens[k]):
            short = lens[k] <= crumb or lens[k] <= 1e-3 * lens[k_long]
            if not short and lens[k] > 10.0 * crumb:
                break
            p, q = tri[k], tri[(k + 1) % 3]
            tries += [(k, p, q, short)] + ([] if short else [(k, q, p, short)])
        if any(collapse(t, tri, k, p, q, short) for k, p, q, short in tries):
            continue
        # cap: corner c lies on the longest edge a-b; flip a-b to c-d, unless that makes
        # a sliver again (c, d and a or b in a row: flipping back and forth for ever)
        a, b, c = tri[k_long], tri[(k_long + 1) % 3], tri[(k_long + 2) % 3]
        t2 = face_with_edge(b, a)
        if t2 is None or t2 in touched:
            continue
        d = (set(F[t2].tolist()) - {a, b}).pop()
        if d == c or face_with_edge(c, d) is not None or face_with_edge(d, c) is not None:
            continue
        if _mesh.face_areas(V, np.array([(a, d, c), (d, b, c)])).min() <= sliver_area:
            continue
        reset(t, (a, d, c))
        reset(t2, (d, b, c))
        touched |= {t, t2}
        changed = True
    if dead:
        keep = np.ones(len(F), bool)
        keep[list(dead)] = False
        F = F[keep]
    return F, changed


def write_ply(path, V, F, face_int_props=None):
    """Write a binary little-endian PLY with optional integer face properties, atomically.

    Parameters
    ----------
    face_int_props : dict name -> (m,) int, e.g. ``{"label": labels}``.
    """
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    props = face_int_props or {}
    head = ["ply", "format binary_little_endian 1.0", "comment metamold, units: mm",
            f"element vertex {len(V)}", "property double x", "property double y",
            "property double z", f"element face {len(F)}", "property list uchar int vertex_indices"]
    head += [f"property int {name}" for name in props]
    head.append("end_header")
    dt = [("k", "u1"), ("v", "<i4", 3)] + [(name, "<i4") for name in props]
    rec = np.zeros(len(F), dtype=np.dtype(dt))
    rec["k"] = 3
    rec["v"] = F
    for name, val in props.items():
        rec[name] = np.asarray(val, dtype=np.int64)
    payload = ("\n".join(head) + "\n").encode() + V.astype("<f8").tobytes() + rec.tobytes()
    _atomic_write(path, payload)


def read_ply_labels(path, name="label"):
    """Read back (V, F, labels) from a PLY written by ``write_ply`` (for tests and tools)."""
    with open(path, "rb") as fh:
        data = fh.read()
    V, F = _read_ply(path, data)
    end = data.find(b"end_header")
    body = data[data.find(b"\n", end) + 1:]
    header = _text(data[:end]).splitlines()
    props = [ln.split()[-1] for ln in header if ln.startswith("property int")
             and not ln.startswith("property list")]
    nv = len(V)
    dt = np.dtype([("k", "u1"), ("v", "<i4", 3)] + [(p, "<i4") for p in props])
    rec = np.frombuffer(body, dtype=dt, count=len(F), offset=nv * 24)
    return V, F, rec[name].astype(np.int64)


def _atomic_write(path, payload):
    tmp = f"{path}.part{os.getpid()}"
    with open(tmp, "wb") as fh:
        fh.write(payload)
    os.replace(tmp, path)
