"""Fixtures shared by the test modules (their helpers are plain functions in ``support.py``)."""

from __future__ import annotations

import pytest
from support import make_sway_clip, short_clip


@pytest.fixture(scope="session")
def sway_clip_path(tmp_path_factory) -> str:
    """A 3 s standing clip file (arms and waist swaying): the quick-to-track training reference."""
    return make_sway_clip(tmp_path_factory.mktemp("clip") / "sway.npz")


@pytest.fixture(scope="session")
def walking_clip():
    """A 16-frame clip (MotionClip object) walking forward slowly while turning."""
    return short_clip()
