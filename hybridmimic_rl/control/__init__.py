"""hybridmimic_rl.control: the HybridMimic centroidal controller (paper Sec. III-A, eqs. 4-12).

Inputs and outputs are the typed values of :mod:`~hybridmimic_rl.control.types`
(``ControllerState``, ``ControllerCommand``, ``ControllerNoise``, ``ControllerOutput``). Three
implementations with identical maths (see ``centroidal_torch`` for the numerics):
``centroidal_torch`` (batched torch, float32/float64), ``CentroidalWarp`` (fused Warp kernel,
graph-capturable, in ``centroidal_warp``; imported lazily since it loads Warp) and
``centroidal_np`` (single robot, numpy, for deployment / MuJoCo evaluation).
``SubstepController`` is the 500 Hz hook the env installs in the physics backend.
"""

from .centroidal_np import centroidal_np, controller_inputs_mjc
from .centroidal_torch import centroidal_torch, constraint_G, srb_A
from .params import CentroidalParams, FCSContactMap, contact_state_from_labels, pd_torque
from .substep import SubstepController
from .types import ControllerCommand, ControllerNoise, ControllerOutput, ControllerState
from .validate import INPUT_SHAPES, check_inputs, check_shapes

__all__ = [
    "INPUT_SHAPES",
    "CentroidalParams",
    "ControllerCommand",
    "ControllerNoise",
    "ControllerOutput",
    "ControllerState",
    "FCSContactMap",
    "SubstepController",
    "centroidal_np",
    "centroidal_torch",
    "check_inputs",
    "check_shapes",
    "constraint_G",
    "contact_state_from_labels",
    "controller_inputs_mjc",
    "pd_torque",
    "srb_A",
]


def __getattr__(name: str):
    if name == "CentroidalWarp":
        from .centroidal_warp import CentroidalWarp

        return CentroidalWarp
    raise AttributeError(f"module 'hybridmimic_rl.control' has no attribute {name!r}")
