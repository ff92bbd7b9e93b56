"""Synthesis of the built-in reference clips (footstep plans, batch ZMP preview CoM, ballistic
flight, swing curves, whole-body IK); ``synth.build.synthesize(name)`` returns the joint-space
trajectory. This package init imports nothing: training imports ``synth.com`` (through the clip
quality gates) on machines without the IK stack (mink), e.g. the GPU device machine."""
