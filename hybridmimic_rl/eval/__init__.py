"""hybridmimic_rl.eval"""
