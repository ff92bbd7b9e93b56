"""Fused Warp kernel of the HybridMimic centroidal controller (paper eqs. 4-12), one thread per world.

The kernel does all per-world work of ``centroidal_torch`` in one launch: assemble Q (12x12), c
and G from the actuated rows of J (eq. 11), equilibrate, clamped-pivot Cholesky of Q and of
M = G Q^-1 G^T (6x6), F* (eq. 12), u_ff = clip(H[6:] - J_a^T F*) (eq. 7), and optionally
``ctrl = u_ff + K_P (q_cmd - q) - K_D qdot`` (eqs. 5-6). Float32 only. It reads J's actuated
columns once to build Q and once for u_ff; all temporaries are fixed-size Warp matrices.

``CentroidalWarp`` owns the persistent outputs (and default randomisation buffers), so a
``launch`` on fixed input arrays can be captured in a CUDA graph.
"""

from __future__ import annotations

import numpy as np
import torch
import warp as wp

from robots.t1.constants import NUM_DOF, NUM_JOINTS, NUM_QPOS

from .centroidal_torch import ControllerOut
from .params import CentroidalParams
from .validate import check_shapes

NU = NUM_JOINTS
vec6 = wp.types.vector(6, wp.float32)
vec12 = wp.types.vector(12, wp.float32)
mat6 = wp.types.matrix((6, 6), wp.float32)
mat12 = wp.types.matrix((12, 12), wp.float32)
mat12x6 = wp.types.matrix((12, 6), wp.float32)
mat6x12 = wp.types.matrix((6, 12), wp.float32)


@wp.func
def chol12(S: mat12, eps: float):
    """Lower Cholesky factor of a unit-diagonal SPD 12x12 matrix, pivots clamped to >= eps."""
    L = mat12()
    for j in range(12):
        d = S[j, j]
        for k in range(j):
            d -= L[j, k] * L[j, k]
        djj = wp.sqrt(wp.max(d, eps))
        L[j, j] = djj
        for i in range(j + 1, 12):
            v = S[i, j]
            for k in range(j):
                v -= L[i, k] * L[j, k]
            L[i, j] = v / djj
    return L


@wp.func
def cholsolve12(L: mat12, b: vec12):
    y = vec12()
    for i in range(12):
        v = b[i]
        for k in range(i):
            v -= L[i, k] * y[k]
        y[i] = v / L[i, i]
    x = vec12()
    for ii in range(12):
        i = 11 - ii
        v = y[i]
        for k in range(i + 1, 12):
            v -= L[k, i] * x[k]
        x[i] = v / L[i, i]
    return x


@wp.func
def chol6(S: mat6, eps: float):
    L = mat6()
    for j in range(6):
        d = S[j, j]
        for k in range(j):
            d -= L[j, k] * L[j, k]
        djj = wp.sqrt(wp.max(d, eps))
        L[j, j] = djj
        for i in range(j + 1, 6):
            v = S[i, j]
            for k in range(j):
                v -= L[i, k] * L[j, k]
            L[i, j] = v / djj
    return L


@wp.func
def cholsolve6(L: mat6, b: vec6):
    y = vec6()
    for i in range(6):
        v = b[i]
        for k in range(i):
            v -= L[i, k] * y[k]
        y[i] = v / L[i, i]
    x = vec6()
    for ii in range(6):
        i = 5 - ii
        v = y[i]
        for k in range(i + 1, 6):
            v -= L[k, i] * x[k]
        x[i] = v / L[i, i]
    return x


@wp.kernel
def centroidal_kernel(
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
):
    e = wp.tid()
    js = jac_scale[e]
    n = u_ref.shape[1]

    # Q = 2 (J_a^T W J_a + D), c = 2 J_a^T W u_ref  (eq. 11)
    Q = mat12()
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

    # xddot_cmd (eq. 10), h = [m b_lin; I_c b_ang] with b = xddot_cmd - g_hat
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

    # G = [[I, 0, I, 0], [[r_1]x, I, [r_2]x, I]]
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

    # Jacobi-equilibrated Cholesky of Q; Z = Q^-1 G^T, z = Q^-1 c
    s = vec12()
    for a in range(12):
        s[a] = 1.0 / wp.sqrt(Q[a, a])
    Qs = mat12()
    for a in range(12):
        for bb in range(12):
            Qs[a, bb] = Q[a, bb] * s[a] * s[bb]
    L = chol12(Qs, eps)
    Z = mat12x6()
    for j in range(6):
        g = vec12()
        for a in range(12):
            g[a] = G[j, a] * s[a]
        y = cholsolve12(L, g)
        for a in range(12):
            Z[a, j] = y[a] * s[a]
    cs = vec12()
    for a in range(12):
        cs[a] = c[a] * s[a]
    yz = cholsolve12(L, cs)
    z = vec12()
    for a in range(12):
        z[a] = yz[a] * s[a]

    # M = G Z (6x6 SPD), lambda = M^-1 (h + G z), F* = -z + Z lambda  (eq. 12)
    M = G @ Z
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
    F = Z @ lam - z
    for a in range(12):
        F_star[e, a] = F[a]

    # u_ff = clip(H[6:] - J_a^T F*, +-tau_limit)  (eq. 7), optional PD sum (eqs. 5-6)
    for k in range(n):
        v = H[e, 6 + k]
        for a in range(12):
            v -= J[e, a, 6 + k] * js * F[a]
        u_ff_raw[e, k] = v
        tl = tau_limit[k]
        uc = wp.clamp(v, -tl, tl)
        u_ff[e, k] = uc
        if with_pd != 0:
            ctrl[e, k] = uc + K_P[k] * (q_cmd[e, k] - qpos[e, 7 + k]) - K_D[k] * qvel[e, 6 + k]


def _as_wp(name: str, x, shape: tuple[int, ...]) -> wp.array:
    """Zero-copy float32 warp view of a torch tensor or warp array, reshaped to ``shape``."""
    if isinstance(x, torch.Tensor):
        if x.dtype != torch.float32:
            raise ValueError(f"CentroidalWarp: {name} must be float32, got {x.dtype}")
        if not x.is_contiguous():
            raise ValueError(f"CentroidalWarp: {name} must be contiguous (a copy would break graph capture)")
        return wp.from_torch(x.reshape(shape))
    if isinstance(x, wp.array):
        if x.dtype != wp.float32:
            raise ValueError(f"CentroidalWarp: {name} must be wp.float32, got {x.dtype}")
        return x.reshape(shape) if tuple(x.shape) != shape else x
    raise TypeError(f"CentroidalWarp: {name} must be a torch.Tensor or wp.array, got {type(x).__name__}")


class CentroidalWarp:
    """Persistent buffers + one fused kernel launch per tick (graph-capturable).

    ``launch`` takes the inputs of ``centroidal_torch`` (torch tensors, zero-copy, or wp.arrays;
    float32, contract shapes) and writes ``F_star``, ``u_ff``, ``u_ff_raw``, ``xddot_cmd``. With
    ``q_cmd, qpos, qvel, ctrl`` it also writes ``ctrl = u_ff + u_PD`` (K_P, K_D given at init).
    Outputs are exposed as torch views via ``out()``. ``block_dim``: CUDA threads per block of the
    one-thread-per-world launch (Warp's default 256; smaller spreads the worlds over more SMs).
    """

    def __init__(
        self,
        nworld: int,
        params: CentroidalParams,
        device: str = "cpu",
        K_P=None,
        K_D=None,
        block_dim: int = 256,
    ):
        if block_dim < 1:
            raise ValueError(f"CentroidalWarp: block_dim must be >= 1, got {block_dim}")
        self.block_dim = int(block_dim)
        self.N = int(nworld)
        self.params = params
        self.device = wp.get_device(device)
        d, N = self.device, self.N
        f32 = np.float32
        self._W = wp.array(params.torque_weight().astype(f32), dtype=wp.float32, device=d)
        self._tau = wp.array(np.asarray(params.tau_limit, dtype=f32), dtype=wp.float32, device=d)
        self._K_vel = wp.array(params.K_vel().astype(f32), dtype=wp.float32, device=d)
        self._K_contact = wp.array(params.contact_weight().astype(f32), dtype=wp.float32, device=d)
        self._ones = wp.ones(N, dtype=wp.float32, device=d)
        self._zeros_r = wp.zeros((N, 6), dtype=wp.float32, device=d)
        self._empty_u = wp.zeros((0, NU), dtype=wp.float32, device=d)
        kp = np.zeros(NU) if K_P is None else np.broadcast_to(np.asarray(K_P, dtype=np.float64), (NU,))
        kd = np.zeros(NU) if K_D is None else np.broadcast_to(np.asarray(K_D, dtype=np.float64), (NU,))
        self._has_gains = K_P is not None and K_D is not None
        self._K_P = wp.array(kp.astype(f32), dtype=wp.float32, device=d)
        self._K_D = wp.array(kd.astype(f32), dtype=wp.float32, device=d)
        self.F_star = wp.zeros((N, 12), dtype=wp.float32, device=d)
        self.u_ff = wp.zeros((N, NU), dtype=wp.float32, device=d)
        self.u_ff_raw = wp.zeros((N, NU), dtype=wp.float32, device=d)
        self.xddot_cmd = wp.zeros((N, 6), dtype=wp.float32, device=d)

    def launch(
        self,
        J,
        H,
        r,
        m,
        I_c,
        xdot,
        xdot_cmd,
        u_ref,
        w,
        *,
        mass_scale=None,
        inertia_scale=None,
        jac_scale=None,
        r_offset=None,
        q_cmd=None,
        qpos=None,
        qvel=None,
        ctrl=None,
    ) -> None:
        """One controller evaluation for all worlds (see the class docstring); no host sync."""
        N = self.N
        check_shapes(
            "CentroidalWarp.launch",
            dict(
                J=J,
                H=H,
                r=r,
                m=m,
                I_c=I_c,
                xdot=xdot,
                xdot_cmd=xdot_cmd,
                u_ref=u_ref,
                w=w,
                mass_scale=mass_scale,
                inertia_scale=inertia_scale,
                jac_scale=jac_scale,
                r_offset=r_offset,
            ),
            N=N,
        )
        pd = (q_cmd, qpos, qvel, ctrl)
        with_pd = all(x is not None for x in pd)
        if any(x is not None for x in pd) and not with_pd:
            raise ValueError(
                "CentroidalWarp.launch: pass all of q_cmd, qpos, qvel, ctrl for the PD sum, or none"
            )
        if with_pd and not self._has_gains:
            raise ValueError("CentroidalWarp.launch: PD sum requested but K_P/K_D were not given at init")
        for name, x, shape in (
            ("q_cmd", q_cmd, (N, NU)),
            ("qpos", qpos, (N, NUM_QPOS)),
            ("qvel", qvel, (N, NUM_DOF)),
            ("ctrl", ctrl, (N, NU)),
        ):
            if x is not None and tuple(x.shape) != shape:
                raise ValueError(
                    f"CentroidalWarp.launch: {name} has shape {tuple(x.shape)}, expected {shape}"
                )
        one = self._ones
        ins = [
            _as_wp("J", J, (N, 12, NUM_DOF)),
            _as_wp("H", H, (N, NUM_DOF)),
            _as_wp("r", r, (N, 6)),
            _as_wp("m", m, (N,)),
            _as_wp("I_c", I_c, (N, 9)),
            _as_wp("xdot", xdot, (N, 6)),
            _as_wp("xdot_cmd", xdot_cmd, (N, 6)),
            _as_wp("u_ref", u_ref, (N, NU)),
            _as_wp("w", w, (N, 2)),
            one if mass_scale is None else _as_wp("mass_scale", mass_scale, (N,)),
            one if inertia_scale is None else _as_wp("inertia_scale", inertia_scale, (N,)),
            one if jac_scale is None else _as_wp("jac_scale", jac_scale, (N,)),
            self._zeros_r if r_offset is None else _as_wp("r_offset", r_offset, (N, 6)),
        ]
        p = self.params
        empty = self._empty_u
        pd_arrays = (
            [
                _as_wp("q_cmd", q_cmd, (N, NU)),
                _as_wp("qpos", qpos, (N, NUM_QPOS)),
                _as_wp("qvel", qvel, (N, NUM_DOF)),
            ]
            if with_pd
            else [empty, empty, empty]
        )
        wp.launch(
            centroidal_kernel,
            dim=N,
            inputs=[
                *ins,
                self._W,
                self._tau,
                self._K_vel,
                self._K_contact,
                float(p.gravity),
                float(p.w_min),
                float(p.w_max),
                float(p.eps_reg),
                int(with_pd),
                *pd_arrays,
                self._K_P,
                self._K_D,
            ],
            outputs=[
                self.F_star,
                self.u_ff,
                self.u_ff_raw,
                self.xddot_cmd,
                _as_wp("ctrl", ctrl, (N, NU)) if with_pd else empty,
            ],
            device=self.device,
            block_dim=self.block_dim,
        )

    def out(self) -> ControllerOut:
        """Torch views (zero-copy) of the persistent outputs, contract shapes."""
        return ControllerOut(
            F_star=wp.to_torch(self.F_star).view(self.N, 2, 6),
            u_ff=wp.to_torch(self.u_ff),
            u_ff_raw=wp.to_torch(self.u_ff_raw),
            xddot_cmd=wp.to_torch(self.xddot_cmd),
        )
