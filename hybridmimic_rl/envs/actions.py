"""Action layout and processing per variant (paper Sec. III, "the policy generates q_cmd, u_ref, w,
xdot_cmd").

Layouts (the raw action ``a`` is clipped to ``+-ActionsCfg.clip`` first):

=================  =====================================================  ==========
variant            action                                                 size
=================  =====================================================  ==========
beyondmimic        ``q_cmd``                                              23
hybrid             ``q_cmd | u_ref | w | xdot_cmd``                       23+23+2+6
hybrid_fcs         ``q_cmd | u_ref | xdot_cmd`` (w from the reference)    23+23+6
hybrid_fcs_rtc     ``q_cmd | xdot_cmd`` (no reference-torque cost, so     23+6
                   no ``u_ref``: paper Sec. V (iv))
=================  =====================================================  ==========

Scales (``ActionsCfg``; ours, the paper gives none):

* ``q_cmd = q_ref + s_q a`` with BeyondMimic's ``s_q = 0.25 tau_limit / K_P,BM`` for every variant,
  ``q_ref`` the reference joint positions of the step's observation (``ActionsCfg.joint_pos_base``
  ``"reference"``, the default; ``"default"``: BeyondMimic's ``q_cmd = q0 + s_q a``),
* ``u_ref = s_u tau_limit a`` (``s_u = 0.2``: a unit action asks for 20 % of the torque limit),
* ``w = s_w a + w0`` (``s_w = 1, w0 = 0``: ``sigmoid(w) = 0.5`` at a zero action),
* ``xdot_cmd`` = ``[0.5 a_lin m/s; 0.5 a_ang rad/s]`` in the base *heading* frame (yaw only), rotated
  to the world once per policy step (with the heading at the start of the step) before eq. 10:
  heading-invariant actions, as in the public port (opt-in ``ActionsCfg.xdot_base="reference"``:
  plus the reference trunk's world ``[v; omega]`` of the step's observation).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from hybridmimic_rl.math.quat import quat_apply, yaw_quat
from robots.t1 import constants as C

from .config import MimicEnvCfg
from .variants import Variant, get_variant

n = C.NUM_JOINTS


def action_terms(variant: str | Variant) -> tuple[tuple[str, int], ...]:
    """``(name, size)`` of the action's parts, in order, for a variant (or its name)."""
    v = get_variant(variant)
    if not v.hybrid:
        return (("q_cmd", n),)
    u_ref = (("u_ref", n),) if v.reference_torque_cost else ()  # u_ref only acts through that cost
    w = (("w", 2),) if v.learned_contact else ()
    return (("q_cmd", n), *u_ref, *w, ("xdot_cmd", 6))


def action_slices(variant: str | Variant) -> dict[str, slice]:
    out, i = {}, 0
    for name, d in action_terms(variant):
        out[name] = slice(i, i + d)
        i += d
    return out


def action_dim(variant: str | Variant) -> int:
    return sum(d for _, d in action_terms(variant))


@dataclass
class ActionScales:
    """Per-entry scale and offset of every action term (tensors on the env device)."""

    q_scale: torch.Tensor  # (n,)
    q_offset: torch.Tensor  # (n,) default pose
    u_scale: torch.Tensor  # (n,) s_u tau_limit
    w_scale: float
    w_offset: float
    xdot_scale: torch.Tensor  # (6,)
    q_from_reference: bool = False  # q_cmd = q_ref + s_q a (ActionsCfg.joint_pos_base "reference")
    xdot_from_reference: bool = False  # xdot_cmd = xdot_ref + R s_x a (ActionsCfg.xdot_base "reference")

    @classmethod
    def from_cfg(cls, cfg: MimicEnvCfg, device: torch.device) -> ActionScales:
        a = cfg.actions
        f = dict(dtype=torch.float32, device=device)
        return cls(
            q_scale=torch.tensor(a.joint_pos_scale, **f),
            q_offset=torch.tensor(C.DEFAULT_JOINT_POS, **f),
            u_scale=a.u_ref_scale * torch.tensor(C.TORQUE_LIMIT, **f),
            w_scale=a.w_scale,
            w_offset=a.w_offset,
            xdot_scale=torch.tensor([a.xdot_lin_scale] * 3 + [a.xdot_ang_scale] * 3, **f),
            q_from_reference=a.joint_pos_base == "reference",
            xdot_from_reference=a.xdot_base == "reference",
        )


def check_actions(actions: torch.Tensor, num_envs: int, num_actions: int) -> None:
    """Clear errors for a wrong shape or non-finite entries (never let NaN reach the simulator)."""
    if not isinstance(actions, torch.Tensor):
        raise TypeError(f"MimicEnv.step: actions must be a torch.Tensor, got {type(actions).__name__}")
    if tuple(actions.shape) != (num_envs, num_actions):
        raise ValueError(
            f"MimicEnv.step: actions must have shape ({num_envs}, {num_actions}), got {tuple(actions.shape)}"
        )
    if not bool(torch.isfinite(actions).all()):
        bad = torch.nonzero(~torch.isfinite(actions).all(-1)).flatten().tolist()
        raise ValueError(f"MimicEnv.step: actions contain NaN/inf in env(s) {bad[:10]}")


def heading_to_world(xdot_heading: torch.Tensor, base_quat: torch.Tensor) -> torch.Tensor:
    """Rotate ``[v; omega]`` given in the base heading frame into the world frame."""
    q = yaw_quat(base_quat)
    return torch.cat([quat_apply(q, xdot_heading[:, :3]), quat_apply(q, xdot_heading[:, 3:])], dim=-1)


def process_actions(
    a: torch.Tensor,
    variant: str | Variant,
    s: ActionScales,
    base_quat: torch.Tensor,
    ref_contact: torch.Tensor | None,
    fcs_values: tuple[float, float],
    q_ref: torch.Tensor | None = None,
    xdot_ref: torch.Tensor | None = None,
) -> dict[str, torch.Tensor]:
    """Raw action -> ``q_cmd``, and for hybrid variants ``u_ref``, ``w``, ``xdot_cmd`` (world).
    ``q_ref (N, n)``: the reference joint positions of the step's observation, the base of ``q_cmd``
    when ``s.q_from_reference``; ``xdot_ref (N, 6)``: the reference trunk's world ``[v; omega]`` of
    that step, added to ``xdot_cmd`` when ``s.xdot_from_reference``."""
    variant = get_variant(variant)
    sl = action_slices(variant)
    if s.q_from_reference:
        if q_ref is None:
            raise ValueError("joint_pos_base 'reference' needs the reference joint positions q_ref")
        base = q_ref
    else:
        base = s.q_offset
    out = {"q_cmd": base + s.q_scale * a[:, sl["q_cmd"]]}
    if not variant.hybrid:
        return out
    if "u_ref" in sl:
        out["u_ref"] = s.u_scale * a[:, sl["u_ref"]]
    if "w" in sl:
        out["w"] = s.w_scale * a[:, sl["w"]] + s.w_offset
    else:
        if ref_contact is None:
            raise ValueError("FCS variants need the reference contact labels")
        w_c, w_s = fcs_values
        out["w"] = torch.where(
            ref_contact > 0.5, torch.full_like(ref_contact, w_c), torch.full_like(ref_contact, w_s)
        )
    out["xdot_cmd"] = heading_to_world(s.xdot_scale * a[:, sl["xdot_cmd"]], base_quat)
    if s.xdot_from_reference:
        if xdot_ref is None:
            raise ValueError("xdot_base 'reference' needs the reference trunk velocity xdot_ref")
        out["xdot_cmd"] = out["xdot_cmd"] + xdot_ref
    return out
