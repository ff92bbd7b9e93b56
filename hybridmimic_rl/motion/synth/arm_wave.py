"""``arm_wave``: a standing clip for the CPU training profile (not one of the paper's motions).

The robot stands in its home pose (``robots/t1/constants.DEFAULT_QPOS``, both feet flat) while the
arms swing in anti-phase (shoulder pitch ±0.7 rad) and the elbows bend to 1 rad at 0.4 Hz, easing
in over the first second (the waist stays still: on the T1 it carries the legs, so turning it with
the trunk fixed would slide the feet). The feet never move and the CoM stays over
the support polygon, so replaying the reference joint targets open loop is stable: there is a
large, balance-free improvement over holding the home pose (the hands leave their reference by
more than the 0.25 m end-effector termination) that PPO finds with CPU-sized batches
(docs/USAGE.md, "CPU profile"). Joint space only: no IK, no footstep plan.
"""

from __future__ import annotations

import numpy as np

from robots.t1 import constants as C

FPS = 50.0
DURATION_S = 6.0
FREQ_HZ = 0.4
SHOULDER_PITCH = 0.7  # rad, amplitude (anti-phase left / right)
ELBOW_PITCH = 1.0  # rad, peak bend


def arm_wave(
    fps: float = FPS, duration_s: float = DURATION_S
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """``(root_pos (T, 3), root_quat_wxyz (T, 4), joint_pos (T, 23), fps)`` of the clip."""
    t = np.arange(int(round(duration_s * fps)) + 1) / fps
    ease = np.clip(t, 0.0, 1.0)  # amplitude ramps in over 1 s
    phase = 2.0 * np.pi * FREQ_HZ * t
    q = np.tile(C.DEFAULT_JOINT_POS, (len(t), 1))
    j = {n: i for i, n in enumerate(C.JOINT_NAMES)}
    swing = np.sin(phase) * ease
    bend = 0.5 * (1.0 - np.cos(phase)) * ease
    for side, sign in (("Left", 1.0), ("Right", -1.0)):
        q[:, j[f"{side}_Shoulder_Pitch"]] += -SHOULDER_PITCH * sign * swing
        q[:, j[f"{side}_Elbow_Pitch"]] -= ELBOW_PITCH * bend
    root_pos = np.tile(C.DEFAULT_QPOS[:3], (len(t), 1))
    root_quat = np.tile(C.DEFAULT_QPOS[3:7], (len(t), 1))
    return root_pos, root_quat, q, fps
