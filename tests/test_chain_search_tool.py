"""tools/bench_chain_search.py: every chain's joint and score kept, each rule's pick, the paired summary."""

from __future__ import annotations

import numpy as np
import pytest


def test_variant_parsing_and_its_error(load_tool):
    tool = load_tool("bench_chain_search")
    assert tool.parse_variant("sm:split_merge=False,split_merge_trials=3") == ("sm", {"split_merge": False, "split_merge_trials": 3})
    with pytest.raises(SystemExit, match="NAME:key=value"):
        tool.parse_variant("split_merge=False")


def test_a_tiny_run_keeps_every_chain_and_picks_by_each_rule(run_report_tool):
    """End to end on Hughes' synthetic set: 2 chains x 3 sweeps, the default and one sampler variant."""
    record, text = run_report_tool("bench_chain_search.py", "chain_search", "--sets", "synthar", "--seeds", "1", "--chains", "2", "--iterations", "3",
                                      "--n-jobs", "1", "--variant", "nosm:split_merge=False", "--score-picks-of", "arhmm")
    assert list(record["variants"]) == ["default", "nosm"] and record["variants"]["nosm"] == {"split_merge": False}
    for name in ("default", "nosm"):
        (row,) = record["sets"]["synthar"][name]
        assert len(row["log_joints"]) == len(row["log_likelihoods"]) == len(row["hamming"]) == len(row["num_labels"]) == 2
        assert all(0.0 <= h <= 1.0 for h in row["hamming"])
        assert row["picked_hamming"]["log_joint"] == row["hamming"][int(np.argmax(row["log_joints"]))]
        assert row["picked_hamming"]["log_likelihood"] == row["hamming"][int(np.argmax(row["log_likelihoods"]))]
    # the default is paired with itself: differences of exactly 0; the variant's against the default's
    (default,) = record["sets"]["synthar"]["default"]
    (variant,) = record["sets"]["synthar"]["nosm"]
    assert "| default | (none) | +0.0 | +0.0 |" in text
    # arhmm's pick scored under the default's model, beside the default's chains (the variant's runs are not)
    assert len(default["chains_under_default"]) == 2 and "picks_of" not in variant
    pick = default["picks_of"]["arhmm"]
    assert np.isfinite(pick["log_joint_under_default"]) and 0.0 <= pick["hamming"] <= 1.0
    assert f"| arhmm | {pick['log_joint_under_default'] - max(default['chains_under_default']):+.1f} |" in text
    assert f"| nosm | split_merge=False | {max(variant['log_joints']) - max(default['log_joints']):+.1f} |" in text
