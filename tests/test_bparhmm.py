"""BP-AR-HMM: IBP prior, hyperparameter moves, prior invariance of the feature moves, recovery, contract."""

from collections import Counter
from math import log
from pathlib import Path

import hydra.utils
import numpy as np
import pytest
from omegaconf import OmegaConf
from scipy.special import digamma
from scipy.stats import binom, poisson

from lfud.metrics import hamming_distance, optimal_label_mapping
from lfud.plugins import load_plugin_yaml
from lfud.plugins.segmenters.ar_emissions import MNIW, log_inverse_wishart_density
from lfud.plugins.segmenters.bparhmm import BPARHMM, BPARHMMChain
from lfud.plugins.segmenters.chains import ARSequences
from lfud.plugins.segmenters.hyperparameters import (
    TransitionRowStats,
    log_ibp_prior,
    log_transition_target,
    NOISE_SHRINKAGE_GRID,
    sample_noise_scale,
    sample_noise_shrinkage,
    sample_transition_hyperparameters,
)
from lfud.plugins.segmenters.split_merge import normalized_log_weights
from lfud.synthetic import generate_synthetic_ar

CONF = Path(__file__).resolve().parents[1] / "conf" / "segmenter"
#: Fox's chain, which these move tests were written for: the block start and no split-merge (the defaults are 15 shared features, split-merge on)
FOX_START_AND_MOVES = dict(init_shared_features=0, split_merge=False)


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


def _ibp_reference(rng, n_rows, mass, samples, concentration=1.0):
    """Generative two-parameter IBP(mass, c) draws (row i takes feature k with probability m_k / (c + i - 1)
    and Poisson(mass c / (c + i - 1)) new ones), rejecting matrices with an empty row: (K+, row-sum) samples."""
    k_plus, ones = [], []
    while len(k_plus) < samples:
        counts = []
        row_sums = []
        for i in range(1, n_rows + 1):
            taken = [rng.random() < m / (concentration + i - 1) for m in counts]
            new = rng.poisson(mass * concentration / (concentration + i - 1))
            counts = [m + t for m, t in zip(counts, taken)] + [1] * new
            row_sums.append(sum(taken) + new)
        if min(row_sums) > 0:
            k_plus.append(len(counts))
            ones.append(sum(row_sums))
    return np.array(k_plus), np.array(ones)


@pytest.mark.parametrize("birth_proposal, concentration", [("prior", 1.0), ("data_driven", 1.0), ("data_driven", 3.0)])
def test_feature_moves_leave_the_ibp_prior_invariant(birth_proposal, concentration):
    """Likelihood switched off: F must follow IBP(gamma) (rows non-empty) and the theta of live
    features the MNIW prior, even when births propose theta far from it (data-driven Hastings factor)."""
    rng = np.random.default_rng(1)
    n_rows, mass = 3, 2.0
    sequences = [10.0 * rng.standard_normal((40, 1)) for _ in range(n_rows)]  # data variance 100, prior mean 0.5
    prior = MNIW(np.zeros((1, 1)), np.eye(1), 0.5 * np.eye(1), 3.0)
    data = ARSequences.from_sequences(sequences, 1)
    settings = BPARHMM.Settings(gamma=mass, ibp_concentration=concentration, sample_ibp_mass=False, birth_proposal=birth_proposal,
                                birth_window_min=15, birth_window_max=30, **FOX_START_AND_MOVES)
    chain = BPARHMMChain(rng, data, prior, settings, emissions=FlatEmissions(prior, data.targets, data.regressors))
    k_plus, ones, log_sigma = [], [], []
    for sweep in range(3000):
        chain.sample_features()
        if sweep >= 200:
            k_plus.append(chain.num_features)
            ones.append(int(chain.features.sum()))
            log_sigma.extend(np.log(chain.emissions.sigma[:, 0, 0]))
    ref_k, ref_ones = _ibp_reference(np.random.default_rng(2), n_rows, mass, 40000, concentration)
    assert np.mean(k_plus) == pytest.approx(ref_k.mean(), rel=0.05)
    assert np.mean(ones) == pytest.approx(ref_ones.mean(), rel=0.05)
    hist = np.bincount(k_plus, minlength=15)[:15] / len(k_plus)
    ref_hist = np.bincount(ref_k, minlength=15)[:15] / len(ref_k)
    assert 0.5 * np.abs(hist - ref_hist).sum() < 0.06
    # Sigma ~ IW(3, 0.5) in 1-D is inverse-gamma(1.5, 0.25): E[log Sigma] = log 0.25 - digamma(1.5)
    assert np.mean(log_sigma) == pytest.approx(log(0.25) - digamma(1.5), abs=0.12)


# ------------------------------------------------------------------------ the noise prior's scale


def test_noise_scale_draws_match_the_posterior_computed_on_a_grid():
    """p(s | Sigma_1..K) ∝ Gamma(s; a, b) prod_k IW(Sigma_k; n, s S), evaluated with the IW density itself."""
    rng = np.random.default_rng(4)
    d, dof, prior = 2, 4.5, (1.5, 0.75)
    unit = np.array([[1.0, 0.3], [0.3, 0.5]])
    sigmas = np.stack([MNIW(np.zeros((d, d)), np.eye(d), 1.7 * unit, dof).sample(rng)[1] for _ in range(3)])
    grid = np.linspace(1e-3, 12.0, 6000)
    log_post = np.array([(prior[0] - 1.0) * log(s) - prior[1] * s + sum(log_inverse_wishart_density(sig, dof, s * unit) for sig in sigmas) for s in grid])
    w = np.exp(log_post - log_post.max())
    w /= w.sum()
    mean = (w * grid).sum()
    sd = np.sqrt((w * grid**2).sum() - mean**2)
    draws = np.array([sample_noise_scale(rng, sigmas, unit, dof, prior) for _ in range(40000)])
    assert draws.mean() == pytest.approx(mean, rel=0.01)
    assert draws.std() == pytest.approx(sd, rel=0.03)
    # no states: the prior itself
    empty = np.array([sample_noise_scale(rng, np.zeros((0, d, d)), unit, dof, prior) for _ in range(40000)])
    assert empty.mean() == pytest.approx(2.0, rel=0.02)


def test_sampled_sigma_scale_keeps_its_prior_with_the_likelihood_switched_off():
    """Flat likelihood: the joint chain over (F, theta, sigma_scale) must leave sigma_scale's Gamma prior
    (mean 0.5, shape 3) invariant, theta's IW prior given it, and F's IBP; every move reads the current prior."""
    rng = np.random.default_rng(5)
    sequences = [rng.standard_normal((40, 1)) for _ in range(3)]
    prior = MNIW(np.zeros((1, 1)), np.eye(1), 0.5 * np.eye(1), 3.0)  # scale = sigma_scale 0.5 * unit scale 1
    data = ARSequences.from_sequences(sequences, 1)
    settings = BPARHMM.Settings(gamma=2.0, sample_ibp_mass=False, sample_transition_hyperparameters=False, sigma_scale=0.5,
                                sample_sigma_scale=True, sigma_scale_prior_shape=3.0, birth_window_min=15, birth_window_max=30, **FOX_START_AND_MOVES)
    chain = BPARHMMChain(rng, data, prior, settings, emissions=FlatEmissions(prior, data.targets, data.regressors))
    scales, k_plus, sigma_over_scale = [], [], []
    for sweep in range(6000):
        chain.sample_features()
        chain.sample_emission_parameters()
        chain.sample_hyperparameters()
        assert chain.emissions.prior is chain.prior and chain.prior.scale[0, 0] == pytest.approx(chain.sigma_scale)
        if sweep >= 200:
            scales.append(chain.sigma_scale)
            k_plus.append(chain.num_features)
            sigma_over_scale.extend(np.log(chain.emissions.sigma[:, 0, 0] / chain.sigma_scale))
    assert chain.trace["sigma_scale"][-1] == chain.sigma_scale
    scales = np.array(scales)
    assert scales.mean() == pytest.approx(0.5, rel=0.06)
    assert scales.std() == pytest.approx(np.sqrt(3.0) / 6.0, rel=0.1)
    assert np.mean(np.log(scales)) == pytest.approx(digamma(3.0) - log(6.0), abs=0.06)
    ref_k, _ = _ibp_reference(np.random.default_rng(2), 3, 2.0, 40000)
    assert np.mean(k_plus) == pytest.approx(ref_k.mean(), rel=0.05)
    # Sigma / s ~ IW(3, 1) in 1-D, inverse-gamma(1.5, 0.5): E[log] = log 0.5 - digamma(1.5)
    assert np.mean(sigma_over_scale) == pytest.approx(log(0.5) - digamma(1.5), abs=0.1)


def _shrunk(scale, lam):
    return (1.0 - lam) * scale + lam * np.diag(np.diag(scale))


def test_noise_shrinkage_draws_match_the_posterior_computed_with_the_inverse_wishart_density():
    """p(lambda | Sigma_1..K) ∝ prod_k IW(Sigma_k; n, S(lambda)) on the uniform grid, S(lambda) the scale's
    off-diagonals times 1 - lambda, evaluated with the IW density itself; no states: the uniform prior."""
    rng = np.random.default_rng(7)
    d, dof = 3, 6.0
    scale = np.array([[1.0, 0.6, -0.3], [0.6, 0.8, 0.2], [-0.3, 0.2, 0.6]])
    sigmas = np.stack([MNIW(np.zeros((d, d)), np.eye(d), _shrunk(scale, 0.4), dof).sample(rng)[1] for _ in range(4)])
    log_post = np.array([sum(log_inverse_wishart_density(sig, dof, _shrunk(scale, lam)) for sig in sigmas) for lam in NOISE_SHRINKAGE_GRID])
    exact = np.exp(log_post - log_post.max())
    exact /= exact.sum()
    assert exact.max() < 0.5  # a spread posterior, so the frequencies test every grid value
    draws = np.array([sample_noise_shrinkage(rng, sigmas, scale, dof) for _ in range(40000)])
    frequencies = np.array([np.mean(draws == lam) for lam in NOISE_SHRINKAGE_GRID])
    assert np.isin(draws, NOISE_SHRINKAGE_GRID).all()
    np.testing.assert_allclose(frequencies, exact, atol=0.008)
    empty = np.array([sample_noise_shrinkage(rng, np.zeros((0, d, d)), scale, dof) for _ in range(21000)])
    np.testing.assert_allclose([np.mean(empty == lam) for lam in NOISE_SHRINKAGE_GRID], 1 / 21, atol=0.006)


def test_noise_shrinkage_concentrates_on_the_shrinkage_the_states_were_drawn_with():
    rng = np.random.default_rng(8)
    d, dof = 3, 8.0
    scale = np.array([[1.0, 0.7, 0.5], [0.7, 1.0, 0.6], [0.5, 0.6, 1.0]])
    for truth in (0.0, 0.3, 0.8):
        sigmas = np.stack([MNIW(np.zeros((d, d)), np.eye(d), _shrunk(scale, truth), dof).sample(rng)[1] for _ in range(400)])
        draws = [sample_noise_shrinkage(rng, sigmas, scale, dof) for _ in range(200)]
        assert np.median(draws) == pytest.approx(truth, abs=0.1)


@pytest.mark.parametrize("sigma_scale", [1.0, 2.0])
def test_sampled_sigma_shrinkage_keeps_its_prior_with_the_likelihood_switched_off(sigma_scale):
    """Flat likelihood: the joint chain over (F, theta, lambda) must leave lambda's uniform prior on the grid
    invariant, and every state's Sigma its IW prior given lambda (here E[Sigma]'s correlation 0.6 (1 - lambda)).
    With ``sigma_scale`` 2 the prior's scale is twice the unit one, and lambda's conditional must use that scale."""
    rng = np.random.default_rng(9)
    sequences = [rng.standard_normal((40, 2)) for _ in range(3)]
    unit = np.array([[1.0, 0.6], [0.6, 1.0]])
    prior = MNIW(np.zeros((2, 2)), np.eye(2), sigma_scale * unit, 5.0)  # dof - d - 1 = 2: E[Sigma] = sigma_scale * unit / 2
    data = ARSequences.from_sequences(sequences, 1)
    settings = BPARHMM.Settings(gamma=2.0, sample_ibp_mass=False, sample_transition_hyperparameters=False, sigma_scale=sigma_scale,
                                sample_sigma_shrinkage=True, birth_window_min=15, birth_window_max=30, **FOX_START_AND_MOVES)
    chain = BPARHMMChain(rng, data, prior, settings, emissions=FlatEmissions(prior, data.targets, data.regressors))
    shrinkages, gaps = [], []
    for sweep in range(8000):
        chain.sample_features()
        chain.sample_emission_parameters()
        chain.sample_hyperparameters()
        assert chain.emissions.prior is chain.prior
        np.testing.assert_allclose(chain.prior.scale, sigma_scale * _shrunk(unit, chain.sigma_shrinkage))
        if sweep >= 200:
            shrinkages.append(chain.sigma_shrinkage)
            # E[Sigma_01 | lambda] = sigma_scale 0.6 (1 - lambda) / 2 under the joint prior
            gaps.extend(chain.emissions.sigma[:, 0, 1] / sigma_scale - 0.3 * (1.0 - chain.sigma_shrinkage))
    assert chain.trace["sigma_shrinkage"][-1] == chain.sigma_shrinkage
    shrinkages = np.array(shrinkages)
    assert shrinkages.mean() == pytest.approx(0.5, abs=0.04)
    assert shrinkages.std() == pytest.approx(NOISE_SHRINKAGE_GRID.std(), rel=0.06)
    assert np.mean(gaps) == pytest.approx(0.0, abs=0.03)


def test_sampled_sigma_shrinkage_is_traced_and_reproducible():
    data = _small_synthetic()
    kwargs = {"seed": 2, "num_chains": 2, "num_iterations": 6, "sample_sigma_shrinkage": True}
    a, b = BPARHMM(**kwargs).segment(data.sequences), BPARHMM(**kwargs).segment(data.sequences)
    trace = a.diagnostics["hyperparameter_traces"]["sigma_shrinkage"]
    assert trace.shape == (2, 6) and np.isin(trace, NOISE_SHRINKAGE_GRID).all() and trace.any()
    np.testing.assert_array_equal(trace, b.diagnostics["hyperparameter_traces"]["sigma_shrinkage"])
    for x, y in zip(a.labels, b.labels):
        np.testing.assert_array_equal(x, y)
    default = BPARHMM(seed=2, num_chains=1, num_iterations=3).segment(data.sequences)
    np.testing.assert_array_equal(default.diagnostics["hyperparameter_traces"]["sigma_shrinkage"], 0.0)  # not sampled by default
    diagonal = BPARHMM(**kwargs, diagonal_sigma_scale=True).segment(data.sequences)
    np.testing.assert_array_equal(diagonal.diagnostics["hyperparameter_traces"]["sigma_shrinkage"], 0.0)  # nothing to shrink: not drawn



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
    kwargs = {"seed": 5, "num_chains": 2, "num_iterations": 8}
    a, b = BPARHMM(**kwargs).segment(data.sequences), BPARHMM(**kwargs).segment(data.sequences)
    for x, y in zip(a.labels, b.labels):
        np.testing.assert_array_equal(x, y)
    np.testing.assert_array_equal(a.diagnostics["log_likelihood_traces"], b.diagnostics["log_likelihood_traces"])
    assert a.diagnostics["log_likelihood_traces"].shape == (2, 8)
    d = a.diagnostics  # the default rule (aligned majority) reports its medoid's own log-likelihood
    assert a.log_likelihood == d["log_likelihood_traces"][d["chosen_chain"], d["chosen_sweep"]]
    by_likelihood = BPARHMM(**kwargs, chain_selection="log_likelihood").segment(data.sequences)
    assert by_likelihood.log_likelihood == by_likelihood.diagnostics["final_log_likelihoods"].max()
    assert [lab.shape for lab in a.labels] == [s.shape[:1] for s in data.sequences]
    assert set(a.label_set) == set(range(a.num_labels))
    for name in ("alpha", "kappa", "gamma", "sigma_scale", "sigma_shrinkage", "num_features"):
        assert a.diagnostics["hyperparameter_traces"][name].shape == (2, 8)
    np.testing.assert_array_equal(a.diagnostics["hyperparameter_traces"]["sigma_scale"], 2.0)  # not sampled by default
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
    with pytest.raises(ValueError, match="sequence 1 must hold real numbers, got dtype complex128"):  # numpy would drop the imaginary part
        BPARHMM(num_chains=1, num_iterations=1).segment([good, good + 1j])
    with pytest.raises(ValueError, match="sequence 0 must hold real numbers, got dtype <U"):
        BPARHMM(num_chains=1, num_iterations=1).segment([good.astype(str)])
    with pytest.raises(ValueError, match="birth_proposal"):
        BPARHMM(num_chains=1, num_iterations=1, birth_proposal="magic").segment([good])
    with pytest.raises(ValueError, match="kappa must be a number > 0, got 'foo'"):  # as a Hydra override types it
        BPARHMM(num_chains=1, num_iterations=1, kappa="foo").segment([good])
    with pytest.raises(ValueError, match="sigma_scale_prior_shape must be a number > 0, got 0"):
        BPARHMM(num_chains=1, num_iterations=1, sample_sigma_scale=True, sigma_scale_prior_shape=0).segment([good])


@pytest.mark.parametrize("name", ["bparhmm", "bparhmm_niekum2013", "bparhmm_mocap6"])
def test_hydra_instantiates_the_yaml(name):
    segmenter = hydra.utils.instantiate(load_plugin_yaml(CONF / f"{name}.yaml"), seed=0)  # seed: ${seed}, the run's
    assert type(segmenter) is BPARHMM
    segmenter.settings()  # the options validate
    if name == "bparhmm_mocap6":  # bparhmm.yaml except the inverse-Wishart dof (tuned on Mocap6 itself)
        default = OmegaConf.to_container(load_plugin_yaml(CONF / "bparhmm.yaml"))  # and the noise prior
        preset = OmegaConf.to_container(load_plugin_yaml(CONF / f"{name}.yaml"))  # it was tuned with
        prior_before_the_panel = {"sigma_scale": 1.0, "diagonal_sigma_scale": False, "include_junction_differences": False,
                                  "chain_selection": "log_likelihood"}  # and the chain rule
        # exactly dof_offset and the options of that prior the default has changed since
        changed_since = {k for k, v in prior_before_the_panel.items() if default[k] != v}
        assert {k for k in default if default[k] != preset.get(k)} == {"dof_offset", *changed_since}
        assert {k: preset[k] for k in prior_before_the_panel} == prior_before_the_panel
    if name == "bparhmm_niekum2013":
        assert segmenter.include_junction_differences and segmenter.diagonal_sigma_scale
        assert (segmenter.ar_order, segmenter.num_chains, segmenter.sigma_scale) == (1, 10, 2.0)
        assert segmenter.chain_selection == "log_likelihood"  # Fox's toolbox, as Niekum used it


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


# ------------------------------------------------------------------ compiled shared-feature flips


def test_scaled_forward_equals_the_log_space_forward_even_when_owned_features_underflow():
    from lfud.plugins.segmenters.ar_emissions import forward_log_marginal_from_weights
    from lfud.plugins.segmenters.feature_flips import (
        forward_log_marginal_scaled,
        scaled_emissions,
    )

    rng = np.random.default_rng(20)
    log_lik = 3.0 * rng.standard_normal((30, 5))
    log_lik[10:14, 4] += 900.0  # an unowned feature dominates some steps: the owned ones underflow against the peak
    weights = rng.gamma(1.0 + 5.0 * np.eye(5))
    emit, peaks = scaled_emissions(log_lik)
    for states in (np.array([0, 2]), np.array([1, 3, 4]), np.array([2])):
        expected = forward_log_marginal_from_weights(log_lik, states, weights)
        assert forward_log_marginal_scaled(emit, peaks, log_lik, states, weights) == pytest.approx(expected, rel=1e-12)


def _reference_flips(log_lik, weights, owned, others, n_seq, c, order, log_uniforms):
    """The MH flip loop written plainly in Python with the log-space forward algorithm."""
    from lfud.plugins.segmenters.ar_emissions import forward_log_marginal_from_weights

    f = owned.copy()
    current = forward_log_marginal_from_weights(log_lik, np.flatnonzero(f), weights)
    for pos, k in enumerate(order):
        m = others[k]
        if m == 0 or (f[k] and f.sum() == 1):
            continue
        proposal = f.copy()
        proposal[k] = not f[k]
        proposed = forward_log_marginal_from_weights(log_lik, np.flatnonzero(proposal), weights)
        off = n_seq + c - 1.0 - m
        log_prior_on = np.log(m) - (np.log(off) if off > 0 else -np.inf)
        if log_uniforms[pos] < proposed - current + (log_prior_on if proposal[k] else -log_prior_on):
            f, current = proposal, proposed
    return f, current


def test_compiled_flips_make_the_same_decisions_as_the_reference_loop():
    from lfud.plugins.segmenters.feature_flips import (
        scaled_emissions,
        shared_feature_flips,
    )

    rng = np.random.default_rng(21)
    K, n_seq = 7, 5
    for trial in range(30):
        log_lik = 2.0 * rng.standard_normal((25, K)) + rng.normal(0, 2, K)
        weights = rng.gamma(1.0 + 10.0 * np.eye(K))
        owned = rng.random(K) < 0.5
        owned[rng.integers(K)] = True
        others = rng.integers(0, n_seq, K)  # includes m = N - 1 = N + c - 1 - 1 and m = 0
        order = rng.permutation(K)
        log_u = np.log(rng.random(K))
        expected_f, expected_ll = _reference_flips(log_lik, weights, owned, others, n_seq, 1.0, order, log_u)
        got = owned.copy()
        emit, peaks = scaled_emissions(log_lik)
        ll, proposed, accepted = shared_feature_flips(emit, peaks, log_lik, weights, got, others.astype(np.int64), n_seq, 1.0, order.astype(np.int64), log_u)
        np.testing.assert_array_equal(got, expected_f)
        assert ll == pytest.approx(expected_ll, rel=1e-10)
        assert 0 <= accepted <= proposed <= K


# --------------------------------------------------------------------------------- split-merge


@pytest.mark.parametrize("selection", ["uniform", "split_bias_marglik"])
def test_split_merge_leaves_the_ibp_prior_invariant(selection):
    """Likelihood switched off (flat emissions, collapsed data term 0): with births/deaths and
    split-merge as the only feature moves, F must follow IBP(gamma) restricted to non-empty rows.
    Thousands of splits and merges are accepted, so a wrong Hastings term would show. The feature
    count mixes slowly: over seeds the mean number of ones scattered by about 5 % at 3000 sweeps,
    hence the 8 % tolerance at 2000.

    ``split_bias_marglik``: the merge partner is still ranked by a real (sharpened) MNIW marginal
    of each feature's data, on sequences of very different scales, so the selection probabilities
    depend strongly on the state while the target stays the prior: both directions' selection
    terms must be right. (Dropping them from the ratio moves the mean feature count by > 25 %.)"""
    rng = np.random.default_rng(1)
    n_rows, mass = (3, 2.0) if selection == "uniform" else (4, 2.5)
    sequences = [rng.standard_normal((5, 1)) * 4.0**i for i in range(n_rows)]
    prior = MNIW(np.zeros((1, 1)), np.eye(1), 0.5 * np.eye(1), 3.0)
    data = ARSequences.from_sequences(sequences, 1)
    settings = BPARHMM.Settings(gamma=mass, sample_ibp_mass=False, birth_proposal="prior", split_merge=True, split_merge_trials=5, kappa=2.0,
                               split_merge_selection=selection, init_shared_features=0)
    chain = BPARHMMChain(rng, data, prior, settings, emissions=FlatEmissions(prior, data.targets, data.regressors))
    chain.collapsed_log_marginal = lambda stats: 0.0
    chain.split_merge.selection_log_marginal = lambda stats: 3.0 * prior.log_marginal_likelihood(stats)
    k_plus, ones = [], []
    for sweep in range(2000):
        for i in range(n_rows):
            chain._sample_unique_feature(i)
        chain.sample_state_sequences()
        for _ in range(settings.split_merge_trials):
            chain.split_merge.trial()
        chain.sample_transition_weights()
        chain.sample_emission_parameters()
        assert chain.features.any(axis=1).all() and chain.emissions.a.shape[0] == chain.num_features
        assert all(np.all(chain.features[i][z]) for i, z in enumerate(chain.z))  # z only uses owned features
        if sweep >= 200:
            k_plus.append(chain.num_features)
            ones.append(int(chain.features.sum()))
    assert min(chain.split_merge.accepted.values()) > (1000 if selection == "uniform" else 500)
    ref_k, ref_ones = _ibp_reference(np.random.default_rng(2), n_rows, mass, 40000)
    assert np.mean(k_plus) == pytest.approx(ref_k.mean(), rel=0.08)
    assert np.mean(ones) == pytest.approx(ref_ones.mean(), rel=0.08)
    hist = np.bincount(k_plus, minlength=15)[:15] / len(k_plus)
    ref_hist = np.bincount(ref_k, minlength=15)[:15] / len(ref_k)
    assert 0.5 * np.abs(hist - ref_hist).sum() < 0.08


def test_unique_z_moves_leave_the_ibp_prior_invariant():
    """zDD (birth/death of a unique feature that redraws z_i) as the only unique-feature move, with the
    shared-feature flips, likelihood switched off: F must follow IBP(gamma) with non-empty rows. The
    proposals' z paths come from FFBS under point estimates of very differently scaled sequences, so
    the forward and reverse path probabilities differ a lot; dropping them (or the reverse FFBS) from
    the ratio takes the mean feature count from ~4.2 to ~1.2."""
    rng = np.random.default_rng(1)
    n_rows, mass = 3, 2.0
    sequences = [rng.standard_normal((12, 1)) * 3.0**i for i in range(n_rows)]
    prior = MNIW(np.zeros((1, 1)), np.eye(1), 0.5 * np.eye(1), 3.0)
    data = ARSequences.from_sequences(sequences, 1)
    settings = BPARHMM.Settings(gamma=mass, sample_ibp_mass=False, sample_transition_hyperparameters=False, kappa=2.0,
                                birth_window_min=3, birth_window_max=8, unique_z_moves=True, **FOX_START_AND_MOVES)
    chain = BPARHMMChain(rng, data, prior, settings, emissions=FlatEmissions(prior, data.targets, data.regressors))
    chain.collapsed_log_marginal = lambda stats: 0.0
    k_plus, ones = [], []
    for sweep in range(2500):
        for i in range(n_rows):
            chain._sample_shared_features(i)
        chain.sample_state_sequences()
        for i in range(n_rows):
            chain.sample_unique_feature_with_z(i)
        chain.sample_transition_weights()  # eta and theta after the collapsed move, as in sweep()
        chain.sample_emission_parameters()
        assert all(np.all(chain.features[i][z]) for i, z in enumerate(chain.z))
        if sweep >= 200:
            k_plus.append(chain.num_features)
            ones.append(int(chain.features.sum()))
    assert min(chain.moves["z_births_accepted"], chain.moves["z_deaths_accepted"]) > 400
    ref_k, ref_ones = _ibp_reference(np.random.default_rng(2), n_rows, mass, 40000)
    assert np.mean(k_plus) == pytest.approx(ref_k.mean(), rel=0.08)
    assert np.mean(ones) == pytest.approx(ref_ones.mean(), rel=0.08)


def test_two_state_runs_scores_paths_exactly():
    """The allocation's a/b chain: its path probabilities sum to 1 and equal joint / marginal by enumeration."""
    import itertools

    from lfud.plugins.segmenters.split_merge import two_state_runs

    rng = np.random.default_rng(3)
    ll_a, ll_b = rng.normal(size=5), rng.normal(size=5)
    run_id = np.array([0, 0, 0, 1, 1])
    stay = 0.8
    total, marginal = 0.0, None
    for path in itertools.product((0, 1), repeat=5):
        forced = np.array(path, dtype=np.int8)
        out, log_q, log_marginal = two_state_runs(ll_a, ll_b, run_id, stay, np.zeros(5), forced)
        np.testing.assert_array_equal(out, forced)
        joint = np.log(0.5) * 2 + sum(np.where(forced == 0, ll_a, ll_b))
        joint += sum(np.log(stay if path[t] == path[t - 1] else 1 - stay) for t in (1, 2, 4))
        assert log_q == pytest.approx(joint - log_marginal, abs=1e-10)
        total += np.exp(log_q)
        marginal = log_marginal
    assert total == pytest.approx(1.0, abs=1e-10)
    assert np.isfinite(marginal)


def test_allocation_probabilities_keep_their_differences_at_log_weights_of_1e11_nats():
    """Long runs under tiny noise covariances give log-weights of 1e9 nats and more; subtracting a
    logsumexp of that size left probabilities whose sum numpy's choice rejects (a panel run crashed)."""
    log_w = np.array([-3e11, 1e11, 1e11 + 0.5])
    log_p = normalized_log_weights(log_w)
    exact = np.array([-np.inf, 0.0, 0.5]) - np.logaddexp(0.0, 0.5)
    np.testing.assert_allclose(log_p[1:], exact[1:], rtol=0, atol=1e-12)
    assert log_p[0] < -1e11
    draws = np.random.default_rng(0).choice(3, size=20000, p=np.exp(log_p))
    assert np.mean(draws == 2) == pytest.approx(np.exp(exact[2]), abs=0.01)


def test_log_transition_marginal_matches_the_dirichlet_multinomial_by_integration():
    """Sticky Dirichlet-multinomial of z given f, checked against Monte Carlo over pi ~ Dir rows."""
    from scipy.special import gammaln

    from lfud.plugins.segmenters.split_merge import log_transition_marginal

    z = np.array([7, 7, 2, 2, 2, 7, 9])
    owned = np.array([2, 7, 9])
    alpha, kappa = 0.7, 3.0
    local = np.searchsorted(owned, z)
    expected = -np.log(3)
    for j in range(3):
        beta = alpha + kappa * np.eye(3)[j]
        n = np.bincount(local[1:][local[:-1] == j], minlength=3)
        expected += gammaln(beta.sum()) - gammaln(beta.sum() + n.sum()) + np.sum(gammaln(beta + n) - gammaln(beta))
    assert log_transition_marginal(z, owned, alpha, kappa) == pytest.approx(expected, rel=1e-12)
    rng = np.random.default_rng(4)
    draws = np.stack([rng.dirichlet(alpha + kappa * np.eye(3)[j], size=200000) for j in range(3)], axis=1)  # (S, 3, 3)
    path = np.prod(draws[:, local[:-1], local[1:]], axis=1) / 3.0
    assert np.log(path.mean()) == pytest.approx(expected, abs=0.02)


# ---------------------------------------------------------------- Hughes' synthetic generator (§6)


def test_synthetic_generator_matches_hughes_specification():
    """Per-state least squares on the generated data recovers A_k = a_k I (a_k = linspace(-0.9, 0.9, 8))
    and Hughes' four noise matrices; self-transitions follow 1 - 2K/T renormalised over each sequence's states."""
    sets = [generate_synthetic_ar(seed=s) for s in range(3)]  # same A, Sigma; pooled for tighter estimates
    data = sets[0]
    assert len(data.sequences) == 50 and all(s.shape == (100, 2) for s in data.sequences)
    np.testing.assert_allclose(data.a[:, 0, 0], np.linspace(-0.9, 0.9, 8))
    y = np.concatenate([s[1:] for d in sets for s in d.sequences])
    x = np.concatenate([s[:-1] for d in sets for s in d.sequences])
    z = np.concatenate([lab[1:] for d in sets for lab in d.labels])
    for k in range(8):
        sel = z == k
        coef = np.linalg.lstsq(x[sel], y[sel], rcond=None)[0].T
        resid = y[sel] - x[sel] @ coef.T
        np.testing.assert_allclose(coef, data.a[k], atol=0.1)
        np.testing.assert_allclose(np.cov(resid.T), data.sigma[k], rtol=0.15, atol=0.5)
    np.testing.assert_array_equal(data.sigma[:4], data.sigma[4:])  # the four matrices cycle
    stay = 1.0 - 2.0 * 8 / 100
    expected = np.mean([stay / (stay + (f.sum() - 1) * (1 - stay) / 7) for f in data.features])
    observed = np.mean(np.concatenate([lab[2:] == lab[1:-1] for lab in data.labels]))
    assert observed == pytest.approx(expected, abs=0.02)


def test_affine_option_adds_an_intercept_column_and_recovers_drifting_states():
    from lfud.plugins.segmenters.chains import build_mniw_prior

    rng = np.random.default_rng(5)
    seqs = [np.cumsum(rng.normal(0, 0.1, (60, 2)), axis=0) for _ in range(2)]
    data = ARSequences.from_sequences(seqs, 1, affine=True)
    np.testing.assert_array_equal(data.regressors[:, -1], 1.0)
    np.testing.assert_array_equal(data.regressors[:, :2], np.concatenate([s[:-1] for s in seqs]))
    assert build_mniw_prior(seqs, 1, 1.0, 0.5, 2.0, False, False, 0, affine=True).dims == (2, 3)
    # two random walks with opposite drifts: the same Sigma and A = I, told apart only by the intercept
    drift = np.array([0.3, -0.2])
    steps = [np.where(np.arange(120)[:, None] < 60, drift, -drift) + rng.normal(0, 0.1, (120, 2)) for _ in range(3)]
    walks = [np.cumsum(s, axis=0) for s in steps]
    truth = [np.r_[np.zeros(60, int), np.ones(60, int)] for _ in walks]
    scores = {}
    for affine in (True, False):
        seg = BPARHMM(seed=0, num_chains=2, num_iterations=100, affine=affine, init_shared_features=4).segment(walks)
        scores[affine] = 1.0 - hamming_distance([t[1:] for t in truth], [z[1:] for z in seg.labels])
    assert scores[True] > 0.95 and scores[False] < 0.9  # the purely linear VAR cannot see the drift direction


def _tiny_two_sequence_problem() -> tuple[ARSequences, MNIW]:
    """Two 1-D sequences (16 and 12 steps), each a low-noise and a high-noise half, and a unit MNIW prior."""
    rng = np.random.default_rng(0)
    seqs = [np.r_[rng.normal(0, 1, 8), rng.normal(0, 3, 8)][:, None], np.r_[rng.normal(0, 3, 8), rng.normal(0, 1, 4)][:, None]]
    return ARSequences.from_sequences(seqs, 1), MNIW(np.zeros((1, 1)), np.eye(1), np.eye(1), 3.0)


@pytest.mark.slow
@pytest.mark.parametrize("selection", ["uniform", "split_bias_marglik"])
def test_split_merge_and_flip_samplers_agree_with_the_likelihood_on(selection):
    """Two independently written feature samplers (compiled flips + births, and split-merge + births)
    must reach the same posterior over F on a tiny two-sequence problem. (Before the transition
    weights' row sums were drawn from their prior law, the flip sampler owned ~0.1 too many shared features.)
    With ``split_bias_marglik`` the merge partners are ranked by the real collapsed marginals."""
    data, prior = _tiny_two_sequence_problem()

    def shared_counts(split_merge, seed, sweeps=12000):
        settings = BPARHMM.Settings(gamma=1.0, kappa=5.0, sample_ibp_mass=False, sample_transition_hyperparameters=False,
                                   birth_proposal="prior", split_merge=split_merge, split_merge_trials=5, split_merge_selection=selection,
                                   init_shared_features=0)
        chain = BPARHMMChain(np.random.default_rng(seed), data, prior, settings)
        out = []
        for sweep in range(sweeps):
            if split_merge:
                for i in range(2):
                    chain._sample_unique_feature(i)
            else:
                chain.sample_features()
            chain.sample_state_sequences()
            if split_merge:
                for _ in range(settings.split_merge_trials):
                    chain.split_merge.trial()
            chain.sample_transition_weights()
            chain.sample_emission_parameters()
            if sweep >= 300:
                out.append(int((chain.features.sum(axis=0) == 2).sum()))
        return np.array(out)

    flips, sm = shared_counts(False, 1), shared_counts(True, 2)
    assert flips.mean() == pytest.approx(sm.mean(), abs=0.05)
    for value in (1, 2):
        assert np.mean(flips == value) == pytest.approx(np.mean(sm == value), abs=0.03)


@pytest.mark.slow
def test_unique_z_moves_agree_with_the_flip_sampler_with_the_likelihood_on():
    """zDD (collapsed, z_i redrawn) as the only unique-feature move, with the shared flips, must reach the
    posterior over F that the flips + uncollapsed births/deaths reach, on the tiny problem above."""
    data, prior = _tiny_two_sequence_problem()

    def run(zdd, seed, sweeps=12000):
        settings = BPARHMM.Settings(gamma=1.0, kappa=5.0, sample_ibp_mass=False, sample_transition_hyperparameters=False,
                                    birth_window_min=3, birth_window_max=8, unique_z_moves=zdd, **FOX_START_AND_MOVES)
        chain = BPARHMMChain(np.random.default_rng(seed), data, prior, settings)
        out = []
        for sweep in range(sweeps):
            if zdd:
                for i in range(2):
                    chain._sample_shared_features(i)
                chain.sample_state_sequences()
                for i in range(2):
                    chain.sample_unique_feature_with_z(i)
            else:
                chain.sample_features()
                chain.sample_state_sequences()
            chain.sample_transition_weights()
            chain.sample_emission_parameters()
            if sweep >= 300:
                out.append((int((chain.features.sum(axis=0) == 2).sum()), chain.num_features))
        return np.array(out)

    reference, zdd = run(False, 1), run(True, 2)
    for column in (0, 1):
        assert zdd[:, column].mean() == pytest.approx(reference[:, column].mean(), abs=0.06)


def test_collapsed_feature_moves_agree_with_the_flips_in_a_short_run_with_the_likelihood_on():
    """The default suite's short version of the slow agreement tests above: Hughes' moves, which integrate
    eta and theta out (data-driven births/deaths, split-merge with his split-bias chooser, zDD), and Fox's
    flips with prior births, which use them, must own as many features on the tiny problem. Drawing eta
    as Fox's ``sample_dist.m`` does (``Gamma(alpha + kappa d_jk + n_jk)`` in every slot) moves the flips'
    mean feature count by 0.17 here; the two correct samplers differ by 0.04."""
    data, prior = _tiny_two_sequence_problem()
    common = dict(gamma=1.0, kappa=5.0, sample_ibp_mass=False, sample_transition_hyperparameters=False, init_shared_features=0)

    def draws(chain: BPARHMMChain, step, sweeps: int = 3000) -> np.ndarray:
        out = []
        for sweep in range(sweeps):
            step(chain)
            if sweep >= 300:
                out.append((int((chain.features.sum(axis=0) == 2).sum()), chain.num_features))
        return np.array(out)

    def collapsed_sweep(chain: BPARHMMChain) -> None:
        for i in range(2):
            chain._sample_unique_feature(i)
        chain.sample_state_sequences()
        for _ in range(chain.settings.split_merge_trials):
            chain.split_merge.trial()
        for i in range(2):
            chain.sample_unique_feature_with_z(i)
        chain.sample_transition_weights()
        chain.sample_emission_parameters()

    flips = draws(BPARHMMChain(np.random.default_rng(1), data, prior, BPARHMM.Settings(**common, birth_proposal="prior", split_merge=False)), BPARHMMChain.sweep)
    hughes = draws(BPARHMMChain(np.random.default_rng(2), data, prior, BPARHMM.Settings(
        **common, birth_window_min=3, birth_window_max=8, split_merge=True, split_merge_trials=3, split_merge_selection="split_bias_marglik", unique_z_moves=True)),
        collapsed_sweep)
    assert hughes[:, 0].mean() == pytest.approx(flips[:, 0].mean(), abs=0.06)  # features both sequences own
    assert hughes[:, 1].mean() == pytest.approx(flips[:, 1].mean(), abs=0.1)  # features in all


def test_transition_hyperparameter_target_is_the_sum_of_dirichlet_log_densities():
    """``log_transition_target`` with a flat hyperprior equals scipy's Dirichlet log-density of every row
    ``pi_j ~ Dir(alpha + kappa e_j)``, summed over the sequences' transition matrices."""
    from scipy.stats import dirichlet

    rng = np.random.default_rng(0)
    pis = [np.stack([rng.dirichlet(1.0 + 4.0 * np.eye(K)[j]) for j in range(K)]) for K in (2, 3, 5)]
    stats_ = TransitionRowStats.from_matrices(pis)
    flat = ((1.0, 0.0), (1.0, 0.0))  # Gamma(1, 0): (shape - 1) log x - rate x = 0
    for alpha, kappa in ((0.3, 1.0), (1.0, 5.0), (4.0, 20.0), (0.05, 0.5)):
        exact = sum(dirichlet(alpha + kappa * np.eye(p.shape[0])[j]).logpdf(p[j]) for p in pis for j in range(p.shape[0]))
        assert log_transition_target(alpha, kappa, stats_, *flat) == pytest.approx(exact, rel=1e-10)


# ------------------------------------------------------------------------------------- annealing


def test_annealing_schedule_reaches_one_before_the_last_sweep_and_is_validated():
    """Hughes' linear schedule: inverse temperature 0 before ``anneal_start``, linear, 1 from ``anneal_end``;
    a schedule that does not end before the last sweep is refused (the chain would never be a valid MCMC)."""
    data = _small_synthetic()
    seg = BPARHMM(seed=0, num_chains=1, num_iterations=12, split_merge=True, split_merge_trials=5, split_merge_selection="split_bias_marglik",
                  anneal="linear", anneal_start=2, anneal_end=6, sigma_scale=0.5, init_shared_features=0)
    out = seg.segment(data.sequences)
    assert out.diagnostics["move_counts"][0]["merges_proposed"] + out.diagnostics["move_counts"][0]["splits_proposed"] == 12 * 5
    chain = BPARHMMChain(np.random.default_rng(0), ARSequences.from_sequences(data.sequences, 1), MNIW(np.zeros((2, 2)), np.eye(2), np.eye(2), 4.0),
                         seg.settings())
    betas = []
    for _ in range(8):
        chain.sweep()
        betas.append(chain.inverse_temperature)
    np.testing.assert_allclose(betas, [0.0, 0.0, 0.0, 0.25, 0.5, 0.75, 1.0, 1.0])
    with pytest.raises(ValueError, match="anneal_end"):
        BPARHMM(num_chains=1, num_iterations=6, anneal="linear", anneal_start=2, anneal_end=6).segment(data.sequences)
    with pytest.raises(ValueError, match="anneal"):
        BPARHMM(num_chains=1, num_iterations=6, anneal="cosine").segment(data.sequences)
    with pytest.raises(ValueError, match="split_merge_selection"):
        BPARHMM(num_chains=1, num_iterations=6, split_merge_selection="best").segment(data.sequences)


def test_split_merge_hastings_term_is_tempered_by_the_inverse_temperature():
    """The log Hastings term (selection + allocation) is multiplied by the inverse temperature; at 0
    a trial accepts on the target ratio alone, at 1 it is the plain MH move."""
    from lfud.plugins.segmenters.split_merge import SplitMerge

    sm = SplitMerge.__new__(SplitMerge)
    sm.chain = type("C", (), {"inverse_temperature": 0.25})()
    assert sm._temper(-8.0) == pytest.approx(-2.0)
    assert sm._temper(-np.inf) == -np.inf  # an impossible reverse move stays impossible at any temperature
    sm.chain.inverse_temperature = 1.0
    assert sm._temper(3.0) == 3.0
