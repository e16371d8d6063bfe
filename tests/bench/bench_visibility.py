"""Benchmark of the visibility stage (paper §4.2.1): armadillo remeshed to 60K faces, k = 650.

Prints one JSON dict: wall and CPU seconds of compute_visibility with the paper's parameters
(cap 5 deg, phi 7 deg), of the plain z-buffer visibility (cap 0, phi 0), the raster size, the
number of renders, the peak resident memory of the process, the OpenCL device, and the agreement
of the plain visibility with the libigl ray-casting oracle on a subset of directions.

Usage: python tests/bench/bench_visibility.py [--model PATH] [--faces 60000] [--k 650] [--out FILE]
"""
import argparse
import json
import os
import resource
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, ROOT)

import numpy as np  # noqa: E402

from MetamoldWorkbench.core.fields import visibility as vz  # noqa: E402
from MetamoldWorkbench.core.geometry.directions import fibonacci_directions  # noqa: E402
from MetamoldWorkbench.core.prepare.model import prepare_model  # noqa: E402


def timed(fn):
    t0, c0 = time.perf_counter(), os.times()
    out = fn()
    c1 = os.times()
    return out, time.perf_counter() - t0, (c1.user - c0.user) + (c1.system - c0.system)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default=os.path.join(os.path.dirname(ROOT), "shared", "models",
                                                    "armadillo.obj"))
    ap.add_argument("--faces", type=int, default=60000)
    ap.add_argument("--k", type=int, default=650)
    ap.add_argument("--oracle-directions", type=int, default=20)
    ap.add_argument("--out", default=None, help="also write the JSON here")
    a = ap.parse_args()

    prep, t_prep, _ = timed(lambda: prepare_model(a.model, size=150.0, faces=a.faces))
    V, F = prep.V, prep.F
    D = fibonacci_directions(a.k)
    R = vz.raster_resolution(V, F)
    vz.compute_visibility(V, F, D[:2])              # build the OpenCL program once
    vis, t_vis, c_vis = timed(lambda: vz.compute_visibility(V, F, D))
    plain, t_plain, c_plain = timed(lambda: vz.compute_visibility(V, F, D, cap_deg=0.0,
                                                                  phi_deg=0.0))
    sub = np.linspace(0, a.k - 1, a.oracle_directions).astype(int)
    ref, t_ref, _ = timed(lambda: vz.visibility_reference(V, F, D[sub]))
    rim = vz.CAP_SAMPLES
    result = {
        "stage": "visibility",
        "model": os.path.basename(a.model),
        "faces": int(len(F)),
        "k": int(a.k),
        "device": vz.device_description(),
        "cpu_count": os.cpu_count(),
        "raster": int(R),
        "rim_raster": int(max(8, round(R * vz.RIM_SCALE / 8.0) * 8)),
        "renders": int(a.k * (1 + rim)),
        "visibility_s": round(t_vis, 2),
        "visibility_cpu_s": round(c_vis, 2),
        "plain_zbuffer_s": round(t_plain, 2),
        "plain_zbuffer_cpu_s": round(c_plain, 2),
        "visible_fraction": round(float(vis.mean()), 4),
        "plain_visible_fraction": round(float(plain.mean()), 4),
        "oracle_agreement": round(float((plain[:, sub] == ref).mean()), 4),
        "oracle_directions": int(len(sub)),
        "oracle_s": round(t_ref, 2),
        "prepare_s": round(t_prep, 2),
        "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, 1),
        "load_average_1min": round(os.getloadavg()[0], 2),
    }
    text = json.dumps(result, indent=1)
    print(text)
    if a.out:
        with open(a.out, "w") as f:
            f.write(text + "\n")


if __name__ == "__main__":
    main()
