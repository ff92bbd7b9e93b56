"""rsl-rl ``OnPolicyRunner`` with atomic checkpoints, clean Ctrl-C, one-line progress, gloo DDP.

Differences from rsl-rl 5.5.1's runner (everything else — PPO, storage, models, the TensorBoard
logger with every ``extras["log"]`` term — is rsl-rl's):

* ``iter`` in a checkpoint is the number of *completed* iterations, so a resumed run starts at
  the next index (rsl-rl would repeat the saved one); checkpoints are ``model_<iter>.pt``,
  written atomically (tmp + ``os.replace``), load with ``weights_only=True`` and carry the task id,
  variant and both configs as JSON dicts (:mod:`hybridmimic_rl.rl.checkpoint`).
* SIGINT / SIGTERM request a stop: the run finishes the current env step, saves a checkpoint of
  the last completed iteration and returns (a second Ctrl-C raises ``KeyboardInterrupt``).
* ``_configure_multi_gpu`` accepts CPU ranks with ``gloo`` (:mod:`hybridmimic_rl.rl.distributed`).
* ``tf32`` (runner config, default on): the actor / critic matmuls of the rollout and the PPO
  update use TF32 tensor cores on cuda (:func:`tf32_matmul`); the env's own torch maths stays
  IEEE fp32. The update of the Table IV networks is matmul-bound in fp32 (docs/PERF.md).
* One progress line per iteration: step reward, ``tracking`` (the per-step sum of the six tracking
  terms) and ``falls/1k`` (early terminations per 1000 env steps), also in TensorBoard ``Train/*``.
"""

from __future__ import annotations

import contextlib
import datetime
import io
import os
import signal
import statistics
import time
from pathlib import Path

import torch
import torch.distributed as dist
from rsl_rl.runners import OnPolicyRunner
from rsl_rl.utils import check_nan

from hybridmimic_rl.envs.config import TRACKING_TERMS  # their per-step sum is the progress line's "tracking"
from hybridmimic_rl.rl.checkpoint import atomic_torch_save, check_compatible, load_checkpoint, make_infos
from hybridmimic_rl.rl.distributed import dist_info_from_env, init_distributed, rank_device


@contextlib.contextmanager
def tf32_matmul(enabled: bool):
    """cuBLAS fp32 matmuls as TF32 inside the block (``enabled``), the previous setting after."""
    m = torch.backends.cuda.matmul
    if not enabled:
        yield
        return
    # torch >= 2.9: fp32_precision; allow_tf32 before
    name, value = ("fp32_precision", "tf32") if hasattr(m, "fp32_precision") else ("allow_tf32", True)
    old = getattr(m, name)
    setattr(m, name, value)
    try:
        yield
    finally:
        setattr(m, name, old)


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


class HybridRunner(OnPolicyRunner):
    def __init__(
        self,
        env,
        train_cfg: dict,
        log_dir: str | None,
        device: str,
        *,
        task_id: str,
        variant: str,
        env_cfg: dict,
        dist_backend: str | None = None,
        print_block: bool = False,
    ) -> None:
        self._dist_backend = dist_backend
        self.task_id, self.variant, self.env_cfg_plain = task_id, variant, env_cfg
        self.print_block = print_block
        self._stop_requested = False
        self.last_saved: Path | None = None
        self.history: list[dict] = []  # per-iteration summary (what the progress line prints)
        super().__init__(env, train_cfg, log_dir=log_dir, device=device)

    # ---------------------------------------------------------------- distributed
    def _configure_multi_gpu(self) -> None:
        info = dist_info_from_env()
        self.gpu_world_size, self.is_distributed = info.world_size, info.enabled
        self.gpu_local_rank, self.gpu_global_rank = info.local_rank, info.rank
        if not info.enabled:
            self.cfg["multi_gpu"] = None
            return
        self.cfg["multi_gpu"] = {
            "global_rank": info.rank,
            "local_rank": info.local_rank,
            "world_size": info.world_size,
        }
        expected = rank_device(self.device, info)
        if str(self.device) != expected:
            raise ValueError(f"rank {info.rank}: device {self.device!r}, expected {expected!r}")
        init_distributed(info, expected, self._dist_backend)

    @property
    def is_main(self) -> bool:
        return self.gpu_global_rank == 0

    # ---------------------------------------------------------------- signals
    def request_stop(self, *_args) -> None:
        if self._stop_requested:
            raise KeyboardInterrupt
        self._stop_requested = True
        if self.is_main:
            print("\n[train] stop requested: saving a checkpoint after the current step ...", flush=True)

    def _install_signal_handlers(self) -> dict:
        old = {}
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                old[sig] = signal.signal(sig, self.request_stop)
            except ValueError:  # not the main thread
                pass
        return old

    def _stop_agreed(self) -> bool:
        if not self.is_distributed:
            return self._stop_requested
        flag = torch.tensor([1.0 if self._stop_requested else 0.0], device=self.device)
        dist.all_reduce(flag, op=dist.ReduceOp.MAX)
        return bool(flag.item() > 0)

    # ---------------------------------------------------------------- training loop
    def learn(self, num_learning_iterations: int, init_at_random_ep_len: bool = False) -> str:
        """Train; returns ``"done"`` or ``"interrupted"``. Saves every ``save_interval`` and at the end."""
        if init_at_random_ep_len:
            self.env.episode_length_buf = torch.randint_like(
                self.env.episode_length_buf, high=int(self.env.max_episode_length)
            )
        obs = self.env.get_observations().to(self.device)
        self.alg.train_mode()
        if self.is_distributed:
            self.alg.broadcast_parameters()
        self.logger.init_logging_writer()
        old_handlers = self._install_signal_handlers()
        start_it = self.current_learning_iteration
        total_it = start_it + num_learning_iterations
        self._session_time = 0.0  # wall time of this call's iterations (ETA; tot_time spans resumes)
        status = "done"
        use_tf32 = bool(self.cfg.get("tf32", False)) and torch.device(self.device).type == "cuda"
        nets = lambda: tf32_matmul(use_tf32)  # noqa: E731  (the actor / critic blocks)
        try:
            for it in range(start_it, total_it):
                t0 = time.time()
                step_rew, n_steps = 0.0, 0
                track, falls = 0.0, 0.0  # tracking reward summed over steps; early terminations
                with torch.inference_mode():
                    for _ in range(self.cfg["num_steps_per_env"]):
                        with nets():
                            actions = self.alg.act(obs)
                        obs, rewards, dones, extras = self.env.step(actions.to(self.env.device))
                        if self.cfg.get("check_for_nan", True):
                            check_nan(obs, rewards, dones)
                        obs, rewards = obs.to(self.device), rewards.to(self.device)
                        dones = dones.to(self.device)
                        self.alg.process_env_step(obs, rewards, dones, extras)
                        self.logger.process_env_step(rewards, dones, extras, None)
                        step_rew, n_steps = step_rew + rewards.mean(), n_steps + 1
                        d_track, d_falls = tracking_and_falls(extras, dones)
                        track, falls = track + d_track, falls + d_falls
                        if self._stop_requested and not self.is_distributed:
                            break
                    if self._stop_agreed():
                        status = "interrupted"
                        self.alg.storage.clear()
                        break
                    collect_time = time.time() - t0
                    t1 = time.time()
                    with nets():
                        self.alg.compute_returns(obs)
                with nets():
                    loss_dict = self.alg.update()
                learn_time = time.time() - t1
                self.current_learning_iteration = it + 1
                self._log(
                    it,
                    start_it,
                    total_it,
                    collect_time,
                    learn_time,
                    loss_dict,
                    float(step_rew / max(n_steps, 1)),
                    float(track / max(n_steps, 1)),
                    float(falls) / max(n_steps * self.env.num_envs, 1) * 1000.0,
                )
                if self._stop_agreed():
                    status = "interrupted"
                    break
                if self.current_learning_iteration % self.cfg["save_interval"] == 0:
                    self.save_numbered()
        finally:
            for sig, h in old_handlers.items():
                signal.signal(sig, h)
        self.save_numbered()
        if self.logger.writer is not None:
            self.logger.writer.flush()
            self.logger.stop_logging_writer()
        return status

    def _log(
        self,
        it,
        start_it,
        total_it,
        collect_time,
        learn_time,
        loss_dict,
        step_reward: float,
        tracking: float = float("nan"),
        falls_per_1k: float = float("nan"),
    ) -> None:
        """Log to rsl-rl's writer and print one line; ``tracking``: mean per-step sum of the tracking
        terms; ``falls_per_1k``: early terminations per 1000 env steps of the rollout (unbiased by
        episode length, unlike the mean length of finished episodes)."""
        sink = contextlib.nullcontext() if self.print_block else contextlib.redirect_stdout(io.StringIO())
        with sink:
            self.logger.log(
                it=it,
                start_it=start_it,
                total_it=total_it,
                collect_time=collect_time,
                learn_time=learn_time,
                loss_dict=loss_dict,
                learning_rate=self.alg.learning_rate,
                action_std=self.alg.get_policy().output_std,
                rnd_weight=None,
            )
        if not self.is_main:
            return
        lg = self.logger
        if lg.writer is not None:  # mean reward per env step of this rollout (not biased by episode length)
            lg.writer.add_scalar("Train/mean_step_reward", step_reward, it)
            lg.writer.add_scalar("Train/tracking_per_step", tracking, it)
            lg.writer.add_scalar("Train/falls_per_1k_steps", falls_per_1k, it)
        rew = statistics.mean(lg.rewbuffer) if lg.rewbuffer else float("nan")
        eplen = statistics.mean(lg.lenbuffer) if lg.lenbuffer else float("nan")
        steps = self.cfg["num_steps_per_env"] * self.env.num_envs * self.gpu_world_size
        sps = steps / max(collect_time + learn_time, 1e-9)
        done = it + 1 - start_it
        self._session_time += collect_time + learn_time
        elapsed = self._session_time
        eta = elapsed / max(done, 1) * (total_it - it - 1)
        row = {
            "iteration": it + 1,
            "mean_reward": rew,
            "mean_step_reward": step_reward,
            "tracking_per_step": tracking,
            "falls_per_1k_steps": falls_per_1k,
            "action_std": float(self.alg.get_policy().output_std.mean()),
            "mean_episode_length": eplen,
            "steps_per_s": sps,
            "learning_rate": self.alg.learning_rate,
            **{f"loss_{k}": v for k, v in loss_dict.items()},
        }
        self.history.append(row)
        print(
            f"[train] it {it + 1:>5}/{total_it} | step reward {step_reward:7.4f} | "
            f"tracking {tracking:6.4f} | falls/1k {falls_per_1k:5.1f} | "
            f"episode return {rew:8.3f} | ep_len {eplen:6.1f} | "
            f"{sps:7.0f} steps/s | lr {self.alg.learning_rate:.1e} | "
            f"ETA {datetime.timedelta(seconds=int(eta))}",
            flush=True,
        )

    # ---------------------------------------------------------------- checkpoints
    def checkpoint_dict(self) -> dict:
        d = self.alg.save()
        d["iter"] = int(self.current_learning_iteration)
        layout = self.env.layout() if hasattr(self.env, "layout") else None
        d["infos"] = make_infos(
            self.task_id,
            self.variant,
            self.env_cfg_plain,
            _json_cfg(self.cfg),
            tot_timesteps=int(self.logger.tot_timesteps),
            tot_time=float(self.logger.tot_time),
            env_layout=_json_cfg(layout),
        )
        return d

    def save(self, path: str, infos: dict | None = None) -> None:
        if not self.is_main:
            return
        atomic_torch_save(self.checkpoint_dict(), path)
        self.last_saved = Path(path)
        self.logger.save_model(path, self.current_learning_iteration)

    def save_numbered(self) -> Path | None:
        if not self.is_main or self.logger.log_dir is None:
            return None
        path = os.path.join(self.logger.log_dir, f"model_{self.current_learning_iteration}.pt")
        self.save(path)
        print(f"[train] saved {path}", flush=True)
        return Path(path)

    def load(
        self, path: str, load_cfg: dict | None = None, strict: bool = True, map_location: str | None = None
    ) -> dict:
        ckpt = load_checkpoint(path, map_location=map_location or self.device)
        check_compatible(ckpt, self.task_id, self.variant, path)
        try:
            self.alg.load(ckpt, load_cfg, strict)
        except RuntimeError as e:  # shape mismatch: other network size / observation layout
            raise RuntimeError(f"checkpoint {path} does not fit this network/observation layout: {e}") from e
        self.current_learning_iteration = int(ckpt["iter"])
        self.logger.tot_timesteps = int(ckpt["infos"].get("tot_timesteps", 0))
        self.logger.tot_time = float(ckpt["infos"].get("tot_time", 0.0))
        return ckpt["infos"]


def _json_cfg(cfg: dict) -> dict:
    from hybridmimic_rl.rl.overrides import to_plain

    return to_plain(cfg)
