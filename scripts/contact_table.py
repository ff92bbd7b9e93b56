"""Print the contact-schedule comparison, synthetic vs mocap per motion (docs/MOTIONS.md).

    python scripts/contact_table.py

For each of the paper's motions: the built-in (synthesised) clip and the library's mocap clips
that stand for it (``MocapSource.motion``: ``walk_to_squat_cmu`` stands for ``walk_to_kneel``),
with the statistics of :mod:`hybridmimic_rl.motion.contact_stats` (the labels HybridMimic+FCS
would follow).
"""

from __future__ import annotations

import sys

from hybridmimic_rl.motion.contact_stats import TABLE_HEAD, clip_contact_stats, stats_row
from hybridmimic_rl.motion.library import BUILTIN_MOTIONS, load_motion, mocap_motions
from hybridmimic_rl.motion.mocap_sources import SOURCES

PAPER = [m for m in BUILTIN_MOTIONS if m != "arm_wave"]


def main() -> int:
    mocap = set(mocap_motions())
    head, sep = TABLE_HEAD.split("\n")
    print(head.replace("| clip |", "| motion | clip |") + "\n" + sep + "---|")
    for motion in PAPER:
        names = [motion] + [src.name for src in SOURCES if src.motion == motion and src.name in mocap]
        for name in names:
            kind = "synthetic" if name == motion else "mocap"
            row = stats_row(f"`{name}` ({kind})", clip_contact_stats(load_motion(name, fps_out=None)))
            print(f"| {motion} " + row)
        if len(names) == 1:
            print(f"| {motion} | (no mocap clip) | | | | | | |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
