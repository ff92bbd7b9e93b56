"""Build Warp's CUDA kernel cache for the training tasks on this CPU machine, to carry to the GPU.

A fresh device machine spends about 100 s of its session's 30 device minutes compiling the Warp
kernels of the training step (docs/PERF.md, "Compile time"; session 9's H100: 103 s over 46
modules). Warp finds a compiled module in its kernel cache by a content hash that does not depend
on the device, only on the kernels and the options (block_dim among them), so the cache can be
built here, with Warp's NVRTC, and copied into ``~/.cache/warp/<version>/`` there: the modules
then load "(cached)".

How: build each ``--tasks`` env on Warp's CPU device (``backend=warp``, a few worlds, the Warp
controller kernel forced on for the HybridMimic variants, as on the GPU), step it, and record
every module launched and the CUDA block size it was launched with (``wp.launch`` /
``wp.launch_tiled``'s ``block_dim``, else the module's default; the CPU itself runs with block
size 1). Each (module, block size) is then compiled for ``--arch`` (sm_90: H100 and H200) as a
CUBIN into ``--out/<module id>/``, the layout of Warp's kernel cache.

    python scripts/warp_aot_cache.py --out .warpcache --clean              # ~3 min on 2 cores
    python scripts/warp_aot_cache.py --out .warpcache --check-against train.log
    # device call, carry [".warpcache"]:
    mkdir -p ~/.cache/warp/1.19.0 && cp -r .warpcache/wp_* ~/.cache/warp/1.19.0/ && ...

``--check-against LOG`` compares the module ids with the ``Module <name> <hash> load on device
'cuda:0'`` lines of a device log (a train.py log from a fresh machine) and lists any module that
the device loaded and this cache lacks. The cache must come from the same Warp version as the
device's (the carried wheel) and the same code: a changed kernel gets a new hash and compiles
there as before (nothing breaks; the time is just not saved).
"""

from __future__ import annotations

import argparse
import re
import shutil
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

# The Table V tasks (all four variants) give the same 60 module ids as these (docs/PERF.md)
DEFAULT_TASKS = ("T1-Walk-Hybrid", "T1-Walk-BeyondMimic")
LOAD_LINE = re.compile(r"Module (\S+) ([0-9a-f]{7}) load on device 'cuda:\d+'")


def record_launches():
    """Wrap ``wp.launch`` / ``wp.launch_tiled`` to record (module, CUDA block size) pairs."""
    import warp as wp

    seen: dict[tuple[str, int], object] = {}
    launch, launch_tiled = wp.launch, wp.launch_tiled

    def _note(kernel, block_dim) -> None:
        module = kernel.module
        bd = int(block_dim) if block_dim else int(module.options["block_dim"])
        seen.setdefault((module.name, bd), module)

    def wrapped_launch(kernel, *args, **kwargs):
        _note(kernel, kwargs.get("block_dim"))
        return launch(kernel, *args, **kwargs)

    def wrapped_launch_tiled(kernel, *args, **kwargs):
        _note(kernel, kwargs.get("block_dim"))
        return launch_tiled(kernel, *args, **kwargs)

    wp.launch, wp.launch_tiled = wrapped_launch, wrapped_launch_tiled
    return seen


def step_task(task_id: str, num_envs: int, steps: int) -> None:
    """Build ``task_id``'s training env on Warp's CPU device and step it with zero actions."""
    import torch

    import tasks
    from hybridmimic_rl.envs.mimic_env import MimicEnv

    env_cfg, _ = tasks.get_cfgs(task_id)
    env_cfg.num_envs, env_cfg.backend, env_cfg.device = num_envs, "warp", "cpu"
    if env_cfg.variant != "beyondmimic":
        env_cfg.controller.kernel = "warp"  # the GPU's default ("auto" is torch on the CPU)
    env = MimicEnv(env_cfg)
    actions = torch.zeros(env.num_envs, env.num_actions)
    for _ in range(steps):
        env.step(actions)


def compile_for_cuda(seen: dict, arch: int, out: Path) -> list[dict]:
    """CUBIN of every recorded (module, block size) for ``arch`` under ``out/<module id>/``."""
    import warp as wp

    rows = []
    for (name, bd), module in sorted(seen.items()):
        ident = module.get_module_identifier(block_dim=bd)
        options = module.resolve_options(wp.config, block_dim=bd)
        t0 = time.perf_counter()
        compiled = module._compile(None, out / ident, None, output_arch=arch, use_ptx=False, options=options)
        rows.append({"module": name, "block_dim": bd, "id": ident, "compiled": compiled,
                     "s": time.perf_counter() - t0})  # fmt: skip
        print(f"[aot] {ident} (block_dim {bd}): {'compiled' if compiled else 'present'} "
              f"in {rows[-1]['s']:.1f} s", flush=True)  # fmt: skip
    return rows


def check_against(log: Path, out: Path) -> int:
    """Modules the device log loaded that ``out`` lacks (printed); returns their count."""
    loaded = sorted(set(LOAD_LINE.findall(log.read_text(errors="replace"))))
    if not loaded:
        raise SystemExit(f"warp_aot_cache: {log}: no \"Module <name> <hash> load on device 'cuda:N'\" lines")
    missing = [f"wp_{n}_{h}" for n, h in loaded if not (out / f"wp_{n}_{h}").is_dir()]
    print(f"[aot] {log}: the device loaded {len(loaded)} modules; {len(loaded) - len(missing)} are in {out}")
    for m in missing:
        print(f"[aot]   missing: {m}")
    return len(missing)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--tasks", nargs="+", default=list(DEFAULT_TASKS), help="training task ids")
    p.add_argument("--arch", type=int, default=90, help="CUDA compute capability (90: H100 / H200)")
    p.add_argument("--out", type=Path, default=Path(".warpcache"), help="cache folder to carry")
    p.add_argument("--num-envs", type=int, default=2)
    p.add_argument("--steps", type=int, default=3, help="env steps per task (all kernels launch in 1)")
    p.add_argument("--check-against", type=Path, nargs="*", default=[], help="device logs to compare")
    p.add_argument("--clean", action="store_true", help="empty --out first")
    a = p.parse_args(argv)
    for log in a.check_against:
        if not log.is_file():
            p.error(f"--check-against {log}: no such file")
    import warp as wp

    wp.config.quiet = True
    wp.init()
    if a.clean and a.out.exists():
        shutil.rmtree(a.out)
    a.out.mkdir(parents=True, exist_ok=True)
    seen = record_launches()
    t0 = time.perf_counter()
    for task in a.tasks:
        step_task(task, a.num_envs, a.steps)
        print(f"[aot] {task}: {len(seen)} (module, block size) pairs so far", flush=True)
    rows = compile_for_cuda(seen, a.arch, a.out)
    size = sum(f.stat().st_size for f in a.out.rglob("*") if f.is_file())
    print(f"[aot] {len(rows)} modules for sm_{a.arch} in {a.out} ({size / 2**20:.1f} MiB), "
          f"{time.perf_counter() - t0:.0f} s, warp {wp.__version__}")  # fmt: skip
    missing = sum(check_against(log, a.out) for log in a.check_against)
    return 1 if missing else 0


if __name__ == "__main__":
    sys.exit(main())
