"""The paper's Table V writer (best / second best marks on hand-made numbers) and an end-to-end
``--table`` from two tiny CPU checkpoints (HybridMimic and BeyondMimic): Markdown, CSVs, Figs. 3-5."""

from __future__ import annotations

import csv
import io
import json

import pytest
from support import make_sway_clip, train_tiny

from hybridmimic_rl.eval import paper_table as P
from hybridmimic_rl.eval import sim2sim as S
from hybridmimic_rl.eval import table as T

KEYS = T.METRICS


def cell(task: str, variant: str, means: list[float] | None, successes: int = 3, travel=None) -> T.Cell:
    """A hand-made cell of 3 runs; ``travel``: per run ``{"train": x, "eval": y}`` (None: no field)."""
    stats = None if means is None else {k: (m, 0.01) for k, m in zip(KEYS, means, strict=True)}
    runs = [{"run": i, "success": i < successes, "metrics": None if means is None else {}} for i in range(3)]
    for r, t in zip(runs, travel or [], strict=False):
        r["travel"] = t
    return T.Cell(task, variant, f"{task}_{variant}.pt", stats, runs)


def hand_made() -> list[T.Cell]:
    return T.sorted_cells([
        cell("walk", "hybrid", [0.30, 0.10, 0.20, 0.5, 0.5]),
        cell("walk", "beyondmimic", [0.40, 0.30, 0.10, 0.5, 0.4], successes=2,
             travel=[{"train": 0.9, "eval": 0.5}, {"train": 0.7, "eval": None}, {"train": 0.8, "eval": 0.7}]),
        cell("walk", "hybrid_fcs", [0.35, 0.20, 0.30, 0.6, 0.4]),
        cell("walk", "hybrid_fcs_rtc", None),  # nothing scored: no mark, "–"
        cell("jump", "hybrid", [0.9, 0.9, 0.9, 0.9, 0.9]),
        cell("jump", "beyondmimic", [0.1, 0.1, 0.1, 0.1, 0.1]),
    ])  # fmt: skip


def test_marks_best_and_second_best_per_task_and_metric():
    cells = hand_made()
    assert [(c.task, c.variant) for c in cells] == [
        ("walk", "beyondmimic"), ("walk", "hybrid_fcs"), ("walk", "hybrid_fcs_rtc"), ("walk", "hybrid"),
        ("jump", "beyondmimic"), ("jump", "hybrid"),
    ]  # fmt: skip  (Table V's row order: BeyondMimic, +FCS, +FCS-RTC, HybridMimic)
    mk = T.marks(cells)
    col = {k: {cells[i].variant + "@" + cells[i].task: v for (i, m), v in mk.items() if m == k} for k in KEYS}
    assert col[KEYS[0]] == {"hybrid@walk": "best", "hybrid_fcs@walk": "second",
                            "beyondmimic@jump": "best", "hybrid@jump": "second"}  # fmt: skip
    assert col[KEYS[1]]["hybrid@walk"] == "best" and col[KEYS[1]]["hybrid_fcs@walk"] == "second"
    assert col[KEYS[2]]["beyondmimic@walk"] == "best" and col[KEYS[2]]["hybrid@walk"] == "second"
    # a tie at the lowest value: both best, the next value second
    assert col[KEYS[3]] == {"beyondmimic@walk": "best", "hybrid@walk": "best", "hybrid_fcs@walk": "second",
                            "beyondmimic@jump": "best", "hybrid@jump": "second"}  # fmt: skip
    assert col[KEYS[4]]["beyondmimic@walk"] == col[KEYS[4]]["hybrid_fcs@walk"] == "best"
    assert col[KEYS[4]]["hybrid@walk"] == "second"
    assert not any(cells[i].variant == "hybrid_fcs_rtc" for i, _ in mk)

    md = T.table_markdown(cells, "caption")
    rows = {r[2].strip(): r for r in (line.split("|") for line in md.splitlines()[4:8])}
    assert rows["HybridMimic"][3].strip() == "**0.3000 ± 0.0100**"
    assert rows["HybridMimic+FCS"][3].strip() == "<u>0.3500 ± 0.0100</u>"
    assert rows["BeyondMimic"][3].strip() == "0.4000 ± 0.0100" and rows["BeyondMimic"][-3].strip() == "2/3"
    # travel: mean over the runs that have one (train 0.9, 0.7, 0.8; eval 0.5, 0.7); none: "–"
    assert rows["BeyondMimic"][-2].strip() == "0.80 / 0.60" and rows["HybridMimic"][-2].strip() == "–"
    assert md.splitlines()[2].endswith("| Success | Travel along the reference (q_train / q_eval) |")
    assert rows["HybridMimic+FCS-RTC"][3].strip() == "–"
    assert md.splitlines()[0] == "caption" and "| jump | BeyondMimic | **0.1000 ± 0.0100**" in md

    got = list(csv.DictReader(io.StringIO(T.table_csv(cells))))
    assert [(r["task"], r["variant"]) for r in got] == [(c.task, c.variant) for c in cells]
    by = {(r["task"], r["variant"]): r for r in got}
    assert by[("walk", "hybrid")][KEYS[0] + "_mark"] == "best"
    assert by[("walk", "hybrid_fcs")][KEYS[0] + "_mark"] == "second"
    assert by[("walk", "beyondmimic")][KEYS[0] + "_mark"] == ""
    assert float(by[("walk", "hybrid")][KEYS[0] + "_mean"]) == 0.30
    bm = by[("walk", "beyondmimic")]
    assert bm["successes"] == "2" and bm["success_rate"] == "0.6667"
    assert float(bm["travel_train_mean"]) == pytest.approx(0.8) and float(bm["travel_eval_mean"]) == 0.6
    assert by[("walk", "hybrid")]["travel_eval_mean"] == ""


def test_travel_leaves_out_the_runs_with_a_fall():
    # run 0: both rollouts complete; run 1: the deploy rollout fell at 4.4 s (both ratios cover
    # the frames to the fall: 0.36 and -3.66); run 2: the training-env rollout fell (0.27, 0.40)
    travel = [{"train": 0.52, "eval": 0.46}, {"train": 0.36, "eval": -3.66}, {"train": 0.27, "eval": 0.40}]
    c = cell("jump", "hybrid", [0.1] * 5, successes=1, travel=travel)
    c.runs[1]["eval_fell_at_s"], c.runs[2]["train_fell_at_s"] = 4.4, 2.5
    assert c.travel("eval") == pytest.approx(0.46) and c.travel("train") == pytest.approx(0.52)
    c.runs[0]["eval_fell_at_s"] = 3.0
    assert c.travel("eval") is None and c.travel("train") is None and c.travel_text() == "–"


def test_paper_rows_follow_their_task_unmarked_and_only_for_the_variants_present():
    cells = hand_made()  # walk: all four variants (the paper has no sim-to-sim walk); jump: two
    md = T.table_markdown(cells, "caption")
    lines = md.splitlines()
    jump = [i for i, line in enumerate(lines) if "| jump |" in line][0]
    # Table V's jump rows as printed in the paper (hand-copied here from paper/hybridmimic.tex)
    assert lines[jump + 2:] == [
        "|  | *paper: BeyondMimic* | *0.4670 ± 0.018* | *0.2794 ± 0.010* | *0.2827 ± 0.006* "
        "| *0.5346 ± 0.001* | *1.4305 ± 0.002* | – | – |",
        "|  | *paper: HybridMimic* | *0.3926 ± 0.017* | *0.2217 ± 0.009* | *0.1521 ± 0.005* "
        "| *0.2306 ± 0.002* | *0.5548 ± 0.003* | – | – |",
    ]
    assert "paper" not in "\n".join(lines[:jump])  # no paper walk rows (its walk is sim-to-real)
    assert "paper" not in T.table_markdown(cells, "caption", paper=False)
    # the paper's rows take no part in the marks: the jump cells' marks are the same without them
    assert "| jump | BeyondMimic | **0.1000 ± 0.0100**" in md and "|  | HybridMimic | <u>0.9000" in md
    assert T.paper_caption(cells).startswith(" *paper:*") and T.paper_caption(cells[:4]) == ""
    kneel = [cell("walk_to_kneel", "hybrid_fcs_rtc", [0.1] * 5)]
    assert T.table_markdown(kneel).splitlines()[-1].startswith(
        "|  | *paper: HybridMimic+FCS-RTC* | *0.3641 ± 0.015* | *0.2633 ± 0.013* |")
    assert P.PAPER_SIM2SIM["run_circle"]["hybrid"][1] == ("0.2622", "0.010")
    assert P.PAPER_SIM2SIM["walk_to_kneel"]["hybrid"][1] == ("0.2366", "0.008")


@pytest.fixture(scope="module")
def two_checkpoints(tmp_path_factory):
    d = tmp_path_factory.mktemp("table")
    clip = make_sway_clip(d / "sway.npz")
    out = []
    for task in ("T1-Walk-Hybrid", "T1-Walk-BeyondMimic"):
        train_tiny(d / task, clip, iters=1, task=task)
        out.append(str(d / task / "run" / "model_1.pt"))
    return d, out


def test_table_end_to_end_writes_markdown_csv_and_the_three_figures(two_checkpoints, capsys):
    d, cks = two_checkpoints
    out = d / "out"
    argv = ["--table", *cks, "--out-dir", str(out), "--runs", "2", "--steps", "15", "--shift", "all"]
    assert S.main(argv) == 0
    printed = capsys.readouterr().out
    md = (out / "table.md").read_text()
    assert "shifts: base, engine, robot, latency, rate, model, push; 2 runs per cell" in md
    assert md.strip() in printed
    body = [line for line in md.splitlines() if line.startswith("| sway") or line.startswith("|  |")]
    assert [line.split("|")[2].strip() for line in body] == ["BeyondMimic", "HybridMimic"]
    for k in range(3, 8):  # two cells, distinct means: one best and one second per metric column
        marks = sorted("**" in line.split("|")[k] or "<u>" in line.split("|")[k] for line in body)
        assert marks == [True, True]
        assert sum("**" in line.split("|")[k] for line in body) == 1
    rows = list(csv.DictReader((out / "table.csv").open()))
    assert [r["variant"] for r in rows] == ["beyondmimic", "hybrid"]
    assert sorted(r[KEYS[0] + "_mark"] for r in rows) == ["best", "second"]
    assert all(r["runs"] == "2" for r in rows)
    runs = list(csv.DictReader((out / "runs.csv").open()))
    assert len(runs) == 4 and all(r["success"] in ("True", "False") for r in runs)
    rep = json.loads((out / "table.json").read_text())
    assert rep["format"] == T.TABLE_FORMAT and len(rep["cells"]) == 2
    for c in rep["cells"]:  # every shift recorded with its sampled values, the same for both cells
        assert set(c["runs"][0]["shifts"]) == {"base", "engine", "robot", "latency", "rate", "model", "push"}
        assert c["runs"][0]["deploy"]["physics_dt"] == 0.001
        assert c["runs"][0]["deploy"]["model"] == "kinematic"
    assert rep["cells"][0]["runs"][1]["shifts"] == rep["cells"][1]["runs"][1]["shifts"]  # paired runs
    for n in (3, 4, 5):
        png = out / f"fig{n}_sway.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000


def test_table_rejects_a_duplicate_cell_and_a_missing_out_dir(two_checkpoints, capsys):
    d, cks = two_checkpoints
    assert S.main(["--table", cks[0], cks[0], "--out-dir", str(d / "dup")]) == 2
    assert "are both task 'sway' x variant 'hybrid'" in capsys.readouterr().err
    assert S.main(["--table", cks[0]]) == 2
    assert "--table needs --out-dir" in capsys.readouterr().err
    assert not (d / "dup").exists()  # nothing ran


def fake_traces(T: int = 200, dt: float = 0.002):
    """Traces of a made-up deploy run: feet alternating in contact every 0.1 s, torques as sines."""
    import numpy as np

    from hybridmimic_rl.eval.deploy import DeployResult
    from hybridmimic_rl.eval.metrics import BaseTrajectory
    from hybridmimic_rl.eval.sim2sim_eval import Traces

    t = dt * np.arange(T)
    contact = np.stack([(t // 0.1) % 2 == 0, (t // 0.1) % 2 == 1], axis=1).astype(float)
    base = BaseTrajectory(np.c_[0.1 * t, 0 * t, 0.65 + 0 * t], np.tile([1.0, 0, 0, 0], (T, 1)),
                          np.zeros((T, 3)), np.zeros((T, 3)))  # fmt: skip
    sines = np.sin(np.outer(t, np.arange(1, 24)))
    phys = {"time": t, "w": 2 * contact - 1, "ref_contact": contact, "grf_z": 300 * contact,
            "F_star": np.zeros((T, 2, 6)), "tau": 20 * sines, "u_ff": 10 * sines,
            "u_ref": 5 * sines}  # fmt: skip
    deploy = DeployResult(time=t, base=base, ref_base=base, physics=phys)
    return Traces(t, base, base, deploy)


def test_figures_draw_u_ref_only_where_the_policy_outputs_it_and_legends_off_the_axes():
    """Fig. 5: no u_ref line for FCS-RTC (its policy has none) nor BeyondMimic, one for HybridMimic
    and +FCS; every legend of Figs. 3-5 lies right of its axes (drawn: their boxes do not overlap)."""
    from hybridmimic_rl.eval import figures as F

    tr = fake_traces()
    entries = [(T.VARIANT_LABELS[v], v, tr) for v in T.VARIANT_ORDER]
    fig = F.fig5_figure("sway", entries)
    rows = [fig.axes[2 * i : 2 * i + 2] for i in range(len(entries))]
    for (_, variant, _), row in zip(entries, rows, strict=True):
        for ax in row:
            labels = [line.get_label() for line in ax.get_lines()]
            assert ("u_ref" in labels) == (variant in ("hybrid", "hybrid_fcs")), (variant, labels)
            assert ("u_FF" in labels) == (variant != "beyondmimic")
    for make in (F.fig3_figure, F.fig4_figure, F.fig5_figure):
        fig = make("sway", entries)
        fig.canvas.draw()
        legends = [(ax, ax.get_legend()) for ax in fig.axes if ax.get_legend() is not None]
        assert legends
        for ax, legend in legends:
            box, frame = legend.get_window_extent(), ax.get_window_extent()
            assert box.x0 >= frame.x1, (make.__name__, box, frame)  # right of the axes: off the curves
    ax = F.fig4_figure("sway", entries).axes[1]  # HybridMimic+FCS: shaded by its fixed schedule
    assert any("FCS schedule" in text.get_text() for text in ax.get_legend().get_texts())
