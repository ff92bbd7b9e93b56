# A locomotion set with weights and two frame rates (tasks T1-Locomotion-<Variant>): the run in
# a circle is drawn twice as often as each of the others before the adaptive sampler adds its
# failure weighting; the sidestep is stored at 30 Hz (the env interpolates every clip at its own
# rate; the others are at the 50 Hz policy rate). Format: hybridmimic_rl/motion/motion_set.py.
name: locomotion
clips:
  - walk
  - motion: sidestep
    fps: 30
  - backstep
  - motion: run_circle
    weight: 2.0
