"""Fixed-K AR-HMM: recovery on synthetic data, determinism, contract, config."""

from pathlib import Path

import hydra.utils
import numpy as np
import pytest

from lfud.metrics import hamming_distance
from lfud.plugins import load_plugin_yaml
from lfud.plugins.segmenters.arhmm import ARHMM
from lfud.synthetic import generate_synthetic_ar

CONF = Path(__file__).resolve().parents[1] / "conf" / "segmenter"


def test_recovers_synthetic_states():
    data = generate_synthetic_ar(seed=3, num_sequences=8, length=150, num_states=4, dim=2)
    # About half of the fixed-K Gibbs chains stick in a mode with two states merged (log-likelihood
    # ~250 nats lower); four chains and the model's own choice make the test about the sampler, not luck.
    seg = ARHMM(num_states=4, seed=0, num_chains=4, num_iterations=40).segment(data.sequences)
    assert 1.0 - hamming_distance([z[1:] for z in data.labels], [z[1:] for z in seg.labels]) > 0.9
    assert seg.diagnostics["transition_matrix"].shape == (4, 4)
    np.testing.assert_allclose(seg.diagnostics["transition_matrix"].sum(1), 1.0)
    assert seg.log_likelihood == seg.diagnostics["final_log_likelihoods"].max()


def test_same_seed_same_result():
    data = generate_synthetic_ar(seed=4, num_sequences=3, length=60, num_states=3, dim=2)
    a = ARHMM(num_states=3, seed=2, num_chains=2, num_iterations=5).segment(data.sequences)
    b = ARHMM(num_states=3, seed=2, num_chains=2, num_iterations=5).segment(data.sequences)
    for x, y in zip(a.labels, b.labels):
        np.testing.assert_array_equal(x, y)
    assert [lab.shape for lab in a.labels] == [s.shape[:1] for s in data.sequences]
    assert a.diagnostics["log_likelihood_traces"].shape == (2, 5)


def test_short_sequence_is_rejected():
    with pytest.raises(ValueError, match="sequence 0 has length 1"):
        ARHMM(num_chains=1, num_iterations=1).segment([np.zeros((1, 2)), np.zeros((5, 2))])


def test_hydra_instantiates_the_yaml():
    segmenter = hydra.utils.instantiate(load_plugin_yaml(CONF / "arhmm.yaml"), seed=0)  # seed: ${seed}, the run's
    assert type(segmenter) is ARHMM and segmenter.num_states == 12


def test_state_and_transition_steps_visit_each_state_sequence_with_its_exact_posterior_probability():
    """Emission parameters held fixed: the z (FFBS) and pi (Dirichlet) Gibbs steps must target p(z | y, theta),
    pi integrated out (a Dirichlet-multinomial per row), computed here by enumerating all K^T sequences."""
    import itertools

    from scipy.special import gammaln

    from lfud.plugins.segmenters.ar_emissions import transition_counts
    from lfud.plugins.segmenters.arhmm import ARHMMChain
    from lfud.plugins.segmenters.chains import ARSequences, build_mniw_prior

    y = [np.random.default_rng(5).standard_normal((7, 1))]
    data = ARSequences.from_sequences(y, 1)
    prior = build_mniw_prior(y, 1, 1.0, 1.0, 2.0, False, False, 1)
    settings = ARHMM.Settings(num_states=2, alpha=0.8, kappa=2.0)
    chain = ARHMMChain(np.random.default_rng(0), data, prior, settings)
    chain.emissions.a = np.array([[[0.6]], [[-0.4]]])  # (K, d, d r)
    chain.emissions.sigma = np.array([[[0.5]], [[1.5]]])
    chain.log_lik = chain.emissions.log_likelihoods()

    k, steps = 2, data.num_steps(0)
    conc = settings.alpha + settings.kappa * np.eye(k)
    exact = {}
    for z in itertools.product(range(k), repeat=steps):
        n = transition_counts(np.array(z), k)
        rows = gammaln(conc.sum(1)) - gammaln(conc.sum(1) + n.sum(1)) + (gammaln(conc + n) - gammaln(conc)).sum(1)
        exact[z] = rows.sum() + chain.log_lik[np.arange(steps), list(z)].sum()
    top = max(exact.values())
    total = sum(np.exp(v - top) for v in exact.values())
    exact = {z: np.exp(v - top) / total for z, v in exact.items()}

    sweeps, visits = 40000, {}
    for _ in range(sweeps):
        chain.sample_state_sequences()
        chain.sample_transitions()
        z = tuple(int(s) for s in chain.z[0])
        visits[z] = visits.get(z, 0) + 1
    total_variation = 0.5 * sum(abs(visits.get(z, 0) / sweeps - p) for z, p in exact.items())
    assert total_variation < 0.025, total_variation


@pytest.mark.parametrize("options, message", [
    ({"num_states": 0}, "num_states must be >= 1"), ({"kappa": -1.0}, "kappa must be >= 0"), ({"alpha": 0.0}, "alpha must be > 0"),
    ({"num_chains": 0}, "num_chains must be >= 1"), ({"ar_order": 0}, "ar_order must be >= 1"),
    ({"sigma_scale": 0.0}, "sigma_scale must be > 0"), ({"chain_selection": "best"}, "chain_selection must be one of"),
])
def test_check_params_names_the_bad_option_without_data(options, message):
    from lfud.errors import ConfigError

    with pytest.raises(ConfigError, match=message):
        ARHMM(**options).check_params()
    ARHMM().check_params()  # the defaults pass
