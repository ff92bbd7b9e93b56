"""Fixtures shared by the test modules (their helpers are plain functions in ``support.py``)."""

from __future__ import annotations

import pytest
from support import make_sway_clip, short_clip, train_tiny


@pytest.fixture(scope="session")
def sway_clip_path(tmp_path_factory) -> str:
    """A 3 s standing clip file (arms and waist swaying): the quick-to-track training reference."""
    return make_sway_clip(tmp_path_factory.mktemp("clip") / "sway.npz")


@pytest.fixture(scope="session")
def tiny_checkpoint(tmp_path_factory, sway_clip_path):
    """One tiny CPU training iteration on the sway clip: its ``model_1.pt`` (the eval modules read
    it; each writes its exports and reports into a folder of its own, never beside it)."""
    d = tmp_path_factory.mktemp("tiny_run")
    train_tiny(d, sway_clip_path, iters=1)
    return d / "run" / "model_1.pt"


@pytest.fixture(scope="session")
def walking_clip():
    """A 16-frame clip (MotionClip object) walking forward slowly while turning."""
    return short_clip()
