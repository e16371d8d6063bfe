"""Pictures without a display: a small software rasterizer and a PNG writer.

Used for the paper's figures (Fig. 4 visibility and moldability, Fig. 6 tubeness, Fig. 14
segmentation with arrows, Fig. 2 exploded assembly). It needs only numpy and zlib, so it works
in CI and on headless servers where OpenGL does not. Triangles are rasterized by sampling a
barycentric lattice at least as dense as the pixel grid and resolving depth per pixel.
"""
import struct
import zlib

import numpy as np

from ..palette import PIECE_RGB8

PIECE_COLORS = np.array(PIECE_RGB8, dtype=np.uint8)

_VIRIDIS = np.array([[68, 1, 84], [72, 40, 120], [62, 74, 137], [49, 104, 142],
                     [38, 130, 142], [31, 158, 137], [53, 183, 121], [109, 205, 89],
                     [180, 222, 44], [253, 231, 37]], dtype=np.float64)


def colormap(values, vmin=None, vmax=None):
    """Map scalars to viridis-like colours.

    Parameters
    ----------
    values : (m,) float
    vmin, vmax : float, optional; default the finite min and max of ``values``.

    Returns
    -------
    (m, 3) uint8
    """
    v = np.asarray(values, dtype=np.float64)
    finite = np.isfinite(v)
    lo = np.min(v[finite]) if vmin is None and finite.any() else (vmin or 0.0)
    hi = np.max(v[finite]) if vmax is None and finite.any() else (vmax if vmax is not None else 1.0)
    s = np.clip((np.where(finite, v, hi) - lo) / max(hi - lo, 1e-300), 0.0, 1.0)
    x = s * (len(_VIRIDIS) - 1)
    i = np.minimum(x.astype(np.int64), len(_VIRIDIS) - 2)
    f = (x - i)[:, None]
    return np.round(_VIRIDIS[i] * (1 - f) + _VIRIDIS[i + 1] * f).astype(np.uint8)


def _camera(view_dir, up):
    w = np.asarray(view_dir, dtype=np.float64)
    w = w / np.linalg.norm(w)
    u = np.cross(np.asarray(up, dtype=np.float64), w)
    if np.linalg.norm(u) < 1e-9:
        u = np.cross([1.0, 0.0, 0.0], w)
    u /= np.linalg.norm(u)
    v = np.cross(w, u)
    return u, v, w


def render_image(V, F, face_colors=None, view_dir=(1.0, -1.5, 0.8), up=(0.0, 0.0, 1.0),
                 size=(800, 600), arrows=None, background=(255, 255, 255), bounds=None,
                 colorbar=None, closed=False):
    """Render a shaded orthographic picture of a mesh.

    Parameters
    ----------
    V : (n, 3) float, F : (m, 3) int
    face_colors : (m, 3) uint8, optional; default light grey.
    view_dir : (3,) direction from the model towards the camera.
    up : (3,) world direction shown upwards.
    size : (width, height) in pixels.
    arrows : list of dict, optional
        ``{"origin": (3,), "direction": (3,), "length": float, "color": (r, g, b)}``,
        drawn over the mesh.
    bounds : (2, 3) float, optional; world box to frame (default: the mesh and arrows).
    colorbar : (vmin, vmax[, title[, low[, high]]]), optional; a vertical colour bar at the
        right edge with its values, its title and what its low and high ends mean.
    closed : the mesh bounds solids, outward oriented: the faces turned away from the
        camera are hidden behind the others and are not drawn (half the work).

    Returns
    -------
    (height, width, 3) uint8
    """
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    W, H = int(size[0]), int(size[1])
    img = np.empty((H, W, 3), dtype=np.uint8)
    img[:] = np.asarray(background, dtype=np.uint8)
    if face_colors is None:
        face_colors = np.full((len(F), 3), 200, dtype=np.uint8)
    face_colors = np.asarray(face_colors, dtype=np.uint8)
    u, v, w = _camera(view_dir, up)
    pts = [V]
    for a in arrows or []:
        o = np.asarray(a["origin"], dtype=np.float64)
        d = np.asarray(a["direction"], dtype=np.float64)
        pts.append(np.stack([o, o + d / np.linalg.norm(d) * a["length"]]))
    if bounds is not None:
        b = np.asarray(bounds, dtype=np.float64)
        pts = [np.array([[x, y, z] for x in b[:, 0] for y in b[:, 1] for z in b[:, 2]])]
    allp = np.vstack(pts)
    px, py = allp @ u, allp @ v
    cx, cy = (px.max() + px.min()) / 2, (py.max() + py.min()) / 2
    span = max(px.max() - px.min(), (py.max() - py.min()) * W / H, 1e-12)
    scale = 0.9 * W / span

    def to_screen(P):
        return (np.stack([(P @ u - cx) * scale + W / 2, H / 2 - (P @ v - cy) * scale], axis=1),
                P @ w)

    if len(F):
        S, depth = to_screen(V)
        n = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
        L = np.linalg.norm(n, axis=1)
        n = np.divide(n, L[:, None], out=np.zeros_like(n), where=L[:, None] > 0)
        if closed:
            front = n @ w >= 0.0
            F, n, face_colors = F[front], n[front], face_colors[front]
        light = w + 0.4 * v + 0.2 * u
        light /= np.linalg.norm(light)
        shade = 0.35 + 0.65 * np.abs(n @ light)
        shaded = np.clip(face_colors * shade[:, None], 0, 255).astype(np.uint8)
        T = S[F]
        emax = np.max(np.linalg.norm(T - np.roll(T, 1, axis=1), axis=2), axis=1)
        steps = np.maximum(1, np.ceil(emax * 1.5)).astype(np.int64)
        buckets = np.minimum(np.ceil(np.log2(steps)).astype(np.int64), 12)
        best_key = np.full(H * W, np.inf)
        best_face = np.full(H * W, -1, dtype=np.int64)
        # large triangles (box walls): every pixel of the bounding box, barycentric test
        for f in np.flatnonzero(buckets > 6):
            t = T[f]
            lo = np.maximum(np.floor(t.min(axis=0)).astype(np.int64), 0)
            hi = np.minimum(np.ceil(t.max(axis=0)).astype(np.int64), [W - 1, H - 1])
            if np.any(hi < lo):
                continue
            xs, ys = np.meshgrid(np.arange(lo[0], hi[0] + 1), np.arange(lo[1], hi[1] + 1))
            q = np.stack([xs.ravel() + 0.5, ys.ravel() + 0.5], 1)
            e1, e2 = t[1] - t[0], t[2] - t[0]
            det = e1[0] * e2[1] - e1[1] * e2[0]
            if abs(det) < 1e-12:
                continue
            r = q - t[0]
            b1 = (r[:, 0] * e2[1] - r[:, 1] * e2[0]) / det
            b2 = (e1[0] * r[:, 1] - e1[1] * r[:, 0]) / det
            ok = (b1 >= 0) & (b2 >= 0) & (b1 + b2 <= 1)
            dv = depth[F[f]]
            key = -(dv[0] + b1[ok] * (dv[1] - dv[0]) + b2[ok] * (dv[2] - dv[0]))
            pix = ys.ravel()[ok] * W + xs.ravel()[ok]
            better = key < best_key[pix]
            best_key[pix[better]] = key[better]
            best_face[pix[better]] = f
        buckets[buckets > 6] = -1
        for b in np.unique(buckets[buckets >= 0]):
            nsub = 2 ** int(b)
            i, j = np.meshgrid(np.arange(nsub + 1), np.arange(nsub + 1), indexing="ij")
            keep = i + j <= nsub
            bary = np.stack([i[keep], j[keep]], axis=1) / nsub
            faces = np.flatnonzero(buckets == b)
            chunk = max(1, 4_000_000 // len(bary))
            for s in range(0, len(faces), chunk):
                fs = faces[s:s + chunk]
                T0 = T[fs, 0][:, None, :]
                P = T0 + bary[None, :, 0:1] * (T[fs, 1][:, None, :] - T0) \
                    + bary[None, :, 1:2] * (T[fs, 2][:, None, :] - T0)
                d0 = depth[F[fs, 0]][:, None]
                D = d0 + bary[None, :, 0] * (depth[F[fs, 1]][:, None] - d0) \
                    + bary[None, :, 1] * (depth[F[fs, 2]][:, None] - d0)
                x = np.floor(P[..., 0]).astype(np.int64).ravel()
                y = np.floor(P[..., 1]).astype(np.int64).ravel()
                key = -D.ravel()
                face = np.repeat(fs, len(bary))
                ok = (x >= 0) & (x < W) & (y >= 0) & (y < H)
                pix = y[ok] * W + x[ok]
                key, face = key[ok], face[ok]
                # the nearest sample of each pixel where it is nearer than what is drawn
                # there, the smallest face among equals: a z-buffer by ufunc.at, twice as
                # fast as sorting the samples
                before = best_key[pix]
                np.minimum.at(best_key, pix, key)
                now = best_key[pix]
                won = (key == now) & (now < before)
                pix, face = pix[won], face[won]
                best_face[pix] = np.iinfo(np.int64).max
                np.minimum.at(best_face, pix, face)
        hit = best_face >= 0
        flat = img.reshape(-1, 3)
        flat[hit] = shaded[best_face[hit]]
    for a in arrows or []:
        o = np.asarray(a["origin"], dtype=np.float64)
        d = np.asarray(a["direction"], dtype=np.float64)
        d = d / np.linalg.norm(d)
        ends, _ = to_screen(np.stack([o, o + d * a["length"]]))
        _draw_arrow(img, ends[0], ends[1], np.asarray(a.get("color", (220, 20, 20)), np.uint8),
                    max(2.0, W / 250.0))
    if colorbar is not None:
        _draw_colorbar(img, *colorbar)
    return img


def _draw_arrow(img, p0, p1, color, width):
    H, W, _ = img.shape
    d = p1 - p0
    L = np.linalg.norm(d)
    if L < 1:
        return
    t = d / L
    nrm = np.array([-t[1], t[0]])
    head = min(L * 0.35, 12 * width)
    base = p1 - t * head
    yy, xx = np.mgrid[0:H, 0:W]
    q = np.stack([xx + 0.5, yy + 0.5], axis=-1)
    rel = q - p0
    along = rel @ t
    across = np.abs(rel @ nrm)
    shaft = (along >= 0) & (along <= L - head) & (across <= width)
    relh = q - base
    ah = relh @ t
    hw = (head - ah) * 0.5
    tip = (ah >= 0) & (ah <= head) & (np.abs(relh @ nrm) <= hw)
    img[shaft | tip] = color


#: a 5 x 7 pixel font for the pictures' legends (upper case, digits, a few signs)
FONT = {
    "0": ("01110", "10001", "10011", "10101", "11001", "10001", "01110"),
    "1": ("00100", "01100", "00100", "00100", "00100", "00100", "01110"),
    "2": ("01110", "10001", "00001", "00010", "00100", "01000", "11111"),
    "3": ("11110", "00001", "00001", "01110", "00001", "00001", "11110"),
    "4": ("00010", "00110", "01010", "10010", "11111", "00010", "00010"),
    "5": ("11111", "10000", "11110", "00001", "00001", "10001", "01110"),
    "6": ("00110", "01000", "10000", "11110", "10001", "10001", "01110"),
    "7": ("11111", "00001", "00010", "00100", "01000", "01000", "01000"),
    "8": ("01110", "10001", "10001", "01110", "10001", "10001", "01110"),
    "9": ("01110", "10001", "10001", "01111", "00001", "00010", "01100"),
    "A": ("01110", "10001", "10001", "11111", "10001", "10001", "10001"),
    "B": ("11110", "10001", "10001", "11110", "10001", "10001", "11110"),
    "C": ("01110", "10001", "10000", "10000", "10000", "10001", "01110"),
    "D": ("11110", "10001", "10001", "10001", "10001", "10001", "11110"),
    "E": ("11111", "10000", "10000", "11110", "10000", "10000", "11111"),
    "F": ("11111", "10000", "10000", "11110", "10000", "10000", "10000"),
    "G": ("01110", "10001", "10000", "10111", "10001", "10001", "01111"),
    "H": ("10001", "10001", "10001", "11111", "10001", "10001", "10001"),
    "I": ("01110", "00100", "00100", "00100", "00100", "00100", "01110"),
    "J": ("00111", "00010", "00010", "00010", "00010", "10010", "01100"),
    "K": ("10001", "10010", "10100", "11000", "10100", "10010", "10001"),
    "L": ("10000", "10000", "10000", "10000", "10000", "10000", "11111"),
    "M": ("10001", "11011", "10101", "10101", "10001", "10001", "10001"),
    "N": ("10001", "11001", "10101", "10011", "10001", "10001", "10001"),
    "O": ("01110", "10001", "10001", "10001", "10001", "10001", "01110"),
    "P": ("11110", "10001", "10001", "11110", "10000", "10000", "10000"),
    "Q": ("01110", "10001", "10001", "10001", "10101", "10010", "01101"),
    "R": ("11110", "10001", "10001", "11110", "10100", "10010", "10001"),
    "S": ("01111", "10000", "10000", "01110", "00001", "00001", "11110"),
    "T": ("11111", "00100", "00100", "00100", "00100", "00100", "00100"),
    "U": ("10001", "10001", "10001", "10001", "10001", "10001", "01110"),
    "V": ("10001", "10001", "10001", "10001", "10001", "01010", "00100"),
    "W": ("10001", "10001", "10001", "10101", "10101", "10101", "01010"),
    "X": ("10001", "10001", "01010", "00100", "01010", "10001", "10001"),
    "Y": ("10001", "10001", "01010", "00100", "00100", "00100", "00100"),
    "Z": ("11111", "00001", "00010", "00100", "01000", "10000", "11111"),
    ".": ("00000", "00000", "00000", "00000", "00000", "01100", "01100"),
    "-": ("00000", "00000", "00000", "11111", "00000", "00000", "00000"),
    "+": ("00000", "00100", "00100", "11111", "00100", "00100", "00000"),
    "(": ("00010", "00100", "01000", "01000", "01000", "00100", "00010"),
    ")": ("01000", "00100", "00010", "00010", "00010", "00100", "01000"),
    "=": ("00000", "00000", "11111", "00000", "11111", "00000", "00000"),
    ":": ("00000", "01100", "01100", "00000", "01100", "01100", "00000"),
    "/": ("00001", "00010", "00010", "00100", "01000", "01000", "10000"),
    ",": ("00000", "00000", "00000", "00000", "01100", "00100", "01000"),
    "%": ("11001", "11010", "00010", "00100", "01000", "01011", "10011"),
    " ": ("00000",) * 7,
}
_GLYPH = {c: np.array([[ch == "1" for ch in row] for row in rows]) for c, rows in FONT.items()}


def text_size(text, scale=2):
    """(width, height) in pixels of ``text`` as :func:`draw_text` draws it."""
    return (6 * len(text) - 1) * scale, 7 * scale


def draw_text(img, x, y, text, scale=2, color=(0, 0, 0)):
    """Draw ``text`` (upper-cased; characters without a glyph are drawn as blanks) with its
    top left corner at pixel (x, y), each font pixel ``scale`` pixels wide, clipped to the
    image."""
    H, W, _ = img.shape
    for k, c in enumerate(str(text).upper()):
        g = _GLYPH.get(c, _GLYPH[" "])
        big = np.kron(g, np.ones((scale, scale), bool))
        x0, y0 = int(x) + 6 * k * scale, int(y)
        ys, xs = np.nonzero(big)
        ys, xs = ys + y0, xs + x0
        keep = (ys >= 0) & (ys < H) & (xs >= 0) & (xs < W)
        img[ys[keep], xs[keep]] = color


def with_legend(img, entries, title=""):
    """The picture with a legend band above it: ``title``, then one line per (colour, text)
    of ``entries``, with a swatch of that colour (None: no swatch, a note)."""
    W = img.shape[1]
    scale = 2 if W >= 600 else 1
    line = 9 * scale + 4
    rows = len(entries) + (1 if title else 0)
    band = np.full((rows * line + 12, W, 3), 255, np.uint8)
    x, y = 10, 8
    if title:
        draw_text(band, x, y, title, scale)
        y += line
    for color, text in entries:
        tx = x
        if color is not None:
            s = 7 * scale
            band[y:y + s, x:x + s] = np.asarray(color, np.uint8)
            band[y:y + s, [x, x + s - 1]] = 0
            band[[y, y + s - 1], x:x + s] = 0
            tx = x + s + 3 * scale
        draw_text(band, tx, y, text, scale)
        y += line
    return np.vstack([band, img])


def _label(v):
    return f"{v:.3g}"


def _draw_colorbar(img, vmin=0.0, vmax=1.0, title="", low="", high=""):
    """The colour bar at the right edge: ``vmin`` at the bottom, ``vmax`` at the top, a tick
    and its value at both ends and the middle, ``title`` above it, and what each end means
    (``low`` under the bar, ``high`` over it, under the title)."""
    H, W, _ = img.shape
    scale = 2 if W >= 600 else 1
    line = 9 * scale
    h0, h1 = int(H * 0.1) + 2 * line + 6, int(H * 0.9) - line - 6
    x0, x1 = W - 30, W - 14
    vals = np.linspace(1.0, 0.0, h1 - h0)
    img[h0:h1, x0:x1] = colormap(vals, 0.0, 1.0)[:, None, :]
    img[h0 - 1:h1 + 1, [x0 - 1, x1]] = 0
    img[[h0 - 1, h1], x0 - 1:x1 + 1] = 0
    for frac in (0.0, 0.5, 1.0):
        y = int(round(h1 - frac * (h1 - h0)))
        img[max(0, y - 1):y + 1, x0 - 6:x0 - 1] = 0
        text = _label(vmin + frac * (vmax - vmin))
        w, h = text_size(text, scale)
        draw_text(img, x0 - 8 - w, y - h // 2, text, scale)
    # clear of the end ticks' values, which reach half a glyph past the bar's ends
    for text, y in ((title, h0 - 2 * line - 6), (high, h0 - line - 6),
                    (low, h1 + 6 + 4 * scale)):
        if text:
            w, _ = text_size(text, scale)
            draw_text(img, W - 6 - w, y, text, scale)


def write_png(path, img):
    """Write an (H, W, 3) uint8 array as an 8-bit RGB PNG."""
    img = np.ascontiguousarray(img, dtype=np.uint8)
    H, W, C = img.shape
    raw = np.concatenate([np.zeros((H, 1), np.uint8), img.reshape(H, W * C)], axis=1).tobytes()

    def chunk(tag, data):
        return (struct.pack(">I", len(data)) + tag + data
                + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF))

    with open(path, "wb") as fh:
        fh.write(b"\x89PNG\r\n\x1a\n")
        fh.write(chunk(b"IHDR", struct.pack(">IIBBBBB", W, H, 8, 2, 0, 0, 0)))
        fh.write(chunk(b"IDAT", zlib.compress(raw, 6)))
        fh.write(chunk(b"IEND", b""))


def read_png(path):
    """Read back an 8-bit RGB PNG written by ``write_png`` (filter type 0 only)."""
    with open(path, "rb") as fh:
        data = fh.read()
    pos, idat, W, H = 8, b"", 0, 0
    while pos < len(data):
        n = struct.unpack(">I", data[pos:pos + 4])[0]
        tag = data[pos + 4:pos + 8]
        body = data[pos + 8:pos + 8 + n]
        if tag == b"IHDR":
            W, H = struct.unpack(">II", body[:8])
        elif tag == b"IDAT":
            idat += body
        pos += 12 + n
    raw = np.frombuffer(zlib.decompress(idat), np.uint8).reshape(H, W * 3 + 1)
    return raw[:, 1:].reshape(H, W, 3).copy()


def side_by_side(*images, gap=8, background=255):
    """Join images horizontally (same height), separated by a gap."""
    H = max(im.shape[0] for im in images)
    parts = []
    for k, im in enumerate(images):
        pad = np.full((H, im.shape[1], 3), background, np.uint8)
        pad[:im.shape[0]] = im
        parts.append(pad)
        if k < len(images) - 1:
            parts.append(np.full((H, gap, 3), background, np.uint8))
    return np.concatenate(parts, axis=1)
