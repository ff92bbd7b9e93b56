"""The play blueprint's views point at entities that play.py really logs."""

import pytest

from hybridmimic_rl.viz import blueprint as B
from hybridmimic_rl.viz.rerun_log import FEET


def test_plot_views_cover_the_paper_figures():
    origins = {str(B.plot_view(g, f, t).origin) for g, t in B.PLOT_GROUPS for f in FEET}
    # GRF and contact (Fig. 4), knee torques (Fig. 5): one view per (group, foot), as logged by play.py
    assert origins == {f"plots/{g}/{f}" for g in ("grf", "contact", "knee") for f in FEET}


def test_blueprint_file_and_bad_input(tmp_path):
    path = B.save_play_blueprint("T1-Walk-Hybrid-Play", tmp_path / "play.rbl")
    assert path.stat().st_size > 0
    with pytest.raises(ValueError, match=".rbl"):
        B.save_play_blueprint("T1-Walk-Hybrid-Play", tmp_path / "play.rrd")
    with pytest.raises(ValueError, match="foot"):
        B.plot_view("grf", "middle", "x")
    with pytest.raises(ValueError, match="plot_share"):
        B.play_blueprint(plot_share=0)
