"""Builders of ``run_circle`` (running with flight phases on a circle) and ``walk_to_kneel``."""

from __future__ import annotations

import numpy as np

from hybridmimic_rl.motion.ik import FrameSpec, IKConfig, WholeBodyIK
from hybridmimic_rl.motion.synth.clips import WALK_DROP
from hybridmimic_rl.motion.synth.com import GRAVITY, HeightProfile, zmp_preview_batch
from hybridmimic_rl.motion.synth.common import (
    FPS,
    arm_swing_posture,
    preview_com,
    progress_steps,
    standing,
    time_grid,
    zmp_reference,
)
from hybridmimic_rl.motion.synth.plan import FLOOR_GEOMS, SynthPlan, yaw_pitch_quat
from hybridmimic_rl.motion.synth.swing import LEFT, RIGHT, FootPose, Swing, foot_tracks, min_jerk
from robots.t1.constants import DEFAULT_QPOS

RUN_RADIUS = 1.0  # m, counter-clockwise circle, centre on the robot's left
RUN_SPEED = 0.9  # m/s
RUN_DROP = 0.04  # running CoM height below standing
# (stance, flight) per step: walking steps (negative flight = double support) ramp into running
RAMP = [(0.45, -0.15), (0.38, -0.10), (0.32, -0.05), (0.28, 0.04), (0.26, 0.07)]
N_RUN = 12
RUN_STEP = (0.24, 0.10)
TAKEOFF_ACC = 0.5  # CoM z_ddot = -0.5 g at take-off: the contact force drops to half weight, then 0


def _speed_profile(t: np.ndarray, t0: float, t_full: float, t_slow: float, t_stop: float) -> np.ndarray:
    up = min_jerk((t - t0) / (t_full - t0))
    down = 1.0 - min_jerk((t - t_slow) / (t_stop - t_slow))
    return RUN_SPEED * up * down


def _circle(s: np.ndarray, offset: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Point at arc length ``s`` of the circle, moved ``offset`` to the left; heading."""
    psi = s / RUN_RADIUS
    r = RUN_RADIUS - offset
    return np.stack([r * np.sin(psi), RUN_RADIUS - r * np.cos(psi)], axis=-1), psi


def run_circle() -> SynthPlan:
    """Run counter-clockwise on a 1 m circle at 0.9 m/s with 0.1 s flights; 10 s.

    Steps ramp from walking (double support) into running (single support + flight) and back.
    Footholds sit on the circle at the arc length of mid-stance, 0.2 m apart across it; the CoM
    height is a quintic in stance joining the ballistic flights (accel ``-g`` at take-off and
    touch-down) and the CoM xy comes from the batch ZMP preview with ballistic flight phases.
    """
    st = standing()
    t = time_grid(10.0)
    schedule = RAMP + [RUN_STEP] * N_RUN + RAMP[::-1]
    # stance k: [td_k, lo_k]; stance 0 is the right foot's standing phase before the first swing
    td, lo = [0.0], []
    t_first_lift, first_swing = 1.0, 0.45
    td.append(t_first_lift + first_swing)  # left touches down
    lo.append(td[1] - schedule[0][1])  # right lifts after the double support
    for k, (ts, tf) in enumerate(schedule, start=1):
        lo.append(td[k] + ts)
        if k < len(schedule):
            td.append(lo[k] + tf)
    t_join = lo[-1]
    t_speed = np.arange(0.0, 12.0, 0.002)
    v = _speed_profile(t_speed, 1.0, 3.2, td[-4], lo[-1])
    s_of_t = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * 0.002)])
    def s_at(x):
        return np.interp(x, t_speed, s_of_t)
    swings = []
    n_st = len(td)
    for k in range(1, n_st):
        foot = LEFT if k % 2 == 1 else RIGHT
        mid = 0.5 * (td[k] + lo[k]) if k < n_st - 1 else td[k]
        side = st.width / 2 if foot == LEFT else -st.width / 2
        p, psi = _circle(np.array(s_at(mid)), side)
        prev_lo = t_first_lift if k == 1 else lo[k - 2]
        height = 0.08 if schedule[min(k - 1, len(schedule) - 1)][1] > 0 else 0.06
        swings.append(Swing(foot, prev_lo, td[k], FootPose(float(p[0]), float(p[1]), float(psi)), height))
    # the trailing foot joins the last one
    last = swings[-1]
    other = RIGHT if last.foot == LEFT else LEFT
    side = st.width / 2 if other == LEFT else -st.width / 2
    p, psi = _circle(np.array(s_at(last.t1)), side)
    swings.append(Swing(other, t_join, t_join + 0.45, FootPose(float(p[0]), float(p[1]), float(psi)), 0.06))
    feet = foot_tracks((st.left, st.right), swings, t)
    # height: walking ramp down, quintic stances joining ballistic flights, ramp back up
    z_s, z_r = st.com[2], st.com[2] - RUN_DROP
    # the flight after stance k (k >= 1) lasts schedule[k - 1][1], from lo[k] to td[k + 1]
    flights = [
        (lo[k], td[k + 1], schedule[k - 1][1]) for k in range(1, len(td) - 1) if schedule[k - 1][1] > 0
    ]
    hp = HeightProfile(z_s, [])
    hp.hold_until(t_first_lift - 0.5)
    hp.go(flights[0][0] - 0.3, z_r)
    for i, (f0, f1, tf) in enumerate(flights):
        a0 = None if i == 0 else -TAKEOFF_ACC * GRAVITY
        hp.go(f0, z_r, GRAVITY * tf / 2, -TAKEOFF_ACC * GRAVITY, a0=a0)
        hp.fly(f1)
    hp.go(flights[-1][1] + 0.3, z_r, a0=-TAKEOFF_ACC * GRAVITY)
    hp.go(t_join + 1.0, z_s)
    hp.hold_until(11.0)
    z = hp(t)
    com, _ = preview_com(feet, t, z)
    yaw = smoothed_heading(feet.yaw.mean(axis=1))
    speed = np.interp(t, t_speed, v)
    pitch = 0.12 * speed / RUN_SPEED
    posture = arm_swing_posture(feet, yaw, gain=1.5)
    meta = {"description": "run counter-clockwise on a 1 m circle, 0.9 m/s, 0.1 s flights",
            "generator": "synth", "fps": FPS}
    return SynthPlan("run_circle", FPS, t, feet, com, yaw, pitch, posture=posture, meta=meta)


def smoothed_heading(feet_yaw: np.ndarray, k: int = 15) -> np.ndarray:
    """Trunk heading: the mean foot yaw, smoothed by a ``2k+1``-frame moving average (edge-padded)."""
    pad = np.r_[np.full(k, feet_yaw[0]), feet_yaw, np.full(k, feet_yaw[-1])]
    return np.convolve(pad, np.ones(2 * k + 1) / (2 * k + 1), mode="valid")


KNEE_BODY = "Shank_Right"  # its origin is the right knee joint
KNEE_HEIGHT = 0.005  # knee-joint height target when kneeling (the floor limit stops the shank capsule at z=0)


def _static_pose(
    targets: dict[str, tuple[str, np.ndarray, np.ndarray | None, float]],
    com: np.ndarray,
    com_cost: tuple[float, float, float],
    q0: np.ndarray = DEFAULT_QPOS,
) -> WholeBodyIK:
    """One converged IK solve (targets: key -> (frame_type-name 'site:x'/'body:x', pos, quat, cost))."""
    frames = {}
    for key, (ref, _, quat, cost) in targets.items():
        ftype, name = ref.split(":")
        frames[key] = FrameSpec(name, ftype, cost, 0.0 if quat is None else 0.3 * cost)
    frames["trunk"] = FrameSpec("Trunk", "body", 0.0, 8.0)
    cfg = IKConfig(frames=frames, com_cost=com_cost, floor_geoms=FLOOR_GEOMS, iters=300, tol=1e-9)
    ik = WholeBodyIK(cfg, q0=q0)
    tg = {k: (p, q) for k, (_, p, q, _) in targets.items()}
    tg["trunk"] = (np.zeros(3), np.array([1.0, 0, 0, 0]))
    ik.solve_frame(tg, com=com)
    return ik


BACK_TOE = 0.24  # m, the right toe edge lands this far behind the left sole site
TOUCH_PITCH = 0.6  # rad, right-foot pitch (heel up) at the step-back touch-down
LUNGE_DROP = 0.12  # CoM lowered by this during the step back
KNEE_FROM_TOE = 0.22  # knee ahead of the right toe edge when kneeling
TOE = 0.1115  # front bottom edge of the foot box, ahead of the sole site (foot frame)


def _pivot_sole(toe_xy: np.ndarray, pitch: np.ndarray) -> np.ndarray:
    """Sole-site positions ``(T,3)`` of a foot pitched by ``pitch (T,)`` about its toe edge."""
    out = np.empty(pitch.shape + (3,))
    out[..., 0] = toe_xy[0] - TOE * np.cos(pitch)
    out[..., 1] = toe_xy[1]
    out[..., 2] = TOE * np.sin(pitch)
    return out


def _kneel_pose(lf_pos: np.ndarray, knee: np.ndarray, toe_xy: np.ndarray) -> tuple[float, WholeBodyIK]:
    """Right-foot pitch (toe on the floor) that best fits the kneel, and its converged IK."""
    flat = np.array([1.0, 0.0, 0.0, 0.0])
    best = None
    for pitch in np.arange(0.5, 1.45, 0.1):
        rf = _pivot_sole(toe_xy, np.array(pitch))
        com_xy = 0.5 * (lf_pos[:2] + np.array([standing().zmp_offset, 0.0])) + 0.3 * knee[:2] + 0.2 * toe_xy
        ik = _static_pose(
            {"lf": ("site:left_sole", lf_pos, flat, 300.0),
             "rf": ("site:right_sole", rf, yaw_pitch_quat(np.array(0.0), np.array(pitch)), 300.0),
             "knee": (f"body:{KNEE_BODY}", knee, None, 100.0)},
            np.r_[com_xy, 0.0], (150.0, 150.0, 0.0),
        )
        err = float(np.linalg.norm(ik.frame_error("knee")[:3]) + np.linalg.norm(ik.frame_error("rf")[:3]))
        if best is None or err < best[0]:
            best = (err, float(pitch), ik)
    return best[1], best[2]


def walk_to_kneel() -> SynthPlan:
    """Walk forward 0.6 m (0.24 m steps), step back onto the right toe, kneel on the right knee; 10 s.

    After the walk (feet together at 4.45 s) the weight goes onto the left foot, the right foot
    steps back and lands on its toe edge with the heel up (5.0-5.6 s, pitch ``TOUCH_PITCH``) while
    the CoM sinks; then the right foot pivots about its toe edge (pitch up to the kneel value) as
    the body is lowered and the right knee goes down to the floor (6.0-8.4 s); the high kneel is
    held to the end. The knee's floor contact is not part of the (feet-only) contact labels; the
    quality gates add any geom touching the floor to the support polygon.
    """
    st = standing()
    t = time_grid(10.0)
    swings = progress_steps((st.left, st.right), LEFT, np.array([1.0, 0.0]), 0.12, 5, 1.0, 0.6, 0.45)
    x_w = swings[-1].end.x
    lf_pos = np.array([x_w, st.left.y, 0.0])
    toe_xy = np.array([x_w - BACK_TOE, st.right.y])
    knee_k = np.array([toe_xy[0] + KNEE_FROM_TOE, st.right.y, KNEE_HEIGHT])
    pitch_k, pose_k = _kneel_pose(lf_pos, knee_k, toe_xy)
    d_k = pose_k.configuration.data
    z_k, com_k_xy = float(d_k.subtree_com[1][2]), d_k.subtree_com[1][:2].copy()
    feet = foot_tracks((st.left, st.right), swings, t)
    t_s0, t_s1, t_l0, t_l1 = 5.0, 5.6, 6.0, 8.4
    hp = HeightProfile(st.com[2], [])
    hp.hold_until(0.2)
    hp.go(1.0, st.com[2] - WALK_DROP)
    hp.hold_until(t_s0 - 0.3)
    hp.go(t_s1, st.com[2] - LUNGE_DROP)
    hp.hold_until(t_l0)
    hp.go(t_l1, z_k)
    hp.hold_until(11.0)
    z = hp(t)
    # right foot: step back landing on the toe edge (pitched), then pivot about the toe edge
    tau_s = (t - t_s0) / (t_s1 - t_s0)
    tau = (t - t_l0) / (t_l1 - t_l0)
    pitch = np.where(
        t < t_l0, TOUCH_PITCH * min_jerk(tau_s), TOUCH_PITCH + (pitch_k - TOUCH_PITCH) * min_jerk(tau)
    )
    after = t >= t_s0
    start = feet.pos[np.searchsorted(t, t_s0), 1].copy()
    landing = _pivot_sole(toe_xy, np.array(TOUCH_PITCH))
    s_sw = min_jerk(tau_s)[:, None]
    rf = start[None] + (landing - start)[None] * s_sw
    rf[:, 2] += 0.05 * (64.0 * np.clip(tau_s, 0, 1) ** 3 * (1 - np.clip(tau_s, 0, 1)) ** 3)
    pivot = _pivot_sole(toe_xy, pitch)
    rf = np.where((t >= t_s1)[:, None], pivot, rf)
    feet.pos[after, 1] = rf[after]
    feet.pitch[after, 1] = pitch[after]
    feet.contact[(t > t_s0) & (t < t_s1), 1] = False
    # ZMP reference: feet plan (weight onto the left foot for the step back), then between the left
    # foot and the right toe, then to the kneel CoM
    p_ref = zmp_reference(feet, t, st.zmp_offset)
    mid = 0.5 * (lf_pos[:2] + np.array([st.zmp_offset, 0.0]) + toe_xy)
    p_s1 = p_ref[np.searchsorted(t, t_s1) - 1]
    w1 = min_jerk((t - t_s1) / (t_l0 - t_s1))[:, None]
    w2 = min_jerk(tau)[:, None]
    p_ref[t >= t_s1] = ((1 - w1) * p_s1 + w1 * mid)[t >= t_s1]
    p_ref[t >= t_l0] = ((1 - w2) * mid + w2 * com_k_xy)[t >= t_l0]
    cxy = zmp_preview_batch(p_ref, z, 1.0 / FPS, p_ref[0], p_ref[-1])
    com = np.column_stack([cxy, z])
    # knee target from t_l0: from the knee of a static solve of the lunge down to the kneel point
    lowering = t >= t_l0
    k0 = np.searchsorted(t, t_l0)
    flat = np.array([1.0, 0.0, 0.0, 0.0])
    pose_l = _static_pose(
        {"lf": ("site:left_sole", lf_pos, flat, 300.0),
         "rf": ("site:right_sole", feet.pos[k0, 1], yaw_pitch_quat(np.array(0.0), pitch[k0]), 300.0)},
        com[k0], (150.0, 150.0, 150.0),
    )
    knee_l = pose_l.configuration.data.body(KNEE_BODY).xpos.copy()
    knee = knee_l[None] + (knee_k - knee_l)[None] * min_jerk(tau)[:, None]
    meta = {"description": "walk 0.6 m then right high kneel (right knee on the floor)", "generator": "synth",
            "fps": FPS, "kneel_time": t_l1, "knee_body": KNEE_BODY, "kneel_foot_pitch": pitch_k}
    yaw = np.zeros(t.shape)
    posture = arm_swing_posture(feet, yaw)
    posture[after] = DEFAULT_QPOS
    return SynthPlan("walk_to_kneel", FPS, t, feet, com, yaw, np.zeros(t.shape),
                     extra={KNEE_BODY: ("body", knee)}, extra_active={KNEE_BODY: lowering},
                     posture=posture, meta=meta)
