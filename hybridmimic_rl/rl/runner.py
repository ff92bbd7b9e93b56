"""rsl-rl's ``OnPolicyRunner`` with atomic checkpoints, clean Ctrl-C, one-line progress, gloo DDP.

The training loop is rsl-rl 5.5.1's own ``OnPolicyRunner.learn``; this runner only hooks into it:

* :class:`~hybridmimic_rl.rl.progress.ProgressLogger` is rsl-rl's ``Logger`` (TensorBoard, every
  ``extras["log"]`` term); after each env step it adds the step's tracking reward and early
  terminations to the rollout sums (on the device) and ends the rollout when a stop was
  requested; after its ``log`` of an iteration it calls :meth:`HybridRunner.end_iteration`, which
  records the iteration, prints one progress line (step reward, ``tracking`` = the per-step sum of the
  six tracking terms, ``falls/1k`` = early terminations per 1000 env steps, ``physics failures``
  = worlds the env reset as non-finite / exploded, shown when not zero; also ``Train/*`` in
  TensorBoard), saves when due and stops when a stop was requested; a motion-set task adds its
  per-clip rows (:mod:`hybridmimic_rl.rl.clip_log`).
* ``tf32`` (runner config, default on): the actor / critic matmuls of the rollout and the PPO
  update use TF32 tensor cores on cuda (:func:`tf32_matmul` around ``learn``); ``MimicEnv.step``
  pins its own matmuls to IEEE fp32.
* Checkpoints: ``iter`` is the number of *completed* iterations, so a resumed run starts at the
  next index (rsl-rl's own checkpoints would repeat the saved one); files are
  ``model_<iter>.pt``, written atomically (tmp + ``os.replace``), load with
  ``weights_only=True`` and carry the task id, variant and both configs as JSON dicts
  (:mod:`hybridmimic_rl.rl.checkpoint`). Inside ``learn`` the loop's own ``save`` calls (named
  after rsl-rl's iteration index) are ignored: :meth:`end_iteration` saves every
  ``save_interval`` completed iterations and after the last one.
* SIGINT / SIGTERM request a stop: the rollout ends after the current env step, a checkpoint of
  the last completed iteration is saved and ``learn`` returns ``"interrupted"`` (a second Ctrl-C
  raises ``KeyboardInterrupt``). Data-parallel ranks agree on the stop at the end of a rollout.
* rsl-rl's print of the actor / critic reprs while it builds them is left out (shown with
  ``print_block``); the runner prints one line of their parameter counts (:mod:`hybridmimic_rl.rl.console`).
* ``_configure_multi_gpu`` accepts CPU ranks with ``gloo`` (:mod:`hybridmimic_rl.rl.distributed`).
"""

from __future__ import annotations

import contextlib
import datetime
import os
import signal
import statistics
from pathlib import Path

import torch
import torch.distributed as dist
from rsl_rl.runners import OnPolicyRunner

from hybridmimic_rl.math.precision import tf32_matmul
from hybridmimic_rl.rl.checkpoint import (
    CheckpointError,
    atomic_torch_save,
    check_compatible,
    is_policy_only,
    load_checkpoint,
    make_infos,
    restore_env_state,
    shape_mismatches,
)
from hybridmimic_rl.rl.clip_log import log_clips
from hybridmimic_rl.rl.console import NETWORK_REPRS, filtered_stdout, network_line
from hybridmimic_rl.rl.distributed import dist_info_from_env, init_distributed, rank_device
from hybridmimic_rl.rl.progress import ProgressLogger, StopTraining


def _caps_text(solver_caps: dict[str, int], substeps: int) -> str:
    """`` | solver caps iterations 1234 (0.06 %)`` for the kinds that are not zero, else ``""``."""
    parts = [
        f"{k} {v}" + (f" ({100.0 * v / substeps:.2f} %)" if substeps else "")
        for k, v in solver_caps.items() if v
    ]  # fmt: skip
    return f" | solver caps {', '.join(parts)}" if parts else ""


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
        ext_modules: list[str] | tuple[str, ...] = (),
    ) -> None:
        self._dist_backend = dist_backend
        self.ext_modules = list(ext_modules)  # recorded so play/eval can name them when the task is unknown
        self.task_id, self.variant, self.env_cfg_plain = task_id, variant, env_cfg
        self.stop_requested = False
        self.last_saved: Path | None = None
        self._saved_iter: int | None = None  # completed-iteration count of the last checkpoint written
        self._learning = False
        self.history: list[dict] = []  # per-iteration summary (what the progress line prints)
        self.resumed_policy_only = False  # the last load() read a policy-only file (fresh optimiser)
        self.use_tf32 = bool(train_cfg.get("tf32", False)) and torch.device(device).type == "cuda"
        with filtered_stdout(NETWORK_REPRS, not print_block):  # rsl-rl prints both networks' reprs
            super().__init__(env, train_cfg, log_dir=log_dir, device=device)
        if self.is_main:
            print(network_line(self.alg.get_policy(), self.alg.critic), flush=True)
        self.logger = ProgressLogger(
            self, print_block, log_dir=log_dir, cfg=self.cfg, env_cfg=env.cfg, num_envs=env.num_envs,
            is_distributed=self.is_distributed, gpu_world_size=self.gpu_world_size,
            gpu_global_rank=self.gpu_global_rank, device=self.device,
        )  # fmt: skip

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
        if self.stop_requested:
            raise KeyboardInterrupt
        self.stop_requested = True
        if self.is_main:
            print("\n[train] stop requested: saving a checkpoint after the current step ...", flush=True)

    def stop_agreed(self) -> bool:
        """Whether a stop was requested (on any rank, data-parallel: one all-reduce)."""
        if not self.is_distributed:
            return self.stop_requested
        flag = torch.tensor([1.0 if self.stop_requested else 0.0], device=self.device)
        dist.all_reduce(flag, op=dist.ReduceOp.MAX)
        return bool(flag.item() > 0)

    @contextlib.contextmanager
    def _signal_handlers(self):
        old = {}
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                old[sig] = signal.signal(sig, self.request_stop)
            except ValueError:  # not the main thread
                pass
        try:
            yield
        finally:
            for sig, h in old.items():
                signal.signal(sig, h)

    # ---------------------------------------------------------------- training loop
    def learn(self, num_learning_iterations: int, init_at_random_ep_len: bool = False) -> str:
        """rsl-rl's ``learn``; returns ``"done"`` or ``"interrupted"``. Saves every ``save_interval``
        completed iterations, after the last one, and on a stop."""
        start = self.current_learning_iteration
        self._session_time = 0.0  # wall time of this call's iterations (ETA; tot_time spans resumes)
        self.logger.reset_sums()
        status = "done"
        self._learning = True
        try:
            with self._signal_handlers(), tf32_matmul(self.use_tf32):
                super().learn(num_learning_iterations, init_at_random_ep_len)
        except StopTraining:
            status = "interrupted"
            self.alg.storage.clear()
        finally:
            self._learning = False
        if self._saved_iter != self.current_learning_iteration or self.current_learning_iteration == start:
            self.save_numbered()
        if status == "interrupted" and self.logger.writer is not None:
            self.logger.writer.flush()
            self.logger.stop_logging_writer()
        return status

    def end_iteration(self, it: int, start_it: int, total_it: int, collect_time: float, learn_time: float,
                      loss_dict: dict) -> None:  # fmt: skip
        """After iteration ``it`` (rsl-rl's index; called from :meth:`ProgressLogger.log`): count it
        as completed, log and print the progress line, save when due, stop when requested."""
        self.current_learning_iteration = it + 1
        e = self.logger
        n = max(e.steps, 1)
        falls_per_1k = float(e.falls) / max(e.steps * e.num_envs, 1) * 1000.0
        decimation = int(getattr(getattr(self.env, "cfg", None), "decimation", 0))  # substeps per step
        substeps = e.steps * e.num_envs * decimation
        caps = {k: int(round(float(v))) for k, v in e.solver_caps.items()}
        self._log(it, start_it, total_it, collect_time, learn_time, loss_dict,
                  float(e.reward_sum / n), float(e.tracking_sum / n), falls_per_1k,
                  int(round(float(e.physics_failures))), caps, substeps)  # fmt: skip
        log_clips(self, it, start_it, total_it)  # a motion set's per-clip rows (rl.clip_log)
        e.reset_sums()
        if self.stop_agreed():
            raise StopTraining
        if (it + 1) % self.cfg["save_interval"] == 0 or it + 1 == total_it:
            self.save_numbered()

    def _log(self, it, start_it, total_it, collect_time, learn_time, loss_dict, step_reward: float,
             tracking: float = float("nan"), falls_per_1k: float = float("nan"),
             physics_failures: int = 0, solver_caps: dict[str, int] | None = None,
             substeps: int = 0) -> None:  # fmt: skip
        """``Train/*`` scalars and one printed line; ``tracking``: mean per-step sum of the tracking
        terms; ``falls_per_1k``: early terminations per 1000 env steps of the rollout (unbiased by
        episode length, unlike the mean length of finished episodes); ``physics_failures``: worlds
        the env reset as non-finite / exploded in this rollout (printed when not zero);
        ``solver_caps``: world-substeps of the rollout whose solver stopped at its iteration /
        line-search cap, per kind, out of ``substeps`` (``Train/solver_caps_<kind>``; printed with
        their share when not zero)."""
        if not self.is_main:
            return
        lg = self.logger
        if lg.writer is not None:  # mean reward per env step of this rollout (not biased by episode length)
            lg.writer.add_scalar("Train/mean_step_reward", step_reward, it)
            lg.writer.add_scalar("Train/tracking_per_step", tracking, it)
            lg.writer.add_scalar("Train/falls_per_1k_steps", falls_per_1k, it)
            lg.writer.add_scalar("Train/physics_failures", physics_failures, it)
            for kind, count in (solver_caps or {}).items():
                lg.writer.add_scalar(f"Train/solver_caps_{kind}", count, it)
        rew = statistics.mean(lg.rewbuffer) if lg.rewbuffer else float("nan")
        eplen = statistics.mean(lg.lenbuffer) if lg.lenbuffer else float("nan")
        steps = self.cfg["num_steps_per_env"] * self.env.num_envs * self.gpu_world_size
        sps = steps / max(collect_time + learn_time, 1e-9)
        done = it + 1 - start_it
        self._session_time += collect_time + learn_time
        eta = self._session_time / max(done, 1) * (total_it - it - 1)
        std = float(self.alg.get_policy().output_std.detach().mean())
        self.history.append({
            "iteration": it + 1,
            "mean_reward": rew,
            "mean_step_reward": step_reward,
            "tracking_per_step": tracking,
            "falls_per_1k_steps": falls_per_1k,
            "physics_failures": physics_failures,
            **{f"solver_caps_{k}": v for k, v in (solver_caps or {}).items()},
            "action_std": std,
            "mean_episode_length": eplen,
            "steps_per_s": sps,
            "learning_rate": self.alg.learning_rate,
            **{f"loss_{k}": v for k, v in loss_dict.items()},
        })  # fmt: skip
        print(
            f"[train] it {it + 1:>5}/{total_it} | step reward {step_reward:7.4f} | "
            f"tracking {tracking:6.4f} | falls/1k {falls_per_1k:5.1f} | "
            f"episode return {rew:8.3f} | ep_len {eplen:6.1f} | "
            f"{sps:7.0f} steps/s | lr {self.alg.learning_rate:.1e} | "
            f"ETA {datetime.timedelta(seconds=int(eta))}"
            + (f" | physics failures {physics_failures}" if physics_failures else "")
            + _caps_text(solver_caps or {}, substeps),
            flush=True,
        )

    # ---------------------------------------------------------------- checkpoints
    def checkpoint_dict(self) -> dict:
        d = self.alg.save()
        d["iter"] = int(self.current_learning_iteration)
        if hasattr(self.env, "state_dict"):  # the adaptive sampler's failure counts (MimicEnv)
            d["env_state"] = self.env.state_dict()
        layout = self.env.layout() if hasattr(self.env, "layout") else None
        d["infos"] = make_infos(
            self.task_id,
            self.variant,
            self.env_cfg_plain,
            _json_cfg(self.cfg),
            tot_timesteps=int(self.logger.tot_timesteps),
            tot_time=float(self.logger.tot_time),
            env_layout=_json_cfg(layout),
            ext_modules=self.ext_modules,
        )
        return d

    def save(self, path: str, infos: dict | None = None) -> None:
        """Atomic checkpoint at ``path`` (main rank; ``infos`` are always this runner's). Inside
        ``learn`` this ignores the loop's own calls, which rsl-rl names after its iteration index:
        the runner saves from :meth:`end_iteration` instead (see the module docstring)."""
        if not self._learning:
            self._write(path)

    def _write(self, path: str) -> None:
        if not self.is_main:
            return
        atomic_torch_save(self.checkpoint_dict(), path)
        self.last_saved = Path(path)
        self._saved_iter = self.current_learning_iteration
        self.logger.save_model(path, self.current_learning_iteration)

    def save_numbered(self) -> Path | None:
        """``<log dir>/model_<completed iterations>.pt`` (main rank with a log dir)."""
        if not self.is_main or self.logger.log_dir is None:
            return None
        path = os.path.join(self.logger.log_dir, f"model_{self.current_learning_iteration}.pt")
        self._write(path)
        print(f"[train] saved {path}", flush=True)
        return Path(path)

    def load(
        self, path: str, load_cfg: dict | None = None, strict: bool = True, map_location: str | None = None
    ) -> dict:
        ckpt = load_checkpoint(path, map_location=map_location or self.device)
        check_compatible(ckpt, self.task_id, self.variant, path)
        self._check_fits(ckpt, path)
        fresh_optimizer = is_policy_only(ckpt)
        if fresh_optimizer:  # models/ files: weights + normalisers, a new optimiser at the stored lr
            base = load_cfg or {"actor": True, "critic": True, "iteration": True}
            load_cfg = {**base, "optimizer": False}
        try:
            self.alg.load(ckpt, load_cfg, strict)
        except RuntimeError as e:  # a mismatch the shape check does not see (e.g. the optimizer's)
            first = " ".join(str(e).split("\n")[0].split())
            raise CheckpointError(
                f"checkpoint {path} does not fit this network/observation layout: {first}"
            ) from e
        if fresh_optimizer and ckpt["infos"].get("learning_rate") is not None:
            self.alg.learning_rate = float(ckpt["infos"]["learning_rate"])
            for group in self.alg.optimizer.param_groups:
                group["lr"] = self.alg.learning_rate
        self.resumed_policy_only = fresh_optimizer
        restore_env_state(self.env, ckpt, path)
        self.current_learning_iteration = int(ckpt["iter"])
        self.logger.tot_timesteps = int(ckpt["infos"].get("tot_timesteps", 0))
        self.logger.tot_time = float(ckpt["infos"].get("tot_time", 0.0))
        return ckpt["infos"]


    def _check_fits(self, ckpt: dict, path: str) -> None:
        """Raise a one-line :class:`CheckpointError` when the stored actor / critic weights do not fit
        this runner's networks (other hidden sizes or observation layout), naming the first misfits."""
        for net in ("actor", "critic"):
            diffs = shape_mismatches(ckpt[f"{net}_state_dict"], getattr(self.alg, net).state_dict())
            if not diffs:
                continue
            stored = ckpt["infos"]["agent_cfg"].get(net, {}).get("hidden_dims")
            here = self.cfg.get(net, {}).get("hidden_dims")
            why = (
                f"{net}.hidden_dims {list(stored)} in the checkpoint, {list(here)} in this config"
                if stored is not None and here is not None and list(stored) != list(here)
                else "other observation layout or network"
            )
            more = f" (+{len(diffs) - 2} more)" if len(diffs) > 2 else ""
            raise CheckpointError(
                f"checkpoint {path} does not fit this {net} network ({why}): {'; '.join(diffs[:2])}{more}"
            )


def _json_cfg(cfg: dict) -> dict:
    from hybridmimic_rl.rl.overrides import to_plain

    return to_plain(cfg)
