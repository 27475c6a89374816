"""Compiled shared-feature moves of the BP-AR-HMM: every MH flip of one sequence in one numba call.

For sequence ``i`` the sampler proposes, in a random order over the features ``k`` that some other
sequence owns (``m_-ik > 0``), to flip ``f_ik``, with the state sequence summed out by the forward
algorithm (Fox ``sample_features.m``, Hughes ``sampleSingleFeatEntry_SharedMH.m``; ``reference/bparhmm.md``
§2 step 1a, §4). With the two-parameter IBP prior ``P(f_ik = 1 | F_-i) = m / (N + c - 1)``, ``m = m_-ik``::

    log r(0 -> 1) = l(f with k) - l(f without k) + log m - log(N + c - 1 - m)

and the inverse for ``1 -> 0``. A sequence never drops its last feature.

The emission likelihoods of the sequence are exponentiated once (``emit[t, k] = exp(ll[t, k] - peak_t)``,
``peak_t`` the maximum over all features), so a forward pass costs no ``exp``; at a step where every
owned feature is far below the peak (``sum < 1e-250``), that step is recomputed from the log values
relative to the owned features' own maximum, so the result stays exact in log space.
"""

from __future__ import annotations

import numba
import numpy as np

_UNDERFLOW = 1e-250


def scaled_emissions(log_lik: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(emit (T, K), peaks (T,))`` with ``emit = exp(log_lik - peaks[:, None])`` and ``peaks`` the row maxima of ``(T, K)`` ``log_lik``."""
    peaks = log_lik.max(axis=1)
    return np.exp(log_lik - peaks[:, None]), peaks


@numba.njit(cache=True, fastmath={"reassoc", "contract"})  # lets the inner products vectorise; no change to inf/nan semantics
def forward_log_marginal_scaled(emit: np.ndarray, peaks: np.ndarray, log_lik: np.ndarray, states: np.ndarray, weights: np.ndarray) -> float:
    """``log p(y_{1:T})`` of the HMM over ``states`` (int64 ``(K_i,)`` columns), ``z`` summed out.

    Args:
        emit, peaks: :func:`scaled_emissions` of ``log_lik`` ``(T, K)``.
        weights: ``(K, K)`` positive transition weights; the chain's transition matrix is
            ``weights[states][:, states]`` row-normalised; the initial distribution is uniform.
    """
    T = emit.shape[0]
    n = states.shape[0]
    trans_t = np.empty((n, n))  # transposed, so the inner product over the previous state is contiguous
    for a in range(n):
        total = 0.0
        for b in range(n):
            total += weights[states[a], states[b]]
        for b in range(n):
            trans_t[b, a] = weights[states[a], states[b]] / total
    alpha = np.full(n, 1.0 / n)
    new = np.empty(n)
    log_total = 0.0
    for t in range(T):
        norm = 0.0
        for b in range(n):
            if t == 0:
                acc = alpha[b]
            else:
                acc = 0.0
                for a in range(n):
                    acc += alpha[a] * trans_t[b, a]
            new[b] = acc
            norm += acc * emit[t, states[b]]
        peak = peaks[t]
        if norm < _UNDERFLOW:  # every owned feature is far below the peak: rescale this step exactly
            peak = -np.inf
            for b in range(n):
                peak = max(peak, log_lik[t, states[b]])
            if peak == -np.inf:
                return -np.inf
            norm = 0.0
            for b in range(n):
                new[b] *= np.exp(log_lik[t, states[b]] - peak)
                norm += new[b]
        else:
            for b in range(n):
                new[b] *= emit[t, states[b]]
        if not norm > 0.0:
            return -np.inf
        for b in range(n):
            alpha[b] = new[b] / norm
        log_total += np.log(norm) + peak
    return log_total


@numba.njit(cache=True)
def shared_feature_flips(
    emit: np.ndarray, peaks: np.ndarray, log_lik: np.ndarray, weights: np.ndarray, owned: np.ndarray,
    others: np.ndarray, num_sequences: int, concentration: float, order: np.ndarray, log_uniforms: np.ndarray,
) -> tuple[float, int, int]:
    """MH flips of ``owned`` ``(K,)`` bool (modified in place) for every feature in ``order`` with ``others[k] > 0``.

    Args:
        emit, peaks, log_lik: the sequence's emissions (see :func:`forward_log_marginal_scaled`).
        weights: ``(K, K)`` the sequence's transition weights ``eta_i``.
        others: ``(K,)`` int64 ``m_-ik``, how many other sequences own each feature.
        num_sequences, concentration: ``N`` and the IBP concentration ``c``.
        order: ``(K,)`` int64 visiting order; log_uniforms: ``(K,)`` ``log U(0, 1)``, one per position of ``order``.
    Returns:
        ``(log-likelihood of the final owned set, flips proposed, flips accepted)``.
    """
    K = owned.shape[0]
    states = np.empty(K, dtype=np.int64)
    n = 0
    for k in range(K):
        if owned[k]:
            states[n] = k
            n += 1
    current = forward_log_marginal_scaled(emit, peaks, log_lik, states[:n], weights)
    proposed_count = 0
    accepted = 0
    for pos in range(order.shape[0]):
        k = order[pos]
        m = others[k]
        if m == 0 or (owned[k] and n == 1):
            continue
        owned[k] = not owned[k]
        n_new = 0
        for j in range(K):
            if owned[j]:
                states[n_new] = j
                n_new += 1
        proposed_count += 1
        proposed = forward_log_marginal_scaled(emit, peaks, log_lik, states[:n_new], weights)
        off_weight = num_sequences + concentration - 1.0 - m
        log_prior_on = np.log(m) - (np.log(off_weight) if off_weight > 0.0 else -np.inf)
        log_ratio = proposed - current + (log_prior_on if owned[k] else -log_prior_on)
        if log_uniforms[pos] < log_ratio:
            current = proposed
            n = n_new
            accepted += 1
        else:
            owned[k] = not owned[k]
            n = 0
            for j in range(K):
                if owned[j]:
                    states[n] = j
                    n += 1
    return current, proposed_count, accepted
