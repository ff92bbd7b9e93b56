"""Learning-curve PNGs of joined training runs (docs/RESULTS.md); see :mod:`hybridmimic_rl.eval.curves`.

    python scripts/plot_results.py runs/walk_hybrid runs/walk_beyondmimic --out docs/img/results/ \
        [--smooth 20] [--time-to "falls_per_1k_steps<2"] [--track docs/results/*.json]
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the checkout, without PYTHONPATH

from hybridmimic_rl.eval.curves import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
