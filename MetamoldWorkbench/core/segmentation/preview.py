"""The segmentation picture (Fig. 14): faces coloured by piece, an arrow per direction."""
import numpy as np

from ..geometry import mesh as M


def render_segmentation_png(path, V, F, labels, directions, size=(800, 600), view_dir=None):
    """Picture of the pieces and their extraction directions (paper Fig. 14).

    Faces are coloured per piece (``render.PIECE_COLORS``); each direction is an arrow from
    the centroid of its piece, of length 0.6 bounding-box diagonals, in the piece's colour.

    Parameters
    ----------
    path : str
        PNG file to write.
    V, F : mesh; labels : (m,) int64; directions : (P, 3) float64.

    Returns
    -------
    (H, W, 3) uint8
        The image written.
    """
    from ..io import render
    V, F = M.as_mesh(V, F)
    labels = np.asarray(labels, np.int64)
    colors = np.asarray(render.PIECE_COLORS, dtype=np.uint8)
    fc = colors[labels % len(colors)]
    A = M.face_areas(V, F)
    C = M.face_centroids(V, F)
    diag = M.bbox_diagonal(V)
    center = V.mean(axis=0)
    arrows = []
    for p, d in enumerate(np.asarray(directions, np.float64)):
        sel = labels == p
        if not sel.any():
            continue
        c = (A[sel, None] * C[sel]).sum(0) / A[sel].sum()
        # start on the outside of the piece, along its direction
        o = center + d * (0.5 * diag) if np.linalg.norm(c - center) < 1e-9 else c + 0.05 * diag * d
        arrows.append({"origin": tuple(o), "direction": tuple(d / np.linalg.norm(d)),
                       "length": 0.6 * diag, "color": tuple(int(x) for x in colors[p % len(colors)])})
    kw = {} if view_dir is None else {"view_dir": view_dir}
    # the prepared model is closed and outward oriented (prepare.repair)
    img = render.render_image(V, F, face_colors=fc, size=size, arrows=arrows, closed=True, **kw)
    total = max(float(A.sum()), 1e-300)
    entries = [(tuple(int(x) for x in colors[p % len(colors)]),
                f"PIECE {p}: {100.0 * A[labels == p].sum() / total:.0f}% OF THE AREA, "
                "PULLED ALONG " + ",".join(f"{x:+.2f}" for x in d / np.linalg.norm(d)))
               for p, d in enumerate(np.asarray(directions, np.float64))]
    img = render.with_legend(img, entries + [(None, "ARROWS: THE DIRECTION EACH PIECE "
                                                   "COMES OFF")],
                             title=f"SEGMENTATION: {len(entries)} PIECES")
    render.write_png(path, img)
    return img
