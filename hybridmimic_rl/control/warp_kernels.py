"""Warp kernels of the HybridMimic centroidal controller (paper eqs. 4-12), float32.

Maths as in ``centroidal_torch`` (see it for the derivation): Q = 2 (J_a^T W J_a + D) and
c = 2 J_a^T W u_ref from the actuated rows of the foot Jacobians (eq. 11), the SRB constraint
G F = h with h = [m b_lin; I_c b_ang], b = xddot_cmd - g_hat and xddot_cmd = K_vel (xdot_cmd - xdot)
(eqs. 4, 10), the closed-form optimum F* = -z + Z lambda with Z = Q^-1 G^T, z = Q^-1 c,
lambda = (G Z)^-1 (h + G z) (eq. 12, Jacobi-equilibrated clamped-pivot Cholesky), and
u_ff = clip(H[6:] - J_a^T F*, +-tau_limit) (eq. 7), optionally with ctrl = u_ff + K_P (q_cmd - q)
- K_D qdot (eqs. 5-6).

Three layouts of the same maths (``CentroidalWarp(layout=...)``):

* ``fused_kernel``: one thread per world does everything (Q assembly by outer products, both
  solves, u_ff). Few launches, but one thread's serial chain (~5 k dependent flops with spilled
  12x12 temporaries) sets the latency.
* ``split``: ``assemble_kernel`` (one thread per (world, entry of Q's upper triangle or c): 90
  threads per world, each a 23-term dot product), ``solve_kernel`` (one thread per world: build
  G / h, the 12x12 and 6x6 solves, F*) and ``torque_kernel`` (one thread per (world, joint):
  u_ff, PD sum). Three launches; the two O(n) stages run with 90x / 23x more threads.
* ``split_rhs``: as ``split``, with the solve stage cut in two: ``column_solve_kernel`` (one
  thread per (world, right-hand side): 7 threads each factor Q and do one of the 7 solves) and
  ``multiplier_kernel`` (one thread per world: the 6x6 system and F*). Four launches; the serial
  chain per thread is one 12x12 factorisation + one solve instead of + seven.
"""

from __future__ import annotations

import warp as wp

from .warp_linalg import chol6, chol12, cholsolve6, cholsolve12, mat6, mat6x12, mat12, mat12x6, vec6, vec12

NQ_UPPER = 78  # entries of the upper triangle of the 12x12 Q
NQ_THREADS = NQ_UPPER + 12  # + the 12 entries of c


@wp.func
def contact_G(e: int, r: wp.array2d(dtype=wp.float32), r_offset: wp.array2d(dtype=wp.float32)):
    """G = [[I, 0, I, 0], [[r_1]x, I, [r_2]x, I]] (6x12) of world ``e`` (eq. 4; r = r + offset)."""
    G = mat6x12()
    for f in range(2):
        o = 6 * f
        rx = r[e, 3 * f] + r_offset[e, 3 * f]
        ry = r[e, 3 * f + 1] + r_offset[e, 3 * f + 1]
        rz = r[e, 3 * f + 2] + r_offset[e, 3 * f + 2]
        for i in range(3):
            G[i, o + i] = 1.0
            G[3 + i, o + 3 + i] = 1.0
        G[3, o + 1] = -rz
        G[3, o + 2] = ry
        G[4, o + 0] = rz
        G[4, o + 2] = -rx
        G[5, o + 0] = -ry
        G[5, o + 1] = rx
    return G


@wp.func
def srb_h(
    e: int,
    m: wp.array(dtype=wp.float32),
    mass_scale: wp.array(dtype=wp.float32),
    I_c: wp.array2d(dtype=wp.float32),
    inertia_scale: wp.array(dtype=wp.float32),
    xdot: wp.array2d(dtype=wp.float32),
    xdot_cmd: wp.array2d(dtype=wp.float32),
    K_vel: wp.array(dtype=wp.float32),
    gravity: float,
    xddot_cmd: wp.array2d(dtype=wp.float32),
):
    """Writes xddot_cmd = K_vel (xdot_cmd - xdot) (eq. 10); returns h = [m b_lin; I_c b_ang],
    b = xddot_cmd - g_hat (eq. 4 with the randomised m, I_c of Table III)."""
    mass = m[e] * mass_scale[e]
    isc = inertia_scale[e]
    b = vec6()
    for i in range(6):
        xc = K_vel[i] * (xdot_cmd[e, i] - xdot[e, i])
        xddot_cmd[e, i] = xc
        b[i] = xc
    b[2] = b[2] + gravity
    h = vec6()
    for i in range(3):
        h[i] = mass * b[i]
        h[3 + i] = isc * (I_c[e, 3 * i] * b[3] + I_c[e, 3 * i + 1] * b[4] + I_c[e, 3 * i + 2] * b[5])
    return h


@wp.func
def equilibrated_chol12(Q: mat12, eps: float):
    """(L, s): s = diag(Q)^-1/2 and L L^T = S Q S with S = diag(s) (clamped pivots)."""
    s = vec12()
    for a in range(12):
        s[a] = 1.0 / wp.sqrt(Q[a, a])
    Qs = mat12()
    for a in range(12):
        for bb in range(12):
            Qs[a, bb] = Q[a, bb] * s[a] * s[bb]
    return chol12(Qs, eps), s


@wp.func
def rhs_column(j: int, G: mat6x12, c: vec12, s: vec12):
    """Column j of the scaled right-hand sides [S G^T, S c] (j < 6: row j of G; j = 6: c)."""
    g = vec12()
    for a in range(12):
        if j < 6:
            g[a] = G[j, a] * s[a]
        else:
            g[a] = c[a] * s[a]
    return g


@wp.func
def wrench_from_solves(Z: mat12x6, z: vec12, G: mat6x12, h: vec6, eps: float):
    """F* = -z + Z lambda, lambda = (G Z)^-1 (h + G z) (eq. 12), equilibrated 6x6 Cholesky."""
    M = G @ Z  # 6x6 SPD
    M = 0.5 * (M + wp.transpose(M))
    rhs = h + G @ z
    t = vec6()
    for i in range(6):
        t[i] = 1.0 / wp.sqrt(M[i, i])
    Ms = mat6()
    for i in range(6):
        rhs[i] = rhs[i] * t[i]
        for j in range(6):
            Ms[i, j] = M[i, j] * t[i] * t[j]
    lam = cholsolve6(chol6(Ms, eps), rhs)
    for i in range(6):
        lam[i] = lam[i] * t[i]
    return Z @ lam - z


@wp.func
def solve_wrench(Q: mat12, c: vec12, G: mat6x12, h: vec6, eps: float):
    """F* (eq. 12) for the SPD Q: Z = Q^-1 G^T, z = Q^-1 c by one equilibrated Cholesky."""
    L, s = equilibrated_chol12(Q, eps)
    Z = mat12x6()
    for j in range(6):
        y = cholsolve12(L, rhs_column(j, G, c, s))
        for a in range(12):
            Z[a, j] = y[a] * s[a]
    yz = cholsolve12(L, rhs_column(6, G, c, s))
    z = vec12()
    for a in range(12):
        z[a] = yz[a] * s[a]
    return wrench_from_solves(Z, z, G, h, eps)


@wp.func
def joint_torque(
    e: int,
    k: int,
    v: float,
    tau_limit: wp.array(dtype=wp.float32),
    with_pd: int,
    clip_ctrl: int,
    q_cmd: wp.array2d(dtype=wp.float32),
    qpos: wp.array2d(dtype=wp.float32),
    qvel: wp.array2d(dtype=wp.float32),
    K_P: wp.array(dtype=wp.float32),
    K_D: wp.array(dtype=wp.float32),
    u_ff: wp.array2d(dtype=wp.float32),
    u_ff_raw: wp.array2d(dtype=wp.float32),
    ctrl: wp.array2d(dtype=wp.float32),
    ctrl_copy: wp.array2d(dtype=wp.float32),
):
    """Joint k of world e: u_ff_raw = v = (H[6:] - J_a^T F*)_k, u_ff = clip(v) (eq. 7) and, with
    ``with_pd``, ctrl = u_ff + K_P (q_cmd - q) - K_D qdot (eqs. 5-6), clipped when ``clip_ctrl``
    (also written to ``ctrl_copy`` when that has rows)."""
    u_ff_raw[e, k] = v
    tl = tau_limit[k]
    uc = wp.clamp(v, -tl, tl)
    u_ff[e, k] = uc
    if with_pd != 0:
        u = uc + K_P[k] * (q_cmd[e, k] - qpos[e, 7 + k]) - K_D[k] * qvel[e, 6 + k]
        if clip_ctrl != 0:
            u = wp.clamp(u, -tl, tl)
        ctrl[e, k] = u
        if ctrl_copy.shape[0] > 0:
            ctrl_copy[e, k] = u


@wp.kernel(module="unique")
def fused_kernel(
    J: wp.array3d(dtype=wp.float32),  # (N, 12, nv)
    H: wp.array2d(dtype=wp.float32),  # (N, nv)
    r: wp.array2d(dtype=wp.float32),  # (N, 6)
    m: wp.array(dtype=wp.float32),  # (N,)
    I_c: wp.array2d(dtype=wp.float32),  # (N, 9)
    xdot: wp.array2d(dtype=wp.float32),  # (N, 6)
    xdot_cmd: wp.array2d(dtype=wp.float32),  # (N, 6)
    u_ref: wp.array2d(dtype=wp.float32),  # (N, n)
    w: wp.array2d(dtype=wp.float32),  # (N, 2)
    mass_scale: wp.array(dtype=wp.float32),
    inertia_scale: wp.array(dtype=wp.float32),
    jac_scale: wp.array(dtype=wp.float32),
    r_offset: wp.array2d(dtype=wp.float32),  # (N, 6)
    W: wp.array(dtype=wp.float32),  # (n,) K_tau / tau_limit^2
    tau_limit: wp.array(dtype=wp.float32),  # (n,)
    K_vel: wp.array(dtype=wp.float32),  # (6,)
    K_contact: wp.array(dtype=wp.float32),  # (6,)
    gravity: float,
    w_min: float,
    w_max: float,
    eps: float,
    with_pd: int,
    clip_ctrl: int,
    q_cmd: wp.array2d(dtype=wp.float32),  # (N, n) or (0, n)
    qpos: wp.array2d(dtype=wp.float32),  # (N, nq)
    qvel: wp.array2d(dtype=wp.float32),  # (N, nv)
    K_P: wp.array(dtype=wp.float32),
    K_D: wp.array(dtype=wp.float32),
    F_star: wp.array2d(dtype=wp.float32),  # (N, 12)
    u_ff: wp.array2d(dtype=wp.float32),  # (N, n)
    u_ff_raw: wp.array2d(dtype=wp.float32),  # (N, n)
    xddot_cmd: wp.array2d(dtype=wp.float32),  # (N, 6)
    ctrl: wp.array2d(dtype=wp.float32),  # (N, n) or (0, n)
    ctrl_copy: wp.array2d(dtype=wp.float32),  # (N, n) or (0, n)
):
    """One thread per world: the whole controller (module docstring)."""
    e = wp.tid()
    js = jac_scale[e]
    n = u_ref.shape[1]
    Q = mat12()  # Q = 2 (J_a^T W J_a + D), c = 2 J_a^T W u_ref  (eq. 11)
    c = vec12()
    for k in range(n):
        jk = vec12()
        for a in range(12):
            jk[a] = J[e, a, 6 + k] * js
        wk = 2.0 * W[k]
        Q += wp.outer(jk, jk * wk)
        c += jk * (wk * u_ref[e, k])
    for a in range(12):
        wi = wp.clamp(w[e, a // 6], w_min, w_max)
        Q[a, a] = Q[a, a] + 2.0 * wp.exp(-wi) * K_contact[a % 6]
    h = srb_h(e, m, mass_scale, I_c, inertia_scale, xdot, xdot_cmd, K_vel, gravity, xddot_cmd)
    F = solve_wrench(Q, c, contact_G(e, r, r_offset), h, eps)
    for a in range(12):
        F_star[e, a] = F[a]
    for k in range(n):
        v = H[e, 6 + k]
        for a in range(12):
            v -= J[e, a, 6 + k] * js * F[a]
        joint_torque(e, k, v, tau_limit, with_pd, clip_ctrl, q_cmd, qpos, qvel, K_P, K_D,
                     u_ff, u_ff_raw, ctrl, ctrl_copy)  # fmt: skip


@wp.kernel(module="unique")
def assemble_kernel(
    J: wp.array3d(dtype=wp.float32),  # (N, 12, nv)
    u_ref: wp.array2d(dtype=wp.float32),  # (N, n)
    w: wp.array2d(dtype=wp.float32),  # (N, 2)
    jac_scale: wp.array(dtype=wp.float32),
    W: wp.array(dtype=wp.float32),  # (n,) K_tau / tau_limit^2
    K_contact: wp.array(dtype=wp.float32),  # (6,)
    w_min: float,
    w_max: float,
    Q: wp.array3d(dtype=wp.float32),  # (N, 12, 12) out
    c: wp.array2d(dtype=wp.float32),  # (N, 12) out
):
    """Thread (e, t): t < 78 -> Q[a, b] = Q[b, a] of the upper-triangle entry t (eq. 11 with the
    e^{-w} contact term on the diagonal); t >= 78 -> c[t - 78]. One 23-term dot product each."""
    e, t = wp.tid()
    js = jac_scale[e]
    n = u_ref.shape[1]
    if t >= NQ_UPPER:
        a = t - NQ_UPPER
        v = wp.float32(0.0)
        for k in range(n):
            v += W[k] * J[e, a, 6 + k] * u_ref[e, k]
        c[e, a] = 2.0 * js * v
        return
    a = wp.int32(0)
    rem = t
    while rem >= 12 - a:  # row-major upper triangle: row a holds 12 - a entries
        rem -= 12 - a
        a += 1
    b = a + rem
    v = wp.float32(0.0)
    for k in range(n):
        v += W[k] * J[e, a, 6 + k] * J[e, b, 6 + k]
    v = 2.0 * js * js * v
    if a == b:
        wi = wp.clamp(w[e, a // 6], w_min, w_max)
        v += 2.0 * wp.exp(-wi) * K_contact[a % 6]
    Q[e, a, b] = v
    Q[e, b, a] = v


@wp.func
def load_Qc(e: int, Q_in: wp.array3d(dtype=wp.float32), c_in: wp.array2d(dtype=wp.float32)):
    """World e's assembled Q (12x12) and c (12) of eq. 11 from ``assemble_kernel``'s outputs."""
    Q = mat12()
    c = vec12()
    for a in range(12):
        c[a] = c_in[e, a]
        for b in range(12):
            Q[a, b] = Q_in[e, a, b]
    return Q, c


@wp.kernel(module="unique")
def solve_kernel(
    Q_in: wp.array3d(dtype=wp.float32),  # (N, 12, 12)
    c_in: wp.array2d(dtype=wp.float32),  # (N, 12)
    r: wp.array2d(dtype=wp.float32),  # (N, 6)
    m: wp.array(dtype=wp.float32),
    I_c: wp.array2d(dtype=wp.float32),  # (N, 9)
    xdot: wp.array2d(dtype=wp.float32),
    xdot_cmd: wp.array2d(dtype=wp.float32),
    mass_scale: wp.array(dtype=wp.float32),
    inertia_scale: wp.array(dtype=wp.float32),
    r_offset: wp.array2d(dtype=wp.float32),
    K_vel: wp.array(dtype=wp.float32),
    gravity: float,
    eps: float,
    F_star: wp.array2d(dtype=wp.float32),  # (N, 12) out
    xddot_cmd: wp.array2d(dtype=wp.float32),  # (N, 6) out
):
    """One thread per world: G, h, the equilibrated solves and F* (eq. 12) from the assembled Q, c."""
    e = wp.tid()
    Q, c = load_Qc(e, Q_in, c_in)
    h = srb_h(e, m, mass_scale, I_c, inertia_scale, xdot, xdot_cmd, K_vel, gravity, xddot_cmd)
    F = solve_wrench(Q, c, contact_G(e, r, r_offset), h, eps)
    for a in range(12):
        F_star[e, a] = F[a]


@wp.kernel(module="unique")
def column_solve_kernel(
    Q_in: wp.array3d(dtype=wp.float32),  # (N, 12, 12)
    c_in: wp.array2d(dtype=wp.float32),  # (N, 12)
    r: wp.array2d(dtype=wp.float32),  # (N, 6)
    r_offset: wp.array2d(dtype=wp.float32),
    eps: float,
    Zz: wp.array3d(dtype=wp.float32),  # (N, 7, 12) out: rows 0-5 = columns of Z, row 6 = z
):
    """Thread (e, j), j < 7: the equilibrated Cholesky of Q (each thread its own copy) and the one
    solve of right-hand side j (G row j, or c for j = 6): the 7 solves of eq. 12 in parallel."""
    e, j = wp.tid()
    Q, c = load_Qc(e, Q_in, c_in)
    L, s = equilibrated_chol12(Q, eps)
    y = cholsolve12(L, rhs_column(j, contact_G(e, r, r_offset), c, s))
    for a in range(12):
        Zz[e, j, a] = y[a] * s[a]


@wp.kernel(module="unique")
def multiplier_kernel(
    Zz: wp.array3d(dtype=wp.float32),  # (N, 7, 12)
    r: wp.array2d(dtype=wp.float32),  # (N, 6)
    m: wp.array(dtype=wp.float32),
    I_c: wp.array2d(dtype=wp.float32),  # (N, 9)
    xdot: wp.array2d(dtype=wp.float32),
    xdot_cmd: wp.array2d(dtype=wp.float32),
    mass_scale: wp.array(dtype=wp.float32),
    inertia_scale: wp.array(dtype=wp.float32),
    r_offset: wp.array2d(dtype=wp.float32),
    K_vel: wp.array(dtype=wp.float32),
    gravity: float,
    eps: float,
    F_star: wp.array2d(dtype=wp.float32),  # (N, 12) out
    xddot_cmd: wp.array2d(dtype=wp.float32),  # (N, 6) out
):
    """One thread per world: h, lambda and F* (eq. 12) from the 7 solves of ``column_solve_kernel``."""
    e = wp.tid()
    Z = mat12x6()
    z = vec12()
    for a in range(12):
        z[a] = Zz[e, 6, a]
        for j in range(6):
            Z[a, j] = Zz[e, j, a]
    h = srb_h(e, m, mass_scale, I_c, inertia_scale, xdot, xdot_cmd, K_vel, gravity, xddot_cmd)
    F = wrench_from_solves(Z, z, contact_G(e, r, r_offset), h, eps)
    for a in range(12):
        F_star[e, a] = F[a]


@wp.kernel(module="unique")
def torque_kernel(
    J: wp.array3d(dtype=wp.float32),  # (N, 12, nv)
    H: wp.array2d(dtype=wp.float32),  # (N, nv)
    F_star: wp.array2d(dtype=wp.float32),  # (N, 12)
    jac_scale: wp.array(dtype=wp.float32),
    tau_limit: wp.array(dtype=wp.float32),
    with_pd: int,
    clip_ctrl: int,
    q_cmd: wp.array2d(dtype=wp.float32),
    qpos: wp.array2d(dtype=wp.float32),
    qvel: wp.array2d(dtype=wp.float32),
    K_P: wp.array(dtype=wp.float32),
    K_D: wp.array(dtype=wp.float32),
    u_ff: wp.array2d(dtype=wp.float32),
    u_ff_raw: wp.array2d(dtype=wp.float32),
    ctrl: wp.array2d(dtype=wp.float32),
    ctrl_copy: wp.array2d(dtype=wp.float32),
):
    """Thread (e, k): u_ff of joint k (eq. 7) and the PD sum (eqs. 5-6)."""
    e, k = wp.tid()
    js = jac_scale[e]
    v = H[e, 6 + k]
    for a in range(12):
        v -= J[e, a, 6 + k] * js * F_star[e, a]
    joint_torque(e, k, v, tau_limit, with_pd, clip_ctrl, q_cmd, qpos, qvel, K_P, K_D,
                 u_ff, u_ff_raw, ctrl, ctrl_copy)  # fmt: skip
