"""Play a trained policy, log it to rerun: ``python play.py --checkpoint PATH [--out x.rrd | --serve]``."""

import sys

if __name__ == "__main__":
    from hybridmimic_rl.rl.play_cli import main

    sys.exit(main())
