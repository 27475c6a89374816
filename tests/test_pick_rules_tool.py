"""tools/bench_pick_rules.py: a tiny run that reproduces the segmenter's picks (the aligned majority itself: tests/test_chains.py)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]


def test_a_tiny_run_reproduces_the_segmenters_own_pick(tmp_path, load_tool, run_report_tool):
    """Hughes' synthetic set, 2 chains x 8 sweeps, the default alone: its 'medoid 0.5/10' and 'majority 0.5/10' are
    BPARHMM.segment's picks by the min-expected-Hamming and aligned-majority rules."""
    arguments = ["--sets", "synthar", "--models", "bparhmm", "--seeds", "1", "--chains", "2", "--iterations", "8", "--n-jobs", "1", "--cache", str(tmp_path)]
    record, text = run_report_tool("bench_pick_rules.py", "pick_rules", *arguments)
    assert "| synthar |" in text
    assert len(list(tmp_path.rglob("*.npz"))) == 1  # cached: a second run reads the chains back
    again, _ = run_report_tool("bench_pick_rules.py", "pick_rules", *arguments)
    assert again["sets"] == record["sets"]
    (row,) = record["sets"]["synthar"]["bparhmm"]
    assert set(row) == set(load_tool("bench_pick_rules").VARIANTS)
    panel_tool = load_tool("bench_segmentation_panel")
    from hydra.utils import instantiate

    from lfud.plugins import load_plugin_yaml

    (panel,) = [p for p in panel_tool.build_sets(_panel_args()) if p.name == "synthar"]
    for variant, rule in (("medoid 0.5/10", "min_expected_hamming"), ("majority 0.5/10", "aligned_majority")):
        segmenter = instantiate(load_plugin_yaml(REPO / "conf" / "segmenter" / "bparhmm.yaml"), seed=0, num_chains=2, num_iterations=8, n_jobs=1,
                                progress=False, chain_selection=rule)
        hamming, _ = panel.score(segmenter.segment(panel.sequences).labels)
        assert row[variant]["hamming"] == pytest.approx(hamming, abs=1e-12), rule
    assert all(0.0 <= r["hamming"] <= 1.0 and 0.0 <= r["risk"] <= 1.0 for r in row.values())


def _panel_args():
    import argparse

    return argparse.Namespace(sets=["synthar"], mocap6=None, whiteboard_seeds=[], metaworld_tasks=[], metaworld_demos=5, cache=None)


def test_combine_takes_the_sets_every_model_was_scored_on_and_refuses_other_protocols(tmp_path, load_tool):
    tool = load_tool("bench_pick_rules")
    row = {v: {"hamming": 0.2, "risk": 0.1, "num_labels": 3} for v in tool.VARIANTS}
    protocol = {"seeds": 1, "chains": 10, "iterations": 500}
    first, second, other = tmp_path / "first.json", tmp_path / "second.json", tmp_path / "other.json"
    first.write_text(json.dumps({"command": "a", "protocol": protocol, "sets": {"x": {"bparhmm": [row], "arhmm": [row]}, "y": {"bparhmm": [row]}}}))
    second.write_text(json.dumps({"command": "b", "protocol": protocol, "sets": {"z": {"bparhmm": [row], "arhmm": [row], "bparhmm_mocap6": [row]}}}))
    other.write_text(json.dumps({"command": "c", "protocol": {**protocol, "iterations": 1000}, "sets": {}}))
    record = tool.combined([first, second], ["bparhmm", "arhmm"], "cmd")
    assert list(record["sets"]) == ["x", "z"] and set(record["sets"]["z"]) == {"bparhmm", "arhmm"}  # y lacks arhmm
    assert "| majority 0.5/10 | 1.00 (x) [1.00, 1.00] | 1.00 | 2 of 2 | 0 |" in tool.summarize(record, ["bparhmm", "arhmm"])
    worse = {**row, "majority 0.5/10": {"hamming": 0.3, "risk": 0.1, "num_labels": 3}}
    record["sets"]["x"]["bparhmm"] = [worse, worse]  # 0.3 on both seeds against 0.2: the interval wholly above 1
    assert "| majority 0.5/10 | 1.50 (x) [1.50, 1.50] | 1.25 | 1 of 2 | 1 (x) |" in tool.summarize(record, ["bparhmm", "arhmm"])
    with pytest.raises(SystemExit, match="protocol"):
        tool.combined([first, other], ["bparhmm", "arhmm"], "cmd")
    with pytest.raises(SystemExit, match="no set"):
        tool.combined([first], ["bparhmm", "bparhmm_mocap6"], "cmd")


def test_the_other_losses_against_hand_computed_values(load_tool):
    """VI and Binder to a pool by hand on 4 steps; the VI merges join two labels every sample of the pool keeps together."""
    tool = load_tool("bench_pick_rules")
    a, b = np.array([0, 0, 1, 1]), np.array([0, 1, 0, 1])
    assert tool.mean_variation_of_information(a, [a]) == pytest.approx(0.0)
    # H(a) = H(b) = log 2, H(a, b) = log 4: VI = 2 log 4 - 2 log 2 = 2 log 2
    assert tool.mean_variation_of_information(a, [b]) == pytest.approx(2 * np.log(2))
    assert tool.mean_variation_of_information(a, [a, b]) == pytest.approx(np.log(2))
    # Binder: a pairs (0,1), (2,3) together, b pairs (0,2), (1,3): 8 ordered pairs of 16 differ
    assert tool.mean_binder_loss(a, [b]) == pytest.approx(8 / 16)
    assert tool.mean_binder_loss(a, [a]) == pytest.approx(0.0)
    one = np.zeros(4, dtype=np.int64)  # against one label: a's 8 ordered cross pairs are apart in a, together in one
    assert tool.mean_binder_loss(a, [one]) == pytest.approx(8 / 16)
    split = np.array([0, 1, 2, 2, 3, 3])
    pool = [np.array([0, 0, 1, 1, 2, 2]), np.array([0, 0, 1, 1, 2, 2]), np.array([0, 1, 2, 2, 3, 3])]
    merged = tool.merged_by_variation_of_information(split, pool)
    assert np.array_equal(merged, [0, 0, 1, 1, 2, 2])
    assert tool.mean_variation_of_information(merged, pool) < tool.mean_variation_of_information(split, pool)
    assert np.array_equal(tool.merged_by_variation_of_information(pool[0], pool), pool[0])  # no merge lowers it


def test_other_losses_and_a_candidate_join_a_tiny_run(tmp_path, run_report_tool):
    """--other-losses adds the VI and Binder estimates; --set runs the first config as a candidate, its chains cached apart."""
    record, text = run_report_tool("bench_pick_rules.py", "pick_rules", "--sets", "synthar", "--models", "bparhmm", "arhmm", "--seeds", "1",
                                      "--chains", "2", "--iterations", "8", "--n-jobs", "1", "--cache", str(tmp_path), "--other-losses",
                                      "--set", "split_merge=False")
    assert record["protocol"]["overrides_of_first_model"] == {"split_merge": False} and "bparhmm with split_merge=False" in text
    assert sorted(p.name for p in (tmp_path / "pick_rules").iterdir() if p.name.endswith(("f2", "False"))) == ["arhmm_c2_i8_f2", "bparhmm_c2_i8_f2_split_merge=False"]
    (row,) = record["sets"]["synthar"]["bparhmm"]
    assert {"VI medoid", "Binder medoid", "majority from VI medoid", "majority, VI merges", "majority 0.5/10"} <= set(row)
    assert "| majority, VI merges |" in text
    assert row["majority, VI merges"]["num_labels"] <= row["majority 0.5/10"]["num_labels"]


def test_a_baseline_json_stands_in_for_the_other_configs(tmp_path, run_report_tool):
    """--baseline: the configs after the first come from the json (not run: no chains cached for them) where it has
    enough seeds of the set; the first config always runs; another protocol is refused."""
    row = {"majority 0.5/10": {"hamming": 0.25, "risk": 0.1, "num_labels": 3}}
    baseline = tmp_path / "baseline.json"
    protocol = {"seeds": 4, "chains": 2, "iterations": 8}
    baseline.write_text(json.dumps({"protocol": protocol, "sets": {"synthar": {"bparhmm": [row], "arhmm": [row, row]}}}))
    arguments = ["--sets", "synthar", "--models", "bparhmm", "arhmm", "--seeds", "2", "--chains", "2", "--iterations", "8", "--n-jobs", "1",
                 "--cache", str(tmp_path / "cache")]
    record, text = run_report_tool("bench_pick_rules.py", "pick_rules", *arguments, "--baseline", str(baseline))
    assert record["sets"]["synthar"]["arhmm"] == [row, row] and record["baseline"] == str(baseline)
    assert len(record["sets"]["synthar"]["bparhmm"]) == 2 and record["sets"]["synthar"]["bparhmm"][0] != row
    assert sorted(p.name for p in (tmp_path / "cache" / "pick_rules").iterdir()) == ["bparhmm_c2_i8_f2"]
    assert "arhmm from" in text and "| majority 0.5/10 |" in text
    baseline.write_text(json.dumps({"protocol": {**protocol, "chains": 10}, "sets": {}}))
    with pytest.raises(AssertionError, match="differs from this run"):
        run_report_tool("bench_pick_rules.py", "pick_rules", *arguments, "--baseline", str(baseline))
