"""Per-clip lines of the training log for a motion-set task (issue 25).

After each iteration :func:`log_clips` takes the env's per-clip summary of the rollout
(:class:`hybridmimic_rl.envs.clip_stats.ClipStats`: env steps, falls, tracking reward and ended
episodes per clip, the sampler's start probability and failure count) and

* writes TensorBoard scalars ``Clip/<name>/falls_per_1k``, ``Clip/<name>/tracking_per_step``,
  ``Clip/<name>/mean_episode_s`` (when an episode of the clip ended), ``Clip/<name>/sampling_prob``
  and ``Clip/<name>/failure_ema``, at the iteration's step (as ``Train/*``);
* adds the rows to the runner's ``history`` entry of the iteration (``"clips"``);
* prints a table, one row per clip, after the first iteration, every :data:`TABLE_EVERY`
  iterations and after the last.

Single-clip envs have no per-clip summary and nothing is added. Data-parallel runs log the main
rank's envs.
"""

from __future__ import annotations

TABLE_EVERY = 50
KEYS = ("falls_per_1k", "tracking_per_step", "mean_episode_s", "sampling_prob", "failure_ema")


def clip_table(rows: list[dict]) -> list[str]:
    """The summary rows as aligned text lines (header first)."""

    def f(v, fmt: str) -> str:
        return f"{'-':>{fmt.split('.')[0]}}" if v is None else format(v, fmt)

    w = max(4, *(len(r["clip"]) for r in rows))
    out = [f"{'clip':>{w}} | falls/1k | tracking | episodes | ep_len s | p_start | fail_ema"]
    for r in rows:
        out.append(
            f"{r['clip']:>{w}} | {f(r['falls_per_1k'], '8.1f')} | {f(r['tracking_per_step'], '8.4f')} | "
            f"{r['episodes']:8d} | {f(r['mean_episode_s'], '8.2f')} | {r['sampling_prob']:7.3f} | "
            f"{r['failure_ema']:8.4f}"
        )
    return out


def log_clips(runner, it: int, start_it: int, total_it: int) -> list[dict] | None:
    """Log and return the per-clip rows of iteration ``it`` (rsl-rl's 0-based index); None for a
    single-clip env. Every rank resets its env's sums; only the main rank writes and prints."""
    stats = getattr(runner.env, "clip_stats", None)
    if stats is None:
        return None
    rows = stats.summary(reset=True)
    if not runner.is_main:
        return rows
    writer = runner.logger.writer
    if writer is not None:
        for r in rows:
            for k in KEYS:
                if r[k] is not None:
                    writer.add_scalar(f"Clip/{r['clip']}/{k}", r[k], it)
    if runner.history:
        runner.history[-1]["clips"] = rows
    if it == start_it or (it + 1) % TABLE_EVERY == 0 or it + 1 == total_it:
        for line in clip_table(rows):
            print(f"[train]   {line}", flush=True)
    return rows
