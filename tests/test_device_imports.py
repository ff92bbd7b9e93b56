"""The GPU device machine's image lacks some of our dependencies (docs/RESULTS.md, "The device
calls"): it gets mujoco, mujoco-warp, warp, rsl-rl, tensordict and gymnasium as carried wheels, but
not the IK stack (mink), pytorch-kinematics or rerun. Training, the chunk tool, the tracking
evaluation and every GPU bench must run without those: each import path is checked in a fresh
interpreter where importing them raises, and train.py trains one tiny iteration there."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# pyproject dependencies that the device machine neither has nor is carried (with their own deps)
NOT_ON_DEVICE = ("mink", "qpsolvers", "daqp", "pytorch_kinematics", "arm_pytorch_utilities", "rerun")

BLOCKER = textwrap.dedent(
    f"""
    import sys
    class _Blocked:
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in {NOT_ON_DEVICE!r}:
                raise ImportError("not on the device machine: " + name)
    sys.meta_path.insert(0, _Blocked())
    """
)

GPU_PATH_MODULES = (
    "hybridmimic_rl.rl.train_cli",
    "hybridmimic_rl.rl.chunks",
    "hybridmimic_rl.eval.track",
    "hybridmimic_rl.sim.warp_backend",
    "hybridmimic_rl.envs.step_graph",
    "tasks",
    "bench.physics",
    "bench.check_cuda",
    "bench.controller",
    "bench.step_breakdown",
    "bench.profile_step",
    "bench.throughput",
    "bench.compile_time",
    "bench.solver_iterations",
    "bench.train_rate",
)


def _run(code: str, tmp_path: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", BLOCKER + textwrap.dedent(code)],
        cwd=ROOT, capture_output=True, text=True, timeout=300,
        env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin", "HOME": str(tmp_path)},
    )


def test_the_blocker_blocks(tmp_path):
    r = _run("import mink", tmp_path)
    assert r.returncode != 0 and "not on the device machine: mink" in r.stderr


def test_gpu_path_modules_import_without_the_ik_stack_kinematics_or_rerun(tmp_path):
    code = "import importlib\n" + "".join(f"importlib.import_module({m!r})\n" for m in GPU_PATH_MODULES)
    code += f"print(sorted(m for m in sys.modules if m.split('.')[0] in {NOT_ON_DEVICE!r}))\n"
    r = _run(code, tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    assert r.stdout.strip().splitlines()[-1] == "[]"


def test_train_py_trains_without_the_ik_stack_kinematics_or_rerun(tmp_path):
    code = f"""
    import runpy
    sys.argv = ["train.py", "task=T1-Walk-Hybrid", "device=cpu", "num_envs=2", "max_iterations=1",
                "num_steps_per_env=2", "log_root={tmp_path / 'runs'}"]
    try:
        runpy.run_path("train.py", run_name="__main__")
    except SystemExit as e:
        sys.exit(e.code)
    """
    r = _run(code, tmp_path)
    assert r.returncode == 0, (r.stdout[-2000:], r.stderr[-3000:])
    assert list((tmp_path / "runs").glob("*/*/model_1.pt")), r.stdout[-2000:]
