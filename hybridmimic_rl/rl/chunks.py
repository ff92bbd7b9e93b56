"""Join the training chunks that come back from the GPU device into one run folder.

A device call runs at most 10 minutes, so a training run is cut into chunks: each call runs
``scripts/gpu_chunk.sh`` (``train.py ... resume=<the run's latest checkpoint>`` stopped with SIGINT
at a wall budget) and returns a flat chunk folder: ``ckpt.pt.part.aa, .ab, ...`` (the last
checkpoint, split in 15 MiB parts), ``events.tfevents``, ``train.log`` and ``chunk.json``.

``python -m hybridmimic_rl.rl.chunks join CHUNK_DIR [RUN_DIR]`` (default ``runs/<run>/``,
git-ignored) checks the chunk and adds it to the run::

    run.json             task, run, policy dt and one record per chunk (iterations, env steps,
                         training wall time, card, device-call start/end, sha256 of its checkpoint)
    chunks/NNN/          chunk.json, events.tfevents, train.log of chunk NNN as they came back
    model_<iter>.pt      every chunk's checkpoint (``iter``: completed iterations)
    latest.pt            a copy of the last one: carry it into the next call as RESUME
    train.log            all chunks' logs, one after the other
    metrics.csv          one row per iteration of the whole run (:mod:`hybridmimic_rl.rl.run_metrics`)

A chunk is refused (one line naming the file and value, exit 2) when its checkpoint parts are
missing, not consecutive, truncated or do not match chunk.json's size / sha256, when the
checkpoint does not load with ``weights_only=True``, when it is from another task than the run,
or when it does not continue the run: its first iteration must be the run's last + 1, it must have
resumed from the run's ``latest.pt`` or from the policy-only ``models/`` file published from it
(``rl.publish``; sha256 in chunk.json), and its env-step count must continue.
``status RUN_DIR`` prints the run; ``rebuild RUN_DIR`` rewrites metrics.csv and train.log.
"""

from __future__ import annotations

import argparse
import datetime
import itertools
import json
import os
import shutil
import string
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

from hybridmimic_rl.rl.checkpoint import CheckpointError, atomic_write_text, load_checkpoint, sha256_file
from hybridmimic_rl.rl.run_metrics import (
    CORE_COLUMNS,
    EventsError,
    chunk_rows,
    column_name,
    extra_tags,
    iteration_steps,
    read_scalars,
    write_csv,
)

RUN_FORMAT = "hybridmimic-run-1"
PART_PREFIX = "ckpt.pt.part."
CHUNK_FILES = ("chunk.json", "events.tfevents", "train.log")


class ChunkError(ValueError):
    """A chunk or run folder that cannot be joined / read; the message names the file and value."""


# ------------------------------------------------------------------ reading a chunk
def read_json(path: Path) -> dict:
    if not path.is_file():
        raise ChunkError(f"{path} not found")
    try:
        d = json.loads(path.read_text())
    except (OSError, ValueError) as e:
        raise ChunkError(f"{path} is not valid JSON: {e}") from e
    if not isinstance(d, dict):
        raise ChunkError(f"{path}: expected a JSON object, got {type(d).__name__}")
    return d


def read_chunk_json(chunk_dir: Path) -> dict:
    meta = read_json(chunk_dir / "chunk.json")
    for key in ("task", "run"):
        if not isinstance(meta.get(key), str) or not meta[key]:
            raise ChunkError(f"{chunk_dir / 'chunk.json'}: field {key!r} missing or empty")
    return meta


def split_suffixes() -> Iterator[str]:
    """``split``'s part suffixes in order: aa, ab, ..., zz (676 parts of 15 MiB: 10 GB)."""
    return ("".join(p) for p in itertools.product(string.ascii_lowercase, repeat=2))


def assemble_checkpoint(chunk_dir: Path, meta: dict, dest: Path) -> Path:
    """Concatenate ``ckpt.pt.part.*`` into ``dest`` after checking that the parts are consecutive
    (aa, ab, ...), that all but the last have the part size, and the total size / sha256 against
    chunk.json when it records them."""
    parts = sorted(p for p in chunk_dir.iterdir() if p.name.startswith(PART_PREFIX))
    if not parts:
        raise ChunkError(
            f"{chunk_dir}: no checkpoint parts ({PART_PREFIX}*): train.py saved none "
            f"(chunk.json train_rc={meta.get('train_rc')!r})"
        )
    expected = list(itertools.islice(split_suffixes(), len(parts)))
    got = [p.name[len(PART_PREFIX) :] for p in parts]
    if got != expected:
        gap = next(e for e, g in zip(expected, got, strict=True) if e != g)
        raise ChunkError(f"{chunk_dir}: checkpoint part {PART_PREFIX}{gap} is missing (parts: {got})")
    part_bytes = int(meta.get("part_bytes") or parts[0].stat().st_size)
    for p in parts[:-1]:
        if p.stat().st_size != part_bytes:
            raise ChunkError(f"{p}: {p.stat().st_size} bytes, expected {part_bytes} (truncated part)")
    with open(dest, "wb") as out:
        for p in parts:
            with open(p, "rb") as f:
                shutil.copyfileobj(f, out)
    size = dest.stat().st_size
    if meta.get("checkpoint_bytes") is not None and size != int(meta["checkpoint_bytes"]):
        raise ChunkError(
            f"{chunk_dir}: checkpoint parts hold {size} bytes, chunk.json checkpoint_bytes="
            f"{meta['checkpoint_bytes']} (a part is truncated or missing)"
        )
    if meta.get("checkpoint_sha256") and sha256_file(dest) != meta["checkpoint_sha256"]:
        raise ChunkError(f"{chunk_dir}: reassembled checkpoint's sha256 differs from chunk.json's")
    return dest


def steps_per_iteration(ckpt: dict) -> int:
    """Env steps of one iteration: ``num_steps_per_env x num_envs x ranks`` (rsl-rl's collection size)."""
    infos = ckpt["infos"]
    multi = infos["agent_cfg"].get("multi_gpu") or {}
    ranks = int(multi.get("world_size", 1))
    return int(infos["agent_cfg"]["num_steps_per_env"]) * int(infos["env_cfg"]["num_envs"]) * ranks


# ------------------------------------------------------------------ the run folder
def load_run(run_dir: Path) -> dict | None:
    """``run.json`` of a run folder, or None for a folder (or path) without one."""
    path = run_dir / "run.json"
    if not path.exists():
        return None
    run = read_json(path)
    if run.get("format") != RUN_FORMAT or not isinstance(run.get("chunks"), list):
        raise ChunkError(f"{path}: not a run file (format {run.get('format')!r}, expected {RUN_FORMAT!r})")
    return run


def _atomic_copy(src: Path, dest: Path) -> None:
    tmp = dest.with_name(dest.name + ".tmp")
    shutil.copyfile(src, tmp)
    os.replace(tmp, dest)


def check_continues(run: dict | None, run_dir: Path, meta: dict, ckpt: dict, first: int, end: int) -> None:
    """Refuse a chunk of another task or one that does not continue the run (see module docstring)."""
    task = ckpt["infos"]["task_id"]
    if task != meta["task"]:
        raise ChunkError(f"chunk.json task {meta['task']!r} but its checkpoint is of task {task!r}")
    last = run["chunks"][-1] if run and run["chunks"] else None
    if run is not None and run["task"] != task:
        raise ChunkError(f"chunk is of task {task!r}, run {run_dir} is of task {run['task']!r}")
    if end == first:
        raise ChunkError(f"chunk adds no iteration (its checkpoint is at iteration {ckpt['iter']})")
    if int(ckpt["iter"]) != end:
        raise ChunkError(
            f"events.tfevents logs iterations {first + 1}..{end} but the checkpoint is at "
            f"iteration {ckpt['iter']}"
        )
    run_end = int(last["last_iteration"]) if last else 0
    if first != run_end:
        raise ChunkError(
            f"chunk starts at iteration {first + 1}, run {run_dir} ends at iteration {run_end}: "
            f"it does not continue the run (resume from {run_dir / 'latest.pt'})"
        )
    published = (run or {}).get("published") or {}
    from_model = bool(last) and published.get("source_sha256") == last["sha256"] and (
        meta.get("resume_sha256") == published.get("sha256")
    )  # resumed from the run's models/ file (``rl.publish``), cut from latest.pt
    if last and meta.get("resume_sha256") and meta["resume_sha256"] != last["sha256"] and not from_model:
        raise ChunkError(
            f"chunk resumed from {meta.get('resume')!r}, which is not {run_dir / 'latest.pt'} "
            f"(sha256 {meta['resume_sha256'][:12]}... vs {last['sha256'][:12]}...)"
        )
    steps_before = int(last["env_steps"]) if last else 0
    want = steps_before + (end - first) * steps_per_iteration(ckpt)
    got = int(ckpt["infos"].get("tot_timesteps", -1))
    if got != want:
        raise ChunkError(
            f"checkpoint tot_timesteps={got}, expected {want} ({steps_before} + {end - first} iterations "
            f"x {steps_per_iteration(ckpt)}): the env-step count does not continue the run"
        )


def join(chunk_dir: str | Path, run_dir: str | Path | None = None, log=print) -> dict:
    """Check the chunk folder and add it to the run folder (created for a first chunk); returns
    the chunk's record in ``run.json``. Nothing is written when the chunk is refused."""
    chunk_dir = Path(chunk_dir)
    if not chunk_dir.is_dir():
        raise ChunkError(f"chunk folder not found: {chunk_dir}")
    meta = read_chunk_json(chunk_dir)
    run_dir = Path(run_dir) if run_dir is not None else Path("runs") / meta["run"]
    run = load_run(run_dir)
    events = chunk_dir / "events.tfevents"
    with tempfile.TemporaryDirectory(prefix="hm_join_") as tmp:
        path = assemble_checkpoint(chunk_dir, meta, Path(tmp) / "ckpt.pt")
        try:
            ckpt = load_checkpoint(path)
        except CheckpointError as e:
            raise ChunkError(f"{chunk_dir}: the reassembled checkpoint does not load: {e}") from e
        if meta.get("checkpoint") and meta["checkpoint"] != f"model_{ckpt['iter']}.pt":
            raise ChunkError(
                f"chunk.json names {meta['checkpoint']!r}, the checkpoint is at iteration {ckpt['iter']}"
            )
        try:
            first, end = iteration_steps(read_scalars(events), events)
        except EventsError as e:
            raise ChunkError(str(e)) from e
        check_continues(run, run_dir, meta, ckpt, first, end)
        infos = ckpt["infos"]
        env_cfg = infos["env_cfg"]
        if run is None:
            dt = float(env_cfg["physics_dt"]) * int(env_cfg["decimation"])
            run = {
                "format": RUN_FORMAT,
                "run": meta["run"],
                "task": infos["task_id"],
                "variant": infos["variant"],
                "policy_dt": dt,
                "chunks": [],
            }
        index = len(run["chunks"]) + 1
        sub = run_dir / "chunks" / f"{index:03d}"
        if sub.exists():  # left by a join that stopped before writing run.json
            shutil.rmtree(sub)
        sub.mkdir(parents=True)
        for name in CHUNK_FILES:
            if (chunk_dir / name).is_file():
                shutil.copyfile(chunk_dir / name, sub / name)
        model = run_dir / f"model_{ckpt['iter']}.pt"
        _atomic_copy(path, model)
        _atomic_copy(path, run_dir / "latest.pt")
        record = {
            "index": index,
            "dir": str(sub.relative_to(run_dir)),
            "source": str(chunk_dir.resolve()),
            "checkpoint": model.name,
            "sha256": sha256_file(path),
            "first_iteration": first + 1,
            "last_iteration": end,
            "env_steps": int(infos["tot_timesteps"]),
            "train_wall_s": float(infos["tot_time"]),
            "steps_per_iteration": steps_per_iteration(ckpt),
            "num_envs": int(env_cfg["num_envs"]),
            **{k: meta.get(k) for k in ("card", "start_utc", "end_utc", "wall_budget_s", "train_rc")},
            "resume_sha256": meta.get("resume_sha256"),
            "joined_utc": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        }
    run["chunks"].append(record)
    atomic_write_text(run_dir / "run.json", json.dumps(run, indent=1))
    rebuild(run_dir)
    log(
        f"[chunks] joined {chunk_dir} into {run_dir} as chunk {index}: iterations {first + 1}..{end}, "
        f"{record['env_steps']} env steps, {record['train_wall_s'] / 60:.1f} min of training"
    )
    return record


def rebuild(run_dir: str | Path) -> Path:
    """Rewrite ``metrics.csv`` (from every chunk's events) and ``train.log`` of a run folder."""
    run_dir = Path(run_dir)
    run = load_run(run_dir)
    if run is None:
        raise ChunkError(f"{run_dir}: no run.json (not a run folder; `join` a chunk first)")
    loaded, tags = [], set()
    for c in run["chunks"]:
        events = run_dir / c["dir"] / "events.tfevents"
        try:
            scalars = read_scalars(events)
        except EventsError as e:
            raise ChunkError(str(e)) from e
        loaded.append(scalars)
        tags.update(scalars)
    extra = extra_tags(tags)
    rows, steps, wall = [], 0, 0.0
    for c, scalars in zip(run["chunks"], loaded, strict=True):
        first, end = c["first_iteration"] - 1, c["last_iteration"]
        rows += chunk_rows(
            scalars, c["index"], first, end, steps, wall, c["steps_per_iteration"], run["policy_dt"], extra
        )
        steps, wall = c["env_steps"], c["train_wall_s"]  # the checkpoint's counts start the next chunk
    out = write_csv(run_dir / "metrics.csv", [*CORE_COLUMNS, *(column_name(t) for t in extra)], rows)
    logs = []
    for c in run["chunks"]:
        log = run_dir / c["dir"] / "train.log"
        body = log.read_text(errors="replace") if log.is_file() else "(no train.log came back)\n"
        head = (
            f"===== chunk {c['index']}: iterations {c['first_iteration']}..{c['last_iteration']}, "
            f"{c.get('card') or 'no GPU'}, {c.get('start_utc')} .. {c.get('end_utc')} ====="
        )
        logs.append(f"{head}\n{body}")
    atomic_write_text(run_dir / "train.log", "".join(logs))
    return out


def _minutes(a: str | None, b: str | None) -> float | None:
    try:
        t = [datetime.datetime.strptime(x, "%Y-%m-%dT%H:%M:%SZ") for x in (a, b)]  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return None
    return (t[1] - t[0]).total_seconds() / 60.0


def status(run_dir: str | Path) -> str:
    """A few lines: the run's iterations, env steps, training wall time and its chunks."""
    run_dir = Path(run_dir)
    run = load_run(run_dir)
    if run is None:
        raise ChunkError(f"{run_dir}: no run.json (not a run folder)")
    ch = run["chunks"]
    if not ch:
        return f"run {run['run']} ({run['task']}): no chunks"
    calls = [_minutes(c.get("start_utc"), c.get("end_utc")) for c in ch]
    call_total = sum(m for m in calls if m is not None)
    lines = [
        f"run {run['run']} ({run['task']}) in {run_dir}: {len(ch)} chunk(s), "
        f"iterations 1..{ch[-1]['last_iteration']}, "
        f"{ch[-1]['env_steps']:,} env steps, training wall {ch[-1]['train_wall_s'] / 60:.1f} min "
        f"(train.py wall over the chunks {call_total:.1f} min)"
    ]
    before = 0.0
    for c, m in zip(ch, calls, strict=True):
        lines.append(
            f"  chunk {c['index']}: it {c['first_iteration']}-{c['last_iteration']} | {c['num_envs']} envs | "
            f"train {(c['train_wall_s'] - before) / 60:.1f} min | "
            f"train.py {'?' if m is None else f'{m:.1f}'} min | "
            f"{c.get('card') or 'no GPU'} | {c.get('start_utc')} | rc {c.get('train_rc')}"
        )
        before = c["train_wall_s"]
    lines.append(f"  latest.pt = {ch[-1]['checkpoint']} (next chunk: RESUME={run_dir / 'latest.pt'})")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m hybridmimic_rl.rl.chunks", description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    j = sub.add_parser("join", help="add a returned chunk folder to its run folder")
    j.add_argument("chunk_dir")
    j.add_argument("run_dir", nargs="?", default=None, help="default: runs/<chunk.json run>/")
    s = sub.add_parser("status", help="print a run's iterations, env steps, wall time and chunks")
    s.add_argument("run_dir")
    r = sub.add_parser("rebuild", help="rewrite a run's metrics.csv and train.log from its chunks")
    r.add_argument("run_dir")
    a = p.parse_args(argv)
    try:
        if a.cmd == "join":
            join(a.chunk_dir, a.run_dir)
        elif a.cmd == "status":
            print(status(a.run_dir))
        else:
            print(f"[chunks] wrote {rebuild(a.run_dir)}")
    except ChunkError as e:
        print(f"chunks: error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
