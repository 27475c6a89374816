"""Switching vector-autoregressive (VAR(r)) emissions shared by the BP-AR-HMM and the AR-HMM.

Model of one state ``k`` (Fox et al. 2009, §1.2 of ``reference/bparhmm.md``)::

    y_t = A_k x_t + e_t,   e_t ~ N(0, Sigma_k),   x_t = [y_{t-1}; ...; y_{t-r}]

``y_t`` is ``(d,)``, the regressor ``x_t`` is ``(m,) = (d*r,)`` and ``A_k`` is ``(d, m)``. The prior
on ``(A_k, Sigma_k)`` is matrix-normal inverse-Wishart (MNIW)::

    Sigma_k ~ IW(dof, scale),   A_k | Sigma_k ~ MN(mean, Sigma_k, col_precision)

i.e. ``vec(A_k) ~ N(vec(mean), col_precision^{-1} (x) Sigma_k)``.

This module holds the emission mathematics and the inner loops of HMM inference:

* :func:`lagged_regressors` builds ``(targets, regressors)`` of one sequence;
* :class:`ARStats` are the sufficient statistics of a set of time steps;
* :class:`MNIW` is the prior/posterior distribution object owning its conjugate update, draws,
  density and marginal likelihood;
* :func:`log_likelihood_matrix` evaluates ``log N(y_t; A_k x_t, Sigma_k)`` for every step and state;
* :func:`forward_log_marginal`, :func:`forward_filter`, :func:`backward_sample` are the
  numba-compiled forward algorithm and backward sampling (scaled in probability space with a
  per-step log offset, so they are exact in log space and never underflow).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numba
import numpy as np
from scipy.linalg import solve_triangular
from scipy.special import multigammaln

LOG_2PI = float(np.log(2.0 * np.pi))


# --------------------------------------------------------------------------------------- data


def lagged_regressors(sequence: np.ndarray, order: int) -> tuple[np.ndarray, np.ndarray]:
    """Targets and lagged regressors of one ``(T, d)`` sequence for a VAR(``order``) model.

    Returns:
        ``targets`` ``(T - r, d)`` = ``y_r .. y_{T-1}`` and ``regressors`` ``(T - r, d*r)`` whose
        row ``t`` is ``[y_{t+r-1}, y_{t+r-2}, ..., y_t]`` (most recent lag first).
    """
    y = np.asarray(sequence, dtype=np.float64)
    if y.ndim != 2:
        raise ValueError(f"a sequence must be a (T, D) array, got shape {y.shape}")
    if order < 1:
        raise ValueError(f"ar_order must be >= 1, got {order}")
    T = y.shape[0]
    if T <= order:
        raise ValueError(f"sequence of length {T} is too short for AR order {order}")
    targets = y[order:]
    regressors = np.concatenate([y[order - lag : T - lag] for lag in range(1, order + 1)], axis=1)
    return np.ascontiguousarray(targets), np.ascontiguousarray(regressors)


def first_difference_covariance(sequences: Sequence[np.ndarray], include_junctions: bool = False, ddof: int = 0) -> np.ndarray:
    """Covariance ``(d, d)`` of first differences ``y_t - y_{t-1}``.

    Args:
        sequences: ``(T_i, d)`` arrays.
        include_junctions: if True the sequences are concatenated first, so the jump from the last
            step of one sequence to the first of the next is counted as a difference (what Niekum's
            MATLAB code did; it inflates the scale when sequence ends differ). Default: differences
            within each sequence only.
        ddof: 0 (Hughes, ``cov(x, 1)``) or 1 (MATLAB ``cov``/``var`` default).
    """
    if include_junctions:
        diffs = np.diff(np.concatenate([np.asarray(s, dtype=np.float64) for s in sequences], axis=0), axis=0)
    else:
        diffs = np.concatenate([np.diff(np.asarray(s, dtype=np.float64), axis=0) for s in sequences], axis=0)
    if diffs.shape[0] <= ddof:
        raise ValueError("not enough time steps to compute the covariance of first differences")
    return np.atleast_2d(np.cov(diffs, rowvar=False, ddof=ddof))


# --------------------------------------------------------------------------------- linear algebra


def stable_cholesky(matrix: np.ndarray, what: str = "matrix") -> np.ndarray:
    """Lower Cholesky factor of a symmetric positive (semi)definite ``(n, n)`` matrix.

    Adds jitter ``eps * mean(diag)`` (eps from 1e-12 up to 1e-6) if the plain factorisation fails,
    and raises a ValueError naming ``what`` if even that fails (the matrix is not a covariance).
    """
    sym = 0.5 * (matrix + matrix.T)
    try:
        return np.linalg.cholesky(sym)
    except np.linalg.LinAlgError:
        pass
    scale = float(np.mean(np.abs(np.diag(sym))))
    if not np.isfinite(scale) or scale <= 0.0:
        raise ValueError(f"{what} is not positive definite (diagonal {np.diag(sym)})")
    for eps in (1e-12, 1e-10, 1e-8, 1e-6):
        try:
            return np.linalg.cholesky(sym + eps * scale * np.eye(sym.shape[0]))
        except np.linalg.LinAlgError:
            continue
    raise ValueError(f"{what} is not positive definite even with jitter 1e-6 * mean diagonal; eigenvalues {np.linalg.eigvalsh(sym)}")


def _logdet_from_cholesky(chol: np.ndarray) -> float:
    return 2.0 * float(np.sum(np.log(np.diag(chol))))


def sample_inverse_wishart(rng: np.random.Generator, dof: float, scale: np.ndarray) -> np.ndarray:
    """One draw ``(d, d)`` from IW(dof, scale) (mean ``scale / (dof - d - 1)``), Bartlett decomposition.

    ``Sigma^{-1} ~ Wishart(dof, scale^{-1})``. With ``scale = L L^T`` and the Bartlett factor ``B``
    (lower, ``B_ii ~ sqrt(chi2(dof - i))``, ``B_ij ~ N(0, 1)`` below), ``Sigma = (L B^{-T})(L B^{-T})^T``.
    """
    d = scale.shape[0]
    if dof <= d - 1:
        raise ValueError(f"inverse-Wishart degrees of freedom must exceed d - 1 = {d - 1}, got {dof}")
    chol = stable_cholesky(scale, "inverse-Wishart scale")
    bartlett = np.tril(rng.standard_normal((d, d)), -1)
    bartlett[np.diag_indices(d)] = np.sqrt(rng.chisquare(dof - np.arange(d)))
    factor = solve_triangular(bartlett, chol.T, lower=True).T  # (B^{-1} L^T)^T = L B^{-T}
    sigma = factor @ factor.T
    return 0.5 * (sigma + sigma.T)


def sample_matrix_normal(rng: np.random.Generator, mean: np.ndarray, row_cov: np.ndarray, col_precision: np.ndarray) -> np.ndarray:
    """One draw ``(d, m)`` from MN(mean, row_cov, col_precision^{-1}).

    ``A = mean + L_row Z L_K^{-1}`` with ``row_cov = L_row L_row^T``, ``col_precision = L_K L_K^T``,
    ``Z`` standard normal, so ``Cov(vec A) = col_precision^{-1} (x) row_cov``.
    """
    z = rng.standard_normal(mean.shape)
    l_row = stable_cholesky(row_cov, "matrix-normal row covariance")
    l_col = stable_cholesky(col_precision, "matrix-normal column precision")
    right = solve_triangular(l_col, z.T, lower=True, trans="T").T  # Z L_K^{-1}
    return mean + l_row @ right


def log_inverse_wishart_density(sigma: np.ndarray, dof: float, scale: np.ndarray) -> float:
    """``log IW(sigma; dof, scale)`` for ``(d, d)`` matrices (nats)."""
    d = scale.shape[0]
    l_sigma = stable_cholesky(sigma, "covariance")
    l_scale = stable_cholesky(scale, "inverse-Wishart scale")
    inv_l_sigma = solve_triangular(l_sigma, np.eye(d), lower=True)
    trace = float(np.sum((inv_l_sigma @ l_scale) ** 2))  # tr(scale sigma^{-1})
    return (
        0.5 * dof * _logdet_from_cholesky(l_scale)
        - 0.5 * dof * d * np.log(2.0)
        - multigammaln(0.5 * dof, d)
        - 0.5 * (dof + d + 1) * _logdet_from_cholesky(l_sigma)
        - 0.5 * trace
    )


def log_matrix_normal_density(a: np.ndarray, mean: np.ndarray, row_cov: np.ndarray, col_precision: np.ndarray) -> float:
    """``log MN(a; mean, row_cov, col_precision^{-1})`` for ``(d, m)`` matrices (nats)."""
    d, m = mean.shape
    l_row = stable_cholesky(row_cov, "matrix-normal row covariance")
    l_col = stable_cholesky(col_precision, "matrix-normal column precision")
    white = solve_triangular(l_row, a - mean, lower=True) @ l_col  # tr(K (A-M)^T Σ^{-1} (A-M)) = |L_row^{-1}(A-M) L_K|^2
    return -0.5 * d * m * LOG_2PI + 0.5 * d * _logdet_from_cholesky(l_col) - 0.5 * m * _logdet_from_cholesky(l_row) - 0.5 * float(np.sum(white**2))


# ---------------------------------------------------------------------------------- statistics


@dataclass
class ARStats:
    """Sufficient statistics of a set of time steps for the VAR likelihood.

    Attributes:
        count: number of steps ``n``.
        yy: ``(d, d)`` sum of ``y y^T``; yx: ``(d, m)`` sum of ``y x^T``; xx: ``(m, m)`` sum of ``x x^T``.
    """

    count: float
    yy: np.ndarray
    yx: np.ndarray
    xx: np.ndarray

    @classmethod
    def from_data(cls, targets: np.ndarray, regressors: np.ndarray) -> "ARStats":
        """Statistics of ``(n, d)`` targets with their ``(n, m)`` regressors."""
        return cls(float(targets.shape[0]), targets.T @ targets, targets.T @ regressors, regressors.T @ regressors)

    @classmethod
    def empty(cls, d: int, m: int) -> "ARStats":
        return cls(0.0, np.zeros((d, d)), np.zeros((d, m)), np.zeros((m, m)))


def stats_by_label(targets: np.ndarray, regressors: np.ndarray, labels: np.ndarray, num_labels: int) -> list[ARStats]:
    """Per-label statistics of ``(T, d)`` targets / ``(T, m)`` regressors with ``(T,)`` labels in ``0..num_labels-1``."""
    order = np.argsort(labels, kind="stable")
    bounds = np.searchsorted(labels[order], np.arange(num_labels + 1))
    out = []
    for k in range(num_labels):
        idx = order[bounds[k] : bounds[k + 1]]
        out.append(ARStats.from_data(targets[idx], regressors[idx]))
    return out


# -------------------------------------------------------------------------------- the MNIW prior


@dataclass
class MNIW:
    """Matrix-normal inverse-Wishart distribution over ``(A, Sigma)``.

    Attributes:
        mean: ``(d, m)`` mean of ``A``.
        col_precision: ``(m, m)`` column precision ``K`` of ``A``.
        scale: ``(d, d)`` inverse-Wishart scale ``S``.
        dof: inverse-Wishart degrees of freedom ``n`` (> d - 1).
    """

    mean: np.ndarray
    col_precision: np.ndarray
    scale: np.ndarray
    dof: float

    def __post_init__(self) -> None:
        d, m = self.mean.shape
        if self.col_precision.shape != (m, m) or self.scale.shape != (d, d):
            raise ValueError(f"MNIW shapes disagree: mean {self.mean.shape}, col_precision {self.col_precision.shape}, scale {self.scale.shape}")
        if not self.dof > d - 1:
            raise ValueError(f"MNIW dof must exceed d - 1 = {d - 1}, got {self.dof}")

    @property
    def dims(self) -> tuple[int, int]:
        """``(d, m)``."""
        return self.mean.shape

    def posterior(self, stats: ARStats) -> "MNIW":
        """Conjugate update given the statistics of the steps assigned to this state."""
        s_xx = stats.xx + self.col_precision
        s_yx = stats.yx + self.mean @ self.col_precision
        s_yy = stats.yy + self.mean @ self.col_precision @ self.mean.T
        l_xx = stable_cholesky(s_xx, "posterior column precision")
        post_mean = solve_triangular(l_xx, solve_triangular(l_xx, s_yx.T, lower=True), lower=True, trans="T").T  # S_yx S_xx^{-1}
        post_scale = self.scale + s_yy - post_mean @ s_yx.T
        return MNIW(post_mean, s_xx, 0.5 * (post_scale + post_scale.T), self.dof + stats.count)

    def sample(self, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """One draw ``(A (d, m), Sigma (d, d))``: Sigma first, then A given Sigma."""
        sigma = sample_inverse_wishart(rng, self.dof, self.scale)
        return sample_matrix_normal(rng, self.mean, sigma, self.col_precision), sigma

    def log_density(self, a: np.ndarray, sigma: np.ndarray) -> float:
        """``log p(A, Sigma)`` (nats)."""
        return log_inverse_wishart_density(sigma, self.dof, self.scale) + log_matrix_normal_density(a, self.mean, sigma, self.col_precision)

    def log_marginal_likelihood(self, stats: ARStats) -> float:
        """``log p(Y | X)`` with ``(A, Sigma)`` integrated out, for the steps summarised by ``stats``."""
        post = self.posterior(stats)
        d = self.mean.shape[0]
        return (
            -0.5 * stats.count * d * np.log(np.pi)
            + multigammaln(0.5 * post.dof, d)
            - multigammaln(0.5 * self.dof, d)
            + 0.5 * self.dof * _logdet_from_cholesky(stable_cholesky(self.scale))
            - 0.5 * post.dof * _logdet_from_cholesky(stable_cholesky(post.scale, "posterior scale"))
            + 0.5 * d * _logdet_from_cholesky(stable_cholesky(self.col_precision))
            - 0.5 * d * _logdet_from_cholesky(stable_cholesky(post.col_precision))
        )


# ------------------------------------------------------------------------------- likelihoods


def log_likelihood_matrix(targets: np.ndarray, regressors: np.ndarray, a: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """``log N(y_t; A_k x_t, Sigma_k)`` for every step and state.

    Args:
        targets: ``(T, d)``; regressors: ``(T, m)``; a: ``(K, d, m)``; sigma: ``(K, d, d)``.
    Returns:
        ``(T, K)`` log densities (nats).
    """
    T, d = targets.shape
    num_states = a.shape[0]
    out = np.empty((T, num_states))
    for k in range(num_states):
        chol = stable_cholesky(sigma[k], f"covariance of state {k}")
        resid = targets - regressors @ a[k].T
        white = solve_triangular(chol, resid.T, lower=True, check_finite=False)
        out[:, k] = -0.5 * np.einsum("ij,ij->j", white, white) - 0.5 * _logdet_from_cholesky(chol) - 0.5 * d * LOG_2PI
    return out


# ------------------------------------------------------------------- forward / backward (numba)


@numba.njit(cache=True)
def forward_log_marginal(log_lik: np.ndarray, states: np.ndarray, trans: np.ndarray, init: np.ndarray) -> float:
    """``log p(y_{1:T})`` of an HMM with the hidden states summed out (forward algorithm).

    Args:
        log_lik: ``(T, K_all)`` emission log-likelihoods; only the columns in ``states`` are used.
        states: ``(K,)`` int64 column indices of the HMM's states.
        trans: ``(K, K)`` row-stochastic transition matrix between those states.
        init: ``(K,)`` initial state distribution.
    """
    T = log_lik.shape[0]
    K = states.shape[0]
    alpha = init.copy()
    total = 0.0
    emit = np.empty(K)
    new = np.empty(K)
    for t in range(T):
        peak = -np.inf
        for j in range(K):
            v = log_lik[t, states[j]]
            if v > peak:
                peak = v
        for j in range(K):
            emit[j] = np.exp(log_lik[t, states[j]] - peak)
        if t == 0:
            for j in range(K):
                new[j] = alpha[j] * emit[j]
        else:
            for j in range(K):
                acc = 0.0
                for i in range(K):
                    acc += alpha[i] * trans[i, j]
                new[j] = acc * emit[j]
        norm = 0.0
        for j in range(K):
            norm += new[j]
        if norm <= 0.0:
            return -np.inf
        for j in range(K):
            alpha[j] = new[j] / norm
        total += np.log(norm) + peak
    return total


@numba.njit(cache=True)
def forward_filter(log_lik: np.ndarray, states: np.ndarray, trans: np.ndarray, init: np.ndarray, alphas: np.ndarray) -> float:
    """Forward algorithm that also stores the filtered distributions.

    Same arguments as :func:`forward_log_marginal`; ``alphas`` ``(T, K)`` is filled with
    ``p(z_t | y_{1:t})``. Returns ``log p(y_{1:T})``.
    """
    T = log_lik.shape[0]
    K = states.shape[0]
    total = 0.0
    emit = np.empty(K)
    for t in range(T):
        peak = -np.inf
        for j in range(K):
            v = log_lik[t, states[j]]
            if v > peak:
                peak = v
        for j in range(K):
            emit[j] = np.exp(log_lik[t, states[j]] - peak)
        norm = 0.0
        for j in range(K):
            if t == 0:
                acc = init[j]
            else:
                acc = 0.0
                for i in range(K):
                    acc += alphas[t - 1, i] * trans[i, j]
            alphas[t, j] = acc * emit[j]
            norm += alphas[t, j]
        if norm <= 0.0:
            return -np.inf
        for j in range(K):
            alphas[t, j] /= norm
        total += np.log(norm) + peak
    return total


@numba.njit(cache=True)
def backward_sample(alphas: np.ndarray, trans: np.ndarray, uniforms: np.ndarray) -> np.ndarray:
    """Draw ``z_{1:T}`` from ``p(z | y)`` given filtered ``alphas`` ``(T, K)`` and ``trans`` ``(K, K)``.

    ``uniforms`` ``(T,)`` are U(0, 1) numbers drawn by the caller's seeded generator (so results
    are reproducible). Returns ``(T,)`` int64 indices ``0..K-1`` into the HMM's states.
    """
    T, K = alphas.shape
    z = np.empty(T, dtype=np.int64)
    weights = np.empty(K)
    for t in range(T - 1, -1, -1):
        total = 0.0
        for j in range(K):
            w = alphas[t, j] if t == T - 1 else alphas[t, j] * trans[j, z[t + 1]]
            weights[j] = w
            total += w
        threshold = uniforms[t] * total
        acc = 0.0
        chosen = K - 1
        for j in range(K):
            acc += weights[j]
            if acc > threshold:
                chosen = j
                break
        z[t] = chosen
    return z


def sample_state_sequence(rng: np.random.Generator, log_lik: np.ndarray, states: np.ndarray, trans: np.ndarray, init: np.ndarray) -> tuple[np.ndarray, float]:
    """Forward-filter backward-sample one sequence.

    Returns the sampled ``(T,)`` labels (values taken from ``states``) and ``log p(y_{1:T})``.
    """
    T = log_lik.shape[0]
    alphas = np.empty((T, states.shape[0]))
    log_marginal = forward_filter(log_lik, states, trans, init, alphas)
    if not np.isfinite(log_marginal):
        raise FloatingPointError("forward filtering found a zero-probability sequence (every state has zero likelihood at some step)")
    idx = backward_sample(alphas, trans, rng.random(T))
    return states[idx], log_marginal


@numba.njit(cache=True)
def transition_counts(labels: np.ndarray, num_states: int) -> np.ndarray:
    """``(K, K)`` counts of ``labels[t-1] -> labels[t]`` transitions in one ``(T,)`` label sequence."""
    counts = np.zeros((num_states, num_states))
    for t in range(1, labels.shape[0]):
        counts[labels[t - 1], labels[t]] += 1.0
    return counts


# --------------------------------------------------------------------- the emission model object


class ARGaussianEmissions:
    """The VAR(r) emission parameters of every state, with their MNIW prior, over fixed data.

    Attributes:
        prior: the :class:`MNIW` prior shared by all states.
        targets: ``(T, d)`` and regressors: ``(T, m)``: all modelled steps of all sequences.
        a: ``(K, d, m)`` and sigma: ``(K, d, d)``: the current parameters of the ``K`` states.
    """

    def __init__(self, prior: MNIW, targets: np.ndarray, regressors: np.ndarray) -> None:
        d, m = prior.dims
        if targets.shape[1] != d or regressors.shape[1] != m:
            raise ValueError(f"data of shapes {targets.shape}, {regressors.shape} do not match the prior's (d, m) = {(d, m)}")
        self.prior = prior
        self.targets = targets
        self.regressors = regressors
        self.a = np.zeros((0, d, m))
        self.sigma = np.zeros((0, d, d))

    @property
    def num_states(self) -> int:
        return int(self.a.shape[0])

    def resample(self, labels: np.ndarray, num_states: int, rng: np.random.Generator) -> None:
        """Gibbs draw of every state's parameters from its MNIW posterior given the ``(T,)`` labels (states without steps: prior draws)."""
        stats = stats_by_label(self.targets, self.regressors, labels, num_states)
        draws = [self.prior.posterior(s).sample(rng) for s in stats]
        self.a = np.stack([d[0] for d in draws])
        self.sigma = np.stack([d[1] for d in draws])

    def log_likelihoods(self) -> np.ndarray:
        """``(T, K)`` emission log-likelihood of every step under every state."""
        return log_likelihood_matrix(self.targets, self.regressors, self.a, self.sigma)

    def log_likelihood_column(self, a: np.ndarray, sigma: np.ndarray, rows: slice = slice(None)) -> np.ndarray:
        """``(T_rows,)`` log-likelihood of the steps ``rows`` under one parameter pair ``a (d, m)``, ``sigma (d, d)``."""
        return log_likelihood_matrix(self.targets[rows], self.regressors[rows], a[None], sigma[None])[:, 0]

    def insert(self, a: np.ndarray, sigma: np.ndarray) -> None:
        """Append a state with parameters ``a (d, m)``, ``sigma (d, d)``."""
        self.a = np.concatenate([self.a, a[None]])
        self.sigma = np.concatenate([self.sigma, sigma[None]])

    def delete(self, k: int) -> None:
        """Remove state ``k`` (later states shift down by one)."""
        self.a = np.delete(self.a, k, axis=0)
        self.sigma = np.delete(self.sigma, k, axis=0)


@numba.njit(cache=True)
def restricted_transition_matrix(weights: np.ndarray, states: np.ndarray) -> np.ndarray:
    """``(K, K)`` row-normalised ``weights[states][:, states]`` of ``(K_all, K_all)`` positive weights."""
    K = states.shape[0]
    trans = np.empty((K, K))
    for i in range(K):
        total = 0.0
        for j in range(K):
            trans[i, j] = weights[states[i], states[j]]
            total += trans[i, j]
        for j in range(K):
            trans[i, j] /= total
    return trans


@numba.njit(cache=True)
def forward_log_marginal_from_weights(log_lik: np.ndarray, states: np.ndarray, weights: np.ndarray) -> float:
    """:func:`forward_log_marginal` with ``trans`` = :func:`restricted_transition_matrix` and a uniform initial distribution.

    The feature moves of the BP-AR-HMM call this thousands of times per sweep, so the restriction
    and normalisation happen here rather than in Python.
    """
    K = states.shape[0]
    init = np.full(K, 1.0 / K)
    return forward_log_marginal(log_lik, states, restricted_transition_matrix(weights, states), init)
