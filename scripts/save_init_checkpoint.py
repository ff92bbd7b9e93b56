"""Save the untrained checkpoint ``train.py`` starts from (``model_0.pt``: the seeded initial actor
and critic, identity observation normalisers) without running an iteration: ``train.py``'s own
command line, with the runner's ``learn`` replaced by one save.

    python scripts/save_init_checkpoint.py task=T1-Jump-Hybrid num_envs=64 backend=mjc device=cpu \
        max_iterations=1 seed=1 env.actions.xdot_base=zero log_root=/tmp/xd/init run_name=s1
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main(argv: list[str]) -> int:
    import hybridmimic_rl.rl.runner as runner
    from hybridmimic_rl.rl.train_cli import main as train_main

    def learn(self, num_learning_iterations: int, init_at_random_ep_len: bool = False) -> str:
        self.save_numbered()
        return "done"

    runner.HybridRunner.learn = learn
    return train_main(argv)


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
