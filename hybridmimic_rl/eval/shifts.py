"""Named domain shifts of the sim-to-sim evaluation (``--shift NAME ...``), sampled per run.

The paper's sim-to-sim shift is another engine (Isaac Lab/PhysX → MuJoCo, Sec. V-B, Table V) and
its hardware ran the centroidal controller at 350 Hz (Sec. V-C). This project trains on
MuJoCo-Warp with ``robots/t1/t1.xml``; each shift below moves the evaluation away from that
along one axis (docs/EVAL.md says why each range):

==========  ====================================================================================
``base``    foot-floor friction U(0.8, 1.2), every body's mass and inertia x U(0.97, 1.03)
``engine``  MuJoCo C with another contact/solver/integrator set: 1 kHz physics under the same
            50 Hz policy and 500 Hz controller, elliptic friction cones (training: pyramidal),
            impratio U(1, 5), solver PGS or CG (training: Newton) with 100 / 50 iterations
            (training: 10 / 20), integrator Euler or implicit (training: implicitfast), contact
            solref timeconst log-U(5, 40) ms, dampratio U(0.7, 1.3), solimp dmin U(0.8, 0.95),
            dmax U(0.95, 0.99), width log-U(0.5, 5) mm, on every geom
``robot``   per-body mass (and inertia) x U(0.9, 1.1), trunk CoM offset U(-3, 3) cm per axis,
            motor strength (actuator gear) x U(0.9, 1.1), joint damping U(0, 0.5) N m s/rad
            (nominal 0), friction loss x U(0.5, 2) (nominal 0.1 N m), armature x U(0.8, 1.2),
            each per joint
``latency`` observation and action delays, each an integer number k of physics steps with
            5 ms <= k dt <= 20 ms, uniform over those k
``rate``    the centroidal controller at 350 Hz (the paper's hardware)
``model``   the controller's model terms (m, I_c, J, H, r) from the NOMINAL MJCF through
            :class:`~hybridmimic_rl.control.robot_model.KinematicRobotModel` fed with the
            simulated robot's measured state, while the simulated robot is perturbed
            (needs ``robot`` or ``base``'s mass scale): what a real robot does
``push``    base velocity pushes: every U(1, 3) s, BeyondMimic's training push added to the
            free joint's velocity, U(+-0.5, +-0.5, +-0.2) m/s and U(+-0.52, +-0.52, +-0.78) rad/s
``all``     every shift above at once
==========  ====================================================================================

Seeds: run ``i`` draws ``base`` from ``default_rng(seed + i)`` (the values of the former
``PerturbCfg``) and shift ``s`` from ``default_rng([seed + i, SHIFT_NAMES.index(s)])``: adding a
shift does not change another's values, and the same run index gets the same shifts for every
checkpoint.
Masses of ``base`` and ``robot`` multiply.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from hybridmimic_rl.eval.inputs import Sim2SimError
from robots.t1 import constants as C

SHIFT_NAMES: tuple[str, ...] = ("base", "engine", "robot", "latency", "rate", "model", "push")
_STREAM = {name: i for i, name in enumerate(SHIFT_NAMES)}
MJCF_SHIFTS = ("base", "engine", "robot")  # the ones written into the simulated robot's MJCF


class ShiftError(Sim2SimError):
    """A bad shift name or range; the message names it."""


def parse_shifts(names: Sequence[str]) -> tuple[str, ...]:
    """``--shift`` values → the shifts in canonical order (``all``: every one, ``none``: none)."""
    names = list(names)
    for n in names:
        if n not in (*SHIFT_NAMES, "all", "none"):
            raise ShiftError(f"unknown shift {n!r}; shifts: {', '.join((*SHIFT_NAMES, 'all', 'none'))}")
    if "none" in names:
        if len(names) > 1:
            raise ShiftError(f"--shift none cannot be combined with other shifts, got {names}")
        return ()
    if "all" in names:
        return SHIFT_NAMES
    return tuple(n for n in SHIFT_NAMES if n in names)


@dataclass
class ShiftCfg:
    """The shifts of an evaluation and their ranges (defaults: the module docstring's table)."""

    names: tuple[str, ...] = ("base",)
    seed: int = 0
    friction: tuple[float, float] | None = (0.8, 1.2)  # base
    mass_scale: float = 0.03  # base
    engine_dt: float = 0.001
    engine_timeconst: tuple[float, float] = (0.005, 0.04)  # log-uniform, s
    engine_dampratio: tuple[float, float] = (0.7, 1.3)
    engine_impratio: tuple[float, float] = (1.0, 5.0)
    robot_mass: float = 0.10
    robot_com: float = 0.03  # m, trunk
    robot_strength: float = 0.10
    robot_damping: tuple[float, float] = (0.0, 0.5)  # N m s / rad
    robot_frictionloss: tuple[float, float] = (0.5, 2.0)  # scale
    robot_armature: tuple[float, float] = (0.8, 1.2)  # scale
    latency_ms: tuple[float, float] = (5.0, 20.0)
    rate_hz: float = 350.0
    push_interval_s: tuple[float, float] = (1.0, 3.0)
    push_vel: tuple[float, ...] = (0.5, 0.5, 0.2, 0.52, 0.52, 0.78)

    def validate(self) -> None:
        """Every range finite and ordered, the seed a non-negative int, ``model`` with a perturbed
        robot; :class:`ShiftError` names the option and the value."""
        parse_shifts(self.names or ("none",))
        if not isinstance(self.seed, int) or isinstance(self.seed, bool) or self.seed < 0:
            raise ShiftError(f"--seed must be an int >= 0 (numpy seeds), got {self.seed!r}")
        f = self.friction
        if f is not None and not (len(f) == 2 and all(math.isfinite(x) for x in f) and 0.0 < f[0] <= f[1]):
            raise ShiftError(f"--friction LO HI must be finite with 0 < LO <= HI, got {tuple(f)}")
        if not (math.isfinite(self.mass_scale) and 0.0 <= self.mass_scale < 1.0):
            raise ShiftError(f"--mass-scale must be in [0, 1) (masses x U(1-a, 1+a)), got {self.mass_scale}")
        if (
            "model" in self.names
            and "robot" not in self.names
            and not ("base" in self.names and self.mass_scale > 0)
        ):
            raise ShiftError(
                "--shift model gives the controller the nominal robot's model while the simulated robot "
                "is perturbed: add the robot shift (or base with --mass-scale > 0)"
            )
        lo, hi = self.latency_ms
        if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo <= hi):
            raise ShiftError(f"latency range must satisfy 0 < lo <= hi ms, got {self.latency_ms}")
        if not (math.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise ShiftError(f"rate must be > 0 Hz, got {self.rate_hz}")

    @property
    def active(self) -> bool:
        return bool(self.names)


def _rng(cfg: ShiftCfg, run: int, name: str) -> np.random.Generator:
    return np.random.default_rng(cfg.seed + run if name == "base" else [cfg.seed + run, _STREAM[name]])


def _loguniform(g: np.random.Generator, lo: float, hi: float) -> float:
    return float(math.exp(g.uniform(math.log(lo), math.log(hi))))


def _floats(x) -> list[float]:
    return [float(v) for v in np.asarray(x).reshape(-1)]


def latency_steps(lo_ms: float, hi_ms: float, dt: float) -> list[int]:
    """The delays k (physics steps) with lo <= k dt <= hi (ms); an error if there is none."""
    dt_ms = 1000.0 * dt
    ks = [k for k in range(1, int(hi_ms / dt_ms) + 2) if lo_ms - 1e-9 <= k * dt_ms <= hi_ms + 1e-9]
    if not ks:
        raise ShiftError(f"latency range {lo_ms}-{hi_ms} ms holds no multiple of the physics step {dt_ms} ms")
    return ks


def sample_shifts(cfg: ShiftCfg, run: int, physics_dt: float, duration: float) -> dict[str, dict]:
    """``{shift: its sampled values}`` of run ``run`` (JSON-able). ``physics_dt``: the metadata's
    (the engine shift's own dt when that shift is on); ``duration``: the evaluated length (s)."""
    out: dict[str, dict] = {}
    nb, nj = len(C.BODY_NAMES), len(C.JOINT_NAMES)
    for name in cfg.names:
        g = _rng(cfg, run, name)
        if name == "base":
            mu = float(g.uniform(*cfg.friction)) if cfg.friction is not None else None
            a = cfg.mass_scale
            scale = g.uniform(1 - a, 1 + a, nb) if a > 0 else np.ones(nb)
            out[name] = {"seed": cfg.seed + run, "foot_friction": mu, "mass_scale": _floats(scale)}
        elif name == "engine":
            out[name] = {
                "timestep": cfg.engine_dt,
                "cone": "elliptic",
                "impratio": float(g.uniform(*cfg.engine_impratio)),
                "solver": str(g.choice(["PGS", "CG"])),
                "iterations": 100,
                "ls_iterations": 50,
                "integrator": str(g.choice(["Euler", "implicit"])),
                "solref": [_loguniform(g, *cfg.engine_timeconst), float(g.uniform(*cfg.engine_dampratio))],
                "solimp": [
                    float(g.uniform(0.8, 0.95)),
                    float(g.uniform(0.95, 0.99)),
                    _loguniform(g, 5e-4, 5e-3),
                    0.5,
                    2.0,
                ],  # fmt: skip
            }
        elif name == "robot":
            a, s = cfg.robot_mass, cfg.robot_strength
            out[name] = {
                "mass_scale": _floats(g.uniform(1 - a, 1 + a, nb)),
                "trunk_com_offset": _floats(g.uniform(-cfg.robot_com, cfg.robot_com, 3)),
                "motor_strength": _floats(g.uniform(1 - s, 1 + s, nj)),
                "damping": _floats(g.uniform(*cfg.robot_damping, nj)),
                "frictionloss_scale": _floats(g.uniform(*cfg.robot_frictionloss, nj)),
                "armature_scale": _floats(g.uniform(*cfg.robot_armature, nj)),
            }
        elif name == "latency":
            dt = cfg.engine_dt if "engine" in cfg.names else physics_dt
            ks = latency_steps(*cfg.latency_ms, dt)
            ko, ka = int(g.choice(ks)), int(g.choice(ks))
            out[name] = {"obs_delay_steps": ko, "action_delay_steps": ka,
                         "obs_delay_ms": 1000.0 * ko * dt, "action_delay_ms": 1000.0 * ka * dt}  # fmt: skip
        elif name == "rate":
            out[name] = {"controller_hz": float(cfg.rate_hz)}
        elif name == "model":
            out[name] = {"controller_model": "kinematic", "controller_mjcf": str(C.T1_XML)}
        elif name == "push":
            pushes, t = [], float(g.uniform(*cfg.push_interval_s))
            while t < duration:
                dv = g.uniform(-np.asarray(cfg.push_vel), np.asarray(cfg.push_vel))
                pushes.append({"time_s": t, "dqvel": _floats(dv)})
                t += float(g.uniform(*cfg.push_interval_s))
            out[name] = {"pushes": pushes}
    return out


def shifted_mjcf(model_path: str | Path, samples: dict[str, dict], out_path: Path) -> Path:
    """Write the robot MJCF with the ``base`` / ``robot`` / ``engine`` samples applied (MjSpec; the
    MJCF stores 6 significant digits). Everything else stays the file's."""
    spec = mujoco.MjSpec.from_file(str(model_path))
    mass = np.ones(len(C.BODY_NAMES))
    for name in ("base", "robot"):
        if name in samples:
            s = np.asarray(samples[name]["mass_scale"])
            if s.shape != mass.shape:
                raise ShiftError(f"{name}: mass_scale needs {len(C.BODY_NAMES)} values, got {s.size}")
            mass = mass * s
    for name, s in zip(C.BODY_NAMES, mass, strict=True):
        b = spec.body(name)
        b.mass, b.inertia = b.mass * s, b.inertia * s
    base = samples.get("base")
    if base is not None and base["foot_friction"] is not None:
        model = mujoco.MjModel.from_xml_path(str(model_path))
        foot_ids = {model.body(b).id for b in C.FOOT_BODIES}
        names = [model.geom(g).name for g in range(model.ngeom) if model.geom_bodyid[g] in foot_ids]
        for gname in [*names, C.FLOOR_GEOM]:
            if not gname:
                raise ShiftError(f"{model_path}: an unnamed foot geom cannot be perturbed")
            spec.geom(gname).friction[0] = base["foot_friction"]
    robot = samples.get("robot")
    if robot is not None:
        trunk = spec.body(C.ANCHOR_BODY)
        trunk.ipos = trunk.ipos + np.asarray(robot["trunk_com_offset"])
        for k, j in enumerate(C.JOINT_NAMES):
            joint, act = spec.joint(j), spec.actuator(j)
            act.gear[0] = act.gear[0] * robot["motor_strength"][k]
            joint.damping = np.array([robot["damping"][k], 0.0, 0.0])
            joint.frictionloss = joint.frictionloss * robot["frictionloss_scale"][k]
            joint.armature = joint.armature * robot["armature_scale"][k]
    eng = samples.get("engine")
    if eng is not None:
        o = spec.option
        o.timestep = eng["timestep"]
        o.cone = (
            mujoco.mjtCone.mjCONE_ELLIPTIC if eng["cone"] == "elliptic" else mujoco.mjtCone.mjCONE_PYRAMIDAL
        )
        o.impratio = eng["impratio"]
        o.solver = getattr(mujoco.mjtSolver, "mjSOL_" + eng["solver"].upper())
        o.iterations, o.ls_iterations = eng["iterations"], eng["ls_iterations"]
        o.integrator = getattr(mujoco.mjtIntegrator, "mjINT_" + eng["integrator"].upper())
        for geom in spec.geoms:
            geom.solref, geom.solimp = eng["solref"], eng["solimp"]
    out_path.write_text(spec.to_xml())
    return out_path


def deploy_overrides(samples: dict[str, dict], controller_hz: float) -> dict:
    """The :class:`~hybridmimic_rl.eval.deploy.DeployCfg` fields the non-MJCF shifts set (plus the
    engine's physics dt); ``controller_hz``: the rate without the ``rate`` shift."""
    kw: dict = {"controller_hz": samples["rate"]["controller_hz"] if "rate" in samples else controller_hz}
    if "engine" in samples:
        kw["physics_dt"] = samples["engine"]["timestep"]
    if "latency" in samples:
        kw["obs_delay_steps"] = samples["latency"]["obs_delay_steps"]
        kw["action_delay_steps"] = samples["latency"]["action_delay_steps"]
    if "model" in samples:
        kw["model"] = "kinematic"
        kw["controller_model_path"] = samples["model"]["controller_mjcf"]
    if "push" in samples:
        kw["pushes"] = tuple((p["time_s"], tuple(p["dqvel"])) for p in samples["push"]["pushes"])
    return kw
