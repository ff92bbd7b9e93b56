"""The training runner's hook into rsl-rl's logger: rollout sums and the stop request.

:class:`ProgressLogger` is rsl-rl's ``Logger`` (TensorBoard, every ``extras["log"]`` term); after
each env step it adds the step's reward, tracking reward (:func:`tracking_and_falls`), early
terminations, physics failures and solver-cap counts to the rollout sums (kept on the device) and
raises :class:`StopTraining` when a stop was requested; after its ``log`` of an iteration it calls
the runner's ``end_iteration`` (:class:`~hybridmimic_rl.rl.runner.HybridRunner`: the progress
line, ``Train/*``, checkpoints).
"""

from __future__ import annotations

import contextlib
import io
from typing import Protocol

import torch
from rsl_rl.utils.logger import Logger

from hybridmimic_rl.envs.config import (
    SOLVER_CAPS_KEY,
    TRACKING_TERMS,  # their per-step sum is the progress line's "tracking"
)

PHYSICS_FAILURES_KEY = "Episode_Termination/physics_failure"  # MimicEnv: worlds reset as failures this step


def tracking_and_falls(extras: dict, dones: torch.Tensor) -> tuple[torch.Tensor | float, torch.Tensor]:
    """One env step's mean tracking reward (the sum of the ``Reward/<TRACKING_TERMS>`` means the env
    logs) and its number of early terminations (dones that are not time-outs), kept on the device."""
    log = extras.get("log", {})
    track = sum(log[f"Reward/{k}"] for k in TRACKING_TERMS if f"Reward/{k}" in log)
    early = dones.bool()
    time_outs = extras.get("time_outs")
    if time_outs is not None:
        early = early & ~time_outs.to(dones.device).bool()
    return track, early.sum()


class StopTraining(Exception):
    """Raised inside rsl-rl's loop to end ``learn`` after a stop request (caught by the runner)."""


class RunnerHooks(Protocol):
    """What :class:`ProgressLogger` reads and calls on its runner (``HybridRunner``)."""

    cfg: dict
    is_distributed: bool
    stop_requested: bool

    def stop_agreed(self) -> bool: ...

    def end_iteration(self, it: int, start_it: int, total_it: int, collect_time: float, learn_time: float,
                      loss_dict: dict) -> None: ...  # fmt: skip


class ProgressLogger(Logger):
    """rsl-rl's ``Logger`` plus the runner's hooks: after each env step it adds the step's reward,
    tracking reward and early terminations to the rollout sums (on the device) and raises
    :class:`StopTraining` when a stop was requested (right after the step; data-parallel: at the
    rollout's last step, when every rank agrees); each ``log`` (its full block printed only with
    ``print_block``) ends with the runner's ``end_iteration``."""

    def __init__(self, runner: RunnerHooks, print_block: bool, **kwargs) -> None:
        super().__init__(**kwargs)
        self.runner, self.print_block = runner, print_block
        self.reset_sums()

    def reset_sums(self) -> None:
        self.steps, self.reward_sum, self.tracking_sum, self.falls = 0, 0.0, 0.0, 0.0
        self.physics_failures: torch.Tensor | float = 0.0  # worlds the env reset as physics failures
        self.solver_caps: dict[str, torch.Tensor | float] = {}  # kind -> world-substeps at the solver cap

    def process_env_step(self, rewards: torch.Tensor, dones: torch.Tensor, extras: dict, *args, **kw) -> None:
        super().process_env_step(rewards, dones, extras, *args, **kw)
        track, falls = tracking_and_falls(extras, dones)
        self.steps += 1
        self.reward_sum = self.reward_sum + rewards.mean()
        self.tracking_sum, self.falls = self.tracking_sum + track, self.falls + falls
        log = extras.get("log", {})
        self.physics_failures = self.physics_failures + log.get(PHYSICS_FAILURES_KEY, 0.0)
        for key, value in log.items():
            if key.startswith(SOLVER_CAPS_KEY + "_"):
                kind = key[len(SOLVER_CAPS_KEY) + 1 :]
                self.solver_caps[kind] = self.solver_caps.get(kind, 0.0) + value
        r = self.runner
        if r.is_distributed:
            if self.steps % r.cfg["num_steps_per_env"] == 0 and r.stop_agreed():
                raise StopTraining
        elif r.stop_requested:
            raise StopTraining

    def log(self, it: int, start_it: int, total_it: int, collect_time: float, learn_time: float,
            loss_dict: dict, *args, **kwargs) -> None:  # fmt: skip
        sink = contextlib.nullcontext() if self.print_block else contextlib.redirect_stdout(io.StringIO())
        with sink:
            super().log(it, start_it, total_it, collect_time, learn_time, loss_dict, *args, **kwargs)
        self.runner.end_iteration(it, start_it, total_it, collect_time, learn_time, loss_dict)
