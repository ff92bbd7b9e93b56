"""Quality gates for reference clips (built-in synthesised, retargeted and imported).

Every gate works on ``qpos (T, nq)`` (root position, wxyz root quaternion, 23 hinges), the clip
rate, the per-foot contact labels ``(T, 2)`` and, for a retargeted clip, its contact schedule;
kinematics are MuJoCo C (``mj_kinematics``, ``mj_comPos``) on ``robots/t1/t1.xml`` (:mod:`.kin`).

Gates
-----
* ``joint_limits``: every hinge inside its MJCF range (tolerance 1e-6 rad) (:mod:`.gates`).
* ``floor_penetration``: lowest point of every robot collision geom at most 5 mm below ``z = 0``.
* ``stance_slip``: for each contiguous labelled contact of each foot and each bottom corner of the
  foot box, the largest horizontal distance of that corner, over the frames where it touches the
  floor (``z < SLIP_TOUCH``), from where it first touched is below 2 cm.
* ``glitch``: no root position, root rotation or sole site jumps within one frame (:mod:`.glitches`).
* ``foot_skate`` / ``foot_hover``: a stance foot moves slower than 3 cm/s and its lowest point is
  within 5 mm of the floor (:mod:`.stance`).
* ``contact_schedule`` (clips with a stored schedule): no frame has both feet labelled off outside
  the schedule's flights.
* ``flight_gravity`` / ``flight_spread`` (clips with a flight): the CoM falls at ``-g``, judged on
  every frame of every flight (median and the worst frame, :mod:`.flight`).
* ``zmp``: the cart-table ZMP of the FK CoM (``c_ddot`` smoothed by ``SMOOTH_KERNEL``) inside the
  support polygon by 5 mm on every judged frame (:func:`.gates.zmp_frames`: a foot labelled in
  contact, the vertical force at least 25 % of the weight, not within two frames of a frame
  without that or of the clip's first or last frame); a support without area (a foot on its toe
  edge) counts minus the distance to it. ``vertical_force``: the floor only pushes, the total
  vertical contact force ``m (g + c_z_ddot)`` of the FK CoM (unsmoothed central second
  difference) is at least ``-FORCE_TOL`` (0.05) of the weight on every frame but the first and
  last, flights and their edges included (:func:`.gates.gate_vertical_force`). ``joint_speed``:
  every hinge speed within ``VELOCITY_LIMIT``. Built-in clips, and in the library report every
  other clip too (:func:`.run.clip_gates` with ``dynamic=True``); the retargeter and importer
  write a clip on the gates without them.
* ``duration``: built-in clips; ``contacts_alternate`` where ``run_gates(alternate=True)`` (:mod:`.gates`).

``python -m hybridmimic_rl.motion.quality data/motions`` prints the library's gate report
(:mod:`.report`).
"""

from .flight import (
    FLIGHT_FRAME_TOL,
    FLIGHT_MEDIAN_TOL,
    Flight,
    flight_acceleration,
    flight_gates,
    flight_mask,
    flights,
)
from .gates import (
    FORCE_TOL,
    JOINT_TOL,
    PENETRATION_MAX,
    SLIP_MAX,
    SMOOTH_KERNEL,
    ZMP_MARGIN,
    gate_alternate,
    gate_duration,
    gate_floor,
    gate_joint_limits,
    gate_joint_speed,
    gate_slip,
    gate_vertical_force,
    gate_zmp,
    joint_limit_margin,
    signed_distance_inside,
    smoothed_acc,
    support_points,
    swing_sequence,
    vertical_force,
    zmp_frames,
    zmp_trajectory,
)
from .glitches import clip_glitches, gate_glitch, glitch_frames
from .kin import (
    SLIP_TOUCH,
    TOUCH_Z,
    GateResult,
    Kinematics,
    clip_qpos,
    com_z_acc,
    kinematics,
    runs_to_mask,
    stance_intervals,
)
from .run import clip_gates, run_gates
from .stance import (
    HOVER_MAX,
    SKATE_MAX,
    gate_hover,
    gate_schedule,
    gate_skate,
    schedule_masks,
    schedule_meta,
    skate_speeds,
)

__all__ = [
    "FLIGHT_FRAME_TOL", "FLIGHT_MEDIAN_TOL", "Flight", "flight_acceleration", "flight_gates", "flight_mask",
    "flights", "FORCE_TOL", "JOINT_TOL", "PENETRATION_MAX", "SLIP_MAX", "SMOOTH_KERNEL", "ZMP_MARGIN",
    "gate_alternate", "gate_duration", "gate_floor", "gate_joint_limits", "gate_joint_speed", "gate_slip",
    "gate_vertical_force", "gate_zmp", "joint_limit_margin", "signed_distance_inside", "smoothed_acc",
    "support_points", "swing_sequence", "vertical_force", "zmp_frames", "zmp_trajectory", "clip_glitches",
    "gate_glitch", "glitch_frames", "SLIP_TOUCH", "TOUCH_Z", "GateResult", "Kinematics", "clip_qpos",
    "com_z_acc", "kinematics", "runs_to_mask", "stance_intervals", "clip_gates", "run_gates", "HOVER_MAX",
    "SKATE_MAX", "gate_hover", "gate_schedule", "gate_skate", "schedule_masks", "schedule_meta",
    "skate_speeds",
]
