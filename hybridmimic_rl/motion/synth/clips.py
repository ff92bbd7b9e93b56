"""Builders of the seven built-in clips (paper Sec. IV experiments) as :class:`SynthPlan` s.

All start and end standing in the ``DEFAULT_QPOS`` stance, at 50 fps, and are deterministic.
Walking gaits use the batch ZMP preview (:mod:`.com`) on their footstep plan; the jump and the
run use the same solver with ballistic flight phases and a planned height profile. The kneel
and the run live in :mod:`.clips_dynamic`.
"""

from __future__ import annotations

import numpy as np

from hybridmimic_rl.motion.synth.com import HeightProfile
from hybridmimic_rl.motion.synth.common import (
    FPS,
    arm_swing_posture,
    preview_com,
    progress_steps,
    standing,
    time_grid,
)
from hybridmimic_rl.motion.synth.plan import SynthPlan
from hybridmimic_rl.motion.synth.swing import LEFT, RIGHT, FootPose, Swing, foot_tracks

PUSH = 0.36  # s, jump push-off duration
TAKEOFF_BEND = 0.03  # m, take-off/landing CoM height below standing (knees bent: finite knee speed)
WALK_DROP = 0.025  # CoM lowered by this while stepping (knees kept off full extension)


def _walk_height(t: np.ndarray, t_down: float, t_up: float, drop: float = WALK_DROP) -> np.ndarray:
    st = standing()
    hp = HeightProfile(st.com[2], [])
    hp.hold_until(max(t_down - 0.8, 0.05))
    hp.go(t_down, st.com[2] - drop)
    hp.hold_until(t_up)
    hp.go(t_up + 0.8, st.com[2])
    hp.hold_until(float(t[-1]) + 1.0)
    return hp(t)


def _gait_plan(name: str, duration: float, swings: list[Swing], meta: dict, arms: bool = True) -> SynthPlan:
    st = standing()
    t = time_grid(duration)
    feet = foot_tracks((st.left, st.right), swings, t)
    t_down = min(s.t0 for s in swings)
    t_up = max(s.t1 for s in swings)
    z = _walk_height(t, t_down, t_up)
    com, p_ref = preview_com(feet, t, z)
    yaw = np.zeros(t.shape)
    posture = arm_swing_posture(feet, yaw) if arms else None
    meta = {**meta, "generator": "synth", "fps": FPS}
    return SynthPlan(name, FPS, t, feet, com, yaw, np.zeros(t.shape), posture=posture, meta=meta)


def walk() -> SynthPlan:
    """Forward walk from standing: 0.24 m steps every 0.6 s (0.4 m/s), 7 s."""
    st = standing()
    swings = progress_steps((st.left, st.right), LEFT, np.array([1.0, 0.0]), 0.12, 8, 1.0, 0.6, 0.45)
    return _gait_plan("walk", 7.0, swings, {"description": "forward walk from standing, 0.4 m/s"})


def sidestep() -> SynthPlan:
    """Three sidesteps to the right (0.16 m each: right foot out, left foot follows), 6.5 s."""
    st = standing()
    swings = []
    step, t0 = 0.16, 1.0
    for k in range(3):
        swings.append(Swing(RIGHT, t0, t0 + 0.5, FootPose(st.right.x, st.right.y - (k + 1) * step), 0.05))
        swings.append(Swing(LEFT, t0 + 0.8, t0 + 1.3, FootPose(st.left.x, st.left.y - (k + 1) * step), 0.05))
        t0 += 1.6
    return _gait_plan("sidestep", 6.5, swings, {"description": "sidestep right, 3 x 0.16 m"})


def backstep() -> SynthPlan:
    """Backward steps: 0.16 m steps every 0.7 s, 0.4 m in total, 6 s."""
    st = standing()
    swings = progress_steps((st.left, st.right), RIGHT, np.array([-1.0, 0.0]), 0.08, 5, 1.0, 0.7, 0.5, 0.05)
    return _gait_plan("backstep", 6.0, swings, {"description": "backward stepping, 0.4 m"})


def kick() -> SynthPlan:
    """Step forward (left, right joins), left kick from the right foot, step back; 8 s."""
    st = standing()
    d = 0.15
    fwd_l = FootPose(st.left.x + d, st.left.y)
    fwd_r = FootPose(st.right.x + d, st.right.y)
    swings = [
        Swing(LEFT, 1.0, 1.5, fwd_l, 0.05),
        Swing(RIGHT, 1.8, 2.3, fwd_r, 0.05),
        Swing(LEFT, 3.3, 4.3, fwd_l, 0.16, excursion=(0.22, 0.0), pitch=-0.35),  # the kick
        Swing(LEFT, 5.3, 5.8, st.left, 0.05),
        Swing(RIGHT, 6.1, 6.6, st.right, 0.05),
    ]
    plan = _gait_plan("kick", 8.0, swings, {"description": "step, left kick, step back"}, arms=False)
    return plan


def jump() -> SynthPlan:
    """Three two-legged forward jumps of 0.12 m with 0.2 s ballistic flight; 10 s.

    Per jump: crouch 0.6 s (CoM -0.09 m), push-off 0.36 s to the take-off speed ``g T_f / 2``,
    flight ``T_f = 0.2 s`` (CoM parabola, feet lifted with the body plus a small tuck), landing
    absorption 0.4 s, recovery 0.6 s.
    """
    st = standing()
    z_s = st.com[2]
    t = time_grid(10.0)
    Tf, d, crouch = 0.2, 0.12, 0.09
    v0 = 9.81 * Tf / 2
    hp = HeightProfile(z_s, [])
    swings: list[Swing] = []
    flights: list[tuple[float, float]] = []
    t_cur = 1.0
    hp.hold_until(t_cur)
    for k in range(3):
        hp.go(t_cur + 0.6, z_s - crouch)
        hp.go(t_cur + 0.6 + PUSH, z_s - TAKEOFF_BEND, v0, -0.5 * 9.81)  # push-off to take-off
        t_to = t_cur + 0.6 + PUSH
        hp.fly(t_to + Tf)
        hp.go(t_to + Tf + 0.4, z_s - 0.8 * crouch, a0=-0.5 * 9.81)  # absorb
        hp.go(t_to + Tf + 0.95, z_s)
        for foot, base in ((LEFT, st.left), (RIGHT, st.right)):
            end = FootPose(base.x + (k + 1) * d, base.y)
            swings.append(Swing(foot, t_to, t_to + Tf, end, height=0.03))
        flights.append((t_to, t_to + Tf))
        t_cur = t_to + Tf + 0.95 + 0.5
    hp.hold_until(10.5)
    z = hp(t)
    feet = foot_tracks((st.left, st.right), swings, t)
    # in flight the feet also rise with the body above its take-off height (legs keep their length)
    for t_to, t_ld in flights:
        m = (t > t_to) & (t < t_ld)
        feet.pos[m, :, 2] += np.maximum(z[m] - (z_s - TAKEOFF_BEND), 0.0)[:, None]
    com, _ = preview_com(feet, t, z)
    meta = {"description": "3 two-legged forward jumps, 0.12 m, 0.2 s flight", "generator": "synth",
            "fps": FPS,
            "flight_time": Tf}
    yaw = np.zeros(t.shape)
    return SynthPlan("jump", FPS, t, feet, com, yaw, np.zeros(t.shape), meta=meta)
