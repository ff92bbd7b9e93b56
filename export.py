"""Export a checkpoint to ONNX + deploy metadata: ``python export.py --checkpoint PATH [--out DIR]``."""

import argparse
import sys

if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--checkpoint", required=True)
    p.add_argument("--out", default=None, help="output folder (default: <checkpoint dir>/exported)")
    a = p.parse_args()
    from hybridmimic_rl.rl.checkpoint import CheckpointError
    from hybridmimic_rl.rl.export import export_checkpoint

    try:
        onnx_path, meta_path = export_checkpoint(a.checkpoint, a.out)
    except CheckpointError as e:
        print(f"export.py: error: {e}")
        sys.exit(2)
    print(f"exported {onnx_path}\n         {meta_path}")
