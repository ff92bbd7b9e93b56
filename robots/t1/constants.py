"""Booster T1 constants: joint order, limits, armature, PD gains, default pose, contact names.

Everything the rest of the stack needs to know about the robot lives here, next to the MJCF
(`t1.xml`).  Sources of the numbers are listed in ``docs/ROBOT.md``.

Conventions
-----------
* ``JOINT_NAMES`` is the MuJoCo order of the 23 hinges, which is also the actuator order and
  the dof order ``6 .. 28`` (the free joint owns dofs ``0 .. 5``).  ``B^dagger`` in the paper
  (eq. 7) therefore selects rows ``6:`` of a generalized-force vector.
* PD gains follow the BeyondMimic armature rule: ``K_P = a * w^2``, ``K_D = 2 * zeta * a * w``
  with natural frequency ``w = 2 pi 10 Hz`` and damping ratio ``zeta = 2``; the position action
  scale is ``0.25 * tau_limit / K_P``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

T1_DIR = Path(__file__).resolve().parent
T1_XML = T1_DIR / "t1.xml"

JOINT_NAMES: tuple[str, ...] = (
    "AAHead_yaw",
    "Head_pitch",
    "Left_Shoulder_Pitch",
    "Left_Shoulder_Roll",
    "Left_Elbow_Pitch",
    "Left_Elbow_Yaw",
    "Right_Shoulder_Pitch",
    "Right_Shoulder_Roll",
    "Right_Elbow_Pitch",
    "Right_Elbow_Yaw",
    "Waist",
    "Left_Hip_Pitch",
    "Left_Hip_Roll",
    "Left_Hip_Yaw",
    "Left_Knee_Pitch",
    "Left_Ankle_Pitch",
    "Left_Ankle_Roll",
    "Right_Hip_Pitch",
    "Right_Hip_Roll",
    "Right_Hip_Yaw",
    "Right_Knee_Pitch",
    "Right_Ankle_Pitch",
    "Right_Ankle_Roll",
)
NUM_JOINTS = len(JOINT_NAMES)  # n = 23
NUM_DOF = NUM_JOINTS + 6  # nv = 29
NUM_QPOS = NUM_JOINTS + 7  # nq = 30
ACTUATED_DOF = slice(6, NUM_DOF)  # rows selected by B^dagger

# Body names in MuJoCo body order (world excluded).
BODY_NAMES: tuple[str, ...] = (
    "Trunk",
    "H1",
    "H2",
    "AL1",
    "AL2",
    "AL3",
    "left_hand_link",
    "AR1",
    "AR2",
    "AR3",
    "right_hand_link",
    "Waist",
    "Hip_Pitch_Left",
    "Hip_Roll_Left",
    "Hip_Yaw_Left",
    "Shank_Left",
    "Ankle_Cross_Left",
    "left_foot_link",
    "Hip_Pitch_Right",
    "Hip_Roll_Right",
    "Hip_Yaw_Right",
    "Shank_Right",
    "Ankle_Cross_Right",
    "right_foot_link",
)

ANCHOR_BODY = "Trunk"  # base / anchor body of the tracking rewards
IMU_SITE = "imu"
# Contact set E = {left foot, right foot} (paper Sec. II-A).
FOOT_BODIES: tuple[str, str] = ("left_foot_link", "right_foot_link")
FOOT_GEOMS: tuple[str, str] = ("left_foot", "right_foot")
FOOT_SITES: tuple[str, str] = ("left_sole", "right_sole")  # sole centre = centroidal contact point
HAND_BODIES: tuple[str, str] = ("left_hand_link", "right_hand_link")
HAND_SITES: tuple[str, str] = ("left_hand", "right_hand")
END_EFFECTOR_BODIES: tuple[str, ...] = FOOT_BODIES + HAND_BODIES
# Bodies whose contact with the ground is "undesired" (Table II): every body except the feet.
UNDESIRED_CONTACT_BODIES: tuple[str, ...] = tuple(b for b in BODY_NAMES if b not in FOOT_BODIES)
FLOOR_GEOM = "floor"

_GROUP_OF_JOINT = {
    "AAHead_yaw": "head",
    "Head_pitch": "head",
    "Waist": "waist",
}
for _side in ("Left", "Right"):
    for _j in ("Shoulder_Pitch", "Shoulder_Roll", "Elbow_Pitch", "Elbow_Yaw"):
        _GROUP_OF_JOINT[f"{_side}_{_j}"] = "arm"
    _GROUP_OF_JOINT[f"{_side}_Hip_Pitch"] = "hip_pitch"
    _GROUP_OF_JOINT[f"{_side}_Hip_Roll"] = "hip_rollyaw"
    _GROUP_OF_JOINT[f"{_side}_Hip_Yaw"] = "hip_rollyaw"
    _GROUP_OF_JOINT[f"{_side}_Knee_Pitch"] = "knee"
    _GROUP_OF_JOINT[f"{_side}_Ankle_Pitch"] = "ankle_pitch"
    _GROUP_OF_JOINT[f"{_side}_Ankle_Roll"] = "ankle_roll"
JOINT_GROUP: tuple[str, ...] = tuple(_GROUP_OF_JOINT[j] for j in JOINT_NAMES)

# Torque limits (N m), as in the reference description's actuatorfrcrange.
_TORQUE = {
    "head": 7.0,
    "arm": 18.0,
    "waist": 30.0,
    "hip_pitch": 45.0,
    "hip_rollyaw": 30.0,
    "knee": 60.0,
    "ankle_pitch": 20.0,
    "ankle_roll": 15.0,
}
# Joint speed limits (rad/s, Booster URDF). The head's is not published; the arm value is used.
_SPEED = {
    "head": 18.0,
    "arm": 18.0,
    "waist": 7.1,
    "hip_pitch": 15.2,
    "hip_rollyaw": 7.1,
    "knee": 14.7,
    "ankle_pitch": 12.9,
    "ankle_roll": 12.9,
}
# Reflected rotor inertia (kg m^2), Booster's Isaac Lab actuator data. Ankles are driven by two
# 4315 motors through a parallel linkage (2 x 0.0340). The head motor is not published; the
# arm's 4310 value is used.
_ARMATURE = {
    "head": 0.0283,
    "arm": 0.0283,
    "waist": 0.0478,
    "hip_pitch": 0.0524,
    "hip_rollyaw": 0.0478,
    "knee": 0.0636,
    "ankle_pitch": 0.068,
    "ankle_roll": 0.068,
}

TORQUE_LIMIT = np.array([_TORQUE[g] for g in JOINT_GROUP], dtype=np.float64)
VELOCITY_LIMIT = np.array([_SPEED[g] for g in JOINT_GROUP], dtype=np.float64)
ARMATURE = np.array([_ARMATURE[g] for g in JOINT_GROUP], dtype=np.float64)
JOINT_FRICTION = 0.1  # frictionloss (N m) on every hinge

NATURAL_FREQ = 2.0 * math.pi * 10.0  # rad/s
DAMPING_RATIO = 2.0
KP_BEYONDMIMIC = ARMATURE * NATURAL_FREQ**2
KD_BEYONDMIMIC = 2.0 * DAMPING_RATIO * ARMATURE * NATURAL_FREQ
ACTION_SCALE_BEYONDMIMIC = 0.25 * TORQUE_LIMIT / KP_BEYONDMIMIC
KP_SCALE_HYBRID = 0.75  # paper Sec. IV-A: HybridMimic uses 0.75 x BeyondMimic's stiffness
KP_HYBRID = KP_SCALE_HYBRID * KP_BEYONDMIMIC
KD_HYBRID = KD_BEYONDMIMIC.copy()

# Home pose (joint order above) and base height.
DEFAULT_JOINT_POS = np.zeros(NUM_JOINTS)
for _name, _val in {
    "Left_Shoulder_Roll": -1.4,
    "Left_Elbow_Yaw": -0.4,
    "Right_Shoulder_Roll": 1.4,
    "Right_Elbow_Yaw": 0.4,
    "Left_Hip_Pitch": -0.2,
    "Left_Knee_Pitch": 0.4,
    "Left_Ankle_Pitch": -0.2,
    "Right_Hip_Pitch": -0.2,
    "Right_Knee_Pitch": 0.4,
    "Right_Ankle_Pitch": -0.2,
}.items():
    DEFAULT_JOINT_POS[JOINT_NAMES.index(_name)] = _val
DEFAULT_BASE_HEIGHT = 0.665
DEFAULT_QPOS = np.concatenate([[0.0, 0.0, DEFAULT_BASE_HEIGHT, 1.0, 0.0, 0.0, 0.0], DEFAULT_JOINT_POS])

TOTAL_MASS = 31.614  # kg, sum of link masses (checked by tests/test_robot.py)
GRAVITY = 9.81
PHYSICS_DT = 0.002  # 500 Hz
POLICY_DT = 0.02  # 50 Hz
DECIMATION = 10
