"""The physics gates on hand-made trajectories with a known answer: per-frame flight gravity (a
CoM that averages -g but is not ballistic fails), foot skate and hover on the stance frames, the
contact schedule (no unplanned flight), and a root that jumps within one frame (a glitch, not a
flight)."""

from __future__ import annotations

import numpy as np
import pytest

from hybridmimic_rl.motion import quality as Q
from hybridmimic_rl.motion.glitch import FOOT_POSITION, ROOT_POSITION, ROOT_ROTATION
from robots.t1.constants import DEFAULT_QPOS, GRAVITY

FPS = 50.0


def standing(T: int = 60) -> np.ndarray:
    q = np.tile(DEFAULT_QPOS, (T, 1))
    q[:, 2] += 0.00085  # the home pose has the soles 0.85 mm below the floor
    return q


def test_per_frame_flight_gate_fails_a_non_ballistic_flight_whose_fit_says_minus_g():
    """z(t) = ballistic + a 4 mm ripple at 12.5 Hz over a 0.4 s flight: its least-squares parabola
    still falls at about -g (the old gate passed it), but frame by frame the CoM accelerates at
    -g +- 2 A fps^2 = -g +- 20 m/s^2 (the ripple's samples are 0, A, 0, -A)."""
    T = 60
    t = np.arange(T) / FPS
    flight = (t >= 0.4) & (t < 0.8)
    tau = np.clip(t - 0.4, 0.0, 0.4)
    ballistic = 0.55 + GRAVITY * 0.4 / 2 * tau - GRAVITY * tau**2 / 2
    ok = Q.flight_gates(Q.flights(ballistic, flight, FPS))
    assert [g.name for g in ok] == ["flight_gravity", "flight_spread"] and all(g.passed for g in ok)
    assert ok[0].value < 1e-9 and ok[1].value < 1e-9  # every interior frame at exactly -g
    ripple = ballistic + np.where(flight, 0.004 * np.sin(2 * np.pi * 12.5 * tau), 0.0)
    (f,) = Q.flights(ripple, flight, FPS)
    assert abs(Q.flight_acceleration(ripple, FPS, f.a, f.b) + GRAVITY) / GRAVITY < 0.2  # the fit is fooled
    med, spread = Q.flight_gates([f])
    assert med.passed and not spread.passed  # the per-frame check is not
    assert f.acc.max() == pytest.approx(-GRAVITY + 20.0) and f.acc.min() == pytest.approx(-GRAVITY - 20.0)
    assert spread.value == pytest.approx(20.0 / GRAVITY)


def test_flight_gate_median_catches_a_slow_fall_and_skips_short_flights():
    T = 60
    t = np.arange(T) / FPS
    flight = (t >= 0.4) & (t < 0.8)
    tau = np.clip(t - 0.4, 0.0, 0.4)
    slow = 0.55 + 0.62 * (GRAVITY * 0.2 * tau - GRAVITY * tau**2 / 2)  # spatially scaled, human clock
    med, _ = Q.flight_gates(Q.flights(slow, flight, FPS))
    assert not med.passed and med.value == pytest.approx(0.38, abs=1e-9)
    short = np.zeros(T, dtype=bool)
    short[20:22] = True  # two frames: no interior frame to judge
    (g,) = Q.flight_gates(Q.flights(slow, short, FPS))
    assert g.passed and "too short to judge" in g.detail
    assert Q.flight_gates(Q.flights(slow, np.zeros(T, dtype=bool), FPS)) == []  # no flight: no gate


def test_skate_and_hover_on_the_stance_frames():
    """Both feet planted for 60 frames; from frame 30 the whole robot drifts at 8 cm/s (a skating
    stance) or stands 9 mm up (a hovering stance): the gates report those speeds and heights."""
    q = standing()
    stance = np.ones((60, 2), dtype=bool)
    kin = Q.kinematics(q)
    assert Q.gate_skate(kin, stance, FPS).value < 1e-9 and Q.gate_hover(kin, stance).value < 1e-3
    drift = q.copy()
    drift[30:, 0] += 0.08 * np.arange(30) / FPS
    g = Q.gate_skate(Q.kinematics(drift), stance, FPS)
    assert not g.passed and g.value == pytest.approx(0.08, rel=1e-6)
    up = q.copy()
    up[30:, 2] += 0.009
    g = Q.gate_hover(Q.kinematics(up), stance)
    assert not g.passed and g.value == pytest.approx(0.009, abs=2e-4)
    swing = stance.copy()
    swing[30:, :] = False  # the same motion outside any stance is not judged
    assert Q.gate_skate(Q.kinematics(drift), swing, FPS).passed
    assert Q.gate_hover(Q.kinematics(up), swing).passed


def test_contact_schedule_gate_flags_both_feet_off_outside_a_flight():
    contact = np.ones((40, 2))
    contact[10:14] = 0.0  # both labelled off for 4 frames
    flight = np.zeros(40, dtype=bool)
    g = Q.gate_schedule(contact, flight)
    assert not g.passed and g.value == 4.0 and "10, 11, 12, 13" in g.detail
    flight[11:13] = True  # a 2-frame planned flight: the frame before and after it are tolerated
    assert Q.gate_schedule(contact, flight).passed
    # a run's handover without double support: left stands until frame 19, right from frame 20; the
    # labels say both off at frame 20 (the landing foot's central-difference speed): tolerated there,
    # but not in the middle of the left stance (frame 10)
    stance = np.zeros((40, 2), dtype=bool)
    stance[:20, 0], stance[20:, 1] = True, True
    labels = stance.astype(float)
    labels[20] = 0.0
    none = np.zeros(40, dtype=bool)
    assert not Q.gate_schedule(labels, none).passed and Q.gate_schedule(labels, none, stance).passed
    labels[10] = 0.0
    g = Q.gate_schedule(labels, none, stance)
    assert not g.passed and g.value == 1.0 and g.detail.endswith(": 10")


def test_schedule_round_trips_through_meta_and_maps_by_time():
    stance = np.zeros((50, 2), dtype=bool)
    stance[:20, 0] = stance[30:, 0] = stance[:, 1] = True
    flight = np.zeros(50, dtype=bool)
    meta = {"contact_schedule": Q.schedule_meta(stance, flight, 50.0)}
    st, fl = Q.schedule_masks(meta, 50, 50.0)
    np.testing.assert_array_equal(st, stance)
    np.testing.assert_array_equal(fl, flight)
    st25, _ = Q.schedule_masks(meta, 25, 25.0)  # the same clip resampled to 25 fps
    np.testing.assert_array_equal(st25[:, 0], stance[::2, 0])
    with pytest.raises(ValueError, match="contact_schedule is malformed"):
        Q.schedule_masks({"contact_schedule": {"fps": 50.0}}, 50, 50.0)


def test_root_jump_is_a_glitch_and_not_a_flight():
    """The robot's root jumps 8 cm up for 6 frames and back (a tracking glitch carried into a
    clip): the glitch gate names the two jumps; the airborne frames are reported as a glitch,
    not judged as a flight."""
    q = standing()
    q[20:26, 2] += 0.08
    kin = Q.kinematics(q)
    contact = np.ones((60, 2))
    contact[20:26] = 0.0
    found = Q.clip_glitches(q, kin, FPS)
    assert {(g.what, g.frame) for g in found} == {("root position", 19), ("root position", 25)}
    gate = Q.gate_glitch(found)
    assert not gate.passed and gate.value == pytest.approx(0.08 / ROOT_POSITION.at(FPS), rel=0.01)
    res = {g.name: g for g in Q.run_gates(q, FPS, contact, zmp=False)}
    assert not res["glitch"].passed
    assert res["flight_gravity"].passed and "1 glitches" in res["flight_gravity"].detail
    assert "flight_spread" not in res  # nothing was judged as a flight


def test_jump_limits_scale_with_the_frame_rate():
    assert ROOT_POSITION.at(120.0) == pytest.approx(0.010 + 60.0 / 120.0**2)
    assert ROOT_POSITION.at(50.0) > ROOT_POSITION.at(120.0)
    assert np.rad2deg(ROOT_ROTATION.at(120.0)) == pytest.approx(6.0 + 8000.0 / 120.0**2)
    assert FOOT_POSITION.at(50.0) == pytest.approx(0.025 + 400.0 / 2500.0)


def dip(period: float, depth: float = 0.04, T: int = 80, t0: float = 0.4) -> np.ndarray:
    """Standing, both feet labelled down, the whole robot lowered by a cosine dip
    ``depth (1 - cos(2 pi (t - t0) / period)) / 2`` over one period from ``t0``: a CoM that starts
    down at ``depth / 2 (2 pi / period)^2``."""
    t = np.arange(T) / FPS
    tau = np.clip(t - t0, 0.0, period)
    q = standing(T)
    q[:, 2] -= depth / 2 * (1.0 - np.cos(2 * np.pi * tau / period))
    return q


def test_vertical_force_gate_fails_a_com_that_dips_faster_than_g_in_contact():
    """A 4 cm dip over 0.2 s starts down at 0.02 (2 pi / 0.2)^2 = 19.7 m/s^2 (2 g): the floor would
    have to pull the robot down at about one weight. The same dip over 1 s (0.79 m/s^2) passes."""
    contact = np.ones((80, 2))
    fast, slow = dip(0.2), dip(1.0)
    kf, ks = Q.kinematics(fast), Q.kinematics(slow)
    z = fast[:, 2]  # a rigid translation: the CoM moves exactly as the root
    want = (GRAVITY + (z[2:] - 2 * z[1:-1] + z[:-2]) * FPS**2) / GRAVITY
    assert np.allclose(Q.vertical_force(kf.com[:, 2], FPS)[1:-1], want, atol=1e-6)
    g = Q.gate_vertical_force(kf, contact, FPS)
    assert not g.passed and g.limit == -Q.FORCE_TOL
    assert g.value == pytest.approx(want.min(), abs=1e-6) and -1.2 < g.value < -0.5
    assert "in contact" in g.detail and "frames below" in g.detail
    bad = np.flatnonzero(want < -Q.FORCE_TOL) + 1
    assert set(bad) <= set(range(20, 31))  # the dip's first and last frames, where it accelerates down
    ok = Q.gate_vertical_force(ks, contact, FPS)
    assert ok.passed and 0.9 < ok.value < 0.95 and "frames below" not in ok.detail
    still = Q.gate_vertical_force(Q.kinematics(standing(80)), contact, FPS)
    assert still.value == pytest.approx(1.0, abs=1e-6)  # standing: the floor carries the weight


def test_vertical_force_gate_judges_flights_and_is_a_dynamic_gate():
    """A ballistic flight has force 0 and passes; one flight frame 2 mm low makes the frames either
    side fall at g + 0.002 fps^2 = g + 5 m/s^2 (force -0.51 weight): fails, with both feet labelled
    off; the gate goes with the ZMP gate."""
    T, a, b = 60, 20, 40
    t = np.arange(T) / FPS
    tau = np.clip(t - a / FPS, 0.0, (b - a) / FPS)
    v0 = GRAVITY * (b - a) / FPS / 2
    q = standing(T)
    q[:, 2] += v0 * tau - GRAVITY * tau**2 / 2  # takes off upward at frame a, lands at frame b
    contact = np.ones((T, 2))
    contact[a + 1 : b] = 0.0
    g = Q.gate_vertical_force(Q.kinematics(q), contact, FPS)
    assert g.passed and g.value == pytest.approx(0.0, abs=1e-6)
    q[30, 2] -= 0.002
    g = Q.gate_vertical_force(Q.kinematics(q), contact, FPS)
    assert not g.passed and "both feet labelled off" in g.detail and "frames below -0.05: 29, 31" in g.detail
    assert g.value == pytest.approx(-0.002 * FPS**2 / GRAVITY, abs=1e-6)
    names = [r.name for r in Q.run_gates(standing(T), FPS, np.ones((T, 2)))]
    assert "vertical_force" in names and "zmp" in names
    assert "vertical_force" not in [r.name for r in Q.run_gates(standing(T), FPS, np.ones((T, 2)), zmp=False)]
