"""Whether each piece can be pulled off along its direction (CONTRACT's first point), from
the visibility of §4.2.1: a face of piece i that is not visible from d_i (relaxed cap and
Lipschitz depth included, so shallow undercuts near visible regions count as visible) is
held by the cast. Scattered small hidden patches (crevices, which silicone's flexibility
takes) are common: 7-22% of a piece's area on the shared models, in connected regions of at
most 9%. One large connected hidden region is not: a closed bottle's inside, seen from
nowhere but its neck, is 35-40% of each piece in one region. Such a region may also be
the segmentation's choice, not the shape's: a cup's inside is close to its rim, so cheap
for a side piece by §4.2.2. The pipeline solves the segmentation again with the region's
faces priced as unreachable where they are hidden (:func:`forbid_hidden`), and refuses a
design still held before any mold is built (the paper: such shapes cannot be molded)."""
import numpy as np

from ..errors import MetamoldError
from ..geometry import mesh as _mesh

#: the largest share of a piece's area one connected region hidden from its direction may be
MAX_HIDDEN_REGION = 0.2
#: the moldability a held region's face gets under a direction it is hidden from: that of a
#: vertex no visible face reaches (fields.moldability.DIST_CAP, exp(20) - 1)
HELD_PRICE = float(np.expm1(20.0))


def _largest_hidden(V, F, labels, visible, direction_index):
    """Per piece: (fraction of its area hidden from its direction, its largest connected
    hidden region as face indices, that region's fraction of the piece's area)."""
    A = _mesh.face_areas(V, F)
    out = []
    for i, k in enumerate(direction_index):
        sel = labels == i
        hid = sel & ~np.asarray(visible[:, int(k)], bool)
        total = max(A[sel].sum(), 1e-300)
        region = np.zeros(0, np.int64)
        if hid.any():
            faces = np.flatnonzero(hid)
            _, comp = _mesh.face_components(F[faces])
            region = faces[comp == np.argmax(np.bincount(comp, weights=A[faces]))]
        out.append((float(A[hid].sum() / total), region, float(A[region].sum() / total)))
    return out


def occluded(V, F, labels, visible, direction_index):
    """Per piece: (fraction of its area hidden from its direction, fraction in the largest
    connected hidden region, centroid (3,) of that region or None).

    Parameters
    ----------
    V (n, 3), F (m, 3) : the segmented surface; labels : (m,) int64 piece per face.
    visible : (m, k) bool, §4.2.1; direction_index : (P,) int64 column of each piece.
    """
    A = _mesh.face_areas(V, F)
    C = _mesh.face_centroids(V, F)
    out = []
    for frac, f, largest in _largest_hidden(V, F, labels, visible, direction_index):
        where = (A[f, None] * C[f]).sum(0) / A[f].sum() if len(f) else None
        out.append((frac, largest, where))
    return out


def hidden_shares(V, F, labels, visible):
    """(P, k) float64: the share of each piece's area hidden from each candidate direction
    (§4.2.1's relaxed visibility). The mold box (``mold.box.pour_candidates``) pours no
    piece's silicone along a direction that hides most of it."""
    A = _mesh.face_areas(V, F)
    vis = np.asarray(visible, bool)
    out = []
    for i in range(int(np.max(labels)) + 1):
        sel = labels == i
        out.append(1.0 - (A[sel] @ vis[sel]) / max(float(A[sel].sum()), 1e-300))
    return np.asarray(out, np.float64)


def held_regions(V, F, labels, visible, direction_index, max_region=MAX_HIDDEN_REGION):
    """The faces of each connected region hidden from its piece's direction that is larger
    than ``max_region`` of the piece (what :func:`refuse_what_cannot_be_pulled` refuses),
    one (r,) int64 array per such piece."""
    return [f for _, f, largest in _largest_hidden(V, F, labels, visible, direction_index)
            if largest > max_region]


#: a held region is worth solving again for when this share of its area is visible from
#: some direction (a cup's inside from above: all of it; a closed bottle's: its neck's view)
SEEN_SHARE = 0.5


def seen_somewhere(V, F, regions, visible, share=SEEN_SHARE):
    """Whether every held region has ``share`` of its area visible from at least one
    candidate direction: else no segmentation can give it to a piece that sees it."""
    A = _mesh.face_areas(V, F)
    for f in regions:
        seen = np.asarray(visible[f], bool).any(axis=1)
        if A[f][seen].sum() < share * A[f].sum():
            return False
    return True


def forbid_hidden(m, visible, regions, cost):
    """The moldability ``m`` (faces x k) with every face of ``regions`` priced at ``cost``
    under each direction it is hidden from: the segmentation must give those faces to a
    piece that sees them (a cup's inside, which a side piece would grip). A copy."""
    m = np.array(m, copy=True)
    for f in regions:
        m[f] = np.where(np.asarray(visible[f], bool), m[f], cost)
    return m


def refuse_what_cannot_be_pulled(V, F, labels, visible, direction_index,
                                 max_region=MAX_HIDDEN_REGION):
    """Raise a one-line MetamoldError when a piece cannot come off its cast."""
    for i, (_, region, where) in enumerate(occluded(V, F, labels, visible, direction_index)):
        if region > max_region:
            at = ", ".join(f"{x:.0f}" for x in where)
            raise MetamoldError(
                f"silicone piece {i} could not be pulled off the cast: {region:.0%} of its "
                f"surface, in one region around {at} mm, is hidden from the direction it comes "
                "off along, as the inside of a closed bottle is from every direction; fill "
                "such a hollow in the model, or cut the model into parts and mold each", 2)
