"""Training speed as train.py measured it: per-iteration env-steps/s, collection and update time.

Two kinds of source, any number of each:

* a train.py log (``*.log``): its ``[train] it N/... | ... | R steps/s`` progress lines (R is one
  iteration's env steps over its collection + update time, ``rl/runner.py``);
* a joined run folder (``runs/<run>/``, docs/RESULTS.md): its ``metrics.csv``, one row per
  iteration with ``steps_per_s``, ``collection_time_s`` and ``learning_time_s``, summarised per
  chunk (``run.json`` names each chunk's card).

The first ``--skip`` iterations of each log / chunk are left out (env build, graph capture and the
first iterations' warm-up). This is how the same-machine graph vs eager training comparison of
docs/PERF.md is read out of two short train.py runs on one card:

    python train.py task=T1-Walk-Hybrid env.cuda_graph=true  ... > graph.log    # on the device
    python train.py task=T1-Walk-Hybrid env.cuda_graph=false ... > eager.log
    python bench/train_rate.py graph.log eager.log runs/walk_hybrid runs/walk_bm \\
        --card "NVIDIA H100 80GB HBM3" --out docs/perf/train_rate_2026-12-24_h100.json
"""

from __future__ import annotations

import argparse
import csv
import datetime
import json
import re
import statistics
from pathlib import Path

PROGRESS = re.compile(r"^\[train\] it\s+(\d+)/\d+ \|.*\|\s+(\d+) steps/s \|")


def _stats(values: list[float]) -> dict:
    return {"median": statistics.median(values), "min": min(values), "max": max(values)}


def log_rows(path: Path, skip: int) -> dict:
    """The progress lines of one train.py log: iterations seen and their steps/s statistics."""
    its, sps = [], []
    for line in path.read_text(errors="replace").splitlines():
        m = PROGRESS.match(line)
        if m:
            its.append(int(m.group(1)))
            sps.append(float(m.group(2)))
    if not its:
        raise SystemExit(f"train_rate: {path}: no '[train] it N/...' progress lines")
    first = its[0]
    kept = [s for i, s in zip(its, sps, strict=True) if i >= first + skip]
    if not kept:
        raise SystemExit(f"train_rate: {path}: only {len(its)} iterations, fewer than --skip {skip}")
    return {"source": str(path), "kind": "log", "iterations": [its[0], its[-1]],
            "timed_iterations": len(kept), "steps_per_s": _stats(kept)}  # fmt: skip


def run_rows(folder: Path, skip: int) -> list[dict]:
    """One row per chunk of a joined run folder, from its metrics.csv."""
    metrics, run_json = folder / "metrics.csv", folder / "run.json"
    for f in (metrics, run_json):
        if not f.is_file():
            raise SystemExit(f"train_rate: {folder}: no {f.name} (not a joined run folder)")
    chunks = {int(c["index"]): c for c in json.loads(run_json.read_text())["chunks"]}
    by_chunk: dict[int, list[dict]] = {}
    with metrics.open() as f:
        for r in csv.DictReader(f):
            by_chunk.setdefault(int(r["chunk"]), []).append(r)
    out = []
    for c, rows in sorted(by_chunk.items()):
        kept = rows[skip:]
        if not kept:
            continue

        def col(k: str, rows=kept) -> dict:
            return _stats([float(r[k]) for r in rows if r[k] != ""])

        out.append({"source": str(folder), "kind": "run_chunk", "chunk": c,
                    "card": chunks.get(c, {}).get("card"),
                    "iterations": [int(rows[0]["iteration"]), int(rows[-1]["iteration"])],
                    "timed_iterations": len(kept), "steps_per_s": col("steps_per_s"),
                    "collection_time_s": col("collection_time_s"),
                    "learning_time_s": col("learning_time_s")})  # fmt: skip
    return out


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("sources", nargs="+", type=Path, help="train.py logs and / or joined run folders")
    p.add_argument("--skip", type=int, default=10, help="first iterations of each log / chunk left out")
    p.add_argument("--card", default=None, help="the card the logs came from (run folders name their own)")
    p.add_argument("--out", type=Path, default=None)
    a = p.parse_args(argv)
    if a.skip < 0:
        p.error(f"--skip must be >= 0, got {a.skip}")
    rows: list[dict] = []
    for src in a.sources:
        if src.is_dir():
            rows += run_rows(src, a.skip)
        elif src.is_file():
            rows.append({**log_rows(src, a.skip), "card": a.card})
        else:
            raise SystemExit(f"train_rate: {src}: no such file or folder")
    for r in rows:
        extra = "".join(
            f" | {k[:-7]} {r[k]['median']:.3f} s" for k in ("collection_time_s", "learning_time_s") if k in r
        )
        where = f"{r['source']}" + (f" chunk {r['chunk']}" if "chunk" in r else "")
        print(f"[train_rate] {where:40s} it {r['iterations'][0]}-{r['iterations'][1]} "
              f"({r['timed_iterations']} timed) | {r['steps_per_s']['median']:9.0f} steps/s{extra} "
              f"| {r.get('card')}")  # fmt: skip
    report = {"meta": {"bench": "train_rate", "skip": a.skip,
                       "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")},
              "rows": rows}  # fmt: skip
    if a.out:
        a.out.parent.mkdir(parents=True, exist_ok=True)
        a.out.write_text(json.dumps(report, indent=1) + "\n")
    return report


if __name__ == "__main__":
    main()
