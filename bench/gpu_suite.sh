#!/usr/bin/env bash
# All GPU measurements in one device call (see docs/PERF.md): compile time (a fresh machine's
# first env, then again from Warp's kernel cache), physics, controller, env-step breakdown and
# profile, env throughput + PPO. Each section has its own time limit so that one
# failure does not eat the call. SECTIONS picks a subset and order (default: all, in this order);
# T_<SECTION> overrides a section's time limit (s), TP_SIZES the throughput env counts, TP_EXTRA
# extra throughput.py arguments (e.g. --skip-train), CTRL_SIZES / CTRL_EXTRA the controller
# bench's sizes and extra arguments (e.g. --no-compile), BD_STEPS the breakdown's timed steps,
# SOLVER_SETTINGS / SOLVER_EXTRA the solver-iteration bench's settings and extra arguments
# (e.g. --checkpoint models/T1-Walk-Hybrid.pt --episodes 512); compile_cold / compile_warm run one
# half of the compile section,
# TP_ITERS the timed PPO iterations, CHECK_STEPS the policy steps of check_cuda, PROFILE_EXTRA extra
# profile_step.py arguments (e.g. --graph).
#   OUT=/some/dir bash bench/gpu_suite.sh                       (on the device machine, after staging; ~10 min)
#   OUT=/some/dir SECTIONS="controller breakdown" bash bench/gpu_suite.sh
set -u
OUT=${OUT:-/tmp/hm_out}; mkdir -p "$OUT"
SECTIONS=${SECTIONS:-"physics check_cuda controller breakdown throughput"}
export PYTHONUNBUFFERED=1 NCCL_NVLS_ENABLE=0
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader | tee "$OUT/gpu.txt"
date -u +%Y-%m-%dT%H:%MZ >> "$OUT/gpu.txt"
run() { local t=$1 name=$2; shift 2; echo "=== $name ($(date -u +%T))"; timeout "$t" "$@" 2>&1 | tee "$OUT/$name.log" | grep -v "^Warp\|^Module\|limit reached\|To disable the print warning\|UserWarning\|originates\|warn_once\|^ *File \|^ *p = _param\|^$" | tail -60; }
for s in $SECTIONS; do
  case $s in
    compile) run ${T_COMPILE:-240} compile_cold python3 bench/compile_time.py --device cuda --out "$OUT/compile_cold.json"
             run ${T_COMPILE:-240} compile_warm python3 bench/compile_time.py --device cuda --out "$OUT/compile_warm.json" ;;
    compile_cold) run ${T_COMPILE:-240} compile_cold python3 bench/compile_time.py --device cuda --out "$OUT/compile_cold.json" ;;
    compile_warm) run ${T_COMPILE:-240} compile_warm python3 bench/compile_time.py --device cuda --out "$OUT/compile_warm.json" ;;
    solver) run ${T_SOLVER:-150} solver python3 bench/solver_iterations.py --device cuda --num-envs 8192 --settings ${SOLVER_SETTINGS:-10,20 30,60} ${SOLVER_EXTRA:-} --out "$OUT/solver_iterations.json" ;;
    physics) run ${T_PHYSICS:-150} physics python3 bench/physics.py --backend warp --device cuda --nworld 4096 8192 16384 --steps 20 --warmup 3 --out "$OUT/physics.json" ;;
    check_cuda) run ${T_CHECK:-90} check_cuda python3 bench/check_cuda.py --num-envs 256 --steps ${CHECK_STEPS:-50} ;;
    controller) run ${T_CONTROLLER:-90} controller python3 bench/controller.py --device cuda --sizes ${CTRL_SIZES:-4096 8192 16384} --iters 30 --block-dims ${BLOCK_DIMS:-64 256 32} ${CTRL_EXTRA:-} --out "$OUT/controller.json" ;;
    breakdown) run ${T_BREAKDOWN:-90} breakdown python3 bench/step_breakdown.py --device cuda --num-envs 8192 --steps ${BD_STEPS:-30} --out "$OUT/breakdown.json" ;;
    profile) run ${T_PROFILE:-60} profile python3 bench/profile_step.py --device cuda --num-envs 8192 ${PROFILE_EXTRA:-} ;;
    throughput) run ${T_THROUGHPUT:-170} throughput python3 bench/throughput.py --device cuda --num-envs ${TP_SIZES:-4096 8192 16384} --iters ${TP_ITERS:-3} --steps 50 ${TP_EXTRA:-} --out "$OUT/throughput.json" ;;
    *) echo "unknown section $s" ;;
  esac
done
echo "=== done ($(date -u +%T))"
