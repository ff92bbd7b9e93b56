"""hybridmimic_rl.envs: the motion-mimicking environment (rsl-rl VecEnv) and its terms."""

from .config import MimicEnvCfg
from .mimic_env import MimicEnv
from .variants import VARIANTS, Variant, get_variant

__all__ = ["VARIANTS", "MimicEnv", "MimicEnvCfg", "Variant", "get_variant"]
