"""Benchmark of a late change on a warm cache (issues 20, 21): which stages a vent-diameter
change, and a clearance change, run again and how long each re-run takes.

`metamold design` on the bundled spot (80 mm) fills a fresh stage cache and writes every
OUTDIR file, mold.FCStd included; the same command with `--vent-diameter 4`, then with
`--clearance 12`, runs on that cache with `--document-only`, what Re-solve and `metamold
rebuild` run. Each run's stages come from its JSON progress lines (a stage's last line says
"cached" when it came from the cache), with its seconds from its first progress line to its
last. Last, `metamold rebuild --set Clearance=14` on a copy of the cold run's mold.FCStd (a
clearance the cache has not seen): the engine and FreeCAD's new objects, what a user waits
for after a change in the property editor. Prints a JSON dict of figures.
"""
import json
import os
import shutil
import subprocess
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
MODEL = os.path.join(ROOT, "Resources", "examples", "spot.obj")


def design(out, work, extra):
    return _timed([os.path.join(ROOT, "metamold"), "design", MODEL, "-o", out, "--size", "80",
                   "--work", work, "--progress", "json"] + extra)


def _timed(command):
    t0 = time.perf_counter()
    proc = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True)
    # a stage's seconds: from its first progress line to its last, read as they arrive
    span, last_message, lines = {}, {}, []
    for line in proc.stderr:
        lines.append(line)
        if not line.startswith("{"):
            continue
        ev = json.loads(line)
        st = ev.get("stage")
        if ev.get("fraction") is None or not st:
            continue
        now = time.perf_counter()
        span[st] = (span.get(st, (now, now))[0], now)
        last_message[st] = ev.get("message", "")
    proc.wait()
    wall = time.perf_counter() - t0
    if proc.returncode:
        raise SystemExit(f"{command[1]} failed: "
                         f"{(''.join(lines).strip().splitlines() or ['?'])[-1]}")
    return {"wall_s": round(wall, 1),
            "ran_s": {s: round(b - a, 2) for s, (a, b) in span.items()
                      if last_message[s] != "cached"},
            "cached": [s for s in span if last_message[s] == "cached"]}


def main():
    with tempfile.TemporaryDirectory() as tmp:
        work = os.path.join(tmp, "cache")
        cold = design(os.path.join(tmp, "a"), work, [])
        vent = design(os.path.join(tmp, "b"), work, ["--vent-diameter", "4", "--document-only"])
        clearance = design(os.path.join(tmp, "c"), work, ["--clearance", "12",
                                                          "--document-only"])
        fcstd = os.path.join(tmp, "rebuild.FCStd")
        shutil.copyfile(os.path.join(tmp, "a", "mold.FCStd"), fcstd)
        rebuilt = _timed([os.path.join(ROOT, "metamold"), "rebuild", fcstd, "--set",
                          "Clearance=14", "--work", work, "--progress", "json"])
    print(json.dumps({"model": "spot.obj, 80 mm, defaults", "cold": cold,
                      "vent_diameter_4_on_warm_cache": vent,
                      "clearance_12_on_warm_cache": clearance,
                      "rebuild_clearance_14_on_warm_cache": rebuilt}))


if __name__ == "__main__":
    main()
