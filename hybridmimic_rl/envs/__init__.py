"""hybridmimic_rl.envs"""
