# The paper's seven motions (HybridMimic Sec. IV) as they exist in the library: the built-in
# synthetic clips (data/motions/<name>.npz, python scripts/make_motions.py), one weight each.
# Tasks T1-Paper7-<Variant>; train with `python train.py task=T1-Paper7-Hybrid`.
name: paper7
clips:
  - walk
  - sidestep
  - backstep
  - kick
  - walk_to_kneel
  - run_circle
  - jump
