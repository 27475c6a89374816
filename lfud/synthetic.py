"""Synthetic switching-AR data with known states and features (Hughes' ``genToySeqData_ARGaussian``).

Defaults follow Hughes' ``'synthar'`` case (``reference/bparhmm.md`` §6): 50 sequences of 100
steps, 8 states, 2 dimensions, AR order 1; each sequence includes each state with probability
0.75; sticky transitions with self-probability ``1 - 2K/T``; ``A_k = a_k I``, ``a_k`` evenly spaced
in [-0.9, 0.9]; fixed noise covariances cycling through four 2x2 matrices. Seeded with a numpy
Generator (the MATLAB generator's numbers are not reproduced, only its distributions).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Hughes' four 2-D noise covariances, used in turn by the states.
TWO_D_COVARIANCES = np.array([[[15.0, 0.0], [0.0, 0.5]], [[10.0, 5.0], [5.0, 3.0]], [[0.5, 0.0], [0.0, 15.0]], [[3.0, -5.0], [-5.0, 10.0]]])
#: Variances the extra dimensions (d > 2) draw from.
EXTRA_DIMENSION_VARIANCES = np.array([0.001, 0.1, 1.0, 2.0, 3.0, 4.0, 5.0, 10.0, 15.0])


@dataclass
class SyntheticARData:
    """A generated data set.

    Attributes:
        sequences: per sequence ``(T_i, d)`` observations (the first ``r`` steps are the zero start).
        labels: per sequence ``(T_i,)`` true state of every step (the first ``r`` steps: the label of step ``r``).
        features: ``(N, K)`` bool, which states each sequence may use.
        a: ``(K, d, d*r)`` AR matrices; sigma: ``(K, d, d)`` noise covariances;
        transition: ``(K, K)`` the unmasked transition matrix.
    """

    sequences: list[np.ndarray]
    labels: list[np.ndarray]
    features: np.ndarray
    a: np.ndarray
    sigma: np.ndarray
    transition: np.ndarray


def generate_synthetic_ar(
    seed: int = 0,
    num_sequences: int = 50,
    length: int = 100,
    num_states: int = 8,
    dim: int = 2,
    ar_order: int = 1,
    feature_probability: float = 0.75,
) -> SyntheticARData:
    """Draw a data set; a negative ``length`` means lengths ~ Poisson(-length) (at least ``ar_order + 2``)."""
    if num_states < 2 or dim < 1 or ar_order < 1 or num_sequences < 1 or length == 0:
        raise ValueError(f"need num_states >= 2, dim >= 1, ar_order >= 1, num_sequences >= 1, length != 0; got {num_states}, {dim}, {ar_order}, {num_sequences}, {length}")
    rng = np.random.default_rng(seed)
    k = num_states
    lags = np.logspace(0, -ar_order / 2, ar_order)
    coefficients = np.linspace(-0.9, 0.9, k)
    a = np.stack([np.concatenate([c * lag * np.eye(dim) for lag in lags], axis=1) for c in coefficients])
    sigma = np.zeros((k, dim, dim))
    for s in range(k):
        if dim == 1:
            sigma[s] = 0.5 / rng.chisquare(3)  # IW(3, 0.5) in one dimension
        else:
            sigma[s, :2, :2] = TWO_D_COVARIANCES[s % 4]
            for extra in range(2, dim):
                sigma[s, extra, extra] = rng.choice(EXTRA_DIMENSION_VARIANCES)
    mean_length = abs(length)
    stay = max(0.0, 1.0 - 2.0 * k / mean_length)
    transition = np.full((k, k), (1.0 - stay) / (k - 1))
    np.fill_diagonal(transition, stay)

    features = rng.random((num_sequences, k)) < feature_probability
    for i in np.flatnonzero(~features.any(axis=1)):
        features[i, rng.integers(k)] = True
    sequences, labels = [], []
    for i in range(num_sequences):
        steps = length if length > 0 else max(int(rng.poisson(-length)), ar_order + 2)
        owned = np.flatnonzero(features[i])
        trans = transition[np.ix_(owned, owned)]
        trans = trans / trans.sum(axis=1, keepdims=True)
        y = np.zeros((steps, dim))
        z = np.zeros(steps, dtype=np.int64)
        state = int(rng.integers(owned.size))
        chols = np.linalg.cholesky(sigma)
        for t in range(ar_order, steps):
            if t > ar_order:
                state = int(rng.choice(owned.size, p=trans[state]))
            regressor = np.concatenate([y[t - lag] for lag in range(1, ar_order + 1)])
            label = owned[state]
            y[t] = a[label] @ regressor + chols[label] @ rng.standard_normal(dim)
            z[t] = label
        z[:ar_order] = z[ar_order]
        sequences.append(y)
        labels.append(z)
    return SyntheticARData(sequences, labels, features, a, sigma, transition)
