"""hybridmimic_rl.viz"""
