"""tools/bench_segmentation_panel.py: reusing an earlier panel's rows and the screening summary."""

from __future__ import annotations

import json

import pytest


@pytest.fixture(scope="module")
def panel(load_tool):
    return load_tool("bench_segmentation_panel")


def _row(seed: int, ll: float, meh: float, labels: int = 4, joint: float | None = None, majority: float | None = None) -> dict:
    """A panel row; without ``joint`` (``majority``), as the panels before the ``log_joint`` (``aligned_majority``) rule wrote them."""
    rules = {"log_likelihood": ll, "min_expected_hamming": meh, **({"log_joint": joint} if joint is not None else {}),
             **({"aligned_majority": majority} if majority is not None else {})}
    return {"seed": seed, "hamming": rules, "nmi": {r: 0.5 for r in rules}, "num_labels": {r: labels for r in rules}, "wall_seconds": 1.0}


def _record(default_rows: list[dict], overrides: dict, protocol: dict | None = None) -> dict:
    """Two sets; the others' rows are the same in every record, as ``--reuse`` leaves them."""
    # the others are scored by the same rules as the default
    j, m = (default_rows[0]["hamming"].get(rule) for rule in ("log_joint", "aligned_majority"))
    others = {"arhmm": [_row(0, 0.4, 0.5, joint=j and 0.4, majority=m and 0.45), _row(1, 0.6, 0.5, joint=j and 0.4, majority=m and 0.45)],
              "bparhmm_niekum2013": [_row(0, 0.2, 0.8, joint=j and 0.3, majority=m and 0.7), _row(1, 0.2, 0.8, joint=j and 0.3, majority=m and 0.7)]}
    return {"models": ["bparhmm", "arhmm", "bparhmm_niekum2013"], "overrides_of_first_model": overrides,
            "protocol": protocol or {"seeds": 2, "chains": 4, "iterations": 500},
            "sets": {"a": {"steps": 100, "models": {"bparhmm": default_rows, **others}},
                     "b": {"steps": 50, "models": {"bparhmm": [_row(0, 0.1, 0.1, joint=j, majority=m), _row(1, 0.1, 0.1, joint=j, majority=m)], **others}}}}


def test_reuse_keys_rows_by_set_steps_config_and_overrides_seed_by_seed_and_refuses_other_chains(panel, tmp_path):
    path = tmp_path / "panel.json"
    path.write_text(json.dumps(_record([_row(0, 0.3, 0.3, joint=0.3, majority=0.3), _row(1, 0.5, 0.3, joint=0.3, majority=0.3)], {"sigma_scale": 1.5})))
    rows = panel.reusable_rows(path, {"seeds": 4, "chains": 4, "iterations": 500})  # more seeds: the 2 there are reused
    assert rows[("a", 100, "arhmm", "{}")][1]["hamming"]["log_likelihood"] == 0.6
    assert ("a", 99, "arhmm", "{}") not in rows  # a set of another size is not the same set
    # the first config is reused only with the overrides it ran with
    assert rows[("a", 100, "bparhmm", panel.overrides_key({"sigma_scale": 1.5}))][1]["hamming"]["log_likelihood"] == 0.5
    assert ("a", 100, "bparhmm", "{}") not in rows
    with pytest.raises(SystemExit, match="chains or iterations"):
        panel.reusable_rows(path, {"seeds": 2, "chains": 4, "iterations": 300})
    # a panel from before the log_joint (aligned_majority) rule lacks that rule's picks: its rows run again
    path.write_text(json.dumps(_record([_row(0, 0.3, 0.3), _row(1, 0.5, 0.3)], {})))
    assert all(not seeds for seeds in panel.reusable_rows(path, {"seeds": 2, "chains": 4, "iterations": 500}).values())
    path.write_text(json.dumps(_record([_row(0, 0.3, 0.3, joint=0.3), _row(1, 0.5, 0.3, joint=0.3)], {})))
    assert all(not seeds for seeds in panel.reusable_rows(path, {"seeds": 2, "chains": 4, "iterations": 500}).values())


def test_screening_gives_each_candidates_worst_ratio_to_the_best_other(panel, tmp_path):
    first, second = tmp_path / "first.json", tmp_path / "second.json"
    first.write_text(json.dumps(_record([_row(0, 0.3, 0.3), _row(1, 0.5, 0.3)], {})))
    second.write_text(json.dumps(_record([_row(0, 0.2, 0.6, labels=7), _row(1, 0.2, 0.6, labels=9)], {"sigma_scale": 8.0})))
    lines = panel.screening([first, second])
    # set a: best other by LL = min(median 0.5, 0.2) = 0.2, by minEH = min(0.5, 0.8) = 0.5;
    # first: medians 0.4 / 0.3 -> ratios 2.0 / 0.6; second: 0.2 / 0.6 -> 1.0 / 1.2 (set b: 0.5 / 0.2 for both)
    assert "| a | 0.200 / 0.500 | 0.400 / 0.300 (4) | 0.200 / 0.600 (9) |" in lines
    worst = next(line for line in lines if "worst ratio" in line)
    assert worst.endswith("| 2.00 / 0.60 | 1.00 / 1.20 |")
    assert any("`sigma_scale=8.0`" in line for line in lines)


def test_summary_gives_the_defaults_median_ratio_and_range_over_seeds(panel):
    record = _record([_row(0, 0.3, 0.3), _row(1, 0.5, 0.3)], {})
    lines = panel.summarize(record, record["models"])
    # set a: default medians 0.4 / 0.3, best other 0.2 / 0.5 -> ratios 2.00 / 0.60; seeds span 0.3-0.5 / 0.3-0.3
    row = next(line for line in lines if line.startswith("| a |"))
    # the ratio's bootstrap medians: the default's 0.3 / 0.4 / 0.5 (1/4, 1/2, 1/4) over the best other 0.2 -> [1.5, 2.5]
    assert row.endswith("| 0.200 / 0.500 | 2.00 [1.50, 2.50] / 0.60 [0.60, 0.60] | 0.300-0.500 / 0.300-0.300 |")
    assert any("worst set a (ratio 2.00)" in line and line.endswith("its 90 % interval wholly above 1 on 1 (a)") for line in lines)
    assert any(line.startswith("- min_expected_hamming rule") and line.endswith("its 90 % interval wholly above 1 on 0") for line in lines)


def test_the_ratio_interval_resamples_each_configs_seeds_and_caps_by_the_known_value(panel):
    assert panel.ratio_interval([0.3, 0.3], [[0.5, 0.5], [0.6]]) == pytest.approx((0.6, 0.6))
    assert panel.ratio_interval([0.3, 0.3], [[0.5, 0.5]], known=0.25) == pytest.approx((1.2, 1.2))
    # default 0.2 or 0.4 (one seed each: bootstrap medians 0.2, 0.3, 0.4 w.p. 1/4, 1/2, 1/4), other fixed at 0.2
    low, high = panel.ratio_interval([0.2, 0.4], [[0.2]], level=0.9)
    assert (low, high) == pytest.approx((1.0, 2.0))
    assert panel.ratio_interval([0.1, 0.2], [[0.0, 0.0]]) == (float("inf"), float("inf"))  # a best of 0, as the point ratio


def test_summary_scores_every_rule_the_rows_have(panel):
    record = _record([_row(0, 0.3, 0.3, joint=0.2), _row(1, 0.5, 0.3, joint=0.2)], {})
    lines = panel.summarize(record, record["models"])
    # set a by the joint rule: default median 0.2, best other min(0.4, 0.3) = 0.3 -> ratio 0.67
    assert lines[0].startswith("| set | bparhmm: Hamming LL / joint / minEH (NMI LL) |")
    row = next(line for line in lines if line.startswith("| a |"))
    assert row.endswith("| 0.200 / 0.300 / 0.500 | 2.00 [1.50, 2.50] / 0.67 [0.67, 0.67] / 0.60 [0.60, 0.60] | 0.300-0.500 / 0.200-0.200 / 0.300-0.300 |")
    assert any(line.startswith("- log_joint rule: `bparhmm` at or below the best other on 2 of 2 sets") for line in lines)


def test_a_missing_mocap6_folder_is_one_clear_line(load_tool, tmp_path):
    with pytest.raises(SystemExit, match=r"Mocap6 not found: .* has no SeqNames.txt"):
        load_tool("bench_mocap6").load_mocap6(tmp_path / "mocap6")


def test_a_row_keeps_the_sampled_hyperparameters_at_the_last_sweep(panel):
    """``final_hyperparameters``: the median over chains of every trace's last value, the noise prior's shrinkage on its grid."""
    import argparse

    import numpy as np

    from lfud.plugins.segmenters.hyperparameters import NOISE_SHRINKAGE_GRID
    from lfud.synthetic import generate_synthetic_ar

    data = generate_synthetic_ar(seed=0, num_sequences=2, length=60, num_states=3)
    tiny = panel.PanelSet("tiny", list(data.sequences), list(data.labels), panel._unchanged, 1, "tiny")
    args = argparse.Namespace(chains=3, iterations=4, n_jobs=1)
    row = panel.run_model(tiny, "bparhmm", 0, args, {"sample_sigma_shrinkage": True})
    final = row["final_hyperparameters"]
    assert {"alpha", "kappa", "gamma", "sigma_shrinkage", "num_features"} <= set(final)
    assert np.isclose(final["sigma_shrinkage"], NOISE_SHRINKAGE_GRID).any()  # three chains: the median is one of them
    assert json.loads(json.dumps(row)) == row  # plain floats, as the json keeps them
