"""Retarget the library's mocap clips into data/motions/mocap/ (sources: motion/mocap_sources.py).

    python scripts/make_mocap.py [--only NAME ...] [--src DIR] [--out DIR] [--keep-failed]

For each clip: retarget the BVH (trim window and time scale from its source entry) at 50 fps, with
the T1's joint-speed limits as a hard IK bound (not for ``NO_SPEED_LIMIT``) and, for the clips in
``BALANCE``, the stance balance step (:mod:`hybridmimic_rl.motion.retarget_balance`); run **every
gate of the library report** (:func:`hybridmimic_rl.motion.quality.clip_gates` with
``dynamic=True``: the kinematic gates plus ``zmp`` and ``joint_speed``, as ``python -m
hybridmimic_rl.motion.quality data/motions`` judges a mocap clip) and, **only if every gate
passes**, write a compact clip with the provenance (source, licence, acknowledgement, frames used
of the trial) in its meta; print the repaired tracking glitches, the rejected flight candidates,
the retarget speed and the contact-schedule statistics. A clip that fails a gate is not written,
and an older file of that name in the output folder is removed (``--keep-failed`` writes it for
inspection); the exit code is then 1; 2 if a source is missing. Shared BVH files are read from
``--src`` (default ../shared/mocap/cmu), excerpts from data/mocap/cmu/.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from hybridmimic_rl.motion.cli import gate_table
from hybridmimic_rl.motion.compact import save_compact
from hybridmimic_rl.motion.contact_stats import TABLE_HEAD, clip_contact_stats, stats_row
from hybridmimic_rl.motion.library import MOCAP_DIR, REPO_ROOT
from hybridmimic_rl.motion.mocap_sources import SOURCES, MocapSource
from hybridmimic_rl.motion.quality import clip_gates
from hybridmimic_rl.motion.retarget import retarget_bvh

SHARED_SRC = REPO_ROOT.parent / "shared" / "mocap" / "cmu"
EXCERPT_DIR = REPO_ROOT / "data" / "mocap" / "cmu"
FPS = 50.0
# Clips retargeted with the stance balance step (retarget_bvh(balance=True)); the others are made
# without it (docs/MOTIONS.md, "Stance balance": measured per clip, with and without).
BALANCE = {"backstep_cmu", "sidestep_cmu", "walk_to_squat_cmu"}
# Clips retargeted without the joint-speed bound (retarget_bvh(speed_limit=False)): the human run's
# knees are faster than the T1's; bounded, the legs lag the root and the stance feet skate.
NO_SPEED_LIMIT = {"run_circle_cmu"}


def bvh_file(src: MocapSource, shared: Path) -> Path:
    return (EXCERPT_DIR if src.in_repo else shared) / src.bvh


def make_one(src: MocapSource, shared: Path, out_dir: Path, keep_failed: bool = False) -> tuple[bool, str]:
    """Retarget, gate and (if every gate of the library report passes, or ``keep_failed``) write
    one clip; returns (gates passed, contact-stats table row)."""
    path = bvh_file(src, shared)
    t0 = time.perf_counter()
    clip, _ = retarget_bvh(path, fps=FPS, start=src.start, end=src.end, time_scale=src.time_scale,
                           balance=src.name in BALANCE, speed_limit=src.name not in NO_SPEED_LIMIT)
    dt = time.perf_counter() - t0
    where = src.fetch() + (f" (excerpt: data/mocap/cmu/{src.bvh})" if src.in_repo else "")
    first, last = clip.meta["bvh_frames"]
    if clip.meta["bvh_frames_total"] != src.trial_frames:
        raise ValueError(f"{path}: {clip.meta['bvh_frames_total']} action frames, the source entry "
                         f"{src.name!r} says the trial has {src.trial_frames}")
    clip.meta.update({"name": src.name, "made_by": "scripts/make_mocap.py", "mocap": src.provenance(),
                      "source": where, "licence": src.provenance()["licence"],
                      "frames_used": f"BVH frames {first}-{last} of {src.trial_frames}",
                      "retarget_seconds": round(dt, 3)})
    gates = clip_gates(clip, dynamic=True)  # every gate the library report judges a mocap clip by
    passed = all(g.passed for g in gates)
    dst = out_dir / f"{src.name}.npz"
    out = save_compact(clip, dst) if passed or keep_failed else None
    if out is None and dst.exists():  # a clip that fails is not shipped: no stale file stays behind
        dst.unlink()
    m = clip.meta
    print(f"{src.name}: {src.trial} ({src.description}), BVH frames {first}-{last} of {src.trial_frames}, "
          f"{clip.num_frames} frames ({clip.num_frames / FPS:.2f} s), scale {m['scale']:.3f}, time factor "
          f"{m['time_factor']:.3f}, retarget {dt:.2f} s = {clip.num_frames / dt:.0f} frames/s, "
          + (f"{out.stat().st_size / 1024:.0f} kB -> {out}" if out else f"NOT WRITTEN ({dst})"))
    for g in m["glitches"]:
        print(f"  tracking glitch repaired: {g['text']}")
    for f in m["rejected_flights"]:
        print(f"  not a flight: {f['s'][0]:.2f}-{f['s'][1]:.2f} s of the action, {f['why']}")
    print(gate_table(gates, "  gates:"))
    return passed, stats_row(src.name, clip_contact_stats(clip))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="+", choices=[s.name for s in SOURCES], help="clips (default: all)")
    ap.add_argument("--src", type=Path, default=SHARED_SRC, help=f"shared BVH folder (default {SHARED_SRC})")
    ap.add_argument("--out", type=Path, default=MOCAP_DIR, help=f"output folder (default {MOCAP_DIR})")
    ap.add_argument("--keep-failed", action="store_true", help="write clips that fail a gate (to inspect)")
    args = ap.parse_args(argv)
    chosen = [s for s in SOURCES if args.only is None or s.name in args.only]
    missing = [str(bvh_file(s, args.src)) for s in chosen if not bvh_file(s, args.src).is_file()]
    if missing:
        print(f"make_mocap: error: BVH source(s) not found: {', '.join(missing)}", file=sys.stderr)
        return 2
    failed, rows = [], []
    for s in chosen:
        passed, row = make_one(s, args.src, args.out, args.keep_failed)
        if not passed:
            failed.append(s.name)
        rows.append(row)
    print("\ncontact schedules (labels of the retargeted clips):\n" + TABLE_HEAD + "\n" + "\n".join(rows))
    written = "written anyway (--keep-failed)" if args.keep_failed else "not written"
    print("all gates passed" if not failed else f"GATES FAILED, {written}: {', '.join(failed)}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
