"""`metamold batch`: many models, each a separate engine process, N at a time or on Dask.

Each model goes to ``OUTDIR/<name>/`` through ``metamold design`` (its OUTDIR is written
atomically, so ``result.json`` there means done). A second run skips the models that are
done, so a killed batch finishes only what was missing. One failing model never stops the
others; its one-line error goes to the summary (``summary.json``, ``summary.md``).

With ``--dask ADDRESS`` the same jobs are tasks on an existing dask.distributed scheduler
(``dask`` is an optional dependency); every worker must see the repository and the model
files at the same paths as here.
"""
import json
import os
import subprocess
import sys
import time

from ..errors import MetamoldError
from ..launch import engine_command



def job_names(models):
    """OUTDIR sub-folder per model: the file's stem, made unique with -2, -3..."""
    names, seen = [], {}
    for m in models:
        stem = os.path.splitext(os.path.basename(m))[0]
        seen[stem] = seen.get(stem, 0) + 1
        names.append(stem if seen[stem] == 1 else f"{stem}-{seen[stem]}")
    return names


def run_one(model, out, design_args, python=None):
    """One `metamold design` process; returns its summary row (never raises)."""
    t0 = time.perf_counter()
    cmd, env = engine_command(["design", model, "-o", out, "--progress", "quiet"] +
                              list(design_args), python)
    try:
        r = subprocess.run(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                           stderr=subprocess.PIPE, text=True, env=env)
        code, err = r.returncode, r.stderr
    except OSError as exc:
        code, err = 3, f"metamold: error: cannot start the engine ({exc})"
    row = {"model": model, "out": out, "exit": code,
           "time_s": round(time.perf_counter() - t0, 1), "host": os.uname().nodename}
    if code == 0:
        row.update(summarise(out))
        row["status"] = "done"
    else:
        lines = [ln.strip() for ln in err.splitlines() if ln.strip()]
        msgs = [ln for ln in lines if ln.startswith("metamold:")]
        row["status"] = "failed"
        row["error"] = (msgs or lines or [f"exit status {code}"])[-1]
    return row


def summarise(out):
    """Pieces, volumes and the OpenCL device of a finished design folder."""
    with open(os.path.join(out, "result.json")) as fh:
        res = json.load(fh)
    return {"pieces": len(res["pieces"]),
            "silicone_volume_mm3": round(sum(p["silicone_volume_mm3"] or 0.0
                                             for p in res["pieces"]), 1),
            "membranes": res.get("membranes", 0), "opencl_device": res.get("opencl_device"),
            "engine_time_s": res.get("timings_s", {}).get("total")}


def run_batch(models, outdir, design_args, jobs=1, dask_address=None, log=None):
    """Design every model into ``outdir``; returns the summary rows in the models' order."""
    missing = [m for m in models if not os.path.isfile(m)]
    if missing:
        raise MetamoldError(f"model file not found: {missing[0]}; check the paths")
    os.makedirs(outdir, exist_ok=True)
    names = job_names(models)
    rows = [None] * len(models)
    todo = []
    for i, (m, name) in enumerate(zip(models, names)):
        out = os.path.join(outdir, name)
        if os.path.isfile(os.path.join(out, "result.json")):
            rows[i] = dict(summarise(out), model=m, out=out, exit=0, status="skipped (done)")
        else:
            todo.append((i, os.path.abspath(m), os.path.abspath(out)))
    if log:
        log(f"batch: {len(models) - len(todo)} done already, {len(todo)} to design")
    if dask_address:
        for i, row in _on_dask(todo, design_args, dask_address, log):
            rows[i] = row
    else:
        from concurrent.futures import ThreadPoolExecutor, as_completed
        with ThreadPoolExecutor(max_workers=max(1, int(jobs))) as pool:
            futures = {pool.submit(run_one, m, out, design_args): i for i, m, out in todo}
            for f in as_completed(futures):
                rows[futures[f]] = f.result()
                if log:
                    r = rows[futures[f]]
                    log(f"batch: {os.path.basename(r['model'])}: {r['status']}"
                        + (f" ({r['error']})" if r.get("error") else ""))
    write_summary(outdir, rows)
    return rows


def _on_dask(todo, design_args, address, log):
    try:
        from dask.distributed import Client, as_completed
    except ImportError:
        raise MetamoldError("--dask needs dask.distributed in the engine's environment: "
                            ".venv/bin/pip install 'dask[distributed]'",
                            exit_code=MetamoldError.RESOURCES) from None
    client = address if hasattr(address, "submit") else Client(address)
    try:
        python = sys.executable
        futures = {client.submit(run_one, m, out, design_args, python, pure=False): i
                   for i, m, out in todo}
        for f in as_completed(list(futures)):
            row = f.result()
            if log:
                log(f"batch: {os.path.basename(row['model'])}: {row['status']} on "
                    f"{row.get('host')}")
            yield futures[f], row
    finally:
        if client is not address:
            client.close()


def write_summary(outdir, rows):
    """summary.json and summary.md (the table), each written then renamed."""
    cols = ["model", "status", "pieces", "silicone_volume_mm3", "membranes", "time_s",
            "opencl_device", "error"]
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for r in rows:
        vals = [os.path.basename(r["model"]) if c == "model" else r.get(c, "") for c in cols]
        lines.append("| " + " | ".join("" if v is None else str(v) for v in vals) + " |")
    for name, text in (("summary.json", json.dumps(rows, indent=1)),
                       ("summary.md", "\n".join(lines) + "\n")):
        path = os.path.join(outdir, name)
        with open(path + ".part", "w") as fh:
            fh.write(text)
        os.replace(path + ".part", path)
    return "\n".join(lines)
