#!/usr/bin/env bash
# One training chunk on the GPU device machine (docs/RESULTS.md, "How a run is cut into chunks").
#
#   TASK=T1-Walk-Hybrid RUN=walk_hybrid WALL=480 OUT=$OUT bash scripts/gpu_chunk.sh [key=value ...]
#
# Runs ``train.py task=$TASK`` for WALL seconds of wall time, then stops it with SIGINT (the runner
# saves a checkpoint of the last completed iteration) and writes under $OUT:
#   ckpt.pt.part.aa, .ab, ...   the last checkpoint, split in 15 MiB parts (a file coming back from
#                               the device is at most 16 MiB; a Table IV checkpoint with its Adam
#                               state is about 28 MB)
#   events.tfevents             the run's TensorBoard events (every scalar the runner logs)
#   train.log                   the run's output
#   chunk.json                  task, run, wall budget, card, start/end time, the checkpoint's name
# Resume: a checkpoint carried in (RESUME=path/to/model_N.pt, or the joined parts of the last
# chunk, see ``python -m hybridmimic_rl.rl.chunks``) continues the same iteration counter,
# optimiser, normaliser and adaptive learning rate. Extra ``key=value`` arguments go to train.py.
# Staging (the two calls of ../shared/device/README.md) must have happened on this machine:
# exits 3 with "restage" when /tmp/site/.staged is missing.
set -uo pipefail
: "${TASK:?TASK=<task id>}" "${OUT:?OUT=<output folder>}"
RUN=${RUN:-chunk}
WALL=${WALL:-480}
test -f /tmp/site/.staged || { echo "restage"; exit 3; }
export PYTHONPATH=/tmp/site:$PWD PYTHONUNBUFFERED=1 NCCL_NVLS_ENABLE=0
root=/tmp/hm_chunk_$RUN
rm -rf "$root"
resume=()
[ -n "${RESUME:-}" ] && resume=("resume=$RESUME")
card=$(nvidia-smi --query-gpu=name --format=csv,noheader 2>/dev/null | head -1)
start=$(date -u +%Y-%m-%dT%H:%M:%SZ)
echo "[chunk] $TASK run $RUN, wall budget ${WALL}s on ${card:-no GPU}${RESUME:+, resume $RESUME}"
# timeout: SIGINT after WALL s (the runner saves and returns), SIGKILL 90 s later if it hangs.
timeout -s INT -k 90 "$WALL" python3 train.py "task=$TASK" "log_root=$root" "run_name=$RUN" \
  save_interval=100000 max_iterations=100000 "${resume[@]}" "$@" 2>&1 | tee "$OUT/train.log"
rc=${PIPESTATUS[0]}
end=$(date -u +%Y-%m-%dT%H:%M:%SZ)
ckpt=$(ls -t "$root"/*/*/model_*.pt 2>/dev/null | head -1)
events=$(ls -t "$root"/*/*/events.out.tfevents.* 2>/dev/null | head -1)
if [ -n "$ckpt" ]; then split -b 15M "$ckpt" "$OUT/ckpt.pt.part."; fi
if [ -n "$events" ]; then cp "$events" "$OUT/events.tfevents"; fi
python3 - "$OUT/chunk.json" "$@" <<EOF
import json, sys
json.dump({"task": "$TASK", "run": "$RUN", "wall_budget_s": $WALL, "card": "$card",
           "start_utc": "$start", "end_utc": "$end", "train_rc": $rc,
           "checkpoint": "$(basename "${ckpt:-none}")", "resume": "${RESUME:-}",
           "extra_args": sys.argv[2:]}, open(sys.argv[1], "w"), indent=1)
EOF
echo "[chunk] train.py exit $rc; checkpoint ${ckpt:-none}; events ${events:-none}"
[ -n "$ckpt" ] || exit 1
