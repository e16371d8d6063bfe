"""Visible faces per candidate direction on OpenCL (paper §4.2.1, Fig. 4a and Fig. 5).

Convention: face i is visible for direction d_j when it is seen from +infinity * d_j, looking
along -d_j (so faces whose outward normal points to the d_j side, unoccluded). For every
direction the mesh is rendered orthographically by an OpenCL rasterizer written with pyopencl;
it runs on PoCL (CPU) and on any OpenCL GPU. Each render goes through the steps of Fig. 5:

1. **Depth and face id per fragment.** One work-item per (triangle, render) rasterizes the
   front-facing triangles (on a closed, outward mesh the first surface a ray from infinity
   meets is front-facing, so culling back faces is exact) and keeps the nearest fragment per
   pixel centre with one 64-bit ``atom_min`` on ``depth_bits << 32 | face_id`` (a positive
   float's bits order like the float; ties go to the lower id, so results are deterministic).
   Devices without 64-bit atomics use two passes (32-bit ``atomic_min`` on the depth, then the
   id where the depth matches).
2. **Lipschitz-continuous depth map**, threshold angle phi (7 deg): the largest map L <= z whose
   slope is at most K = cot(phi), L(p) = min_q z(q) + K |p - q| (depths and distances in
   pixels). A fragment is visible when its depth is within 0.02 px of L, i.e. when no part of
   the surface lies in the cone of half-angle phi around the view direction above it. Two
   consequences: the slivers right behind an occluder's silhouette are not visible, and neither
   is a face within phi of grazing (its own slope exceeds K). The grid cannot see the slope of
   a face narrower than a pixel, so that second condition is also tested per face
   (n . d >= sin phi). *Interpretation:* the paper states only "a threshold angle"; the cone
   reading is the one under which a sphere keeps a hemisphere (a slope threshold of tan 7 deg
   would leave a 7 deg disk). *Approximation:* the paper computes L by Jump Flooding (Rong &
   Tan 2006); here L is computed exactly for the octagonal (8-neighbour chamfer, weights 1 and
   sqrt 2) distance instead of the Euclidean one, by a forward and a backward scan along every
   row, column, diagonal and antidiagonal (an optimal chamfer path uses one axis and one
   diagonal move type, and moves commute, so four directional passes are exact). That is 8
   min-adds per pixel, independent lines, no seeds, instead of JFA's 9 log2(R) lookups; the
   octagonal metric overestimates Euclidean distance by at most 8.2 % (at 22.5 deg), so the
   occluder cone is between 7.0 and 6.5 deg wide depending on the azimuth.
3. **Relaxed visibility** over the spherical cap of polar angle theta (5 deg) around d_j: the
   face counts for d_j if it is visible from d_j or from one of ``cap_samples`` (default 4)
   tilted renders on the cap's rim, rendered at half the raster side (``rim_scale``).
   Visibility grows with the tilt toward a face, so the rim matters most; *approximation:* 4
   rim samples reach at least theta cos 45 = 3.5 deg in every azimuth (6 would reach 4.3 deg
   for 1.5x the rim cost). The grazing test of step 2 is relaxed exactly instead: some d' in
   the cap has angle(n, d') <= 90 - phi iff angle(n, d_j) <= 90 - phi + theta. Directions of D
   that lie inside the cap are reused as well (host-side OR), and a direction whose cap already
   holds ``cap_samples`` other directions of D gets no tilted renders. With k = 650 Fibonacci
   directions (about 8 deg apart) the caps hold no neighbour, so every direction gets its 4
   rim renders: 5 k renders in all. Note: with phi >= theta (the paper's 7 and 5 deg) the cone
   around any cap direction contains d_j itself, so the cap never reveals what an occluder
   hides from d_j; it relaxes the grazing and silhouette-sliver conditions of step 2 (and, with
   phi = 0, it does reveal faces behind an occluder's edge and faces up to theta past grazing).

Raster size and sub-pixel faces: the pixel size is chosen from the mesh so that a face of
median area covers ``PIXELS_PER_FACE`` = 3 pixels at full size (R in [64, 1024]; R = 416 for
the 60K-face armadillo); one square frame of side 2.04 r (r the radius of a sphere around the
bounding box) serves every direction. A face may still cover no pixel centre (small, or seen
near grazing). Such faces are tested by their centroid: visible when, for one of the 2 x 2
pixels around the centroid's projection, the pixel is background or its face shares a vertex
with the tested face or the centroid is not behind that face's plane by more than 0.5 px, and
the centroid is not below L there by more than K times the distance to the pixel centre (L is
K-Lipschitz, so that is the same cone test). So a sub-pixel face is decided by the surface
around it, never silently counted as hidden. A face that covers pixel centres is decided by
them alone (a face visible only between pixel centres is missed: a sub-pixel-scale error).

Device choice: ``opencl_device`` (argument, else the environment variable
``METAMOLD_OPENCL_DEVICE``: "gpu", "cpu" or a substring of the device name; default the first
GPU, else the first CPU). The program is built once per device and cached; device arithmetic is
float32 (depths in pixels, at most 2R); renders are batched (up to 160 MiB of buffers) to
amortise launches. The envelope and the marking of visible fragments run one work-group per
render, so one core sweeps a render's maps from start to end; each pass sweeps the lines of its
direction together a row at a time, in vectors (on a CPU one work-item per render, whose
barriers are then trivial).
Faces already visible from d_j itself skip the centroid test in its rim renders.
"""
import math
import os

import numpy as np

from ..geometry.directions import orthonormal_frame
from ..errors import MetamoldError
from ..geometry.mesh import as_mesh, face_areas, face_centroids, face_normals

ENV_DEVICE = "METAMOLD_OPENCL_DEVICE"
MIN_RES, MAX_RES = 64, 1024
PIXELS_PER_FACE = 3.0
CAP_SAMPLES = 4
RIM_SCALE = 0.5     # rim renders use a raster of side rim_scale * R
EPS_PIXEL = 0.02    # depth tolerance (pixels) of a fragment against L
EPS_SAMPLE = 0.5    # depth tolerance (pixels) of a centroid against the neighbouring face's plane
BUDGET_BYTES = 160 * 2 ** 20   # device memory for one batch of renders

_KERNELS = r"""
#define BG 0xFFFFFFFFu
#define BIG 1.0e30f

inline float3 vert(__global const float *V, int i) { return vload3(i, V); }

/* frame layout per render: u/h (3), v/h (3), d/h (3), dc (3): screen = (x.u, x.v) / h + R/2,
   depth = r/h - x.d / h (pixel units), x relative to the bounding-sphere centre; dc is the
   centre direction of the cap the render belongs to (for the grazing-angle test). */
inline float3 project(float3 x, __global const float *fr, float hw, float rad) {
    float3 u = vload3(0, fr), v = vload3(1, fr), d = vload3(2, fr);
    return (float3)(dot(x, u) + hw, dot(x, v) + hw, rad - dot(x, d));
}

inline float edgef(float ax, float ay, float bx, float by, float px, float py) {
    return (bx - ax) * (py - ay) - (by - ay) * (px - ax);
}

__kernel void raster(__global const float *V, __global const int *F, __global const float *N,
                     int m, __global const float *frames, int R, float hw, float rad,
                     __global ulong *zbuf, __global uchar *covered, int pass) {
    int t = get_global_id(0), b = get_global_id(1);
    if (t >= m) return;
    __global const float *fr = frames + 12 * b;
    if (!(dot(vload3(t, N), vload3(2, fr)) > 0.0f)) return;    /* back-facing: culled */
    float3 p0 = project(vert(V, F[3 * t]), fr, hw, rad);
    float3 p1 = project(vert(V, F[3 * t + 1]), fr, hw, rad);
    float3 p2 = project(vert(V, F[3 * t + 2]), fr, hw, rad);
    float A = edgef(p0.x, p0.y, p1.x, p1.y, p2.x, p2.y);
    if (!(A > 0.0f)) return;                       /* back-facing or edge-on: culled */
    int x0 = max(0, (int)ceil(fmin(fmin(p0.x, p1.x), p2.x) - 0.5f));
    int x1 = min(R - 1, (int)floor(fmax(fmax(p0.x, p1.x), p2.x) - 0.5f));
    int y0 = max(0, (int)ceil(fmin(fmin(p0.y, p1.y), p2.y) - 0.5f));
    int y1 = min(R - 1, (int)floor(fmax(fmax(p0.y, p1.y), p2.y) - 0.5f));
    float inv = 1.0f / A, tol = -1e-5f * A;
    __global ulong *zb = zbuf + (size_t)b * R * R;
    int any = 0;
    for (int y = y0; y <= y1; ++y) {
        float py = y + 0.5f;
        for (int x = x0; x <= x1; ++x) {
            float px = x + 0.5f;
            float w0 = edgef(p1.x, p1.y, p2.x, p2.y, px, py);
            float w1 = edgef(p2.x, p2.y, p0.x, p0.y, px, py);
            float w2 = edgef(p0.x, p0.y, p1.x, p1.y, px, py);
            if (w0 < tol || w1 < tol || w2 < tol) continue;
            float z = fmax((w0 * p0.z + w1 * p1.z + w2 * p2.z) * inv, 0.0f);
            size_t idx = (size_t)y * R + x;
            any = 1;
#ifdef PACKED64
            atom_min(zb + idx, ((ulong)as_uint(z) << 32) | (ulong)(uint)t);
#else
            __global uint *w = (__global uint *)(zb + idx);   /* little endian: w[1] = high word */
            if (pass == 0) atomic_min(w + 1, as_uint(z));
            else if (w[1] == as_uint(z)) w[0] = (uint)t;
#endif
        }
    }
    if (any && pass == 0) covered[(size_t)b * m + t] = 1;
}

/* One pass of the envelope over a render's L: for rows s = first, first + ds, ..., last, every
   pixel x in [x0, x1) of row s takes l[s][x] = min(l[s][x], l[s - ds][x + off] + w), its
   predecessor being one step back along the line (a column for off = 0, a diagonal or an
   antidiagonal for off = -ds or +ds). All pixels of a row are independent, so a row is swept in
   vectors of 8; the work-group's items share a row's vectors and meet at a barrier per row. */
inline void sweep(__global float *l, int R, int first, int last, int ds, int off, int x0,
                  int x1, float w, int lid, int nl) {
    int nv = (x1 - x0) / 8, xs = x0 + 8 * nv;
    for (int s = first; ds > 0 ? s <= last : s >= last; s += ds) {
        __global float *row = l + (size_t)s * R, *pred = l + (size_t)(s - ds) * R + off;
        for (int v = lid; v < nv; v += nl) {
            int x = x0 + 8 * v;
            vstore8(fmin(vload8(0, row + x), vload8(0, pred + x) + w), 0, row + x);
        }
        if (lid == 0)
            for (int x = xs; x < x1; ++x) row[x] = fmin(row[x], pred[x] + w);
        barrier(CLK_GLOBAL_MEM_FENCE);
    }
}

/* Lipschitz lower envelope L(p) = min_q z(q) + K chamfer(p - q), then the visible fragments,
   one work-group per render, so that one core sweeps its maps from start to end. L is
   initialised from the depths, then one forward and one backward scan along every line of
   one of four directions: rows, columns, diagonals, antidiagonals. An optimal chamfer path uses one axis
   and one diagonal move type, and moves commute, so the four passes in a row give the exact
   envelope. The row pass runs as a column pass on the transposed map (L is initialised
   transposed, then transposed back in place), so every pass sweeps rows in vectors.
   A fragment is visible when its depth is within eps of L and its face is not within phi of
   grazing (a slope the pixel grid may be too coarse to see). */
__kernel void envelope_mark(__global const ulong *zbuf, __global float *L, int R, float K,
                            float sinphi, float eps, __global const float *N,
                            __global const float *frames, int m, __global const int *slot,
                            __global uchar *vis) {
    int lid = get_local_id(0), nl = get_local_size(0), b = get_group_id(1);
    int R2 = R * R;
    __global const ulong *zb = zbuf + (size_t)b * R2;
    __global float *l = L + (size_t)b * R2;
    for (int y = lid; y < R; y += nl)
        for (int x = 0; x < R; ++x) {
            uint hi = (uint)(zb[y * R + x] >> 32);
            l[x * R + y] = hi == BG ? BIG : as_float(hi);
        }
    barrier(CLK_GLOBAL_MEM_FENCE);
    float wd = K * 1.41421356f;
    sweep(l, R, 1, R - 1, 1, 0, 0, R, K, lid, nl);           /* rows (transposed), forward */
    sweep(l, R, R - 2, 0, -1, 0, 0, R, K, lid, nl);          /* rows, backward */
    for (int y = lid; y < R; y += nl)                        /* transpose back */
        for (int x = y + 1; x < R; ++x) {
            float t = l[y * R + x]; l[y * R + x] = l[x * R + y]; l[x * R + y] = t;
        }
    barrier(CLK_GLOBAL_MEM_FENCE);
    sweep(l, R, 1, R - 1, 1, 0, 0, R, K, lid, nl);           /* columns, forward */
    sweep(l, R, R - 2, 0, -1, 0, 0, R, K, lid, nl);          /* columns, backward */
    sweep(l, R, 1, R - 1, 1, -1, 1, R, wd, lid, nl);         /* diagonals x - y, forward */
    sweep(l, R, R - 2, 0, -1, 1, 0, R - 1, wd, lid, nl);     /* diagonals, backward */
    sweep(l, R, 1, R - 1, 1, 1, 0, R - 1, wd, lid, nl);      /* antidiagonals x + y, forward */
    sweep(l, R, R - 2, 0, -1, -1, 1, R, wd, lid, nl);        /* antidiagonals, backward */
    __global const float *dc = frames + 12 * b + 9;
    size_t row = (size_t)slot[b] * m;
    for (int i = lid; i < R2; i += nl) {
        ulong pk = zb[i];
        uint hi = (uint)(pk >> 32);
        if (hi == BG) continue;
        int f = (int)(uint)(pk & 0xFFFFFFFFul);
        if (as_float(hi) > l[i] + eps || dot(vload3(f, N), vload3(0, dc)) < sinphi) continue;
        vis[row + f] = 1;
    }
}

/* Centroid test for the front-facing faces that no pixel centre fell on (sub-pixel faces). */
__kernel void sample(__global const float *V, __global const int *F, __global const float *C,
                     __global const float *N, int m, __global const float *frames, int R,
                     float hw, float rad, __global const ulong *zbuf, __global const float *L,
                     float K, float sinphi, float eps, __global const int *slot,
                     __global const uchar *covered, __global uchar *vis) {
    int t = get_global_id(0), b = get_global_id(1);
    if (t >= m) return;
    __global const float *fr = frames + 12 * b;
    size_t out = (size_t)slot[b] * m + t;
    if (vis[out] || covered[(size_t)b * m + t]) return;   /* decided by its pixels */
    float3 n = vload3(t, N);
    if (!(dot(n, vload3(2, fr)) > 0.0f)) return;              /* back-facing */
    if (K > 0.0f && dot(n, vload3(3, fr)) < sinphi) return;   /* too close to grazing */
    float3 c = project(vload3(t, C), fr, hw, rad);
    int a0 = F[3 * t], a1 = F[3 * t + 1], a2 = F[3 * t + 2];
    __global const ulong *zb = zbuf + (size_t)b * R * R;
    __global const float *l = L + (size_t)b * R * R;
    int bx = (int)floor(c.x - 0.5f), by = (int)floor(c.y - 0.5f);
    for (int j = 0; j < 4; ++j) {
        int x = bx + (j & 1), y = by + (j >> 1);
        if (x < 0 || y < 0 || x >= R || y >= R) continue;
        size_t idx = (size_t)y * R + x;
        ulong pk = zb[idx];
        uint hi = (uint)(pk >> 32);
        if (hi != BG) {
            int f = (int)(uint)(pk & 0xFFFFFFFFul);
            int f0 = F[3 * f], f1 = F[3 * f + 1], f2 = F[3 * f + 2];
            int adjacent = f0 == a0 || f0 == a1 || f0 == a2 || f1 == a0 || f1 == a1 || f1 == a2
                           || f2 == a0 || f2 == a1 || f2 == a2;
            if (!adjacent) {                       /* another sheet: compare with its plane */
                float3 p0 = project(vert(V, f0), fr, hw, rad);
                float3 p1 = project(vert(V, f1), fr, hw, rad);
                float3 p2 = project(vert(V, f2), fr, hw, rad);
                float A = edgef(p0.x, p0.y, p1.x, p1.y, p2.x, p2.y);
                float w0 = edgef(p1.x, p1.y, p2.x, p2.y, c.x, c.y);
                float w1 = edgef(p2.x, p2.y, p0.x, p0.y, c.x, c.y);
                float w2 = edgef(p0.x, p0.y, p1.x, p1.y, c.x, c.y);
                float zp = (w0 * p0.z + w1 * p1.z + w2 * p2.z) / A;
                if (c.z > zp + eps) continue;      /* behind the surface seen there */
            }
        }
        if (K > 0.0f) {
            float dx = c.x - (x + 0.5f), dy = c.y - (y + 0.5f);
            if (c.z > l[idx] + K * sqrt(dx * dx + dy * dy) + eps) continue;
        }
        vis[out] = 1;
        return;
    }
}

/* Visible fragments without the Lipschitz threshold (phi = 0): every pixel's face. */
__kernel void mark(__global const ulong *zbuf, int R2, int m, __global const int *slot,
                   __global uchar *vis) {
    int i = get_global_id(0), b = get_global_id(1);
    if (i >= R2) return;
    ulong pk = zbuf[(size_t)b * R2 + i];
    if ((uint)(pk >> 32) == BG) return;
    vis[(size_t)slot[b] * m + (int)(uint)(pk & 0xFFFFFFFFul)] = 1;
}
"""

_CACHE = {}


def _cl():
    try:
        import pyopencl as cl
    except ImportError as e:  # pragma: no cover - pyopencl is a hard dependency
        raise MetamoldError("pyopencl is not installed: install it (pip install pyopencl) and an "
                            "OpenCL driver (apt install pocl-opencl-icd)", exit_code=4) from e
    return cl


def _all_devices():
    cl = _cl()
    try:
        platforms = cl.get_platforms()
    except cl.Error:
        platforms = []
    out = []
    for p in platforms:
        try:
            out.extend(p.get_devices())
        except cl.Error:
            pass
    if not out:
        raise MetamoldError("no OpenCL platform found: install an OpenCL driver, e.g. "
                            "'apt install pocl-opencl-icd' (CPU) or your GPU vendor's ICD",
                            exit_code=4)
    return out


def opencl_device(preference=None):
    """Choose the OpenCL device for visibility rendering.

    Parameters
    ----------
    preference : str or pyopencl.Device, optional
        "gpu", "cpu" or a case-insensitive substring of the device (or platform) name; default
        the environment variable ``METAMOLD_OPENCL_DEVICE``, else the first GPU, else the
        first CPU (any device when neither kind exists).

    Returns
    -------
    pyopencl.Device

    Raises
    ------
    MetamoldError
        No OpenCL platform, or no device matches the preference.
    """
    cl = _cl()
    if isinstance(preference, cl.Device):
        return preference
    pref = preference if preference is not None else os.environ.get(ENV_DEVICE, "")
    pref = str(pref).strip().lower()
    devs = _all_devices()
    gpus = [d for d in devs if d.type & cl.device_type.GPU]
    cpus = [d for d in devs if d.type & cl.device_type.CPU]
    if pref in ("", "auto", "default"):
        return (gpus or cpus or devs)[0]
    if pref == "gpu":
        if not gpus:
            raise MetamoldError(f"{ENV_DEVICE}=gpu but no OpenCL GPU is present (devices: "
                                f"{', '.join(d.name.strip() for d in devs)})", exit_code=4)
        return gpus[0]
    if pref == "cpu":
        if not cpus:
            raise MetamoldError(f"{ENV_DEVICE}=cpu but no OpenCL CPU device is present; "
                                "install pocl-opencl-icd", exit_code=4)
        return cpus[0]
    for d in devs:
        if pref in d.name.lower() or pref in d.platform.name.lower():
            return d
    raise MetamoldError(f"no OpenCL device matches '{pref}' (devices: "
                        f"{', '.join(d.name.strip() for d in devs)})", exit_code=4)


def device_description(device=None):
    """'platform / device' of the device ``opencl_device(device)`` picks, for reports (str)."""
    d = opencl_device(device)
    return f"{d.platform.name.strip()} / {d.name.strip()}"


def _runtime(device):
    """(context, queue, kernels, packed64, group) for a device, built once and cached; group is
    the work-group size of ``envelope_mark`` (one work-group per render)."""
    cl = _cl()
    packed = ("cl_khr_int64_extended_atomics" in device.extensions
              and not os.environ.get("METAMOLD_OPENCL_NO_INT64_ATOMICS"))  # test the fallback
    key = (device.int_ptr, packed)
    if key not in _CACHE:
        ctx = cl.Context([device])
        queue = cl.CommandQueue(ctx)
        src = ("#pragma OPENCL EXTENSION cl_khr_int64_extended_atomics : enable\n#define PACKED64\n"
               if packed else "") + _KERNELS
        prog = cl.Program(ctx, src).build(options=["-cl-fast-relaxed-math"])
        kernels = {n: cl.Kernel(prog, n)
                   for n in ("raster", "envelope_mark", "sample", "mark")}
        # A CPU runs a work-group's items in turn, so one item per render avoids the barriers.
        group = 1 if device.type & cl.device_type.CPU else int(min(
            64, kernels["envelope_mark"].get_work_group_info(
                cl.kernel_work_group_info.WORK_GROUP_SIZE, device)))
        _CACHE[key] = (ctx, queue, kernels, packed, group)
    return _CACHE[key]


def raster_resolution(V, F, pixels_per_face=PIXELS_PER_FACE):
    """Square raster side R so that a median-area face covers ``pixels_per_face`` pixels.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
    pixels_per_face : float

    Returns
    -------
    int
        R in [64, 1024], a multiple of 16; the frame has side 2 r (bounding sphere radius r).
    """
    V, F = as_mesh(V, F)
    c, r = _bounding_sphere(V)
    a = float(np.median(face_areas(V, F)))
    if not a > 0:
        return MAX_RES
    h = math.sqrt(a / float(pixels_per_face))
    R = int(math.ceil(2.0 * r / h / 16.0)) * 16
    return int(min(MAX_RES, max(MIN_RES, R)))


def _morton(P, bits=10):
    """Morton (z-order) codes of points on a 2^bits grid over their bounding cube, (p,) int64."""
    P = np.asarray(P, dtype=np.float64)
    lo, span = P.min(axis=0), float(np.ptp(P, axis=0).max()) or 1.0
    q = np.clip(((P - lo) / span * (2 ** bits - 1)).astype(np.int64), 0, 2 ** bits - 1)
    code = np.zeros(len(P), dtype=np.int64)
    for b in range(bits):
        for a in range(3):
            code |= ((q[:, a] >> b) & 1) << (3 * b + a)
    return code


def _bounding_sphere(V):
    """Centre (bbox centre) and radius of a sphere containing all vertices."""
    c = 0.5 * (V.min(axis=0) + V.max(axis=0))
    return c, float(np.sqrt(((V - c) ** 2).sum(axis=1).max()))


def cap_directions(d, cap_deg, samples):
    """``samples`` unit directions on the rim of the cap of polar angle ``cap_deg`` around d.

    Returns
    -------
    (samples, 3) float64
    """
    u, v, d = orthonormal_frame(d)
    t = math.radians(cap_deg)
    a = 2.0 * np.pi * np.arange(samples) / max(samples, 1)
    return (math.cos(t) * d[None, :] + math.sin(t) * (np.cos(a)[:, None] * u[None, :]
                                                      + np.sin(a)[:, None] * v[None, :]))


def compute_visibility(V, F, D, cap_deg=5.0, phi_deg=7.0, resolution=None, device=None,
                       progress=None, cap_samples=CAP_SAMPLES, rim_scale=RIM_SCALE):
    """Which faces are visible from which direction, relaxed by the spherical cap (§4.2.1).

    Face i is visible for direction j when, looking from +infinity * D[j] toward the model, a
    part of it is the nearest surface and no part of the surface lies in the cone of half-angle
    ``phi_deg`` around the view direction above it (Lipschitz depth threshold), for D[j] itself
    or for one direction in the cap of polar angle ``cap_deg`` around D[j]. See the module
    docstring for the method and its approximations.

    Parameters
    ----------
    V : (n, 3) float64
        Vertices of a closed, outward-oriented mesh.
    F : (m, 3) int64
    D : (k, 3) float64
        Unit directions (need not be normalised).
    cap_deg : float
        Polar angle theta of the relaxation cap; 0 disables the relaxation.
    phi_deg : float
        Threshold angle of the Lipschitz depth map; 0 disables it (plain z-buffer visibility).
    resolution : int, optional
        Raster side R; default :func:`raster_resolution`.
    device : str or pyopencl.Device, optional
        See :func:`opencl_device`.
    progress : callable(fraction, message), optional
    cap_samples : int
        Tilted renders on the cap's rim per direction (when the cap holds fewer than that many
        other directions of D).
    rim_scale : float
        Raster side of the rim renders relative to R.

    Returns
    -------
    (m, k) bool

    Raises
    ------
    MetamoldError
        No OpenCL platform or no matching device (see :func:`opencl_device`).
    """
    cl = _cl()
    V, F = as_mesh(V, F)
    D = np.asarray(D, dtype=np.float64).reshape(-1, 3)
    D = D / np.linalg.norm(D, axis=1, keepdims=True)
    m, k = len(F), len(D)
    if m == 0 or k == 0:
        return np.zeros((m, k), dtype=bool)
    dev = opencl_device(device)
    ctx, queue, prog, packed, group = _runtime(dev)
    R = max(8, int(resolution) if resolution else raster_resolution(V, F))
    Rt = max(8, int(round(R * float(rim_scale) / 8.0)) * 8)
    center, rad = _bounding_sphere(V)

    # Renders: each direction, plus rim samples where the cap holds too few directions of D.
    cosc = math.cos(math.radians(cap_deg))
    near = (D @ D.T) >= cosc - 1e-12 if cap_deg > 0 else np.eye(k, dtype=bool)
    np.fill_diagonal(near, True)
    centre_renders = [(j, 0, D[j]) for j in range(k)]
    rim_renders = []
    for j in range(k):
        if cap_deg > 0 and cap_samples > 0 and near[j].sum() - 1 < cap_samples:
            rim_renders.extend((j, 1, e) for e in cap_directions(D[j], cap_deg, cap_samples))

    # Faces in Morton order of their centroids: neighbouring work-items then touch neighbouring
    # pixels and agree on culling (about 15 % faster on PoCL). Device face ids are sorted ids.
    Cw = face_centroids(V, F)
    order = np.argsort(_morton(Cw), kind="stable")
    mf = cl.mem_flags
    Vc = (V - center).astype(np.float32).ravel()
    Cc = (Cw[order] - center).astype(np.float32).ravel()
    Ns = face_normals(V, F)[order].astype(np.float32).ravel()
    bV = cl.Buffer(ctx, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=Vc)
    bF = cl.Buffer(ctx, mf.READ_ONLY | mf.COPY_HOST_PTR,
                   hostbuf=F[order].astype(np.int32).ravel())
    bC = cl.Buffer(ctx, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=Cc)
    bN = cl.Buffer(ctx, mf.READ_ONLY | mf.COPY_HOST_PTR, hostbuf=Ns)
    K = 1.0 / math.tan(math.radians(phi_deg)) if phi_deg > 0 else -1.0
    # A face's own slope against phi, relaxed exactly over the cap: some d' in the cap has
    # angle(n, d') <= 90 - phi iff angle(n, D[j]) <= 90 - phi + theta.
    sinphi = math.sin(math.radians(phi_deg - max(cap_deg, 0.0))) if phi_deg > 0 else 0.0
    gm = int(math.ceil(m / 64.0)) * 64
    total = len(centre_renders) + len(rim_renders)
    state = {"done": 0}
    plain = np.zeros((k, m), dtype=bool)           # visible from D[j] itself
    tilted = np.zeros((k, m), dtype=bool)          # visible from a rim sample of D[j]'s cap

    def run(renders, Rr, seen=None):
        """Render ``renders`` at side Rr; ``seen`` (k, m) marks faces already visible for each
        direction, which the centroid test then skips (a rim render can only add faces)."""
        if not renders:
            return
        h = 2.0 * rad * 1.02 / Rr                  # 1 % margin on each side
        hw, radp, R2 = Rr / 2.0, rad / h, Rr * Rr
        B = int(max(1, min(len(renders), BUDGET_BYTES // (R2 * 12 + 3 * m + 64), 256)))
        bZ = cl.Buffer(ctx, mf.READ_WRITE, size=B * R2 * 8)
        bL = cl.Buffer(ctx, mf.READ_WRITE, size=B * R2 * 4) if K > 0 else bZ
        bFr = cl.Buffer(ctx, mf.READ_ONLY, size=B * 12 * 4)
        bSlot = cl.Buffer(ctx, mf.READ_ONLY, size=B * 4)
        bVis = cl.Buffer(ctx, mf.READ_WRITE, size=2 * B * m)
        bCov = cl.Buffer(ctx, mf.READ_WRITE, size=B * m)
        for start in range(0, len(renders), B):
            batch = renders[start:start + B]
            nb = len(batch)
            js = sorted({j for j, _, _ in batch})
            local = {j: i for i, j in enumerate(js)}
            frames = np.zeros((nb, 12), dtype=np.float32)
            slots = np.zeros(nb, dtype=np.int32)
            for b, (j, tl, e) in enumerate(batch):
                fr = orthonormal_frame(e)
                frames[b, :9] = (fr / h).ravel()
                frames[b, 9:] = D[j]
                slots[b] = 2 * local[j] + tl
            cl.enqueue_copy(queue, bFr, frames)
            cl.enqueue_copy(queue, bSlot, slots)
            cl.enqueue_fill_buffer(queue, bZ, np.uint64(0xFFFFFFFFFFFFFFFF), 0, nb * R2 * 8)
            if seen is None:
                cl.enqueue_fill_buffer(queue, bVis, np.uint8(0), 0, 2 * len(js) * m)
            else:
                init = np.zeros((len(js), 2, m), dtype=np.uint8)
                init[:, 1] = seen[js]
                cl.enqueue_copy(queue, bVis, init)
            cl.enqueue_fill_buffer(queue, bCov, np.uint8(0), 0, nb * m)
            args = (bV, bF, bN, np.int32(m), bFr, np.int32(Rr), np.float32(hw), np.float32(radp),
                    bZ, bCov)
            for rpass in ((0,) if packed else (0, 1)):
                prog["raster"](queue, (gm, nb), None, *args, np.int32(rpass))
            if K > 0:
                prog["envelope_mark"](queue, (group, nb), (group, 1), bZ, bL, np.int32(Rr),
                                      np.float32(K), np.float32(sinphi), np.float32(EPS_PIXEL),
                                      bN, bFr, np.int32(m), bSlot, bVis)
            else:
                prog["mark"](queue, (R2, nb), None, bZ, np.int32(R2), np.int32(m), bSlot, bVis)
            prog["sample"](queue, (gm, nb), None, bV, bF, bC, bN, np.int32(m), bFr, np.int32(Rr),
                           np.float32(hw), np.float32(radp), bZ, bL, np.float32(K),
                           np.float32(sinphi), np.float32(EPS_SAMPLE), bSlot, bCov, bVis)
            out = np.empty((len(js), 2, m), dtype=np.uint8)
            cl.enqueue_copy(queue, out, bVis)      # blocking
            jj = np.asarray(js)
            plain[jj] |= out[:, 0].astype(bool)
            tilted[jj] |= out[:, 1].astype(bool)
            state["done"] += nb
            if progress is not None:
                progress(state["done"] / total,
                         f"visibility: {state['done']}/{total} renders ({R}x{R}, rim {Rt}x{Rt})")

    run(centre_renders, R)
    run(rim_renders, Rt, seen=plain)

    # Relaxation: OR of D[j]'s own renders and of every direction of D inside its cap.
    vis = tilted
    multi = np.flatnonzero(near.sum(axis=1) > 1)
    for j in multi:
        vis[j] |= plain[near[j]].any(axis=0)
    vis |= plain
    out = np.empty((m, k), dtype=bool)
    out[order] = vis.T
    return out


def visibility_reference(V, F, D, samples=4):
    """Brute-force CPU visibility (no cap, no Lipschitz threshold): a test oracle.

    A face is visible from d when it faces d (n . d > 0) and the ray from one of its sample
    points toward +infinity * d hits nothing (libigl AABB ray casting, float64). Samples: the
    centroid, then points at barycentric (2/3, 1/6, 1/6) and its permutations.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
    D : (k, 3) float64
    samples : int
        1 (centroid only) to 4.

    Returns
    -------
    (m, k) bool
    """
    import igl
    V, F = as_mesh(V, F)
    D = np.asarray(D, dtype=np.float64).reshape(-1, 3)
    D = D / np.linalg.norm(D, axis=1, keepdims=True)
    bary = np.array([[1 / 3, 1 / 3, 1 / 3], [2 / 3, 1 / 6, 1 / 6], [1 / 6, 2 / 3, 1 / 6],
                     [1 / 6, 1 / 6, 2 / 3]])[:max(1, min(4, samples))]
    P = np.einsum("sc,mcx->smx", bary, V[F]).reshape(-1, 3)     # (s*m, 3)
    owner = np.tile(np.arange(len(F)), len(bary))
    N = face_normals(V, F)
    tree = igl.AABB()
    tree.init(V, F)
    off = 1e-7 * float(np.linalg.norm(V.max(axis=0) - V.min(axis=0)))
    out = np.zeros((len(F), len(D)), dtype=bool)
    for j, d in enumerate(D):
        front = N @ d > 0
        sel = front[owner]
        O = P[sel] + off * d
        hit = tree.intersect_ray_first(V, F, O, np.tile(d, (len(O), 1)))[0]
        free = hit < 0
        out[np.unique(owner[sel][free]), j] = True
    return out


def render_visibility_png(path, V, F, visible_column, direction=None,
                          view_dir=(1.0, -1.5, 0.8), size=(800, 600)):
    """Write the paper's Fig. 4a: faces visible from one direction in red, the others grey.

    Parameters
    ----------
    path : str
    V : (n, 3) float64
    F : (m, 3) int64
    visible_column : (m,) bool
        One column of :func:`compute_visibility`.
    direction : (3,) float, optional
        The direction d_j; drawn as an arrow pointing from the model toward the viewer at
        +infinity * d_j.
    view_dir : (3,) float
        Camera direction of the picture.
    size : (width, height)

    Returns
    -------
    str
        ``path``.
    """
    from ..io import render
    V, F = as_mesh(V, F)
    vis = np.asarray(visible_column, dtype=bool).reshape(-1)
    if len(vis) != len(F):
        raise ValueError(f"visible_column has {len(vis)} entries for {len(F)} faces")
    colors = np.where(vis[:, None], np.array([[215, 40, 40]], np.uint8),
                      np.array([[200, 200, 200]], np.uint8)).astype(np.uint8)
    arrows = None
    if direction is not None:
        c, r = _bounding_sphere(V)
        d = np.asarray(direction, dtype=np.float64)
        d = d / np.linalg.norm(d)
        arrows = [{"origin": c + 1.05 * r * d, "direction": d, "length": 0.5 * r,
                   "color": (30, 30, 30)}]
    img = render.render_image(V, F, face_colors=colors, view_dir=view_dir, size=size,
                              arrows=arrows)
    render.write_png(path, img)
    return path
