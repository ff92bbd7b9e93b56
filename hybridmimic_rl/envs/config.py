"""Configuration of :class:`~hybridmimic_rl.envs.mimic_env.MimicEnv` (plain dataclasses).

Numbers come from the paper (Tables I-IV) unless marked "BeyondMimic" (Liao et al. 2025, the
public ``whole_body_tracking`` task config) or "ours" (a choice the paper does not make; the
reason is given next to it).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from robots.t1 import constants as C

from . import observations as O
from . import rewards as R
from . import terminations as T
from .terms import ObsTerm, RewardTerm, TerminationTerm, terms_of
from .variants import VARIANTS, Variant, get_variant

# ActionsCfg.joint_pos_base: what a zero q_cmd action commands
JOINT_POS_BASES = ("default", "reference")
# ActionsCfg.xdot_base: what a zero xdot_cmd action commands
XDOT_BASES = ("zero", "reference")

# Tracked bodies of the BeyondMimic tracking rewards: trunk, waist, hips, shanks, feet,
# shoulders, elbows, hands (T1 names of BeyondMimic's G1 body list).
TRACKED_BODIES: tuple[str, ...] = (
    "Trunk",
    "Waist",
    "Hip_Roll_Left",
    "Shank_Left",
    "left_foot_link",
    "Hip_Roll_Right",
    "Shank_Right",
    "right_foot_link",
    "AL1",
    "AL3",
    "left_hand_link",
    "AR1",
    "AR3",
    "right_hand_link",
)


def _reward(func, weight: float, group: str = "tracking", **params) -> RewardTerm:
    return field(default_factory=lambda: RewardTerm(func, weight, dict(params), group))


def _obs(func, dim: int, noise: float = 0.0, enabled: bool = True) -> ObsTerm:
    return field(default_factory=lambda: ObsTerm(func, dim, noise, enabled))


def _termination(func, **params) -> TerminationTerm:
    return field(default_factory=lambda: TerminationTerm(func, dict(params)))


@dataclass
class RewardsCfg:
    """Table II, one entry per term (:class:`~hybridmimic_rl.envs.terms.RewardTerm`). Tracking
    terms follow BeyondMimic (``exp(-eps / sigma^2)``: the paper's caption drops the minus sign).
    ``scale_by_dt``: every term is multiplied by the policy dt (0.02 s), as Isaac Lab's reward
    manager does, so the paper's weights keep BeyondMimic's meaning. A term of weight 0 is off."""

    anchor_pos: RewardTerm = _reward(R.anchor_pos, 0.7, sigma=0.3)
    anchor_ori: RewardTerm = _reward(R.anchor_ori, 0.7, sigma=0.4)
    body_pos: RewardTerm = _reward(R.body_pos, 1.0, sigma=0.2)
    body_ori: RewardTerm = _reward(R.body_ori, 1.0, sigma=0.3)
    body_lin_vel: RewardTerm = _reward(R.body_lin_vel, 1.0, sigma=0.5)
    body_ang_vel: RewardTerm = _reward(R.body_ang_vel, 1.25, sigma=2.09)
    action_rate: RewardTerm = _reward(R.action_rate, -0.08, "regularisation")
    undesired_contacts: RewardTerm = _reward(R.undesired_contacts, -0.5, "regularisation", threshold=1.0)  # N
    # HybridMimic terms (only for the hybrid variants); contact_state / torque_limit are
    # penalties written as -sum(...) in the paper, hence positive weights.
    grf: RewardTerm = _reward(R.grf, 0.15, "hybrid", sigma=100.0)
    contact_state: RewardTerm = _reward(R.contact_state, 0.5, "hybrid")
    torque_limit: RewardTerm = _reward(R.torque_limit, 0.1, "hybrid", soft_ratio=0.9)  # the paper's alpha
    centroidal_acc_lin: RewardTerm = _reward(R.centroidal_acc_lin, 0.1, "hybrid", sigma=6.0)
    centroidal_acc_ang: RewardTerm = _reward(R.centroidal_acc_ang, 0.1, "hybrid", sigma=12.0)
    tracked_bodies: tuple[str, ...] = TRACKED_BODIES
    undesired_contact_bodies: tuple[str, ...] = C.UNDESIRED_CONTACT_BODIES
    # w_sim of the contact-state reward (and the viewer's contact trace): a foot is "in contact" above
    # this normal force; the paper names no value (ours)
    contact_force_threshold: float = 20.0  # N
    contact_logit: float = 5.0  # w_sim = +c / -c (ours: sigmoid(+-5) = 0.993 / 0.007)
    scale_by_dt: bool = True

    def active(self, hybrid: bool) -> dict[str, RewardTerm]:
        """The terms a variant computes: nonzero weight, the ``"hybrid"`` group only if ``hybrid``."""
        return {k: t for k, t in terms_of(self, RewardTerm).items()
                if t.weight != 0.0 and (hybrid or t.group != "hybrid")}  # fmt: skip

    def names(self, group: str) -> tuple[str, ...]:
        """Names of the terms of a group, in declaration order."""
        return tuple(k for k, t in terms_of(self, RewardTerm).items() if t.group == group)


@dataclass
class PolicyObsCfg:
    """Actor frame (Table I, baseline observation) with Table III's uniform noise half-widths."""

    q_ref: ObsTerm = _obs(O.q_ref, C.NUM_JOINTS)
    qd_ref: ObsTerm = _obs(O.qd_ref, C.NUM_JOINTS)
    base_lin_vel_b: ObsTerm = _obs(O.base_lin_vel_b, 3, noise=0.5)  # m/s
    base_ang_vel_b: ObsTerm = _obs(O.base_ang_vel_b, 3, noise=0.2)  # rad/s
    q: ObsTerm = _obs(O.q, C.NUM_JOINTS, noise=0.02)  # rad
    qd: ObsTerm = _obs(O.qd, C.NUM_JOINTS, noise=0.5)  # rad/s
    # ours, off: the reference's travel velocity (not in Table I; observations.py says why)
    ref_base_lin_vel_b: ObsTerm = _obs(O.ref_base_lin_vel_b, 3, enabled=False)


@dataclass
class CriticObsCfg:
    """Privileged critic terms (Table I), current step."""

    p_ref: ObsTerm = _obs(O.p_ref, 3)
    p: ObsTerm = _obs(O.p, 3)
    R_ref: ObsTerm = _obs(O.R_ref, 6)
    R: ObsTerm = _obs(O.R, 6)
    # ours, off: the reference's velocity and the clip phase (not in Table I; observations.py says why)
    ref_vel_w: ObsTerm = _obs(O.ref_vel_w, 6, enabled=False)
    clip_phase: ObsTerm = _obs(O.clip_phase, 1, enabled=False)


@dataclass
class ObservationsCfg:
    """Table I (actor: baseline, critic: privileged), the actor's history and Table III's noise."""

    history: int = 4
    noise: bool = True
    policy: PolicyObsCfg = field(default_factory=PolicyObsCfg)
    critic: CriticObsCfg = field(default_factory=CriticObsCfg)


@dataclass
class ActionsCfg:
    """Action layout and scales (ours, documented in ``actions.py``).

    ``q_cmd = q_base + s_q a``; ``u_ref = s_u tau_limit a``; ``w = s_w a + w0``;
    ``xdot_cmd = [s_x_lin a_lin; s_x_ang a_ang]`` in the heading (yaw) frame of the base,
    rotated to the world before eq. 10. ``s_q`` defaults to BeyondMimic's per-joint scale.

    ``joint_pos_base``: ``"reference"`` (the default, every variant) gives ``q_cmd = q_ref + s_q a``,
    the reference joint positions of the step's observation plus the scaled action, so that a zero
    action is the reference-PD tracker and the policy's PD targets correct the residual error (the
    paper's Sec. I: "joint-level PD targets for residual error correction"); ``"default"`` gives
    BeyondMimic's ``q_cmd = q_default + s_q a``. For the T1, ``s_q`` is 0.014-0.06 rad per unit and
    the deep poses of the Table V clips need ``|a|`` up to 36 from the default pose: with the
    default base, trained legs moved through 4-45 % of the reference's range, with the reference
    base 95-103 % (docs/RESULTS.md, "The legs hardly move"). Checkpoints written before this field
    existed were trained with ``"default"`` and are restored so (``rl.policy.LEGACY_ENV_FIELDS``).

    ``xdot_base`` (opt-in, ours): ``"zero"`` (the default) gives the ``xdot_cmd`` above, so a zero
    action asks eq. 10 for ``xddot_cmd = -K_vel xdot``, braking the centroidal velocity;
    ``"reference"`` adds the reference trunk's world velocity ``[v; omega]`` of the step's
    observation (the proxy for the reference's centroidal velocity), so a zero action commands the
    reference's travel (docs/RESULTS.md, "The residual action base, measured": at 5.7 min the
    Hybrid jump policy commands -0.13 m/s on average where the reference moves +0.04 m/s).
    """

    joint_pos_scale: tuple[float, ...] = tuple(float(s) for s in C.ACTION_SCALE_BEYONDMIMIC)
    joint_pos_base: str = "reference"  # "reference" (q_ref + s_q a) or "default" (BeyondMimic)
    u_ref_scale: float = 0.2
    w_scale: float = 1.0
    w_offset: float = 0.0
    xdot_lin_scale: float = 0.5  # m/s per unit action
    xdot_ang_scale: float = 0.5  # rad/s per unit action
    xdot_base: str = "zero"  # "zero" or "reference" (+ the reference trunk's [v; omega], world)
    clip: float = 100.0  # |a| clip before scaling (Isaac Lab style guard against exploding policies)


@dataclass
class ControllerCfg:
    """Table IV controller gains (K_tau set to 0 by the -RTC variant) and FCS contact values."""

    K_vel_lin: float = 5.0
    K_vel_ang: float = 10.0
    K_tau: float = 100.0
    K_lin: float = 1e-3
    K_ang: float = 0.02
    fcs_w_contact: float = 1.0
    fcs_w_swing: float = 0.0
    # FCS contact schedule (paper Fig. 4 caption): the reference foot is "in contact" below this
    # height (lowest point of the foot box); with fcs_contact_speed (m/s) also only while its sole
    # moves slower than that (ours, off by default)
    fcs_contact_height: float = 0.007  # m
    fcs_contact_speed: float | None = None
    # "auto": the fused graph-capturable Warp kernel on warp+cuda, torch otherwise; "warp" forces the
    # kernel on the warp backend (any device), "torch" forces the torch controller.
    kernel: str = "auto"
    # layout of the Warp kernels (``CentroidalWarp``): "split" (assemble / solve / torque kernels,
    # many threads per world), "split_rhs" (the 7 solves in parallel too) or "fused" (one thread
    # per world); block_dim: CUDA threads per block. The defaults are the fastest measured
    # (docs/PERF.md, "Controller")
    warp_layout: str = "fused"
    warp_block_dim: int = 64


@dataclass
class TerminationsCfg:
    """BeyondMimic's early terminations (one entry each) + time-out + physics failure."""

    enabled: bool = True
    anchor_height: TerminationTerm = _termination(T.anchor_height_term, threshold=0.25)  # |z - z_ref| (m)
    anchor_ori: TerminationTerm = _termination(T.anchor_ori_term, threshold=0.8)  # |g_b,z - g_ref,z|
    ee_height: TerminationTerm = _termination(T.ee_height_term, threshold=0.25)  # any foot/hand (m)
    ee_bodies: tuple[str, ...] = C.END_EFFECTOR_BODIES
    max_episode_s: float = 10.0  # Table IV
    max_abs_qvel: float = 1e3  # a world whose |qvel| exceeds this has exploded
    # backend.check() (buffer overflow -> SimOverflowError; mjc: auto-reset worlds) every k policy
    # steps, from the first. None: every step on cpu (cheap; mjc's auto-reset worlds caught at once),
    # every 50 steps (1 s) on cuda, where check() copies buffers to the host (a sync). NaN/exploded
    # worlds are caught every step on the device by ``physics_failure`` either way.
    check_interval: int | None = None

    def early(self) -> dict[str, TerminationTerm]:
        """The early-termination entries, ``{name: TerminationTerm}`` in declaration order."""
        return terms_of(self, TerminationTerm)

    def names(self) -> tuple[str, ...]:
        """Every termination the env logs: the early ones, then physics failure and time-out."""
        return (*self.early(), "physics_failure", "time_out")


@dataclass
class EventsCfg:
    """Table III domain randomisation; each row can be switched off (range 0 / flag False)."""

    enabled: bool = True
    # HybridMimic-input noise (controller model only): multipliers U(1-a, 1+a), offsets U(-a, a).
    ctrl_mass: float = 0.02
    ctrl_inertia: float = 0.02
    ctrl_jacobian: float = 0.02
    ctrl_r_offset: float = 0.02  # m
    # Initial state at reset (reference state + noise).
    init_joint_pos: float = 0.1  # rad
    # BeyondMimic's root pose / velocity perturbation at reset (x, y, z, roll, pitch, yaw).
    init_root_pose: tuple[float, ...] = (0.05, 0.05, 0.01, 0.1, 0.1, 0.2)
    init_root_vel: tuple[float, ...] = (0.5, 0.5, 0.2, 0.52, 0.52, 0.78)
    # Startup: CoM offset of these bodies (U(-a, a) per axis) and foot friction U(lo, hi).
    com_offset: float = 0.025
    com_bodies: tuple[str, ...] = ("Trunk",)
    foot_friction: tuple[float, float] | None = (0.3, 1.6)  # BeyondMimic's static-friction range; None: off
    # Pushes: interval U(lo, hi) seconds; velocity added to the base, ranges as init_root_vel.
    push_interval_s: tuple[float, float] = (1.0, 3.0)
    push_vel: tuple[float, ...] = (0.5, 0.5, 0.2, 0.52, 0.52, 0.78)


@dataclass
class CommandCfg:
    """The motion reference and BeyondMimic's adaptive (failure-weighted) start-phase sampling."""

    motion: str = "walk"  # built-in name or a clip file path
    adaptive: bool = True
    bin_s: float = 1.0  # one bin per second of the clip (BeyondMimic)
    adaptive_uniform_ratio: float = 0.1
    adaptive_kernel_size: int = 1
    adaptive_lambda: float = 0.8
    adaptive_alpha: float = 0.001
    # ours, off (BeyondMimic counts failures per bin): weigh each bin by its failures per visit
    # (envs.sampling says why: raw counts pile the starts up at the clip's end)
    adaptive_per_visit: bool = False
    fixed_start_phase: float | None = None  # seconds; Play configs use 0.0


@dataclass
class MimicEnvCfg:
    num_envs: int = 64
    backend: str = "mjc"  # "mjc" | "warp"
    device: str = "cpu"
    variant: str = "hybrid"
    seed: int = 0
    decimation: int = C.DECIMATION
    physics_dt: float = C.PHYSICS_DT
    backend_cfg: dict = field(default_factory=dict)
    # Capture the whole policy step (controller, physics, rewards, resets, observations) as one
    # CUDA graph and replay it (``step_graph.StepGraph``); None: on for backend "warp" on cuda
    # unless ``backend_cfg["graph"]`` is False (the eager reference path of bench/check_cuda.py).
    cuda_graph: bool | None = None
    rewards: RewardsCfg = field(default_factory=RewardsCfg)
    observations: ObservationsCfg = field(default_factory=ObservationsCfg)
    actions: ActionsCfg = field(default_factory=ActionsCfg)
    controller: ControllerCfg = field(default_factory=ControllerCfg)
    terminations: TerminationsCfg = field(default_factory=TerminationsCfg)
    events: EventsCfg = field(default_factory=EventsCfg)
    command: CommandCfg = field(default_factory=CommandCfg)

    @property
    def policy_dt(self) -> float:
        return self.decimation * self.physics_dt

    def validate(self) -> None:
        if self.variant not in VARIANTS:
            raise ValueError(f"MimicEnvCfg.variant must be one of {list(VARIANTS)}, got {self.variant!r}")
        if self.backend not in ("mjc", "warp"):
            raise ValueError(f"MimicEnvCfg.backend must be 'mjc' or 'warp', got {self.backend!r}")
        if not isinstance(self.num_envs, int) or self.num_envs <= 0:
            raise ValueError(f"MimicEnvCfg.num_envs must be a positive int, got {self.num_envs!r}")
        if self.decimation < 1 or self.physics_dt <= 0:
            raise ValueError(f"MimicEnvCfg: bad decimation {self.decimation} / physics_dt {self.physics_dt}")
        if self.cuda_graph not in (None, True, False):
            raise ValueError(f"MimicEnvCfg.cuda_graph must be None, True or False, got {self.cuda_graph!r}")
        if self.cuda_graph and not (self.backend == "warp" and str(self.device).startswith("cuda")):
            raise ValueError(
                f"MimicEnvCfg.cuda_graph=True needs backend='warp' on a cuda device, got backend="
                f"{self.backend!r} device={self.device!r}"
            )
        if self.controller.kernel not in ("auto", "torch", "warp"):
            raise ValueError(
                f"ControllerCfg.kernel must be 'auto', 'torch' or 'warp', got {self.controller.kernel!r}"
            )
        if self.controller.warp_layout not in ("split", "split_rhs", "fused"):
            raise ValueError(
                "ControllerCfg.warp_layout must be 'split', 'split_rhs' or 'fused', "
                f"got {self.controller.warp_layout!r}"
            )
        if self.controller.warp_block_dim < 1:
            bd = self.controller.warp_block_dim
            raise ValueError(f"ControllerCfg.warp_block_dim must be >= 1, got {bd}")
        if self.controller.kernel == "warp" and self.backend != "warp":
            raise ValueError("ControllerCfg.kernel='warp' needs backend='warp' (the mjc backend uses torch)")
        ci = self.terminations.check_interval
        if ci is not None and (not isinstance(ci, int) or isinstance(ci, bool) or ci < 1):
            raise ValueError(f"TerminationsCfg.check_interval must be None or an int >= 1, got {ci!r}")
        if self.observations.history < 1:
            raise ValueError(f"ObservationsCfg.history must be >= 1, got {self.observations.history}")
        if len(self.actions.joint_pos_scale) != C.NUM_JOINTS:
            raise ValueError(f"ActionsCfg.joint_pos_scale needs {C.NUM_JOINTS} values")
        if self.actions.xdot_base not in XDOT_BASES:
            raise ValueError(
                f"ActionsCfg.xdot_base must be one of {list(XDOT_BASES)}, got {self.actions.xdot_base!r}"
            )
        if self.actions.joint_pos_base not in JOINT_POS_BASES:
            raise ValueError(
                f"ActionsCfg.joint_pos_base must be one of {list(JOINT_POS_BASES)}, "
                f"got {self.actions.joint_pos_base!r}"
            )
        for name in self.rewards.tracked_bodies + self.terminations.ee_bodies + self.events.com_bodies:
            if name not in C.BODY_NAMES:
                raise ValueError(f"MimicEnvCfg: unknown body {name!r}; bodies: {C.BODY_NAMES}")

    @property
    def uses_cuda_graph(self) -> bool:
        """Whether ``MimicEnv.step`` replays a captured whole-step CUDA graph (``cuda_graph``)."""
        cuda = self.backend == "warp" and str(self.device).startswith("cuda")
        auto = cuda and bool(self.backend_cfg.get("graph", True))
        return auto if self.cuda_graph is None else bool(self.cuda_graph)

    @property
    def variant_spec(self) -> Variant:
        """The :class:`~hybridmimic_rl.envs.variants.Variant` named by ``variant``."""
        return get_variant(self.variant)

    @property
    def is_hybrid(self) -> bool:
        return self.variant_spec.hybrid

    @property
    def uses_fcs(self) -> bool:
        return self.variant_spec.fixed_contact_schedule


# BeyondMimic's six tracking terms (the training progress line's "tracking" is their per-step sum).
TRACKING_TERMS: tuple[str, ...] = RewardsCfg().names("tracking")
# ``extras["log"]`` key prefix of the per-step solver-cap counts (``MimicEnv``: one key per
# ``sim.solver_cap_kinds`` entry, e.g. ``Metrics/solver_caps_iterations``): world-substeps of the
# step whose constraint solver stopped at ``opt.iterations`` / a line search at ``opt.ls_iterations``
SOLVER_CAPS_KEY = "Metrics/solver_caps"
