"""hybridmimic_rl.envs: the motion-mimicking environment (rsl-rl VecEnv) and its terms."""

from .config import HYBRID_VARIANTS, VARIANTS, MimicEnvCfg
from .mimic_env import MimicEnv

__all__ = ["HYBRID_VARIANTS", "VARIANTS", "MimicEnv", "MimicEnvCfg"]
