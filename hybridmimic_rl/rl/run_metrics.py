"""Per-iteration metrics of a chunked training run, read from the runner's TensorBoard event files.

rsl-rl's logger (and :class:`~hybridmimic_rl.rl.runner.HybridRunner`) writes every scalar at step
``it``, the 0-based index of the iteration; a checkpoint's ``iter`` counts *completed* iterations,
so the CSV's ``iteration`` is ``it + 1`` (the number the ``[train] it N/...`` progress line prints).
Env steps and training wall time are not scalars of their own: they are rebuilt from the
checkpoints' ``tot_timesteps`` / ``tot_time`` at the end of the previous chunk plus, inside a
chunk, ``collection size x iterations`` and the cumulative ``Perf/collection_time +
Perf/learning_time`` (what rsl-rl's ``tot_time`` adds up), so they continue across chunks.

Columns: :data:`CORE_COLUMNS` first (always present, empty where an iteration did not log the
scalar, e.g. the episode length before any episode ended), then every other scalar of any chunk,
``Group/name`` written ``group_name`` (``Reward/grf`` -> ``reward_grf``,
``Episode_Termination/time_out`` -> ``episode_termination_time_out``), the paper's reward terms in
Table II order.
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Iterable
from pathlib import Path

# CSV column -> TensorBoard tag (None: computed here)
CORE_COLUMNS: dict[str, str | None] = {
    "iteration": None,
    "chunk": None,
    "env_steps": None,
    "wall_s": None,
    "mean_step_reward": "Train/mean_step_reward",
    "tracking_per_step": "Train/tracking_per_step",
    "falls_per_1k_steps": "Train/falls_per_1k_steps",
    "mean_episode_length": "Train/mean_episode_length",
    "mean_episode_length_s": None,
    "mean_episode_return": "Train/mean_reward",
    "value_loss": "Loss/value",
    "surrogate_loss": "Loss/surrogate",
    "entropy": "Loss/entropy",
    "learning_rate": "Loss/learning_rate",
    "action_std": "Policy/mean_std",
    "steps_per_s": "Perf/total_fps",
    "collection_time_s": "Perf/collection_time",
    "learning_time_s": "Perf/learning_time",
    "unix_time": None,
}
ITERATION_TAG = "Perf/collection_time"  # logged once per completed iteration, always
_GROUPS = ("Reward/", "Episode_Reward/", "Episode_Termination/", "Metrics/")


class EventsError(ValueError):
    """An event file is missing or does not hold the iterations it should; the message names it."""


def read_scalars(path: str | Path) -> dict[str, dict[int, tuple[float, float]]]:
    """Every scalar of a TensorBoard event file: ``{tag: {step: (value, unix wall time)}}``.

    rsl-rl's ``Train/*/time`` curves (stepped by ``int(tot_time)``, not by iteration) are left out."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    path = Path(path)
    if not path.is_file():
        raise EventsError(f"event file not found: {path}")
    acc = EventAccumulator(str(path), size_guidance={"scalars": 0})  # 0: keep every event
    acc.Reload()
    out: dict[str, dict[int, tuple[float, float]]] = {}
    for tag in acc.Tags().get("scalars", []):
        if tag.endswith("/time"):
            continue
        out[tag] = {int(e.step): (float(e.value), float(e.wall_time)) for e in acc.Scalars(tag)}
    return out


def iteration_steps(scalars: dict, path: str | Path = "<events>") -> tuple[int, int]:
    """``(first, end)``: the event file logs iterations with 0-based index ``first .. end - 1``, each
    once and none missing (an error naming ``path`` otherwise); ``(0, 0)`` when it logs none."""
    steps = sorted(scalars.get(ITERATION_TAG, {}))
    if not steps:
        return 0, 0
    first, end = steps[0], steps[-1] + 1
    if len(steps) != end - first:
        missing = sorted(set(range(first, end)) - set(steps))[:5]
        raise EventsError(f"{path}: iterations missing from {ITERATION_TAG}: {[m + 1 for m in missing]} ...")
    return first, end


def column_name(tag: str) -> str:
    """``Episode_Reward/grf`` -> ``episode_reward_grf``."""
    return tag.lower().replace("/", "_").replace(" ", "_")


def _term_orders() -> tuple[list[str], list[str]]:
    """(reward terms in Table II order, termination terms in the env's order)."""
    from hybridmimic_rl.envs.config import RewardsCfg, TerminationsCfg
    from hybridmimic_rl.envs.terms import RewardTerm, terms_of

    return list(terms_of(RewardsCfg(), RewardTerm)), list(TerminationsCfg().names())


def extra_tags(tags: Iterable[str]) -> list[str]:
    """Tags outside :data:`CORE_COLUMNS`, grouped (rewards, episode rewards, terminations, metrics,
    the rest) and inside a group in Table II / termination order, then alphabetically."""
    core = {t for t in CORE_COLUMNS.values() if t}
    rewards, terminations = _term_orders()

    def key(tag: str) -> tuple:
        g = next((i for i, p in enumerate(_GROUPS) if tag.startswith(p)), len(_GROUPS))
        order = terminations if _GROUPS[min(g, len(_GROUPS) - 1)] == "Episode_Termination/" else rewards
        name = tag.split("/", 1)[-1]
        return (g, order.index(name) if name in order else len(order), tag)

    return sorted({t for t in tags if t not in core}, key=key)


def chunk_rows(
    scalars: dict,
    chunk: int,
    first: int,
    end: int,
    env_steps_before: int,
    wall_before: float,
    steps_per_iteration: int,
    policy_dt: float,
    tags: list[str],
) -> list[dict[str, float | int | None]]:
    """The CSV rows of one chunk (iterations ``first + 1 .. end``), continuing the env-step and
    wall-time counts of the chunks before it."""
    rows = []
    wall = wall_before

    def get(tag: str, it: int) -> float | None:
        v = scalars.get(tag, {}).get(it)
        return None if v is None else v[0]

    for it in range(first, end):
        collect, learn = get("Perf/collection_time", it), get("Perf/learning_time", it) or 0.0
        wall += (collect or 0.0) + learn
        row: dict[str, float | int | None] = {
            "iteration": it + 1,
            "chunk": chunk,
            "env_steps": env_steps_before + (it + 1 - first) * steps_per_iteration,
            "wall_s": wall,
            "unix_time": scalars[ITERATION_TAG][it][1],
        }
        for col, tag in CORE_COLUMNS.items():
            if tag is not None:
                row[col] = get(tag, it)
        length = row["mean_episode_length"]
        row["mean_episode_length_s"] = None if length is None else float(length) * policy_dt
        for tag in tags:
            row[column_name(tag)] = get(tag, it)
        rows.append(row)
    return rows


def _fmt(v: float | int | None) -> str:
    """Empty for a missing value; 9 significant digits (a float32 scalar exactly), all 17 for large
    values (unix times, long wall times)."""
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return ""
    if isinstance(v, int):
        return str(v)
    return f"{v:.9g}" if abs(v) < 1e5 else f"{v:.17g}"


def write_csv(path: str | Path, columns: list[str], rows: list[dict]) -> Path:
    """Write ``rows`` (missing values empty) atomically (tmp + ``os.replace``)."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(columns)
        for r in rows:
            w.writerow([_fmt(r.get(c)) for c in columns])
    os.replace(tmp, path)
    return path


def read_csv(path: str | Path) -> dict[str, list[float]]:
    """A metrics CSV as ``{column: values}`` (empty cells: NaN), for plots and checks."""
    path = Path(path)
    if not path.is_file():
        raise EventsError(f"metrics file not found: {path}")
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    if not rows:
        raise EventsError(f"{path}: empty metrics file (no header)")
    header, body = rows[0], rows[1:]
    out: dict[str, list[float]] = {c: [] for c in header}
    for n, r in enumerate(body, start=2):
        if len(r) != len(header):
            raise EventsError(f"{path}:{n}: {len(r)} cells, header has {len(header)}")
        for c, v in zip(header, r, strict=True):
            out[c].append(float(v) if v != "" else math.nan)
    return out
