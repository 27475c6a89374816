"""Choosing one state sequence from several chains (lfud.plugins.segmenters.chains.select_chain), and the chain workers."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from lfud.metrics import hamming_distance
from lfud.plugins.segmenters import ARHMM
from lfud.plugins.segmenters.bparhmm import BPARHMM
from lfud.plugins.segmenters.chains import ChainResult, aligned_majority, kept_sweeps, match_labels, select_chain
from lfud.synthetic import generate_synthetic_ar


def _result(final_ll: float, samples: list[list[np.ndarray]], sweeps: list[int]) -> ChainResult:
    trace = np.full(max(sweeps) + 1, -1e9)
    trace[-1] = final_ll
    for s in sweeps:
        trace[s] = final_ll - (max(sweeps) - s)  # a distinct value per kept sweep
    return ChainResult(labels=samples[-1], log_likelihood_trace=trace, samples=list(zip(sweeps, samples)))


def test_log_likelihood_rule_takes_the_final_state_of_the_best_chain():
    a = [np.array([0, 0, 1, 1])]
    b = [np.array([2, 2, 2, 3])]
    results = [_result(-10.0, [a], [4]), _result(-5.0, [b], [4])]
    choice = select_chain(results, "log_likelihood")
    assert (choice.chain, choice.sweep, choice.log_likelihood, choice.expected_hamming) == (1, 4, -5.0, None)
    assert choice.labels is results[1].labels


def test_min_expected_hamming_picks_the_consensus_sample_and_scores_every_sample_exactly():
    truth = np.repeat([0, 1, 2], 20)
    # three chains agree up to a renaming of labels and a few steps (all in behaviour 2) given
    # behaviour 0's label; a fourth, with the highest likelihood, merges behaviours 1 and 2: the
    # consensus is not the likelihood's choice
    def noisy(rename: dict[int, int], flipped: list[int]) -> list[np.ndarray]:
        z = np.array([rename[v] for v in truth])
        z[flipped] = rename[0]
        return [z[:25], z[25:]]
    merged = [np.where(truth[:25] == 2, 1, truth[:25]), np.where(truth[25:] == 2, 1, truth[25:])]
    results = [
        _result(-30.0, [noisy({0: 0, 1: 1, 2: 2}, [45, 46, 47]), noisy({0: 0, 1: 1, 2: 2}, [50])], [5, 9]),
        _result(-20.0, [noisy({0: 5, 1: 3, 2: 4}, [41, 55]), noisy({0: 5, 1: 3, 2: 4}, [])], [5, 9]),
        _result(-25.0, [noisy({0: 7, 1: 8, 2: 9}, [42, 43, 44, 56]), noisy({0: 7, 1: 8, 2: 9}, [57, 58])], [5, 9]),
        _result(-1.0, [merged, merged], [5, 9]),
    ]
    choice = select_chain(results, "min_expected_hamming")
    pool = [(c, s, lab) for c, r in enumerate(results) for s, lab in r.samples]
    flat = [np.concatenate(lab) for _, _, lab in pool]
    brute = np.array([np.mean([hamming_distance([flat[a]], [flat[b]]) for b in range(len(pool)) if b != a]) for a in range(len(pool))])
    np.testing.assert_allclose(choice.expected_hamming, brute)
    best = int(np.argmin(brute))
    assert (choice.chain, choice.sweep) == pool[best][:2]
    assert choice.chain == 1 and choice.sweep == 9  # the relabelled, unflipped sample: closest to all others
    assert choice.log_likelihood == results[1].log_likelihood_trace[9]
    assert select_chain(results, "log_likelihood").chain == 3
    assert brute[6:].min() > brute[:6].max()  # the merged samples are the farthest from the rest


def test_aligned_majority_by_hand_is_no_sample_and_takes_the_medoids_values():
    # the truth 0 0 0 1 1 1 (two sequences of 3 steps), each sample wrong at one step of its own and
    # named in labels of its own: every pair is 2/6 apart, so the medoid is the first (ties: the lowest);
    # the per-step majority is the truth, which no sample is, 1/6 from each
    a = np.array([9, 4, 4, 9, 9, 9])  # step 0 wrong
    b = np.array([7, 7, 3, 3, 3, 3])  # step 2 wrong
    c = np.array([1, 1, 1, 2, 1, 2])  # step 4 wrong
    results = [_result(-3.0, [[z[:3], z[3:]]], [7]) for z in (a, b, c)]
    medoid = select_chain(results, "min_expected_hamming")
    choice = select_chain(results, "aligned_majority")
    np.testing.assert_allclose(choice.expected_hamming, [2 / 6] * 3)
    assert (choice.chain, choice.sweep, choice.log_likelihood, choice.consensus) == (0, 7, -3.0, True)
    assert [z.tolist() for z in choice.labels] == [[4, 4, 4], [9, 9, 9]]  # in the medoid's feature ids
    assert [z.tolist() for z in choice.medoid_labels] == [[9, 4, 4], [9, 9, 9]]
    assert [z.tolist() for z in medoid.labels] == [z.tolist() for z in choice.medoid_labels] and not medoid.consensus
    assert [hamming_distance([np.concatenate(choice.labels)], [z]) for z in (a, b, c)] == pytest.approx([1 / 6] * 3)


def test_match_labels_renames_by_the_best_one_to_one_matching():
    reference = np.array([0, 0, 1, 1, 2, 2])
    np.testing.assert_array_equal(match_labels(reference, np.array([1, 1, 0, 0, 0, 2])), [0, 0, 1, 1, 1, 2])
    # more labels than the reference: the label matched to nothing (the smallest overlap) gets -1
    np.testing.assert_array_equal(match_labels(np.array([0, 0, 0, 1, 1, 1]), np.array([0, 0, 1, 2, 2, 2])), [0, 0, -1, 1, 1, 1])


def test_aligned_majority_is_never_farther_from_the_pool_than_its_start():
    """The vote and each re-matching can only lower the summed Hamming distance to the pool, so the
    majority started from the medoid is at least as close to the pool as the medoid, with no more labels."""
    rng = np.random.default_rng(0)
    truth = np.repeat(rng.permutation(4), rng.integers(5, 30, size=4))
    for trial in range(30):
        pool = []
        for _ in range(int(rng.integers(3, 12))):
            z = rng.permutation(6)[truth]  # renamed
            noisy = rng.random(truth.size) < 0.3
            z[noisy] = rng.integers(0, 6, size=noisy.sum())
            pool.append(np.unique(z, return_inverse=True)[1])
        risk = [np.mean([hamming_distance([x], [z]) for z in pool]) for x in pool]
        medoid = pool[int(np.argmin(risk))]
        majority = aligned_majority(pool, medoid)
        assert np.mean([hamming_distance([majority], [z]) for z in pool]) <= min(risk) + 1e-12, trial
        assert majority.max() <= medoid.max() and np.array_equal(np.unique(majority), np.arange(majority.max() + 1))


def test_selection_rejects_bad_settings():
    with pytest.raises(ValueError, match="chain_selection must be one of"):
        select_chain([_result(0.0, [[np.zeros(3, dtype=int)]], [0])], "best_score")
    with pytest.raises(ValueError, match="needs kept samples"):
        select_chain([ChainResult(labels=[np.zeros(3, dtype=int)], log_likelihood_trace=np.zeros(2))], "min_expected_hamming")
    with pytest.raises(ValueError, match="aligned_majority needs kept samples"):
        select_chain([ChainResult(labels=[np.zeros(3, dtype=int)], log_likelihood_trace=np.zeros(2))], "aligned_majority")
    with pytest.raises(ValueError, match="selection_burn_in"):
        kept_sweeps("min_expected_hamming", 100, 1.0, 10)
    with pytest.raises(ValueError, match="selection_samples_per_chain"):
        kept_sweeps("min_expected_hamming", 100, 0.5, 0)
    with pytest.raises(ValueError, match="chain_selection must be one of"):
        BPARHMM(num_chains=1, num_iterations=1, chain_selection="oracle").segment([np.random.default_rng(0).normal(size=(20, 2))])


def test_kept_sweeps_are_evenly_spaced_after_burn_in_and_end_at_the_last_sweep():
    rule = "min_expected_hamming"
    np.testing.assert_array_equal(kept_sweeps(rule, 1000, 0.5, 10), np.linspace(500, 999, 10).round().astype(int))
    assert kept_sweeps(rule, 1000, 0.5, 1).tolist() == [999]
    assert kept_sweeps(rule, 4, 0.0, 10).tolist() == [0, 1, 2, 3]  # fewer sweeps than samples: every sweep once
    assert kept_sweeps("log_likelihood", 1000, 0.5, 10).size == 0  # the likelihood rule keeps nothing
    np.testing.assert_array_equal(kept_sweeps("aligned_majority", 1000, 0.5, 10), kept_sweeps(rule, 1000, 0.5, 10))  # the same pool
    with pytest.raises(ValueError, match="chain_selection must be one of"):
        kept_sweeps("best_score", 1000, 0.5, 10)


@pytest.mark.parametrize("segmenter_class", [BPARHMM, ARHMM])
def test_segmenters_return_the_chosen_sample(segmenter_class):
    data = generate_synthetic_ar(seed=3, num_sequences=6, length=80, num_states=3, dim=2)
    kwargs = {"num_states": 3} if segmenter_class is ARHMM else {}
    seg = segmenter_class(seed=0, num_chains=2, num_iterations=12, chain_selection="min_expected_hamming", selection_burn_in=0.5, selection_samples_per_chain=3, **kwargs).segment(data.sequences)
    d = seg.diagnostics
    assert d["expected_hamming"].shape == (6,)
    assert d["chosen_sweep"] in kept_sweeps("min_expected_hamming", 12, 0.5, 3)
    assert seg.log_likelihood == d["log_likelihood_traces"][d["chosen_chain"], d["chosen_sweep"]]
    assert d["feature_matrix"].shape == (6, seg.num_labels)
    assert [z.shape for z in seg.labels] == [y.shape[:1] for y in data.sequences]
    again = segmenter_class(seed=0, num_chains=2, num_iterations=12, chain_selection="min_expected_hamming", selection_burn_in=0.5, selection_samples_per_chain=3, **kwargs).segment(data.sequences)
    assert all(np.array_equal(a, b) for a, b in zip(seg.labels, again.labels))


@pytest.mark.parametrize("segmenter_class", [BPARHMM, ARHMM])
def test_segmenters_return_the_aligned_majority_of_the_min_expected_hamming_pool(segmenter_class):
    data = generate_synthetic_ar(seed=3, num_sequences=6, length=80, num_states=3, dim=2)
    kwargs = dict(seed=0, num_chains=2, num_iterations=12, selection_burn_in=0.5, selection_samples_per_chain=3,
                  **({"num_states": 3} if segmenter_class is ARHMM else {}))
    by_medoid = segmenter_class(**kwargs, chain_selection="min_expected_hamming").segment(data.sequences)
    seg = segmenter_class(**kwargs, chain_selection="aligned_majority").segment(data.sequences)
    d, m = seg.diagnostics, by_medoid.diagnostics
    np.testing.assert_array_equal(d["log_likelihood_traces"], m["log_likelihood_traces"])  # the same chains
    np.testing.assert_array_equal(d["expected_hamming"], m["expected_hamming"])
    assert (d["chosen_chain"], d["chosen_sweep"], d["chain_selection"]) == (m["chosen_chain"], m["chosen_sweep"], "aligned_majority")
    assert hamming_distance(d["medoid_labels"], by_medoid.labels) == 0.0  # the medoid, in the sampler's ids
    assert hamming_distance(m["medoid_labels"], by_medoid.labels) == 0.0
    assert seg.log_likelihood == by_medoid.log_likelihood  # the medoid's (the majority is no chain's state)
    assert d.get("num_features") == m.get("num_features")  # the medoid's chain's F (BP-AR-HMM only)
    np.testing.assert_array_equal(d["feature_matrix"], seg.usage_matrix())
    assert [z.shape for z in seg.labels] == [y.shape[:1] for y in data.sequences]
    assert seg.num_labels <= by_medoid.num_labels


@pytest.mark.parametrize("segmenter_class", [BPARHMM, ARHMM])
def test_chain_final_labels_hold_the_likelihood_and_joint_rules_picks(segmenter_class):
    """bench_mocap6 and the panel score every rule from one run: the log-likelihood and log-joint rules'
    segmentations are the final labels of the chain with the highest final log-likelihood / log-joint."""
    data = generate_synthetic_ar(seed=3, num_sequences=6, length=80, num_states=3, dim=2)
    kwargs = dict(seed=0, num_chains=3, num_iterations=8, **({"num_states": 4} if segmenter_class is ARHMM else {}))
    by_hamming = segmenter_class(**kwargs, chain_selection="min_expected_hamming", selection_samples_per_chain=2).segment(data.sequences)
    d = by_hamming.diagnostics
    for rule, finals in (("log_likelihood", d["final_log_likelihoods"]), ("log_joint", d["final_log_joints"])):
        by_rule = segmenter_class(**kwargs, chain_selection=rule).segment(data.sequences)
        best = int(np.argmax(finals))
        assert best == by_rule.diagnostics["chosen_chain"]
        np.testing.assert_array_equal(d["log_likelihood_traces"], by_rule.diagnostics["log_likelihood_traces"])  # keeping samples changes no chain
        np.testing.assert_array_equal(d["final_log_joints"], by_rule.diagnostics["final_log_joints"])
        assert hamming_distance(by_rule.labels, d["chain_final_labels"][best]) == 0.0


def _child_pids(parent: int) -> list[int]:
    """Pids of ``parent``'s children, from /proc (Linux)."""
    pids = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == parent:
            pids.append(int(stat.parent.name))
    return pids


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc")
def test_chain_workers_exit_when_their_parent_is_killed():
    # a killed parent never closes the workers' input: without the orphan check they would run their chain to the end
    script = (
        "from lfud.plugins.segmenters.bparhmm import BPARHMM\n"
        "from lfud.synthetic import generate_synthetic_ar\n"
        "data = generate_synthetic_ar(seed=3, num_sequences=4, length=60, num_states=2, dim=2)\n"
        "BPARHMM(seed=0, num_chains=2, num_iterations=10**7, n_jobs=2).segment(data.sequences)\n"
    )
    parent = subprocess.Popen([sys.executable, "-c", script])
    try:
        deadline = time.monotonic() + 60
        while len(workers := _child_pids(parent.pid)) < 2 and time.monotonic() < deadline:
            time.sleep(0.2)
        assert len(workers) == 2, "the segmenter did not start its two chain workers"
    finally:
        parent.kill()
        parent.wait()
    deadline = time.monotonic() + 15
    while (alive := [pid for pid in workers if _running(pid)]) and time.monotonic() < deadline:
        time.sleep(0.2)
    for pid in alive:  # leave no stray process behind when the check fails
        os.kill(pid, signal.SIGKILL)
    assert not alive, f"chain workers {alive} outlived their killed parent"


def _running(pid: int) -> bool:
    """Whether ``pid`` exists and is not a zombie."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.parametrize("segmenter_class", [BPARHMM, ARHMM])
def test_settings_type_is_the_constructor_signature_and_is_picklable(segmenter_class):
    """``cls.Settings`` has the constructor's arguments with their defaults (one declaration), a number gets
    its annotated type (a Hydra override ``kappa=30`` is an int), and it pickles for the worker processes."""
    import dataclasses
    import inspect
    import pickle

    fields = {f.name: f.default for f in dataclasses.fields(segmenter_class.Settings)}
    assert fields == {n: p.default for n, p in inspect.signature(segmenter_class).parameters.items()}
    settings = segmenter_class(kappa=30, num_chains=2).settings()
    assert type(settings.kappa) is float and settings.kappa == 30.0 and settings.num_chains == 2
    assert pickle.loads(pickle.dumps(settings)) == settings
    with pytest.raises(ValueError, match="num_iterations must be >= 1, got 'x'"):  # not a TypeError from comparing
        segmenter_class(num_iterations="x").settings()


# ----------------------------------------------------------- the collapsed joint (the "log_joint" rule)


def _tiny_1d_problem():
    """Two 1-D sequences of 4 steps (3 modelled steps each, AR(1)) and a unit MNIW prior (dof 3)."""
    from lfud.plugins.segmenters.ar_emissions import MNIW
    from lfud.plugins.segmenters.chains import ARSequences

    rng = np.random.default_rng(3)
    seqs = [np.cumsum(rng.normal(0, 1, 4))[:, None], rng.normal(0, 1.5, 4)[:, None]]
    return ARSequences.from_sequences(seqs, 1), MNIW(np.zeros((1, 1)), np.eye(1), np.eye(1), 3.0)


def _monte_carlo_log_marginal(data, owned: list[np.ndarray], num_features: int, alpha: float, kappa: float,
                              shared_transitions: bool = False, draws: int = 400_000) -> float:
    """``log p(y | owned features, alpha, kappa)`` by Monte Carlo over the generative model, written without
    the library: per feature ``sigma^2 ~ IW(3, 1)`` (an inverse gamma), ``a ~ N(0, sigma^2)``; per
    sequence (or, ``shared_transitions``, one for all: the AR-HMM's) the rows over its owned features
    ``~ Dir(alpha + kappa e_j)``, a uniform first state; ``y`` summed over every state path by a forward pass."""
    from scipy.special import logsumexp

    rng = np.random.default_rng(11)
    sigma2 = 1.0 / rng.gamma(1.5, 2.0, size=(draws, num_features))  # IW(dof 3, scale 1) in 1-D: InvGamma(3/2, 1/2)
    a = rng.normal(0.0, np.sqrt(sigma2))

    def draw_rows(k: int) -> np.ndarray:
        return np.stack([rng.dirichlet(alpha + kappa * np.eye(k)[j], size=draws) for j in range(k)], axis=1)  # (S, k, k)

    shared = draw_rows(owned[0].size) if shared_transitions else None
    total = np.zeros(draws)
    for i, states in enumerate(owned):
        rows = data.rows(i)
        y, x = data.targets[rows, 0], data.regressors[rows, 0]
        s2, ak = sigma2[:, states], a[:, states]  # (S, K_i)
        log_lik = -0.5 * (np.log(2 * np.pi * s2)[:, None, :] + (y[None, :, None] - ak[:, None, :] * x[None, :, None]) ** 2 / s2[:, None, :])
        k = states.size
        trans = shared if shared_transitions else draw_rows(k)
        log_alpha = log_lik[:, 0, :] - np.log(k)
        for t in range(1, y.size):
            log_alpha = logsumexp(log_alpha[:, :, None] + np.log(trans), axis=1) + log_lik[:, t, :]
        total += logsumexp(log_alpha, axis=1)
    return float(logsumexp(total) - np.log(draws))


def _log_sum_over_paths(chain, owned: list[np.ndarray]) -> float:
    """``log sum_z exp(chain.log_joint())`` over every state path of every sequence through its owned features."""
    import itertools

    from scipy.special import logsumexp

    values = []
    lengths = [chain.data.num_steps(i) for i in range(chain.data.num_sequences)]
    for paths in itertools.product(*[itertools.product(states, repeat=n) for states, n in zip(owned, lengths)]):
        chain.z = [np.array(p, dtype=np.int64) for p in paths]
        values.append(chain.log_joint())
    return float(logsumexp(values))


def test_bparhmm_log_joint_sums_over_the_state_paths_to_the_generative_models_marginal():
    """``BPARHMMChain.log_joint`` = log p(y, z, F): summed over every z consistent with F it is
    log p(y | F) + log P([F]), with log p(y | F) by Monte Carlo over the model's own prior."""
    from lfud.plugins.segmenters.bparhmm import BPARHMMChain
    from lfud.plugins.segmenters.hyperparameters import log_ibp_prior

    data, prior = _tiny_1d_problem()
    chain = BPARHMMChain(np.random.default_rng(0), data, prior, BPARHMM.Settings(init_shared_features=0))
    chain.features = np.array([[True, True, False], [True, False, True]])  # feature 0 shared, one unique each
    chain.alpha, chain.kappa, chain.gamma, chain.c = 0.8, 2.0, 1.5, 1.0
    owned = [np.flatnonzero(f) for f in chain.features]
    summed = _log_sum_over_paths(chain, owned)
    assert summed - log_ibp_prior(chain.features, 1.5, 1.0) == pytest.approx(_monte_carlo_log_marginal(data, owned, 3, 0.8, 2.0), abs=0.02)


def test_arhmm_log_joint_sums_over_the_state_paths_to_the_generative_models_marginal():
    """``ARHMMChain.log_joint`` = log p(y, z): summed over every z it is log p(y), here by Monte Carlo
    with one transition matrix shared by both sequences (which couples them)."""
    from lfud.plugins.segmenters.arhmm import ARHMMChain

    data, prior = _tiny_1d_problem()
    chain = ARHMMChain(np.random.default_rng(0), data, prior, ARHMM.Settings(num_states=2))
    chain.alpha, chain.kappa = 0.8, 2.0
    owned = [np.arange(2), np.arange(2)]
    summed = _log_sum_over_paths(chain, owned)
    assert summed == pytest.approx(_monte_carlo_log_marginal(data, owned, 2, 0.8, 2.0, shared_transitions=True), abs=0.02)


def test_log_joint_rule_takes_the_final_state_of_the_chain_with_the_highest_joint():
    a, b = [np.array([0, 0, 1, 1])], [np.array([2, 2, 2, 3])]
    results = [ChainResult(labels=a, log_likelihood_trace=np.array([-9.0, -1.0]), final_log_joint=-20.0),
               ChainResult(labels=b, log_likelihood_trace=np.array([-9.0, -3.0]), final_log_joint=-10.0)]
    choice = select_chain(results, "log_joint")
    assert (choice.chain, choice.sweep, choice.log_likelihood) == (1, 1, -3.0) and choice.labels is b
    assert select_chain(results, "log_likelihood").chain == 0  # the likelihood prefers the other chain
    assert kept_sweeps("log_joint", 100, 0.5, 10).size == 0
    with pytest.raises(ValueError, match="needs each chain's final log-joint"):
        select_chain([ChainResult(labels=a, log_likelihood_trace=np.zeros(2))], "log_joint")
