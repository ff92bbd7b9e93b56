"""hybridmimic_rl.control"""
