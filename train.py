"""Train a policy with rsl-rl: ``python train.py task=T1-Kick-Hybrid key=value ...``.

See ``hybridmimic_rl/rl/train_cli.py`` for the keys (``num_envs device backend max_iterations seed
run_name logger resume save_interval distributed``, ``env.<field>``, ``algorithm.<field>`` ...).
Data-parallel: ``torchrun --nproc_per_node=N train.py task=... distributed=true``.
"""

import os
import sys

os.environ.setdefault("NCCL_NVLS_ENABLE", "0")

if __name__ == "__main__":
    from hybridmimic_rl.rl.train_cli import main

    sys.exit(main(sys.argv[1:]))
