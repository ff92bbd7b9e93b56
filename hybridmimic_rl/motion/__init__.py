"""hybridmimic_rl.motion"""
