"""hybridmimic_rl.rl"""
