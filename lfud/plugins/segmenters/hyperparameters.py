"""Hyperparameter moves and the IBP prior shared by the BP-AR-HMM (and, for transitions, the AR-HMM).

* :func:`sample_transition_hyperparameters`: Metropolis-Hastings on the transition concentration
  ``alpha`` and the sticky weight ``kappa`` given the normalised transition rows ``pi^(i)`` of every
  sequence (Fox ``sample_distparams.m``, Hughes ``sampleHMMhypers.m``; ``reference/bparhmm.md`` §2).
  Row ``j`` of sequence ``i`` is ``Dir(alpha + kappa * e_j)`` over that sequence's ``K_i`` features.
* :func:`log_ibp_prior`: ``log p([F] | gamma, c)`` of a binary feature matrix under the two-parameter
  Indian buffet process (Ghahramani, Griffiths, Sollich 2006, eq. 21), equivalence classes included.
* :func:`sample_ibp_mass`: Gibbs draw of the IBP mass ``gamma``; :func:`sample_ibp_concentration`:
  MH on the IBP concentration ``c`` (Hughes ``sampleIBPhypers.m``).
* :func:`sample_noise_scale`: Gibbs draw of the multiplier ``s`` of the inverse-Wishart scale shared
  by every state's noise covariance (the BP-AR-HMM's optional ``sample_sigma_scale``);
  :func:`sample_noise_shrinkage`: Gibbs draw of how far that scale's off-diagonals are shrunk towards
  its diagonal (the BP-AR-HMM's optional ``sample_sigma_shrinkage``).

Every Gamma prior is given as ``(shape, rate)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from math import lgamma, log

import numba
import numpy as np
from scipy.special import gammaln

from lfud.plugins.segmenters.ar_emissions import shrink_to_diagonal


@dataclass(frozen=True)
class TransitionRowStats:
    """What the (alpha, kappa) target needs from the transition rows of all sequences.

    Attributes:
        num_features: ``(N,)`` ``K_i``, the number of features (rows) of each sequence.
        sum_log_diagonal: ``(N,)`` ``sum_j log pi_jj^(i)``.
        sum_log_all: ``(N,)`` ``sum_jk log pi_jk^(i)``.
    """

    num_features: np.ndarray
    sum_log_diagonal: np.ndarray
    sum_log_all: np.ndarray

    @classmethod
    def from_matrices(cls, transition_matrices: list[np.ndarray]) -> TransitionRowStats:
        """From each sequence's row-stochastic ``(K_i, K_i)`` matrix (entries must be > 0)."""
        logs = [np.log(p) for p in transition_matrices]
        return cls(
            np.array([p.shape[0] for p in transition_matrices], dtype=np.float64),
            np.array([float(np.trace(lp)) for lp in logs]),
            np.array([float(lp.sum()) for lp in logs]),
        )


def log_transition_target(alpha: float, kappa: float, stats: TransitionRowStats, alpha_prior: tuple[float, float], kappa_prior: tuple[float, float]) -> float:
    """``log p(pi | alpha, kappa) + log p(alpha) + log p(kappa)`` up to a constant (nats)."""
    return _transition_target_kernel(
        float(alpha), float(kappa), stats.num_features, stats.sum_log_diagonal, stats.sum_log_all,
        float(alpha_prior[0]), float(alpha_prior[1]), float(kappa_prior[0]), float(kappa_prior[1]),
    )


@numba.njit(cache=True)
def _transition_target_kernel(
    alpha: float, kappa: float, num_features: np.ndarray, sum_log_diagonal: np.ndarray, sum_log_all: np.ndarray,
    alpha_shape: float, alpha_rate: float, kappa_shape: float, kappa_rate: float,
) -> float:
    # compiled: the MH loop evaluates this 2 * hyperparameter_mh_iterations times per sweep
    if alpha <= 0.0 or kappa < 0.0:
        return -np.inf
    total = (alpha_shape - 1.0) * math.log(alpha) - alpha_rate * alpha
    if kappa > 0.0:
        total += (kappa_shape - 1.0) * math.log(kappa) - kappa_rate * kappa
    lg_alpha, lg_alpha_kappa = math.lgamma(alpha), math.lgamma(alpha + kappa)
    for i in range(num_features.shape[0]):
        k = num_features[i]
        total += (
            k * (math.lgamma(alpha * k + kappa) - lg_alpha_kappa)
            - k * (k - 1.0) * lg_alpha
            + (alpha - 1.0) * sum_log_all[i]
            + kappa * sum_log_diagonal[i]
        )
    return total


def _gamma_random_walk(rng: np.random.Generator, x: float, variance: float) -> tuple[float, float]:
    """Propose ``x' ~ Gamma(shape x^2/v, rate x/v)`` (mean x, variance v); return ``(x', log q(x|x') - log q(x'|x))``."""
    shape = x * x / variance
    x_new = rng.gamma(shape, variance / x)
    shape_new = x_new * x_new / variance
    if not shape_new > 0.0:  # x' underflowed: the reverse proposal has no density, reject
        return x_new, -np.inf
    log_hastings = (
        lgamma(shape) - lgamma(shape_new)
        + (shape_new - shape - 1.0) * log(x)
        - (shape - shape_new - 1.0) * log(x_new)
        + (shape - shape_new) * log(variance)
    )
    return x_new, log_hastings


def sample_transition_hyperparameters(
    rng: np.random.Generator,
    alpha: float,
    kappa: float,
    stats: TransitionRowStats,
    alpha_prior: tuple[float, float],
    kappa_prior: tuple[float, float],
    alpha_proposal_variance: float,
    kappa_proposal_variance: float,
    num_iterations: int,
    sample_kappa: bool = True,
) -> tuple[float, float]:
    """``num_iterations`` rounds of MH: kappa given alpha, then alpha given kappa. Returns ``(alpha, kappa)``."""
    current = log_transition_target(alpha, kappa, stats, alpha_prior, kappa_prior)
    for _ in range(num_iterations):
        if sample_kappa and kappa > 0.0:
            kappa_new, log_h = _gamma_random_walk(rng, kappa, kappa_proposal_variance)
            proposed = log_transition_target(alpha, kappa_new, stats, alpha_prior, kappa_prior)
            if np.log(rng.random()) < proposed - current + log_h:
                kappa, current = kappa_new, proposed
        alpha_new, log_h = _gamma_random_walk(rng, alpha, alpha_proposal_variance)
        proposed = log_transition_target(alpha_new, kappa, stats, alpha_prior, kappa_prior)
        if np.log(rng.random()) < proposed - current + log_h:
            alpha, current = alpha_new, proposed
    return alpha, kappa


# ------------------------------------------------------------------------------ noise prior


def sample_noise_scale(rng: np.random.Generator, sigmas: np.ndarray, unit_scale: np.ndarray, dof: float, prior: tuple[float, float]) -> float:
    """Gibbs draw of ``s`` in ``Sigma_k ~ IW(dof, s * unit_scale)`` (i.i.d. over the ``K`` states),
    ``s ~ Gamma(shape, rate)``.

    ``IW(Sigma | n, s S) ∝ s^{n d / 2} exp(-s tr(S Sigma^{-1}) / 2)`` in ``s``, so the conditional is
    ``Gamma(shape + K n d / 2, rate + sum_k tr(S Sigma_k^{-1}) / 2)``. The matrix-normal prior of
    ``A_k`` given ``Sigma_k`` does not involve ``s``.

    Args:
        sigmas: ``(K, d, d)`` the states' noise covariances (K >= 0).
        unit_scale: ``(d, d)`` the inverse-Wishart scale at ``s = 1``.
        dof: the inverse-Wishart degrees of freedom ``n``.
        prior: ``(shape, rate)`` of the Gamma prior on ``s``.
    """
    k, d = sigmas.shape[0], unit_scale.shape[0]
    traces = np.trace(np.linalg.solve(sigmas, np.broadcast_to(unit_scale, sigmas.shape)), axis1=1, axis2=2) if k else np.zeros(0)
    return float(rng.gamma(prior[0] + 0.5 * k * dof * d, 1.0 / (prior[1] + 0.5 * float(np.sum(traces)))))


#: the values the shrinkage of :func:`sample_noise_shrinkage` can take, under a uniform prior: 0, 0.05, ..., 1
NOISE_SHRINKAGE_GRID = np.linspace(0.0, 1.0, 21)


def noise_shrinkage_log_conditional(sigmas: np.ndarray, scale: np.ndarray, dof: float, grid: np.ndarray = NOISE_SHRINKAGE_GRID) -> np.ndarray:
    """``log p(lambda | Sigma_1..K)`` up to a constant, ``(len(grid),)``, for ``Sigma_k ~ IW(dof, S(lambda))`` i.i.d. and
    a uniform prior on ``grid``, where ``S(lambda) = (1 - lambda) scale + lambda diag(scale)`` (the off-diagonals
    of the ``(d, d)`` inverse-Wishart scale ``scale`` shrunk by ``1 - lambda``).

    ``IW(Sigma | n, S) ∝ |S|^{n / 2} exp(-tr(S Sigma^{-1}) / 2)`` in ``S``, so the log conditional is
    ``K n / 2 log|S(lambda)| - tr(S(lambda) sum_k Sigma_k^{-1}) / 2``. The matrix-normal prior of ``A_k`` given
    ``Sigma_k`` does not involve ``S``. ``S(lambda)`` is a convex combination of two positive definite matrices,
    so it is positive definite on all of ``[0, 1]``.
    """
    k = sigmas.shape[0]
    if k == 0:
        return np.zeros(len(grid))
    precision_sum = np.linalg.inv(sigmas).sum(axis=0)
    out = np.empty(len(grid))
    for j, lam in enumerate(grid):
        s = shrink_to_diagonal(scale, lam)
        out[j] = 0.5 * k * dof * np.linalg.slogdet(s)[1] - 0.5 * float(np.sum(s * precision_sum))  # tr(S P), S and P symmetric
    return out


def sample_noise_shrinkage(rng: np.random.Generator, sigmas: np.ndarray, scale: np.ndarray, dof: float, grid: np.ndarray = NOISE_SHRINKAGE_GRID) -> float:
    """Gibbs draw of ``lambda`` from :func:`noise_shrinkage_log_conditional` (an exact draw on the grid).

    Args:
        sigmas: ``(K, d, d)`` the states' noise covariances (K >= 0; K = 0 draws from the uniform prior).
        scale: ``(d, d)`` the inverse-Wishart scale at ``lambda = 0``.
        dof: the inverse-Wishart degrees of freedom ``n``.
    """
    log_p = noise_shrinkage_log_conditional(sigmas, scale, dof, grid)
    p = np.exp(log_p - log_p.max())
    return float(grid[rng.choice(len(grid), p=p / p.sum())])


# --------------------------------------------------------------------------------------- IBP


def ibp_harmonic(num_sequences: int, concentration: float) -> float:
    """``sum_{i=1..N} c / (c + i - 1)`` (the harmonic number ``H_N`` when ``c = 1``)."""
    i = np.arange(1, num_sequences + 1)
    return float(np.sum(concentration / (concentration + i - 1.0)))


def log_ibp_prior(features: np.ndarray, mass: float, concentration: float = 1.0) -> float:
    """``log P([F])`` of the lof-equivalence class of a binary ``(N, K)`` matrix under IBP(mass, c).

    Columns with no ones are ignored. ``P([F]) = (mass c)^{K+} / prod_h K_h! * exp(-mass sum_i c/(c+i-1))
    * prod_k B(m_k, N - m_k + c)``, ``K_h`` the number of columns with the same history ``h``.
    """
    f = np.asarray(features, dtype=bool)
    n = f.shape[0]
    f = f[:, f.any(axis=0)]
    k_plus = f.shape[1]
    m = f.sum(axis=0).astype(np.float64)
    _, history_counts = np.unique(f.T, axis=0, return_counts=True) if k_plus else (None, np.zeros(0))
    return float(
        k_plus * np.log(mass * concentration)
        - np.sum(gammaln(history_counts + 1.0))
        - mass * ibp_harmonic(n, concentration)
        + np.sum(gammaln(m) + gammaln(n - m + concentration) - gammaln(n + concentration))
    )


def sample_ibp_mass(rng: np.random.Generator, num_features: int, num_sequences: int, concentration: float, prior: tuple[float, float]) -> float:
    """Gibbs draw ``gamma ~ Gamma(a + K+, rate b + sum_i c/(c+i-1))``."""
    return float(rng.gamma(prior[0] + num_features, 1.0 / (prior[1] + ibp_harmonic(num_sequences, concentration))))


def sample_ibp_concentration(
    rng: np.random.Generator, concentration: float, mass: float, features: np.ndarray, prior: tuple[float, float], proposal_variance: float, num_iterations: int
) -> float:
    """MH on the IBP concentration ``c`` with target ``P([F] | mass, c) p(c)``, Gamma random-walk proposals."""

    def target(c: float) -> float:
        return log_ibp_prior(features, mass, c) + (prior[0] - 1.0) * log(c) - prior[1] * c

    current = target(concentration)
    for _ in range(num_iterations):
        c_new, log_h = _gamma_random_walk(rng, concentration, proposal_variance)
        if c_new <= 0.0:
            continue
        proposed = target(c_new)
        if np.log(rng.random()) < proposed - current + log_h:
            concentration, current = c_new, proposed
    return concentration
