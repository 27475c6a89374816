"""The sampled segmenters do not depend on the data's units (issue 18): ``segment`` standardises each
dimension by its first-difference scale, drops dimensions that never move, and reports its
log-likelihood in the data's own units; robust to a noisy channel and to very unequal lengths."""

from __future__ import annotations

import itertools
import warnings

import numpy as np
import pytest

from lfud.metrics import hamming_distance
from lfud.plugins.segmenters.ar_emissions import first_difference_covariance
from lfud.plugins.segmenters.arhmm import ARHMM
from lfud.plugins.segmenters.bparhmm import BPARHMM
from lfud.plugins.segmenters.chains import model_inputs, standardize_sequences
from lfud.synthetic import generate_synthetic_ar

SEGMENTERS = {
    "bparhmm": lambda **kw: BPARHMM(seed=1, num_chains=2, num_iterations=40, **kw),
    "arhmm": lambda **kw: ARHMM(seed=1, num_chains=2, num_iterations=40, num_states=6, **kw),
}


@pytest.fixture(scope="module")
def data():
    return generate_synthetic_ar(seed=3, num_sequences=8, length=150, num_states=4, dim=2)


def _same(a, b) -> bool:
    return len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b))


@pytest.mark.parametrize("name", sorted(SEGMENTERS))
@pytest.mark.parametrize("factor", [1e-6, 1e6])
def test_scaling_a_channel_leaves_the_labels_unchanged(data, name, factor):
    make = SEGMENTERS[name]
    base = make().segment(data.sequences)
    assert hamming_distance(data.labels, base.labels) < 0.1  # it segments the data at all
    scaled = make().segment([y * np.array([factor, 1.0]) for y in data.sequences])
    assert _same(scaled.labels, base.labels)
    # the log-likelihood is a density of the data in its own units: it moves by exactly the Jacobian
    steps = sum(y.shape[0] - 1 for y in data.sequences)
    assert scaled.log_likelihood - base.log_likelihood == pytest.approx(-steps * np.log(factor), rel=1e-9)
    np.testing.assert_allclose(scaled.diagnostics["final_log_likelihoods"] - base.diagnostics["final_log_likelihoods"], -steps * np.log(factor), rtol=1e-9)
    assert scaled.diagnostics["standardization"].scale[0] == pytest.approx(factor * base.diagnostics["standardization"].scale[0])


def test_scaling_and_shifting_every_channel_leaves_the_labels_unchanged(data):
    base = SEGMENTERS["bparhmm"]().segment(data.sequences)
    moved = SEGMENTERS["bparhmm"]().segment([y * np.array([1e6, 1e-6]) + np.array([3e3, -7.0]) for y in data.sequences])
    assert _same(moved.labels, base.labels)


def test_without_standardisation_tiny_units_merge_the_states(data):
    """The failure standardisation prevents: the A prior is in the data's units, so at 1e-6 it wins."""
    tiny = [y * np.array([1e-6, 1.0]) for y in data.sequences]
    raw = SEGMENTERS["bparhmm"](standardize=False).segment(tiny)
    assert hamming_distance(data.labels, raw.labels) > 0.3
    assert hamming_distance(data.labels, SEGMENTERS["bparhmm"]().segment(tiny).labels) < 0.1


def test_a_channel_that_never_moves_is_dropped_with_a_warning(data):
    base = SEGMENTERS["bparhmm"]().segment(data.sequences)
    with_still = [np.column_stack([y[:, :1], np.full(y.shape[0], 3.0), y[:, 1:]]) for y in data.sequences]
    with pytest.warns(UserWarning, match=r"dimension\(s\) \[1\] of the input never move"):
        segmentation = SEGMENTERS["bparhmm"]().segment(with_still)
    assert _same(segmentation.labels, base.labels)
    assert segmentation.diagnostics["standardization"].kept.tolist() == [True, False, True]


def test_a_channel_constant_within_each_sequence_is_still():
    """Still means no motion within any sequence, whatever level each sequence holds it at."""
    rng = np.random.default_rng(0)
    sequences = [np.column_stack([rng.normal(size=50).cumsum(), np.full(50, float(i))]) for i in range(3)]
    with pytest.warns(UserWarning, match=r"\[1\]"):
        arrays, standardization = standardize_sequences(sequences, 1)
    assert standardization.kept.tolist() == [True, False] and arrays[0].shape == (50, 1)
    # standardised: zero mean over all steps, unit variance of the first differences
    assert np.concatenate(arrays).mean() == pytest.approx(0.0, abs=1e-12)
    assert np.concatenate([np.diff(a, axis=0) for a in arrays]).std(ddof=1) == pytest.approx(1.0)
    # standardised data is modelled bit for bit as given (lfud's preprocessing output: its chains unchanged)
    again, identity = standardize_sequences(arrays, 1)
    assert all(np.array_equal(x, y) for x, y in zip(again, arrays))
    assert identity.mean.tolist() == [0.0] and identity.scale.tolist() == [1.0]


def test_nothing_moves_is_refused():
    with pytest.raises(ValueError, match="no dimension of the 2 sequences ever moves"):
        BPARHMM(num_chains=1, num_iterations=2).segment([np.ones((20, 3)), np.zeros((30, 3))])


def test_small_motion_in_small_units_is_not_mistaken_for_stillness():
    """Stillness is relative to the channel's own magnitude, not to 1 (no absolute tolerance)."""
    rng = np.random.default_rng(1)
    sequences = [1e-9 * rng.normal(size=(40, 2)).cumsum(axis=0) for _ in range(2)]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        _, standardization = standardize_sequences(sequences, 1)
    assert standardization.kept.all()


def test_a_noisy_force_like_channel_does_not_break_the_segmentation(data):
    """A wrist force/torque-like channel: the signal of one dimension buried in noise 50 times its spread."""
    rng = np.random.default_rng(0)
    noisy = [np.column_stack([y, 5.0 * y[:, :1] + rng.normal(0.0, 50.0 * y.std(), (y.shape[0], 1))]) for y in data.sequences]
    segmentation = SEGMENTERS["bparhmm"]().segment(noisy)
    assert hamming_distance(data.labels, segmentation.labels) < 0.1


def test_sequences_of_very_different_lengths():
    """One sequence twenty times longer than the others: the short ones are still segmented right."""
    long = generate_synthetic_ar(seed=5, num_sequences=6, length=600, num_states=3, dim=2)
    sequences = [long.sequences[0]] + [y[:30] for y in long.sequences[1:]]
    truth = [long.labels[0]] + [z[:30] for z in long.labels[1:]]
    segmentation = SEGMENTERS["bparhmm"]().segment(sequences)
    assert [z.shape for z in segmentation.labels] == [(600,)] + [(30,)] * 5
    assert hamming_distance(truth, segmentation.labels) < 0.1
    assert hamming_distance(truth[1:], segmentation.labels[1:]) < 0.2


def test_the_readme_override_turns_standardisation_off(data):
    """``segmenter.standardize=false`` (README) composes into the app's segmenter, which then models the data's units."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from hydra.utils import instantiate

    from lfud.apps.common import CONFIG_DIR

    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
        cfg = compose(config_name="learn", overrides=["segmenter.standardize=false"])
    segmenter = instantiate(cfg.segmenter, num_chains=2, num_iterations=40, n_jobs=1, progress=False, seed=1)
    assert segmenter.standardize is False
    tiny = segmenter.segment([y * np.array([1e-6, 1.0]) for y in data.sequences])
    assert tiny.diagnostics["standardization"].scale.tolist() == [1.0, 1.0]
    assert hamming_distance(data.labels, tiny.labels) > 0.3


# ------------------------------------------------- the junction differences and the sequences' order


def _curves(seed=0, count=4):
    rng = np.random.default_rng(seed)
    return [rng.standard_normal((int(rng.integers(4, 9)), 3)).cumsum(axis=0) + 3.0 * rng.standard_normal(3) for _ in range(count)]


@pytest.mark.parametrize("ddof", [0, 1])
def test_all_junction_pairs_are_the_average_of_the_concatenation_over_every_order(ddof):
    """The first and second moments of the differences, averaged over all N! orders of the concatenation,
    are those of junction_pairs="all" (each end-to-start jump weighted 1 / N); its covariance follows."""
    seqs = _curves()
    s1, s2, count = 0.0, 0.0, None
    orders = list(itertools.permutations(range(len(seqs))))
    for order in orders:
        diffs = np.diff(np.concatenate([seqs[i] for i in order]), axis=0)
        s1, s2, count = s1 + diffs.sum(axis=0), s2 + diffs.T @ diffs, diffs.shape[0]
    s1, s2 = s1 / len(orders), s2 / len(orders)
    expected = (s2 - np.outer(s1, s1) / count) / (count - ddof)
    np.testing.assert_allclose(first_difference_covariance(seqs, True, ddof, "all"), expected, rtol=1e-12)
    # "adjacent" is the concatenation in the given order, and so depends on it; "all" does not
    concatenated = np.cov(np.diff(np.concatenate(seqs), axis=0), rowvar=False, ddof=ddof)
    np.testing.assert_allclose(first_difference_covariance(seqs, True, ddof, "adjacent"), concatenated, rtol=1e-12)
    assert not np.allclose(first_difference_covariance(seqs[::-1], True, ddof, "adjacent"), concatenated)
    np.testing.assert_allclose(first_difference_covariance(seqs[::-1], True, ddof, "all"), expected, rtol=1e-12)
    # without the junctions both are the differences within the sequences
    within = np.cov(np.concatenate([np.diff(y, axis=0) for y in seqs]), rowvar=False, ddof=ddof)
    for pairs in ("adjacent", "all"):
        np.testing.assert_allclose(first_difference_covariance(seqs, False, ddof, pairs), within, rtol=1e-12)


def test_with_all_junction_pairs_the_order_of_the_sequences_does_not_change_what_is_modelled(data):
    """The junctions set the standardisation's scale and the noise prior's (off-diagonal) covariance."""
    order = (3, 0, 5, 1, 4, 2)
    seqs = list(data.sequences[:6])
    for pairs, same in (("all", True), ("adjacent", False)):
        settings = BPARHMM(include_junction_differences=True, junction_pairs=pairs).settings()
        (std_a, data_a, prior_a), (std_b, data_b, prior_b) = model_inputs(seqs, settings), model_inputs([seqs[i] for i in order], settings)
        assert np.allclose(std_a.scale, std_b.scale, rtol=1e-12) is same, pairs
        assert np.allclose(prior_a.scale, prior_b.scale, rtol=1e-12) is same, pairs
        if same:
            for k, i in enumerate(order):
                np.testing.assert_allclose(data_b.targets[data_b.rows(k)], data_a.targets[data_a.rows(i)], rtol=1e-12)
    with pytest.raises(ValueError, match="junction_pairs must be one of"):
        BPARHMM(num_chains=1, num_iterations=1, junction_pairs="some").segment(seqs)


# ------------------------------------------------- the noise prior's shrinkage towards its diagonal (sigma_shrinkage)


@pytest.mark.parametrize(("n", "d"), [(20, 3), (200, 8), (2000, 4), (50, 10)])
def test_ledoit_wolf_shrinkage_is_scikit_learns_on_the_scaled_samples(n, d):
    from sklearn.covariance import ledoit_wolf_shrinkage as sklearn_shrinkage

    from lfud.plugins.segmenters.ar_emissions import ledoit_wolf_shrinkage

    rng = np.random.default_rng(n + d)
    x = rng.standard_normal((n, d)) @ rng.standard_normal((d, d)) * rng.uniform(0.1, 10.0, d) + rng.standard_normal(d)
    expected = sklearn_shrinkage((x - x.mean(axis=0)) / x.std(axis=0))
    assert ledoit_wolf_shrinkage(x) == pytest.approx(expected, rel=1e-10)
    assert ledoit_wolf_shrinkage(x, np.full(n, 3.0)) == pytest.approx(expected, rel=1e-10)  # equal weights: the same
    assert ledoit_wolf_shrinkage(x * np.array([1e-6] + [1.0] * (d - 1))) == pytest.approx(expected, rel=1e-8)  # units-free
    # one column, or the others constant: nothing to shrink
    assert ledoit_wolf_shrinkage(x[:, :1]) == 0.0
    assert ledoit_wolf_shrinkage(np.column_stack([x[:, 0], np.ones(n)])) == 0.0


def test_the_shrinkage_grows_as_the_samples_become_fewer():
    from lfud.plugins.segmenters.ar_emissions import ledoit_wolf_shrinkage

    rng = np.random.default_rng(0)
    mixing = np.array([[1.0, 0.6, 0.0], [0.0, 1.0, 0.3], [0.0, 0.0, 1.0]])
    x = rng.standard_normal((4000, 3)) @ mixing
    few, many = ledoit_wolf_shrinkage(x[:30]), ledoit_wolf_shrinkage(x)
    assert 0.0 < many < few <= 1.0 and many < 0.01


def test_sigma_shrinkage_scales_the_priors_off_diagonals_only():
    from lfud.plugins.segmenters.ar_emissions import first_differences, ledoit_wolf_shrinkage
    from lfud.plugins.segmenters.chains import build_mniw_prior

    rng = np.random.default_rng(1)
    mixing = np.array([[1.0, 0.8, 0.0], [0.0, 1.0, 0.5], [0.0, 0.0, 1.0]])
    seqs = [(rng.standard_normal((int(rng.integers(20, 40)), 3)) @ mixing).cumsum(axis=0) for _ in range(6)]
    full = build_mniw_prior(seqs, 1, 2.0, 0.5, 2.0, False, True, 0).scale
    shrunk = build_mniw_prior(seqs, 1, 2.0, 0.5, 2.0, False, True, 0, sigma_shrinkage="ledoit_wolf").scale
    intensity = ledoit_wolf_shrinkage(*first_differences(seqs, True, "adjacent"))
    assert 0.0 < intensity < 1.0
    np.testing.assert_allclose(np.diag(shrunk), np.diag(full), rtol=1e-12)
    off = ~np.eye(3, dtype=bool)
    np.testing.assert_allclose(shrunk[off], (1.0 - intensity) * full[off], rtol=1e-12)
    diagonal = build_mniw_prior(seqs, 1, 2.0, 0.5, 2.0, True, True, 0, sigma_shrinkage="ledoit_wolf").scale
    np.testing.assert_allclose(diagonal, np.diag(np.diag(full)), rtol=1e-12)  # the diagonal option wins
    # with junction_pairs="all" the intensity comes from the weighted differences, so the order does not matter
    forward = build_mniw_prior(seqs, 1, 2.0, 0.5, 2.0, False, True, 0, junction_pairs="all", sigma_shrinkage="ledoit_wolf").scale
    backward = build_mniw_prior(seqs[::-1], 1, 2.0, 0.5, 2.0, False, True, 0, junction_pairs="all", sigma_shrinkage="ledoit_wolf").scale
    np.testing.assert_allclose(forward, backward, rtol=1e-10)


@pytest.mark.parametrize("name", sorted(SEGMENTERS))
def test_sigma_shrinkage_is_checked_and_keeps_the_labels_units_free(data, name):
    from lfud.errors import ConfigError

    with pytest.raises(ConfigError, match="sigma_shrinkage"):
        SEGMENTERS[name](sigma_shrinkage="oas").segment(data.sequences)
    base = SEGMENTERS[name](sigma_shrinkage="ledoit_wolf").segment(data.sequences)
    assert hamming_distance(data.labels, base.labels) < 0.1
    scaled = [y * np.array([1e6, 1.0]) for y in data.sequences]
    assert _same(SEGMENTERS[name](sigma_shrinkage="ledoit_wolf").segment(scaled).labels, base.labels)
