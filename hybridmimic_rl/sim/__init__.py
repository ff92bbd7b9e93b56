"""hybridmimic_rl.sim"""
