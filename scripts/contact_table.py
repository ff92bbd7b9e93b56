"""Print the contact-schedule comparison, synthetic vs mocap per motion (docs/MOTIONS.md).

    python scripts/contact_table.py

For each of the paper's motions: the built-in (synthesised) clip and, where the library has
one, its mocap clip (``<motion>_cmu``), with the statistics of
:mod:`hybridmimic_rl.motion.contact_stats` (the labels HybridMimic+FCS would follow).
"""

from __future__ import annotations

import sys

from hybridmimic_rl.motion.contact_stats import TABLE_HEAD, clip_contact_stats, stats_row
from hybridmimic_rl.motion.library import BUILTIN_MOTIONS, load_motion, mocap_motions

PAPER = [m for m in BUILTIN_MOTIONS if m != "arm_wave"]


def main() -> int:
    mocap = set(mocap_motions())
    head, sep = TABLE_HEAD.split("\n")
    print(head.replace("| clip |", "| motion | clip |") + "\n" + sep + "---|")
    for motion in PAPER:
        for name in (motion, f"{motion}_cmu"):
            if name == motion or name in mocap:
                kind = "synthetic" if name == motion else "mocap"
                row = stats_row(f"`{name}` ({kind})", clip_contact_stats(load_motion(name, fps_out=None)))
                print(f"| {motion} " + row)
            else:
                print(f"| {motion} | `{name}` (mocap) | no clip | | | | | |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
