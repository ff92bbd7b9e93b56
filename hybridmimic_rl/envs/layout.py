"""The action / observation layout a deployment needs (ONNX metadata, ``policy.json``)."""

from __future__ import annotations

from robots.t1 import constants as C

from .actions import action_slices, action_terms
from .terms import obs_dim, obs_slices


def env_layout(env) -> dict:
    """Action / observation layout of ``env`` for ONNX metadata: names, slices, scales, gains, history."""
    sl = action_slices(env.variant)
    s = env.scales
    actions = {
        name: {"start": sl[name].start, "stop": sl[name].stop} for name, _ in action_terms(env.variant)
    }
    base = env.cfg.actions.joint_pos_base  # "reference": the offset is q_ref, not the default pose
    actions["q_cmd"].update(scale=s.q_scale.tolist(), offset=s.q_offset.tolist(), base=base)
    if env.cfg.is_hybrid:
        if "u_ref" in actions:
            actions["u_ref"].update(scale=s.u_scale.tolist(), offset=0.0)
        actions["xdot_cmd"].update(scale=s.xdot_scale.tolist(), offset=0.0, frame="base_heading")
        if "w" in actions:
            actions["w"].update(scale=s.w_scale, offset=s.w_offset)
    oc = env.cfg.observations
    pol = obs_slices(oc.policy)
    return {
        "variant": env.variant,
        "num_actions": env.num_actions,
        "action_clip": env.cfg.actions.clip,
        "actions": actions,
        "joint_names": list(C.JOINT_NAMES),
        "default_joint_pos": C.DEFAULT_JOINT_POS.tolist(),
        "K_P": env.controller.K_P.tolist(),
        "K_D": env.controller.K_D.tolist(),
        "tau_limit": C.TORQUE_LIMIT.tolist(),
        "fcs_w": [env.cfg.controller.fcs_w_contact, env.cfg.controller.fcs_w_swing]
        if env.cfg.uses_fcs
        else None,
        "controller": None
        if env.params is None
        else {
            "K_vel_lin": env.params.K_vel_lin,
            "K_vel_ang": env.params.K_vel_ang,
            "K_tau": env.params.K_tau_eff,
            "K_lin": env.params.K_lin,
            "K_ang": env.params.K_ang,
        },
        "observations": {
            "policy": {
                "history": env.cfg.observations.history,
                "order": "oldest_first",
                "frame_dim": obs_dim(oc.policy),
                "frame": {k: [v.start, v.stop] for k, v in pol.items()},
                "joint_pos_relative_to_default": True,
            },
            "critic": {
                "history": oc.history,
                "order": "oldest_first",
                "frame_dim": obs_dim(oc.policy) + obs_dim(oc.critic),
                "frame": {**{k: [v.start, v.stop] for k, v in pol.items()},
                          **{k: [v.start + obs_dim(oc.policy), v.stop + obs_dim(oc.policy)]
                             for k, v in obs_slices(oc.critic).items()}},
                "noise_free": True,
            },
        },
        "policy_dt": env.dt,
        "physics_dt": env.cfg.physics_dt,
        "motion_set": {  # the clips the policy was trained on (one for a single-clip task)
            "motion": str(env.cfg.command.motion),
            "clips": list(env.motion.names),
            "weights": list(env.sampler.weights),
            "durations_s": list(env.motion.durations_s),
        },
    }
