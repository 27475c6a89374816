"""Fixed-K AR-HMM: recovery on synthetic data, determinism, contract, config."""

from pathlib import Path

import hydra.utils
import numpy as np
import pytest
from omegaconf import OmegaConf

from lfud.metrics import hamming_distance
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
    segmenter = hydra.utils.instantiate(OmegaConf.load(CONF / "arhmm.yaml"))
    assert type(segmenter) is ARHMM and segmenter.num_states == 12
