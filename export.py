"""Export a checkpoint to ONNX + deploy metadata: ``python export.py --checkpoint PATH [--out DIR]``.

A bad checkpoint (missing, truncated, foreign, weights that do not match its metadata) is one line
on stderr, exit code 2, and no output folder is made.
"""

import sys

if __name__ == "__main__":
    from hybridmimic_rl.motion.cli import OneLineParser

    p = OneLineParser(prog="export.py", description=__doc__.split("\n")[0])
    p.add_argument("--checkpoint", required=True)
    p.add_argument("--out", default=None, help="output folder (default: <checkpoint dir>/exported)")
    a = p.parse_args()
    from hybridmimic_rl.rl.checkpoint import CheckpointError
    from hybridmimic_rl.rl.export import export_checkpoint
    from hybridmimic_rl.rl.preflight import fail

    try:
        onnx_path, meta_path = export_checkpoint(a.checkpoint, a.out)
    except CheckpointError as e:
        sys.exit(fail("export.py", e))
    print(f"exported {onnx_path}\n         {meta_path}")
