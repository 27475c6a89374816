"""BP-AR-HMM: IBP prior, hyperparameter moves, prior invariance of the feature moves, recovery, contract."""

from collections import Counter
from math import exp, lgamma, log
from pathlib import Path

import hydra.utils
import numpy as np
import pytest
from omegaconf import OmegaConf
from scipy.special import digamma
from scipy.stats import binom, poisson

from lfud.metrics import hamming_distance, optimal_label_mapping
from lfud.plugins.segmenters.ar_emissions import MNIW
from lfud.plugins.segmenters.bparhmm import BPARHMM, BPARHMMChain, BPARHMMSettings
from lfud.plugins.segmenters.chains import ARSequences
from lfud.plugins.segmenters.hyperparameters import (
    TransitionRowStats,
    log_ibp_prior,
    log_transition_target,
    sample_transition_hyperparameters,
)
from lfud.synthetic import generate_synthetic_ar

CONF = Path(__file__).resolve().parents[1] / "conf" / "segmenter"


# ------------------------------------------------------------------------------------ IBP prior


def _ibp_class_probabilities(n_rows, mass, c, max_new):
    """Exact P([F]) of every lof class reachable with <= max_new new dishes per customer.

    Dynamic programme over customers on the multiset of column histories (the lof class itself):
    customer i takes j of the K_h dishes of history h w.p. Binomial(K_h, m_h / (c + i - 1)) and
    Poisson(mass c / (c + i - 1)) new dishes.
    """
    states = {(): 1.0}  # tuple of (history, count) sorted
    for i in range(1, n_rows + 1):
        new_states = Counter()
        for state, p in states.items():
            partial = [((), p)]
            for history, count in state:
                m = sum(history)
                q = m / (c + i - 1)
                nxt = []
                for taken in range(count + 1):
                    pt = binom.pmf(taken, count, q)
                    for groups, pp in partial:
                        nxt.append((groups + (((history + (1,)), taken), ((history + (0,)), count - taken)), pp * pt))
                partial = nxt
            rate = mass * c / (c + i - 1)
            for groups, pp in partial:
                for new in range(max_new + 1):
                    g = [gc for gc in groups if gc[1] > 0]
                    if new:
                        g.append(((0,) * (i - 1) + (1,), new))
                    new_states[tuple(sorted(g))] += pp * poisson.pmf(new, rate)
        states = dict(new_states)
    return states


def _class_to_matrix(state, n_rows):
    cols = [np.array(h, dtype=bool) for h, count in state for _ in range(count)]
    return np.stack(cols, axis=1) if cols else np.zeros((n_rows, 0), dtype=bool)


@pytest.mark.parametrize("mass, c", [(0.8, 1.0), (1.3, 2.5)])
def test_log_ibp_prior_matches_enumeration(mass, c):
    probs = _ibp_class_probabilities(3, mass, c, max_new=3)
    assert sum(probs.values()) > 0.9  # the truncation keeps most of the mass
    for state, p in probs.items():
        assert log_ibp_prior(_class_to_matrix(state, 3), mass, c) == pytest.approx(log(p), abs=1e-9)


# ------------------------------------------------------------------------- (alpha, kappa) MH


def test_transition_hyperparameter_mh_samples_the_analytic_target():
    rng = np.random.default_rng(0)
    pis = [np.stack([rng.dirichlet(1.0 + 4.0 * np.eye(K)[j]) for j in range(K)]) for K in (2, 3, 4)]
    stats_ = TransitionRowStats.from_matrices([np.maximum(p, 1e-3) / np.maximum(p, 1e-3).sum(1, keepdims=True) for p in pis])
    priors = ((2.0, 1.0), (2.0, 0.5))
    alphas = np.linspace(0.005, 12, 400)
    kappas = np.linspace(0.005, 30, 400)
    grid = np.array([[log_transition_target(a, k, stats_, *priors) for k in kappas] for a in alphas])
    w = np.exp(grid - grid.max())
    w /= w.sum()
    mean_alpha, mean_kappa = (w.sum(1) * alphas).sum(), (w.sum(0) * kappas).sum()
    sd_alpha = np.sqrt((w.sum(1) * alphas**2).sum() - mean_alpha**2)
    sd_kappa = np.sqrt((w.sum(0) * kappas**2).sum() - mean_kappa**2)
    a, k = 1.0, 1.0
    draws = []
    for it in range(12000):
        a, k = sample_transition_hyperparameters(rng, a, k, stats_, *priors, 2.0, 4.0, 1)
        draws.append((a, k))
    draws = np.array(draws[1000:])
    assert draws[:, 0].mean() == pytest.approx(mean_alpha, rel=0.08)
    assert draws[:, 1].mean() == pytest.approx(mean_kappa, rel=0.08)
    assert draws[:, 0].std() == pytest.approx(sd_alpha, rel=0.12)
    assert draws[:, 1].std() == pytest.approx(sd_kappa, rel=0.12)


# ------------------------------------------------------- feature moves leave the IBP prior invariant


class FlatEmissions:
    """Emission stand-in with likelihood identically 1: the posterior over (F, theta) is the prior."""

    def __init__(self, prior, targets, regressors):
        self.prior, self.targets, self.regressors = prior, targets, regressors
        d, m = prior.dims
        self.a, self.sigma = np.zeros((0, d, m)), np.zeros((0, d, d))

    @property
    def num_states(self):
        return self.a.shape[0]

    def resample(self, labels, num_states, rng):
        draws = [self.prior.sample(rng) for _ in range(num_states)]
        self.a, self.sigma = np.stack([d[0] for d in draws]), np.stack([d[1] for d in draws])

    def log_likelihoods(self):
        return np.zeros((self.targets.shape[0], self.a.shape[0]))

    def log_likelihood_column(self, a, sigma, rows=slice(None)):
        return np.zeros(self.targets[rows].shape[0])

    def insert(self, a, sigma):
        self.a, self.sigma = np.concatenate([self.a, a[None]]), np.concatenate([self.sigma, sigma[None]])

    def delete(self, k):
        self.a, self.sigma = np.delete(self.a, k, 0), np.delete(self.sigma, k, 0)


def _ibp_reference(rng, n_rows, mass, samples):
    """Generative IBP(mass, 1) draws, rejecting matrices with an empty row: (K+, row-sum) samples."""
    k_plus, ones = [], []
    while len(k_plus) < samples:
        counts = []
        row_sums = []
        for i in range(1, n_rows + 1):
            taken = [rng.random() < m / i for m in counts]
            new = rng.poisson(mass / i)
            counts = [m + t for m, t in zip(counts, taken)] + [1] * new
            row_sums.append(sum(taken) + new)
        if min(row_sums) > 0:
            k_plus.append(len(counts))
            ones.append(sum(row_sums))
    return np.array(k_plus), np.array(ones)


@pytest.mark.parametrize("birth_proposal", ["prior", "data_driven"])
def test_feature_moves_leave_the_ibp_prior_invariant(birth_proposal):
    """Likelihood switched off: F must follow IBP(gamma) (rows non-empty) and the theta of live
    features the MNIW prior, even when births propose theta far from it (data-driven Hastings factor)."""
    rng = np.random.default_rng(1)
    n_rows, mass = 3, 2.0
    sequences = [10.0 * rng.standard_normal((40, 1)) for _ in range(n_rows)]  # data variance 100, prior mean 0.5
    prior = MNIW(np.zeros((1, 1)), np.eye(1), 0.5 * np.eye(1), 3.0)
    data = ARSequences.from_sequences(sequences, 1)
    settings = BPARHMMSettings(gamma=mass, sample_ibp_mass=False, birth_proposal=birth_proposal, birth_window=(15, 30))
    chain = BPARHMMChain(rng, data, prior, settings, emissions=FlatEmissions(prior, data.targets, data.regressors))
    k_plus, ones, log_sigma = [], [], []
    for sweep in range(3000):
        chain.sample_features()
        if sweep >= 200:
            k_plus.append(chain.num_features)
            ones.append(int(chain.features.sum()))
            log_sigma.extend(np.log(chain.emissions.sigma[:, 0, 0]))
    ref_k, ref_ones = _ibp_reference(np.random.default_rng(2), n_rows, mass, 40000)
    assert np.mean(k_plus) == pytest.approx(ref_k.mean(), rel=0.05)
    assert np.mean(ones) == pytest.approx(ref_ones.mean(), rel=0.05)
    hist = np.bincount(k_plus, minlength=15)[:15] / len(k_plus)
    ref_hist = np.bincount(ref_k, minlength=15)[:15] / len(ref_k)
    assert 0.5 * np.abs(hist - ref_hist).sum() < 0.06
    # Sigma ~ IW(3, 0.5) in 1-D is inverse-gamma(1.5, 0.25): E[log Sigma] = log 0.25 - digamma(1.5)
    assert np.mean(log_sigma) == pytest.approx(log(0.25) - digamma(1.5), abs=0.12)


# ---------------------------------------------------------------------- recovery and contract


def _small_synthetic():
    return generate_synthetic_ar(seed=3, num_sequences=8, length=150, num_states=4, dim=2)


def test_posterior_concentrates_on_true_states_and_features():
    data = _small_synthetic()
    seg = BPARHMM(seed=0, num_chains=1, num_iterations=40).segment(data.sequences)
    truth = [z[1:] for z in data.labels]
    est = [z[1:] for z in seg.labels]
    assert 1.0 - hamming_distance(truth, est) > 0.93
    mapping = optimal_label_mapping(truth, est)
    used = np.zeros_like(data.features)
    for i, z in enumerate(est):
        for label in np.unique(z):
            if label in mapping:
                used[i, mapping[label]] = True
    true_used = np.zeros_like(data.features)
    for i, z in enumerate(truth):
        true_used[i, np.unique(z)] = True
    assert (used == true_used).mean() >= 0.9
    assert seg.diagnostics["feature_matrix"].shape == (8, seg.num_labels)


def test_same_seed_same_result_and_contract():
    data = _small_synthetic()
    kwargs = dict(seed=5, num_chains=2, num_iterations=8)
    a, b = BPARHMM(**kwargs).segment(data.sequences), BPARHMM(**kwargs).segment(data.sequences)
    for x, y in zip(a.labels, b.labels):
        np.testing.assert_array_equal(x, y)
    np.testing.assert_array_equal(a.diagnostics["log_likelihood_traces"], b.diagnostics["log_likelihood_traces"])
    assert a.diagnostics["log_likelihood_traces"].shape == (2, 8)
    assert a.log_likelihood == a.diagnostics["final_log_likelihoods"].max()
    assert [lab.shape for lab in a.labels] == [s.shape[:1] for s in data.sequences]
    assert set(a.label_set) == set(range(a.num_labels))
    for name in ("alpha", "kappa", "gamma", "num_features"):
        assert a.diagnostics["hyperparameter_traces"][name].shape == (2, 8)
    c = BPARHMM(seed=6, num_chains=2, num_iterations=8).segment(data.sequences)
    assert not np.array_equal(a.diagnostics["log_likelihood_traces"], c.diagnostics["log_likelihood_traces"])


def test_bad_input_is_rejected_with_a_clear_message():
    good = np.random.default_rng(0).standard_normal((20, 2))
    with pytest.raises(ValueError, match="sequence 1 has length 2"):
        BPARHMM(ar_order=2, num_chains=1, num_iterations=1).segment([good, good[:2]])
    bad = good.copy()
    bad[4, 1] = np.nan
    with pytest.raises(ValueError, match="sequence 0 contains a non-finite value at step 4"):
        BPARHMM(num_chains=1, num_iterations=1).segment([bad])
    with pytest.raises(ValueError, match="dimensions"):
        BPARHMM(num_chains=1, num_iterations=1).segment([good, good[:, :1]])
    with pytest.raises(ValueError, match="birth_proposal"):
        BPARHMM(num_chains=1, num_iterations=1, birth_proposal="magic").segment([good])


@pytest.mark.parametrize("name", ["bparhmm", "bparhmm_niekum2013"])
def test_hydra_instantiates_the_yaml(name):
    segmenter = hydra.utils.instantiate(OmegaConf.load(CONF / f"{name}.yaml"))
    assert type(segmenter) is BPARHMM
    if name == "bparhmm_niekum2013":
        assert segmenter.include_junction_differences and segmenter.diagonal_sigma_scale
        assert (segmenter.ar_order, segmenter.num_chains, segmenter.sigma_scale) == (1, 10, 2.0)


@pytest.mark.slow
def test_parallel_chains_equal_serial_chains():
    data = _small_synthetic()
    serial = BPARHMM(seed=1, num_chains=2, num_iterations=5, n_jobs=1).segment(data.sequences)
    parallel = BPARHMM(seed=1, num_chains=2, num_iterations=5, n_jobs=2).segment(data.sequences)
    np.testing.assert_array_equal(serial.diagnostics["log_likelihood_traces"], parallel.diagnostics["log_likelihood_traces"])


def test_shared_feature_initialisation_recovers_states():
    data = _small_synthetic()
    seg = BPARHMM(seed=0, num_chains=1, num_iterations=30, init_shared_features=6).segment(data.sequences)
    assert 1.0 - hamming_distance([z[1:] for z in data.labels], [z[1:] for z in seg.labels]) > 0.9
    assert [lab.shape for lab in seg.labels] == [s.shape[:1] for s in data.sequences]
