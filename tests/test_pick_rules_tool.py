"""tools/bench_pick_rules.py: the aligned majority on a hand case, and a tiny run that reproduces the segmenter's pick."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from lfud.metrics import hamming_distance

REPO = Path(__file__).resolve().parents[1]
TOOL = REPO / "tools" / "bench_pick_rules.py"


def test_the_aligned_majority_is_no_sample_and_is_closer_to_the_pool_than_each(load_tool):
    tool = load_tool("bench_pick_rules")
    consensus = np.array([0, 0, 0, 1, 1, 1])
    # each sample differs from it at one step, and two of them use other label names
    pool = [np.array([1, 0, 0, 1, 1, 1]), np.array([7, 7, 3, 3, 3, 3]), np.array([4, 4, 4, 2, 4, 2])]
    compacted = [tool.compact(z) for z in pool]
    estimate = tool.aligned_majority(compacted, compacted[0])
    assert hamming_distance([consensus], [estimate]) == 0.0
    risk = [np.mean([hamming_distance([z], [other]) for other in pool]) for z in [estimate, *pool]]
    assert risk[0] == pytest.approx(1 / 6) and min(risk[1:]) == pytest.approx(2 / 9)  # 0 + 2/6 + 2/6 over three
    # a sample with more labels than the reference: its extra label's steps do not vote
    assert np.array_equal(tool.match_to(np.array([0, 0, 1, 1, 1]), np.array([0, 0, 1, 1, 2])), np.array([0, 0, 1, 1, -1]))


def test_the_aligned_majority_never_raises_the_risk_of_the_medoid_it_starts_from(load_tool):
    """Matched to the medoid, each sample disagrees with it at exactly their Hamming distance; the majority
    disagrees with the matched samples at no more steps, and matching again only lowers it."""
    tool = load_tool("bench_pick_rules")
    rng = np.random.default_rng(1)
    for _ in range(20):
        base = np.repeat(rng.integers(0, 5, 12), 5)
        pool = [tool.compact(np.where(rng.random(base.size) < 0.3, rng.integers(0, 7, base.size), base) * rng.integers(1, 4)) for _ in range(9)]
        risk = lambda z: np.mean([hamming_distance([z], [other]) for other in pool])  # noqa: E731
        medoid = pool[int(np.argmin([risk(z) for z in pool]))]
        majority = tool.aligned_majority(pool, medoid)
        assert risk(majority) <= risk(medoid) + 1e-12 and majority.max() <= medoid.max()


def test_a_tiny_run_reproduces_the_segmenters_own_pick(tmp_path, load_tool):
    """Hughes' synthetic set, 2 chains x 8 sweeps, the default alone: its 'medoid 0.5/10' is BPARHMM.segment's pick."""
    tag = f"_pytest_{tmp_path.name}"
    out = REPO / "tools" / "results" / f"pick_rules{tag}"
    command = [sys.executable, str(TOOL), "--sets", "synthar", "--models", "bparhmm", "--seeds", "1", "--chains", "2", "--iterations", "8",
               "--n-jobs", "1", "--cache", str(tmp_path), "--tag", tag]
    try:
        done = subprocess.run(command, capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, done.stderr
        record = json.loads(out.with_suffix(".json").read_text())
        assert "| synthar |" in out.with_suffix(".md").read_text()
        assert len(list(tmp_path.rglob("*.npz"))) == 1  # cached: a second run reads the chains back
        again = subprocess.run(command, capture_output=True, text=True, timeout=300)
        assert again.returncode == 0, again.stderr
        assert json.loads(out.with_suffix(".json").read_text())["sets"] == record["sets"]
    finally:
        for suffix in (".json", ".md"):
            out.with_suffix(suffix).unlink(missing_ok=True)
    (row,) = record["sets"]["synthar"]["bparhmm"]
    assert set(row) == set(load_tool("bench_pick_rules").VARIANTS)
    panel_tool = load_tool("bench_segmentation_panel")
    from hydra.utils import instantiate

    from lfud.plugins import load_plugin_yaml

    (panel,) = [p for p in panel_tool.build_sets(_panel_args()) if p.name == "synthar"]
    segmenter = instantiate(load_plugin_yaml(REPO / "conf" / "segmenter" / "bparhmm.yaml"), seed=0, num_chains=2, num_iterations=8, n_jobs=1, progress=False)
    hamming, _ = panel.score(segmenter.segment(panel.sequences).labels)
    assert row["medoid 0.5/10"]["hamming"] == pytest.approx(hamming, abs=1e-12)
    assert all(0.0 <= r["hamming"] <= 1.0 and 0.0 <= r["risk"] <= 1.0 for r in row.values())


def _panel_args():
    import argparse

    return argparse.Namespace(sets=["synthar"], mocap6=None, whiteboard_seeds=[], metaworld_tasks=[], metaworld_demos=5, cache=None)
