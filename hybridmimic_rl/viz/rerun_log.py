"""Rerun (0.41) logging as small functions of arrays, shared by ``play.py`` and other tools.

Entity layout (``world/`` 3-D, ``plots/`` time series; timeline ``time`` in seconds and ``step``)::

    world/robot/<body>            Transform3D of each body (from body_pos_w / body_quat_w)
    world/robot/<body>/geom_<k>   its collision geoms (static: Boxes3D / Capsules3D / Ellipsoids3D)
    world/robot/skeleton          LineStrips3D joining each body origin to its parent's
    world/reference/<body>/...    the same for the reference ghost (translucent)
    world/base_traj, world/ref_traj   LineStrips3D of the base path (robot vs reference)
    plots/base/{x,y,z}/{sim,ref}      base position vs reference              (paper Fig. 3)
    plots/grf/{left,right}/{sim,F_star}  vertical GRF simulated vs F*            (Fig. 4)
    plots/contact/{left,right}/{sigmoid_w,sim}  sigmoid(w) and the sim contact state
    plots/knee/{left,right}/{u_ff,u_ref,u}      knee torques                     (Fig. 5)
    clip                          the name of the clip being tracked (motion sets, sequences)

Quaternions are MuJoCo ``wxyz``; rerun wants ``xyzw`` (converted here).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
import rerun as rr

from hybridmimic_rl.math.quat_np import quat_to_matrix, wxyz_to_xyzw
from robots.t1 import constants as C

ROBOT_COLOR = (150, 155, 165, 255)
GHOST_COLOR = (80, 200, 120, 90)
FEET = ("left", "right")
KNEES = ("Left_Knee_Pitch", "Right_Knee_Pitch")


@dataclass(frozen=True)
class GeomSpec:
    body: str
    kind: str  # "box" | "capsule" | "sphere"
    size: tuple[float, ...]
    pos: tuple[float, float, float]
    quat_wxyz: tuple[float, float, float, float]


def geoms_from_model(model: mujoco.MjModel) -> list[GeomSpec]:
    """Primitive robot geoms (floor / world geoms skipped) with their pose in the body frame."""
    out = []
    for g in range(model.ngeom):
        b = int(model.geom_bodyid[g])
        if b == 0:
            continue
        t = int(model.geom_type[g])
        size = tuple(float(s) for s in model.geom_size[g])
        kind = {
            mujoco.mjtGeom.mjGEOM_BOX: "box",
            mujoco.mjtGeom.mjGEOM_CAPSULE: "capsule",
            mujoco.mjtGeom.mjGEOM_CYLINDER: "capsule",
            mujoco.mjtGeom.mjGEOM_SPHERE: "sphere",
            mujoco.mjtGeom.mjGEOM_ELLIPSOID: "sphere",
        }.get(t)
        if kind is None:
            raise ValueError(f"viz: geom {g} of body {model.body(b).name!r} has unsupported type {t}")
        out.append(
            GeomSpec(model.body(b).name, kind, size, tuple(model.geom_pos[g]), tuple(model.geom_quat[g]))
        )
    return out


def init_recording(
    app_id: str = "hybridmimic", out: str | Path | None = None, serve: bool = False
) -> rr.RecordingStream:
    """A recording that saves to ``out`` (.rrd) and/or serves the web viewer."""
    rec = rr.RecordingStream(app_id)
    if out is not None:
        Path(out).parent.mkdir(parents=True, exist_ok=True)
        rec.save(str(out))
    if serve:
        uri = rec.serve_grpc()
        rr.serve_web_viewer(connect_to=uri, open_browser=False)
    return rec


def set_step(rec: rr.RecordingStream, step: int, t: float) -> None:
    rec.set_time("step", sequence=int(step))
    rec.set_time("time", duration=float(t))


def log_body_geoms(rec: rr.RecordingStream, root: str, geoms: list[GeomSpec], color=ROBOT_COLOR) -> None:
    """Static geometry of every body under ``<root>/<body>/geom_<k>`` (body-frame poses)."""
    counts: dict[str, int] = {}
    for g in geoms:
        k = counts.get(g.body, 0)
        counts[g.body] = k + 1
        path = f"{root}/{g.body}/geom_{k}"
        q = wxyz_to_xyzw(np.array(g.quat_wxyz))
        if g.kind == "box":
            arch = rr.Boxes3D(
                half_sizes=[g.size[:3]],
                centers=[g.pos],
                quaternions=[rr.Quaternion(xyzw=q)],
                colors=[color],
                fill_mode="solid",
            )
        elif g.kind == "capsule":  # MuJoCo: centred, half-length size[1]; rerun: starts at the origin
            R = quat_to_matrix(np.array(g.quat_wxyz))
            start = np.array(g.pos) - R @ np.array([0.0, 0.0, g.size[1]])
            arch = rr.Capsules3D(
                lengths=[2 * g.size[1]],
                radii=[g.size[0]],
                translations=[start],
                quaternions=[rr.Quaternion(xyzw=q)],
                colors=[color],
            )
        else:
            half = g.size[:3] if len(g.size) >= 3 and g.size[1] > 0 else (g.size[0],) * 3
            arch = rr.Ellipsoids3D(
                half_sizes=[half],
                centers=[g.pos],
                quaternions=[rr.Quaternion(xyzw=q)],
                colors=[color],
                fill_mode="solid",
            )
        rec.log(path, arch, static=True)


def log_body_poses(
    rec: rr.RecordingStream,
    root: str,
    body_pos_w: np.ndarray,
    body_quat_w: np.ndarray,
    body_names: tuple[str, ...] = C.BODY_NAMES,
) -> None:
    """Transform3D of each body (world frame) at the current time."""
    pos = np.asarray(body_pos_w, dtype=np.float64)
    quat = wxyz_to_xyzw(body_quat_w)
    if pos.shape != (len(body_names), 3) or quat.shape != (len(body_names), 4):
        raise ValueError(
            f"viz: body poses must be ({len(body_names)}, 3)/(.., 4), got {pos.shape}/{quat.shape}"
        )
    for i, name in enumerate(body_names):
        rec.log(f"{root}/{name}", rr.Transform3D(translation=pos[i], quaternion=rr.Quaternion(xyzw=quat[i])))


def body_parents(model: mujoco.MjModel) -> np.ndarray:
    """Parent index (in BODY_NAMES order, -1 for the root) of every robot body."""
    return np.array([int(model.body_parentid[b]) - 1 for b in range(1, model.nbody)])


def log_skeleton(
    rec: rr.RecordingStream, root: str, body_pos_w: np.ndarray, parents: np.ndarray, color=ROBOT_COLOR
) -> None:
    """Body frame origins joined to their parents (a stick figure next to the collision geoms)."""
    pos = np.asarray(body_pos_w, dtype=np.float64)
    strips = [np.stack([pos[p], pos[i]]) for i, p in enumerate(parents) if p >= 0]
    rec.log(f"{root}/skeleton", rr.LineStrips3D(strips, colors=[color], radii=0.012))


def log_series_styles(rec: rr.RecordingStream) -> None:
    """Static names/colours of the time series (so the plots read like the paper's figures)."""
    styles = {}
    for ax in "xyz":
        styles[f"plots/base/{ax}/sim"] = (f"base {ax}", (40, 110, 220))
        styles[f"plots/base/{ax}/ref"] = (f"reference {ax}", (80, 200, 120))
    for f in FEET:
        styles[f"plots/grf/{f}/sim"] = ("F_z simulated", (40, 110, 220))
        styles[f"plots/grf/{f}/F_star"] = ("F_z* (QP)", (230, 120, 30))
        styles[f"plots/contact/{f}/sigmoid_w"] = ("sigmoid(w)", (230, 120, 30))
        styles[f"plots/contact/{f}/sim"] = ("contact (sim)", (40, 110, 220))
        styles[f"plots/knee/{f}/u_ff"] = ("u_FF", (230, 120, 30))
        styles[f"plots/knee/{f}/u_ref"] = ("u_ref", (150, 80, 200))
        styles[f"plots/knee/{f}/u"] = ("applied torque", (40, 110, 220))
    for path, (name, color) in styles.items():
        rec.log(path, rr.SeriesLines(names=name, colors=[color]), static=True)


def log_base(rec: rr.RecordingStream, base_pos: np.ndarray, ref_pos: np.ndarray) -> None:
    """Base position vs reference, per axis (Fig. 3)."""
    for i, ax in enumerate("xyz"):
        rec.log(f"plots/base/{ax}/sim", rr.Scalars(float(base_pos[i])))
        rec.log(f"plots/base/{ax}/ref", rr.Scalars(float(ref_pos[i])))


def log_paths(rec: rr.RecordingStream, base_path: np.ndarray, ref_path: np.ndarray) -> None:
    """The base trajectory so far as 3-D line strips (robot blue, reference green)."""
    rec.log("world/base_traj", rr.LineStrips3D([np.asarray(base_path)], colors=[(40, 110, 220)], radii=0.005))
    rec.log("world/ref_traj", rr.LineStrips3D([np.asarray(ref_path)], colors=[(80, 200, 120)], radii=0.005))


def log_grf_contact(
    rec: rr.RecordingStream,
    fz_sim: np.ndarray,
    fz_star: np.ndarray | None,
    w: np.ndarray | None,
    contact_sim: np.ndarray,
) -> None:
    """Per foot: vertical GRF simulated vs F* and the contact state sigmoid(w) (Fig. 4)."""
    for i, f in enumerate(FEET):
        rec.log(f"plots/grf/{f}/sim", rr.Scalars(float(fz_sim[i])))
        rec.log(f"plots/contact/{f}/sim", rr.Scalars(float(contact_sim[i])))
        if fz_star is not None:
            rec.log(f"plots/grf/{f}/F_star", rr.Scalars(float(fz_star[i])))
        if w is not None:
            rec.log(f"plots/contact/{f}/sigmoid_w", rr.Scalars(float(1.0 / (1.0 + np.exp(-w[i])))))


def log_knees(
    rec: rr.RecordingStream,
    u_ff: np.ndarray | None,
    u_ref: np.ndarray | None,
    u: np.ndarray,
    joint_names: tuple[str, ...] = C.JOINT_NAMES,
) -> None:
    """u_FF, u_ref and the applied torque of both knees (Fig. 5)."""
    for f, j in zip(FEET, KNEES, strict=True):
        k = joint_names.index(j)
        rec.log(f"plots/knee/{f}/u", rr.Scalars(float(u[k])))
        if u_ff is not None:
            rec.log(f"plots/knee/{f}/u_ff", rr.Scalars(float(u_ff[k])))
        if u_ref is not None:
            rec.log(f"plots/knee/{f}/u_ref", rr.Scalars(float(u_ref[k])))


def recorded_entity_paths(rrd: str | Path) -> set[str]:
    """Entity paths stored in an .rrd file (read back with the rerun SDK)."""
    from rerun.chunk import RrdReader

    return {c.entity_path for c in RrdReader(str(rrd)).stream()}


def log_clip_name(rec: rr.RecordingStream, name: str) -> None:
    """The clip being tracked (a motion set's clip, or ``a->b`` while a sequence blends) under
    ``clip`` (a text document; log it when it changes, the viewer shows the latest)."""
    rec.log("clip", rr.TextDocument(name))
