"""Centre-of-mass trajectories: ZMP preview control (cart-table) in batch form, and height profiles.

Cart-table model (Kajita et al. 2003): with CoM ``c = (c_x, c_y, z)`` the ZMP is

    p = c_xy - z * c_xy_ddot / (g + z_ddot)                                    (1)

which is the familiar ``p = c - z_c c_ddot / g`` for a constant height ``z_c``; the ``z_ddot``
term keeps (1) exact for the crouch / push-off of jumps and the bounce of running.

Preview control minimises ``sum Qe |p_k - p_ref_k|^2 + R |c_dddot_k|^2`` over a receding horizon;
:func:`zmp_preview_batch` minimises the same cost over the *whole* clip at once (a sparse linear
least-squares problem per axis, deterministic), which is the limit of an infinite preview window
and handles a time-varying height. Stance frames whose vertical force ``m (g + z_ddot)`` is below
``LOW_FORCE`` of the weight (the instants around take-off/touch-down) get no ZMP row: as the
force vanishes the ZMP is 0/0 (friction also forces ``c_xy_ddot -> 0``). Flight phases (no
``p_ref``, NaN) get the ballistic condition ``c_xy_ddot = 0`` with a large weight; the clip starts
and ends at rest at given points.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from robots.t1.constants import GRAVITY

LOW_FORCE = 0.25  # stance frames with g + z_ddot below this share of g carry no ZMP row / gate


@dataclass(frozen=True)
class PreviewWeights:
    """Weights of the batch preview problem (units: m for ZMP error, m/s^3 for jerk)."""

    Qe: float = 1.0
    R: float = 1e-7
    flight: float = 1e3  # weight on |c_ddot|^2 in flight (ballistic), relative to Qe
    rest: float = 1e4  # weight on the start/end rest conditions


def zmp_of_com(c_xy: np.ndarray, z: np.ndarray, dt: float) -> np.ndarray:
    """Cart-table ZMP (1) of a sampled CoM path: ``c_xy (T,2)``, ``z (T,)`` -> ``(T,2)``.

    Accelerations are central second differences (first/last frame copy their neighbour).
    """
    acc = second_difference(c_xy, dt)
    zdd = second_difference(z[:, None], dt)[:, 0]
    return c_xy - (z / (GRAVITY + zdd))[:, None] * acc


def second_difference(x: np.ndarray, dt: float) -> np.ndarray:
    """Central second difference along axis 0 (edge frames copy their neighbour)."""
    out = np.zeros_like(x, dtype=np.float64)
    if x.shape[0] >= 3:
        out[1:-1] = (x[2:] - 2.0 * x[1:-1] + x[:-2]) / dt**2
        out[0], out[-1] = out[1], out[-2]
    return out


def zmp_preview_batch(
    p_ref: np.ndarray,
    z: np.ndarray,
    dt: float,
    c_start: np.ndarray,
    c_end: np.ndarray,
    weights: PreviewWeights | None = None,
) -> np.ndarray:
    """CoM ``c_xy (T,2)`` whose ZMP (1) tracks ``p_ref (T,2)`` (NaN rows = flight) at height ``z``.

    Minimises ``Qe |p - p_ref|^2 + R |dddot c|^2 + flight |ddot c|^2 (flight) +
    rest (|c_0..2 - c_start|^2 + |c_T-3..T-1 - c_end|^2)`` by a sparse normal-equation solve.
    """
    w = PreviewWeights() if weights is None else weights
    T = p_ref.shape[0]
    if p_ref.shape != (T, 2) or z.shape != (T,) or T < 8:
        raise ValueError(f"zmp_preview_batch: p_ref {p_ref.shape}, z {z.shape}; need (T,2), (T,), T >= 8")
    zdd = second_difference(z[:, None], dt)[:, 0]
    denom = GRAVITY + zdd
    stance = np.isfinite(p_ref[:, 0])
    if np.any(denom < -1e-6):
        raise ValueError("zmp_preview_batch: height profile accelerates down faster than gravity")
    # ZMP rows only where the vertical contact force is well defined (>= LOW_FORCE of the weight)
    loaded = stance & (denom >= LOW_FORCE * GRAVITY)
    a = np.where(loaded, z / np.maximum(denom, 1e-9), 0.0)
    k = np.arange(1, T - 1)
    # D2: (T-2, T) second difference / dt^2 ; D3: (T-3, T) third difference / dt^3
    D2 = (sp.diags([1.0, -2.0, 1.0], [0, 1, 2], shape=(T - 2, T)) / dt**2).tocsr()
    D3 = (sp.diags([-1.0, 3.0, -3.0, 1.0], [0, 1, 2, 3], shape=(T - 3, T)) / dt**3).tocsr()
    Z = sp.eye(T, format="csr")[k] - sp.diags(a[k]) @ D2  # ZMP of frames 1..T-2
    flight = np.isnan(p_ref[k, 0])
    stance_rows = np.flatnonzero(loaded[k])
    flight_rows = np.flatnonzero(flight)
    rest_idx = np.r_[0, 1, 2, T - 3, T - 2, T - 1]
    Rest = sp.eye(T, format="csr")[rest_idx]
    blocks = [np.sqrt(w.Qe) * Z[stance_rows], np.sqrt(w.R) * D3]
    if flight_rows.size:
        blocks.append(np.sqrt(w.flight) * D2[flight_rows])
    blocks.append(np.sqrt(w.rest) * Rest)
    A = sp.vstack(blocks).tocsc()
    out = np.empty((T, 2))
    for ax in range(2):
        rhs = [np.sqrt(w.Qe) * p_ref[k[stance_rows], ax], np.zeros(T - 3)]
        if flight_rows.size:
            rhs.append(np.zeros(flight_rows.size))
        rest_val = np.r_[np.full(3, c_start[ax]), np.full(3, c_end[ax])]
        rhs.append(np.sqrt(w.rest) * rest_val)
        b = np.concatenate(rhs)
        out[:, ax] = spla.spsolve((A.T @ A).tocsc(), A.T @ b)
    if not np.all(np.isfinite(out)):
        raise FloatingPointError("zmp_preview_batch: non-finite CoM solution")
    return out


def quintic(z0: float, v0: float, a0: float, z1: float, v1: float, a1: float, T: float) -> np.ndarray:
    """Coefficients ``c0..c5`` of the quintic joining ``(z, z', z'')`` states over ``[0, T]``."""
    M = np.array(
        [
            [1, 0, 0, 0, 0, 0],
            [0, 1, 0, 0, 0, 0],
            [0, 0, 2, 0, 0, 0],
            [1, T, T**2, T**3, T**4, T**5],
            [0, 1, 2 * T, 3 * T**2, 4 * T**3, 5 * T**4],
            [0, 0, 2, 6 * T, 12 * T**2, 20 * T**3],
        ],
        dtype=np.float64,
    )
    return np.linalg.solve(M, np.array([z0, v0, a0, z1, v1, a1], dtype=np.float64))


def ballistic(z0: float, v0: float) -> np.ndarray:
    """Quintic coefficients of free flight ``z0 + v0 t - g t^2 / 2``."""
    return np.array([z0, v0, -0.5 * GRAVITY, 0.0, 0.0, 0.0])


@dataclass
class HeightProfile:
    """Piecewise-quintic height ``z(t)``; segments ``(t0, t1, coeffs)`` in time order, constant
    ``z_init`` before the first and the last segment's end value after it."""

    z_init: float
    segments: list[tuple[float, float, np.ndarray]]

    def state_at_end(self) -> tuple[float, float, float]:
        if not self.segments:
            return self.z_init, 0.0, 0.0
        t0, t1, c = self.segments[-1]
        d = t1 - t0
        z = sum(c[i] * d**i for i in range(6))
        v = sum(i * c[i] * d ** (i - 1) for i in range(1, 6))
        acc = sum(i * (i - 1) * c[i] * d ** (i - 2) for i in range(2, 6))
        return float(z), float(v), float(acc)

    @property
    def t_end(self) -> float:
        return self.segments[-1][1] if self.segments else 0.0

    def hold_until(self, t1: float) -> None:
        z, _, _ = self.state_at_end()
        self.segments.append((self.t_end, t1, np.array([z, 0, 0, 0, 0, 0.0])))

    def go(self, t1: float, z1: float, v1: float = 0.0, a1: float = 0.0, a0: float | None = None) -> None:
        """Quintic to ``(z1, v1, a1)`` at ``t1``; starts from the current state (its acceleration
        replaced by ``a0`` if given: a force jump at touch-down)."""
        z0, v0, a_end = self.state_at_end()
        a0 = a_end if a0 is None else a0
        self.segments.append((self.t_end, t1, quintic(z0, v0, a0, z1, v1, a1, t1 - self.t_end)))

    def fly(self, t1: float) -> None:
        z0, v0, _ = self.state_at_end()
        self.segments.append((self.t_end, t1, ballistic(z0, v0)))

    def __call__(self, t: np.ndarray) -> np.ndarray:
        z = np.full(t.shape, self.z_init, dtype=np.float64)
        for t0, t1, c in self.segments:
            m = t >= t0 if t1 == self.t_end else (t >= t0) & (t < t1)
            d = np.minimum(t[m], t1) - t0
            z[m] = sum(c[i] * d**i for i in range(6))
        return z
