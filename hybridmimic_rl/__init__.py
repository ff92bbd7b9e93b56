"""hybridmimic-rl: HybridMimic (RL + centroidal control) for humanoid motion mimicking."""
__version__ = "0.1.0"
