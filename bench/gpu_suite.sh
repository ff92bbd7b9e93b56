#!/usr/bin/env bash
# All GPU measurements in one device call (see docs/PERF.md): physics, controller, env
# throughput + PPO. Each step has its own time limit so that one failure does not eat the call.
#   OUT=/some/dir bash bench/gpu_suite.sh      (on the device machine, after staging; ~10 min)
set -u
OUT=${OUT:-/tmp/hm_out}; mkdir -p "$OUT"
export PYTHONUNBUFFERED=1 NCCL_NVLS_ENABLE=0
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader | tee "$OUT/gpu.txt"
date -u +%Y-%m-%dT%H:%MZ >> "$OUT/gpu.txt"
run() { local t=$1 name=$2; shift 2; echo "=== $name ($(date -u +%T))"; timeout "$t" "$@" 2>&1 | tee "$OUT/$name.log" | grep -v "^Warp\|^Module" | tail -40; }
run 170 physics python3 bench/physics.py --backend warp --device cuda --nworld 4096 8192 16384 --steps 20 --warmup 3 --out "$OUT/physics.json"
run 100 check_cuda python3 bench/check_cuda.py --num-envs 256 --steps 50
run 90 controller python3 bench/controller.py --device cuda --sizes 4096 8192 16384 --iters 30 --block-dims 256 64 32 --out "$OUT/controller.json"
run 60 profile python3 bench/profile_step.py --device cuda --num-envs 8192
run 150 throughput python3 bench/throughput.py --device cuda --num-envs 4096 8192 16384 --iters 2 --steps 50 --out "$OUT/throughput.json"
echo "=== done ($(date -u +%T))"
