"""Read-only views of the substep controller's persistent buffers on the env.

``MimicEnv`` exposes the controller's last-substep outputs (``F_star``, ``u_ff``, ``u_ff_raw``,
``xddot_cmd``), the command the env wrote for the step (``u_ref``, ``w``, ``xdot_cmd``) and the
applied control ``u`` as attributes of its own: the rewards, the viewer and the exporter read
them there. Each is a property reading ``env.controller.<part>.<name>`` (no copy), collected in the
mixin :class:`ControllerViews`.
"""

from __future__ import annotations

from hybridmimic_rl.control import SubstepController


def _controller_view(part: str, name: str) -> property:
    """Read-only view of the substep controller's persistent buffer ``controller.<part>.<name>``
    (``part`` "" for the controller itself): rewards, viewer and exporter read these."""
    if not part:
        return property(lambda self: getattr(self.controller, name), doc=f"``controller.{name}``")
    doc = f"``controller.{part}.{name}``"
    return property(lambda self: getattr(getattr(self.controller, part), name), doc=doc)


class ControllerViews:
    """Mixin of an env holding a :class:`~hybridmimic_rl.control.SubstepController` as
    ``self.controller``: its buffers as read-only attributes (see the module docstring)."""

    controller: SubstepController

    F_star = _controller_view("out", "F_star")
    u_ff = _controller_view("out", "u_ff")
    u_ff_raw = _controller_view("out", "u_ff_raw")
    xddot_cmd = _controller_view("out", "xddot_cmd")
    u_ref = _controller_view("cmd", "u_ref")
    w = _controller_view("cmd", "w")
    xdot_cmd = _controller_view("cmd", "xdot_cmd")
    u = _controller_view("", "u")
