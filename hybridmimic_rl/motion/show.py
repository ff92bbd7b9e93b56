"""Look at a clip in rerun (0.41): ``python -m hybridmimic_rl.motion.show clip.npz [--out x.rrd] [--spawn]``.

Entities (timeline ``time``, seconds):

* ``world/robot/<body>``: ``Transform3D`` world pose of every body (flat, not nested), with the
  robot's collision primitives (boxes, capsules, spheres) logged once (static) under
  ``world/robot/<body>/geoms`` in the body frame;
* ``world/skeleton``: ``LineStrips3D`` of the kinematic tree (parent origin -> child origin);
* ``world/base_trajectory``: ``LineStrips3D`` of the root path (static);
* ``plots/contact/left``, ``plots/contact/right``: the contact labels as ``Scalars``;
* ``plots/foot_height/left|right``: world z of the ``*_foot_link`` body origins.

Default: save ``<clip>.rrd`` next to the clip (works without a display); ``--spawn`` opens a
viewer instead.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import mujoco
import numpy as np
import rerun as rr

from hybridmimic_rl.math.quat_np import quat_apply, wxyz_to_xyzw
from robots.t1.constants import BODY_NAMES, FOOT_BODIES

from .clip import MotionClip
from .fk import load_model
from .library import load_motion

ROBOT = "world/robot"


def log_geometry(rec: rr.RecordingStream, model: mujoco.MjModel) -> None:
    """Static collision primitives of every body, in the body frame."""
    for g in range(model.ngeom):
        b = int(model.geom_bodyid[g])
        if b == 0:
            continue
        path = f"{ROBOT}/{BODY_NAMES[b - 1]}/geoms/{model.geom(g).name or g}"
        pos, quat, size = model.geom_pos[g], model.geom_quat[g], model.geom_size[g]
        rgba = (np.asarray(model.geom_rgba[g]) * 255).astype(np.uint8)
        gtype = model.geom_type[g]
        if gtype == mujoco.mjtGeom.mjGEOM_BOX:
            q_xyzw = [wxyz_to_xyzw(quat)]
            arch = rr.Boxes3D(half_sizes=[size], centers=[pos], quaternions=q_xyzw, colors=[rgba])
        elif gtype == mujoco.mjtGeom.mjGEOM_CAPSULE:
            start = pos + quat_apply(quat, np.array([0.0, 0.0, -size[1]]))  # rerun: capsule from origin, +z
            arch = rr.Capsules3D(
                lengths=[2 * size[1]],
                radii=[size[0]],
                translations=[start],
                quaternions=[wxyz_to_xyzw(quat)],
                colors=[rgba],
            )
        elif gtype == mujoco.mjtGeom.mjGEOM_SPHERE:
            arch = rr.Ellipsoids3D(half_sizes=[[size[0]] * 3], centers=[pos], colors=[rgba])
        else:
            raise ValueError(f"show: geom {model.geom(g).name} has unsupported type {gtype}")
        rec.log(path, arch, static=True)


def log_clip(rec: rr.RecordingStream, clip: MotionClip) -> None:
    """Log the whole clip to ``rec`` (columnar for poses/scalars, per frame for the skeleton)."""
    model = load_model()
    times = np.arange(clip.num_frames) / clip.fps
    index = [rr.TimeColumn("time", duration=times)]
    log_geometry(rec, model)
    for b, name in enumerate(BODY_NAMES):
        rec.send_columns(
            f"{ROBOT}/{name}",
            indexes=index,
            columns=rr.Transform3D.columns(
                translation=clip.body_pos_w[:, b], quaternion=wxyz_to_xyzw(clip.body_quat_w[:, b])
            ),
        )
    for k, side in enumerate(("left", "right")):
        rec.send_columns(
            f"plots/contact/{side}", indexes=index, columns=rr.Scalars.columns(scalars=clip.contact[:, k])
        )
        foot = BODY_NAMES.index(FOOT_BODIES[k])
        rec.send_columns(
            f"plots/foot_height/{side}",
            indexes=index,
            columns=rr.Scalars.columns(scalars=clip.body_pos_w[:, foot, 2]),
        )
    rec.log("world/base_trajectory", rr.LineStrips3D([clip.root_pos_w], colors=[[255, 160, 0]]), static=True)
    parents = [int(model.body_parentid[b]) - 1 for b in range(1, model.nbody)]
    edges = [(p, c) for c, p in enumerate(parents) if p >= 0]
    for t in range(clip.num_frames):
        rec.set_time("time", duration=float(times[t]))
        strips = [clip.body_pos_w[t, [p, c]] for p, c in edges]
        rec.log("world/skeleton", rr.LineStrips3D(strips, colors=[[80, 200, 255]]))


def show(clip_path: str | Path, out: str | Path | None = None, spawn: bool = False) -> Path | None:
    """Log ``clip_path`` (file or built-in name) to an ``.rrd`` (default) or a spawned viewer."""
    clip = load_motion(clip_path, fps_out=None) if str(clip_path).endswith(".npz") else load_motion(clip_path)
    rec = rr.RecordingStream("hybridmimic_motion")
    target: Path | None = None
    if spawn:
        rec.spawn()
    else:
        target = Path(out) if out is not None else Path(clip_path).with_suffix(".rrd")
        target.parent.mkdir(parents=True, exist_ok=True)
        rec.save(target)
    log_clip(rec, clip)
    rec.flush()
    rec.disconnect()
    return target


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m hybridmimic_rl.motion.show", description=__doc__.splitlines()[0]
    )
    p.add_argument("clip", help="clip .npz (or another motion file, or a built-in name)")
    p.add_argument("--out", default=None, help="output .rrd (default: next to the clip)")
    p.add_argument("--spawn", action="store_true", help="open a rerun viewer instead of saving")
    a = p.parse_args(argv)
    try:
        target = show(a.clip, a.out, a.spawn)
    except (FileNotFoundError, ValueError) as e:  # MotionFormatError is a ValueError
        print(f"error: {e}", file=sys.stderr)
        return 1
    if target is not None:
        print(f"wrote {target} (open with: rerun {target})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
