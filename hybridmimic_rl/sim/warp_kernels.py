"""Warp kernels of the mujoco_warp backend: controller inputs and per-foot contact wrenches.

All kernels read mujoco_warp Data/Model arrays (model arrays may be batched per world: index
``[worldid % arr.shape[0]]``) and write persistent float32 buffers that torch sees zero-copy.
"""

from __future__ import annotations

import warp as wp
from mujoco_warp._src.support import contact_force_fn, jac_dof
from mujoco_warp._src.types import vec5


@wp.kernel(enable_backward=False)
def foot_jac_kernel(
    body_parentid: wp.array[int],
    body_rootid: wp.array[int],
    dof_bodyid: wp.array[int],
    body_isdofancestor: wp.array2d[int],
    subtree_com: wp.array2d[wp.vec3],
    cdof: wp.array2d[wp.spatial_vector],
    site_xpos: wp.array2d[wp.vec3],
    foot_site: wp.array[int],
    foot_body: wp.array[int],
    # out
    foot_jac: wp.array4d[float],  # (N, 2, 6, nv)
    foot_pos: wp.array3d[float],  # (N, 2, 3)
):
    """Rows [jacp; jacr] of each sole site (MuJoCo's mj_jacSite), world frame."""
    w, k, dof = wp.tid()
    p = site_xpos[w, foot_site[k]]
    jp, jr = jac_dof(body_parentid, body_rootid, dof_bodyid, body_isdofancestor, subtree_com, cdof, p,
                     foot_body[k], dof, w)
    for i in range(3):
        foot_jac[w, k, i, dof] = jp[i]
        foot_jac[w, k, 3 + i, dof] = jr[i]
    if dof == 0:
        for i in range(3):
            foot_pos[w, k, i] = p[i]


@wp.kernel(enable_backward=False)
def centroidal_kernel(
    nbody: int,
    root: int,
    body_rootid: wp.array[int],
    body_mass: wp.array2d[float],
    body_inertia: wp.array2d[wp.vec3],
    xpos: wp.array2d[wp.vec3],
    xipos: wp.array2d[wp.vec3],
    ximat: wp.array2d[wp.mat33],
    subtree_com: wp.array2d[wp.vec3],
    cvel: wp.array2d[wp.spatial_vector],
    # out
    com_vel: wp.array2d[float],  # (N, 3)
    inertia_com: wp.array3d[float],  # (N, 3, 3)
    body_lin_vel: wp.array3d[float],  # (N, nb, 3)
    body_ang_vel: wp.array3d[float],  # (N, nb, 3)
):
    """CoM velocity, composite inertia about the CoM (world) and body-origin velocities.

    cvel = [omega; v] at subtree_com[rootid]; v(p) = v + omega x (p - subtree_com[rootid]).
    I_c = sum_b R_b diag(I_b) R_b^T + m_b (|d|^2 1 - d d^T), d = xipos_b - com.
    """
    w = wp.tid()
    bm = w % body_mass.shape[0]
    bi = w % body_inertia.shape[0]
    c = subtree_com[w, root]
    mv = wp.vec3(0.0)
    msum = float(0.0)  # noqa: UP018 (a mutable Warp variable)
    ic = wp.mat33(0.0)
    for b in range(1, nbody):
        v6 = cvel[w, b]
        om = wp.spatial_top(v6)
        vl = wp.spatial_bottom(v6)
        o = subtree_com[w, body_rootid[b]]
        v_origin = vl + wp.cross(om, xpos[w, b] - o)
        for i in range(3):
            body_lin_vel[w, b - 1, i] = v_origin[i]
            body_ang_vel[w, b - 1, i] = om[i]
        m = body_mass[bm, b]
        v_com = vl + wp.cross(om, xipos[w, b] - o)
        mv += m * v_com
        msum += m
        R = ximat[w, b]
        I = body_inertia[bi, b]
        ic += R * wp.diag(I) * wp.transpose(R)
        d = xipos[w, b] - c
        ic += m * (wp.dot(d, d) * wp.identity(3, float) - wp.outer(d, d))
    vc = mv / msum
    for i in range(3):
        com_vel[w, i] = vc[i]
        for j in range(3):
            inertia_com[w, i, j] = ic[i, j]


@wp.kernel(enable_backward=False)
def zero_contact_kernel(foot_wrench: wp.array3d[float], body_force: wp.array2d[float]):
    w, j = wp.tid()
    if j < 12:
        foot_wrench[w, j // 6, j % 6] = 0.0
    if j < body_force.shape[1]:
        body_force[w, j] = 0.0


@wp.kernel(enable_backward=False)
def contact_wrench_kernel(
    opt_cone: int,
    floor_geom: int,
    geom_bodyid: wp.array[int],
    foot_body: wp.array[int],
    foot_site: wp.array[int],
    site_xpos: wp.array2d[wp.vec3],
    naconmax: int,
    njmax: int,
    nacon: wp.array[int],
    contact_pos: wp.array[wp.vec3],
    contact_frame: wp.array[wp.mat33],
    contact_friction: wp.array[vec5],
    contact_dim: wp.array[int],
    contact_geom: wp.array[wp.vec2i],
    contact_efc_address: wp.array2d[int],
    contact_worldid: wp.array[int],
    contact_adhesion: wp.array[float],
    efc_force: wp.array2d[float],
    # out
    foot_wrench: wp.array3d[float],  # (N, 2, 6): [force; torque about sole site], world
    body_force: wp.array2d[float],  # (N, nb): |normal force| of floor contacts
):
    """Sum of each foot's floor-contact wrenches (like mj_contactForce + contact frame -> world)."""
    cid = wp.tid()
    if cid >= wp.min(nacon[0], naconmax):
        return
    g = contact_geom[cid]
    if g[0] != floor_geom and g[1] != floor_geom:
        return
    if contact_efc_address[cid, 0] < 0:
        return
    w = contact_worldid[cid]
    other = g[1]
    sign = float(1.0)  # noqa: UP018 (mutable Warp variable); the force in the contact frame acts on geom[1]
    if g[1] == floor_geom:
        other = g[0]
        sign = -1.0
    f_local = contact_force_fn(opt_cone, contact_frame, contact_friction, contact_dim, contact_efc_address,
                               contact_adhesion, efc_force, njmax, nacon, w, cid, False)
    f_world = contact_force_fn(opt_cone, contact_frame, contact_friction, contact_dim, contact_efc_address,
                               contact_adhesion, efc_force, njmax, nacon, w, cid, True)
    force = sign * wp.spatial_top(f_world)
    torque = sign * wp.spatial_bottom(f_world)
    b = geom_bodyid[other]
    wp.atomic_add(body_force, w, b - 1, wp.abs(f_local[0]))
    for k in range(2):
        if b == foot_body[k]:
            tq = torque + wp.cross(contact_pos[cid] - site_xpos[w, foot_site[k]], force)
            for i in range(3):
                wp.atomic_add(foot_wrench, w, k, i, force[i])
                wp.atomic_add(foot_wrench, w, k, 3 + i, tq[i])


@wp.kernel(enable_backward=False)
def masked_reset_kernel(
    mask: wp.array[bool],
    qpos_in: wp.array2d[float],
    qvel_in: wp.array2d[float],
    # out (mujoco_warp Data and the backend's contact buffers)
    qpos: wp.array2d[float],
    qvel: wp.array2d[float],
    time: wp.array[float],
    qacc_warmstart: wp.array2d[float],
    ctrl: wp.array2d[float],
    act: wp.array2d[float],
    qfrc_applied: wp.array2d[float],
    xfrc_applied: wp.array2d[wp.spatial_vector],
    foot_wrench: wp.array3d[float],
    body_contact_force: wp.array2d[float],
):
    """Worlds with ``mask[w]``: state := (qpos_in, qvel_in), time, warm start, controls, applied
    forces and contact outputs := 0.  This is the part of mujoco_warp's ``reset_data`` that the
    next ``step1`` does not recompute (kinematics, contacts and constraint rows are rebuilt there);
    one module-level kernel, so that the reset can live in a captured CUDA graph."""
    w = wp.tid()
    if not mask[w]:
        return
    for i in range(qpos.shape[1]):
        qpos[w, i] = qpos_in[w, i]
    for i in range(qvel.shape[1]):
        qvel[w, i] = qvel_in[w, i]
        qacc_warmstart[w, i] = 0.0
        qfrc_applied[w, i] = 0.0
    time[w] = 0.0
    for i in range(ctrl.shape[1]):
        ctrl[w, i] = 0.0
    for i in range(act.shape[1]):
        act[w, i] = 0.0
    for b in range(xfrc_applied.shape[1]):
        xfrc_applied[w, b] = wp.spatial_vector()
    for k in range(foot_wrench.shape[1]):
        for i in range(foot_wrench.shape[2]):
            foot_wrench[w, k, i] = 0.0
    for b in range(body_contact_force.shape[1]):
        body_contact_force[w, b] = 0.0


@wp.kernel(enable_backward=False)
def solver_cap_kernel(
    cap_bits: int,
    iter_bit: int,
    ls_bit: int,
    # in / out
    overflow: wp.array[int],
    solver_caps: wp.array2d[int],  # (N, 2): [iteration caps, line-search caps]
):
    """Count, per world, the substeps whose constraint solver stopped at its iteration cap
    (mujoco_warp's ``OverflowType.ITERATIONS``) or a line search at its cap (``LS_ITERATIONS``), and
    clear those two bits of the sticky ``overflow`` mask, so every substep is counted anew and only
    real buffer overflows stay for ``check()``. Launched after every ``step2`` (the solver's
    half); the counts are read and zeroed by the env once per policy step (a logged metric
    instead of one printed line per event)."""
    w = wp.tid()
    bits = overflow[w]
    if bits & cap_bits:
        if bits & iter_bit:
            solver_caps[w, 0] = solver_caps[w, 0] + 1
        if bits & ls_bit:
            solver_caps[w, 1] = solver_caps[w, 1] + 1
        overflow[w] = bits & ~cap_bits
