"""Command line of the BVH retargeter (:mod:`.retarget`): one file or a folder.

    python -m hybridmimic_rl.motion.retarget_cli in.bvh out.npz [options]
    python -m hybridmimic_rl.motion.retarget_cli DIR_IN DIR_OUT [options]   (every DIR_IN/*.bvh)

Options: ``--fps`` (output rate, 1-1000 Hz, default 50), ``--start`` / ``--end`` (action window,
seconds of the BVH; one file only), ``--time-scale auto|froude|none`` (:mod:`.retarget_timing`),
``--compact`` (write :mod:`.compact` files), ``--balance`` (the stance balance step,
:mod:`.retarget_balance`; off by default), ``--keep-failed`` (write a clip that fails a quality
gate anyway, to inspect it; the exit code stays 1).

One file: bad input gives one line on stderr, exit 2, nothing written. The tracking glitches that
were repaired and the flight candidates that were rejected are listed, then the quality gates
(:func:`.quality.clip_gates` with ``dynamic=True``: the gates the library report judges a mocap
clip by, the kinematic ones plus ``zmp`` and ``joint_speed``). **A failed gate means no clip**:
nothing is written, one line on stderr says which gates failed and by how much, exit 1 (with
``--keep-failed``: written, exit 1).

A folder: a progress bar on stderr, then a summary table (one row per clip: frames, scale, time
factor, retarget time and speed in frames/s, each gate, and a status naming every failed gate
with its value and limit) on stdout. A clip that fails (bad input or a failed gate) is not
written (unless ``--keep-failed``), the others are; the exit code is 1 if any clip failed, 0
otherwise (2 for a bad folder or option). Every file is written atomically (temporary file +
rename), so an interrupted run leaves no half-written clip.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from .bvh import BVHError
from .cli import EXIT_BAD_INPUT, EXIT_GATES_FAILED, OneLineParser, fail, gate_table, one_line, rate_type
from .clip import MotionFormatError
from .quality import GateResult
from .retarget_checks import RetargetInputError
from .retarget_timing import TIME_SCALES

PROG = "python -m hybridmimic_rl.motion.retarget_cli"
INPUT_ERRORS = (BVHError, RetargetInputError, MotionFormatError, UnicodeDecodeError, OSError)
GATE_COLUMNS = ("joint_limits", "floor_penetration", "stance_slip", "glitch", "foot_skate", "foot_hover",
                "contact_schedule", "flight_gravity", "flight_spread", "zmp", "joint_speed")


@dataclass
class ClipReport:
    """What happened to one clip."""

    name: str
    frames: int = 0
    scale: float = float("nan")
    time_factor: float = float("nan")
    seconds: float = 0.0
    gates: list[GateResult] = field(default_factory=list)
    error: str = ""
    written: bool = False
    notes: list[str] = field(default_factory=list)  # repaired glitches, rejected flight candidates

    @property
    def failed(self) -> list[GateResult]:
        return [g for g in self.gates if not g.passed]

    @property
    def frames_per_s(self) -> float:
        return self.frames / self.seconds if self.seconds > 0 else float("nan")


def build_parser() -> OneLineParser:
    p = OneLineParser(prog=PROG, description="Retarget CMU-style BVH motion capture to the T1 (npz clips).")
    p.add_argument("input", type=Path, help="a .bvh file, or a folder of them")
    p.add_argument("output", type=Path, help="the .npz to write, or a folder (created if missing)")
    p.add_argument("--fps", type=rate_type("--fps"), default=50.0, help="output frame rate, 1-1000 Hz (50)")
    p.add_argument("--start", type=float, default=None, help="start of the action, s of the BVH (0)")
    p.add_argument("--end", type=float, default=None, help="end of the action, s of the BVH (its end)")
    p.add_argument("--time-scale", choices=TIME_SCALES, default="auto",
                   help="auto: Froude t'=t*sqrt(s) if the clip has a flight phase; froude; none")
    p.add_argument("--compact", action="store_true", help="write compact files (root pose + joints)")
    p.add_argument("--balance", action="store_true",
                   help="stance balance (least CoM shift keeping the ZMP inside the feet; off by default)")
    p.add_argument("--keep-failed", action="store_true",
                   help="write a clip that fails a quality gate anyway (to inspect it); exit code stays 1")
    return p


def retarget_one(src: Path, dst: Path, fps: float, start: float | None, end: float | None,
                 time_scale: str, compact: bool, keep_failed: bool = False, balance: bool = False
                 ) -> ClipReport:
    """Retarget ``src``, gate it and write ``dst`` (not on bad input, nor on a failed gate unless
    ``keep_failed``). Input errors are caught into the report's ``error``; bugs propagate."""
    from .clip import save_clip
    from .compact import save_compact
    from .quality import clip_gates
    from .retarget import retarget_bvh

    rep = ClipReport(src.stem)
    t0 = time.perf_counter()
    try:
        clip, _ = retarget_bvh(src, fps=fps, start=start, end=end, time_scale=time_scale, balance=balance)
    except INPUT_ERRORS as e:
        rep.error = one_line(e)
        return rep
    rep.seconds = time.perf_counter() - t0
    rep.frames, rep.scale, rep.time_factor = clip.num_frames, clip.meta["scale"], clip.meta["time_factor"]
    rep.gates = clip_gates(clip, dynamic=True)  # every gate of the library report
    rep.notes = [f"tracking glitch repaired: {g['text']}" for g in clip.meta["glitches"]]
    rep.notes += [f"not a flight: {f['s'][0]:.2f}-{f['s'][1]:.2f} s of the action, {f['why']}"
                  for f in clip.meta["rejected_flights"]]
    if rep.failed:
        rep.error = "gates failed: " + "; ".join(g.shortfall() for g in rep.failed)
        if not keep_failed:
            rep.error += " (not written; --keep-failed writes it)"
            return rep
    try:
        save_compact(clip, dst) if compact else save_clip(clip, dst, precision="float32")
    except OSError as e:
        rep.error = one_line(e)
        return rep
    rep.written = True
    return rep


def progress(i: int, n: int, label: str, width: int = 30) -> None:
    """A one-line progress bar on stderr, redrawn in place (``\\r``); a newline after the last."""
    done = int(width * i / n) if n else width
    sys.stderr.write(f"\r[{'#' * done}{'.' * (width - done)}] {i}/{n} {label[:40]:<40}")
    if i == n:
        sys.stderr.write("\n")
    sys.stderr.flush()


def summary_table(reports: list[ClipReport]) -> str:
    """Markdown table: one row per clip (numbers, each gate's value and PASS/FAIL, status)."""
    head = ["clip", "frames", "scale", "time factor", "time s", "frames/s", *GATE_COLUMNS, "status"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in reports:
        by_name = {g.name: g for g in r.gates}
        cells = [r.name, str(r.frames) if r.frames else "-", f"{r.scale:.3f}", f"{r.time_factor:.3f}",
                 f"{r.seconds:.2f}", f"{r.frames_per_s:.0f}"]
        for name in GATE_COLUMNS:
            g = by_name.get(name)
            cells.append("-" if g is None else f"{'PASS' if g.passed else 'FAIL'} {g.value:.3g}")
        status = "written" if r.written else "not written"
        cells.append(status if not r.error else f"FAILED ({status}): {r.error}")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def run_batch(a) -> int:
    """Every ``*.bvh`` of the input folder into the output folder (see the module docstring)."""
    if a.start is not None or a.end is not None:
        return fail(PROG, "--start/--end apply to one file, not to a folder")
    if a.output.exists() and not a.output.is_dir():
        return fail(PROG, f"{a.output}: output must be a folder when the input is a folder")
    files = sorted(p for p in a.input.iterdir() if p.suffix.lower() == ".bvh" and p.is_file())
    if not files:
        return fail(PROG, f"{a.input}: no .bvh files in this folder")
    a.output.mkdir(parents=True, exist_ok=True)
    reports = []
    for i, src in enumerate(files):
        progress(i, len(files), src.name)
        reports.append(retarget_one(src, a.output / f"{src.stem}.npz", a.fps, None, None,
                                    a.time_scale, a.compact, a.keep_failed, a.balance))
    progress(len(files), len(files), "done")
    print(summary_table(reports))
    failed = [r.name for r in reports if r.error]
    print(f"{sum(r.written for r in reports)} of {len(reports)} clips written to {a.output}"
          + (f"; failed: {', '.join(failed)}" if failed else ""))
    return 1 if failed else 0


def run_single(a) -> int:
    """One BVH file to one clip (see the module docstring)."""
    if a.output.is_dir():
        return fail(PROG, f"{a.output}: output is a folder; give the .npz file to write")
    rep = retarget_one(a.input, a.output, a.fps, a.start, a.end, a.time_scale, a.compact, a.keep_failed,
                       a.balance)
    if not rep.gates:  # input error: nothing was made
        return fail(PROG, rep.error)
    print(f"{a.input}: {rep.frames} frames at {a.fps:g} fps, scale {rep.scale:.3f}, time factor "
          f"{rep.time_factor:.3f}, {rep.seconds:.2f} s ({rep.frames_per_s:.0f} frames/s)")
    for note in rep.notes:
        print(f"  {note}")
    print(gate_table(rep.gates, "quality gates:"))
    if rep.written:
        print(f"wrote {a.output}" + (" (gates failed, --keep-failed)" if rep.failed else ""))
    if rep.error:
        print(f"{PROG}: {rep.error}", file=sys.stderr)
        return EXIT_GATES_FAILED if rep.failed else EXIT_BAD_INPUT
    return 0


def main(argv: list[str] | None = None) -> int:
    """Parse the arguments and run one file or a folder."""
    a = build_parser().parse_args(argv)
    return run_batch(a) if a.input.is_dir() else run_single(a)


if __name__ == "__main__":
    sys.exit(main())
