#!/usr/bin/env bash
# Creates .venv and installs the project (CPU build of torch first, so nothing pulls a CUDA torch).
#   scripts/setup.sh          runtime only
#   scripts/setup.sh --dev    plus pytest and ruff
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
[ -x .venv/bin/python ] || "$PY" -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q torch==2.13.0
extra=""
[ "${1:-}" = "--dev" ] && extra="[dev]"
.venv/bin/python -m pip install -q -e ".${extra}"
.venv/bin/python -c "import torch, mujoco, warp, rsl_rl; print('ready: torch', torch.__version__, 'mujoco', mujoco.__version__, 'warp', warp.__version__)"
