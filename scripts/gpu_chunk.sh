#!/usr/bin/env bash
# One training chunk on the GPU device machine (docs/RESULTS.md, "How a run is cut into chunks").
#
#   TASK=T1-Walk-Hybrid RUN=walk_hybrid WALL=480 OUT=$OUT [RESUME=runs/walk_hybrid/latest.pt] \
#     bash scripts/gpu_chunk.sh [key=value ...]
#
# Runs ``train.py task=$TASK`` for WALL seconds of wall time, then stops it with SIGINT (the runner
# saves a checkpoint of the last completed iteration) and writes under $OUT:
#   ckpt.pt.part.aa, .ab, ...   the last checkpoint, split in 15 MiB parts (a file coming back from
#                               the device is at most 16 MiB; a Table IV checkpoint with its Adam
#                               state is about 28 MB)
#   events.tfevents             the run's TensorBoard events (every scalar the runner logs)
#   train.log                   the run's output
#   chunk.json                  task, run, wall budget, card, start/end time, train.py's exit code,
#                               the checkpoint's name, size and sha256, the resumed checkpoint's sha256
# Resume: a checkpoint carried in (RESUME=path/to/model_N.pt, or runs/<run>/latest.pt written by
# ``python -m hybridmimic_rl.rl.chunks join``) continues the same iteration counter, optimiser,
# normaliser and adaptive learning rate. Extra ``key=value`` arguments go to train.py; the chunk's
# own defaults (max_iterations=100000 save_interval=100000) apply only to keys not given there.
# WALL counts from train.py's start, so it includes the env build (Warp kernel compilation on a
# fresh machine: 75-145 s); a SIGINT before training starts leaves no checkpoint (exit 1).
#
# Staging (the two calls of ../shared/device/README.md) must have happened on this machine:
# exits 3 with "restage" when /tmp/site/.staged is missing. Knobs for other machines (the CPU
# tests run this script): SKIP_STAGE_CHECK=1 (no /tmp/site), PYTHON (default python3),
# CHUNK_TMP (train.py's log root, default /tmp/hm_chunk_$RUN; emptied first).
set -uo pipefail
: "${TASK:?TASK=<task id>}" "${OUT:?OUT=<output folder>}"
RUN=${RUN:-chunk}
WALL=${WALL:-480}
PYTHON=${PYTHON:-python3}
if [ "${SKIP_STAGE_CHECK:-0}" = 1 ]; then
  export PYTHONPATH=$PWD${PYTHONPATH:+:$PYTHONPATH}
else
  test -f /tmp/site/.staged || { echo "restage"; exit 3; }
  export PYTHONPATH=/tmp/site:$PWD
fi
export PYTHONUNBUFFERED=1 NCCL_NVLS_ENABLE=0
if [ -n "${RESUME:-}" ] && [ ! -f "$RESUME" ]; then echo "[chunk] error: RESUME=$RESUME is not a file"; exit 2; fi
mkdir -p "$OUT"
root=${CHUNK_TMP:-/tmp/hm_chunk_$RUN}
rm -rf "$root"
args=("task=$TASK" "log_root=$root" "run_name=$RUN")
for kv in max_iterations=100000 save_interval=100000; do  # defaults only where the caller gave none
  given=0
  for a in "$@"; do [ "${a%%=*}" = "${kv%%=*}" ] && given=1; done
  [ "$given" = 1 ] || args+=("$kv")
done
[ -n "${RESUME:-}" ] && args+=("resume=$RESUME")
card=$(nvidia-smi --query-gpu=name --format=csv,noheader 2>/dev/null | head -1)
start=$(date -u +%Y-%m-%dT%H:%M:%SZ)
echo "[chunk] $TASK run $RUN, wall budget ${WALL}s on ${card:-no GPU}${RESUME:+, resume $RESUME}"
# timeout: SIGINT after WALL s (the runner saves and returns), SIGKILL 90 s later if it hangs.
timeout -s INT -k 90 "$WALL" "$PYTHON" train.py "${args[@]}" "$@" 2>&1 | tee "$OUT/train.log"
rc=${PIPESTATUS[0]}
end=$(date -u +%Y-%m-%dT%H:%M:%SZ)
ckpt=$(ls -t "$root"/*/*/model_*.pt 2>/dev/null | head -1)
events=$(ls -t "$root"/*/*/events.out.tfevents.* 2>/dev/null | head -1)
rm -f "$OUT"/ckpt.pt.part.*
if [ -n "$ckpt" ]; then split -b 15M "$ckpt" "$OUT/ckpt.pt.part."; fi
if [ -n "$events" ]; then cp "$events" "$OUT/events.tfevents"; fi
# chunk.json: values go through the environment, not into the Python source (quotes, spaces).
C_TASK=$TASK C_RUN=$RUN C_WALL=$WALL C_CARD=$card C_START=$start C_END=$end C_RC=$rc C_CKPT=${ckpt:-} \
C_RESUME=${RESUME:-} "$PYTHON" - "$OUT/chunk.json" "$@" <<'EOF'
import hashlib, json, os, sys

def sha256(path):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()

e = os.environ
ckpt, resume = e["C_CKPT"], e["C_RESUME"]
json.dump({"task": e["C_TASK"], "run": e["C_RUN"], "wall_budget_s": float(e["C_WALL"]),
           "card": e["C_CARD"] or None, "start_utc": e["C_START"], "end_utc": e["C_END"],
           "train_rc": int(e["C_RC"]), "checkpoint": os.path.basename(ckpt) if ckpt else None,
           "checkpoint_bytes": os.path.getsize(ckpt) if ckpt else None,
           "checkpoint_sha256": sha256(ckpt) if ckpt else None, "part_bytes": 15 * 1024 * 1024,
           "resume": resume, "resume_sha256": sha256(resume) if resume else None,
           "extra_args": sys.argv[2:]}, open(sys.argv[1], "w"), indent=1)
EOF
echo "[chunk] train.py exit $rc (124: stopped at the wall budget); checkpoint ${ckpt:-none}; events ${events:-none}"
[ -n "$ckpt" ] || exit 1
