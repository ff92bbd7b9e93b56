"""``bench/train_rate.py`` reads training speed out of train.py logs and joined run folders: the
medians it reports are those of hand-made progress lines and metrics rows, with the warm-up
iterations left out, and a bad source is named in one line."""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from bench.train_rate import main  # noqa: E402


def _progress(it: int, sps: int) -> str:
    return (f"[train] it {it:>5}/100000 | step reward  0.0572 | tracking 0.0964 | falls/1k   1.3 | "
            f"episode return    2.444 | ep_len   41.3 | {sps:>7} steps/s | lr 3.4e-05 | "
            "ETA 1:00:00")  # fmt: skip


def test_log_medians_skip_the_first_iterations(tmp_path):
    log = tmp_path / "graph.log"
    rates = [50_000, 60_000] + [190_000, 200_000, 210_000]  # two warm-up iterations, then three
    log.write_text("\n".join(["[train] building env ...", *(_progress(i + 1, r) for i, r in enumerate(rates)),
                              "[train] saved model_5.pt"]))  # fmt: skip
    out = tmp_path / "rate.json"
    rep = main([str(log), "--skip", "2", "--card", "NVIDIA H100 80GB HBM3", "--out", str(out)])
    (row,) = rep["rows"]
    assert row["iterations"] == [1, 5] and row["timed_iterations"] == 3
    assert row["steps_per_s"] == {"median": 200_000, "min": 190_000, "max": 210_000}
    assert row["card"] == "NVIDIA H100 80GB HBM3"
    assert json.loads(out.read_text())["rows"][0]["steps_per_s"]["median"] == 200_000


def test_run_folder_gives_one_row_per_chunk_with_its_card(tmp_path):
    run = tmp_path / "walk"
    run.mkdir()
    chunks = [{"index": 1, "card": "NVIDIA H200"}, {"index": 2, "card": "NVIDIA H100 80GB HBM3"}]
    (run / "run.json").write_text(json.dumps({"chunks": chunks}))
    cols = ["iteration", "chunk", "steps_per_s", "collection_time_s", "learning_time_s"]
    rows = [[1, 1, 10, 9.0, 9.0], [2, 1, 100, 0.8, 0.2], [3, 1, 300, 0.6, 0.1],
            [4, 2, 10, 9.0, 9.0], [5, 2, 200, 0.7, 0.3]]  # fmt: skip
    with (run / "metrics.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(cols)
        w.writerows(rows)
    rep = main([str(run), "--skip", "1"])
    c1, c2 = rep["rows"]
    assert (c1["chunk"], c1["card"], c1["iterations"]) == (1, "NVIDIA H200", [1, 3])
    assert c1["timed_iterations"] == 2
    assert c1["steps_per_s"]["median"] == 200 and c1["learning_time_s"]["median"] == pytest.approx(0.15)
    assert (c2["chunk"], c2["card"], c2["timed_iterations"]) == (2, "NVIDIA H100 80GB HBM3", 1)
    assert c2["collection_time_s"] == {"median": 0.7, "min": 0.7, "max": 0.7}


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda d: d / "missing.log", "no such file or folder"),
        (lambda d: (d / "empty.log").write_text("no progress\n") and d / "empty.log", "no '[train] it N/"),
        (lambda d: (d / "run").mkdir() or d / "run", "not a joined run folder"),
    ],
)
def test_bad_source_is_named(tmp_path, make, message):
    src = make(tmp_path)
    with pytest.raises(SystemExit) as e:
        main([str(src)])
    assert str(src) in str(e.value) and message in str(e.value)
