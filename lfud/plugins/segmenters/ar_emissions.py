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
  density and marginal likelihood; :func:`sample_mniw_posteriors` draws every state's posterior
  in one compiled call (sweeps call it once; the per-state Python path cost more than the maths);
* :func:`sample_inverse_wishart`, :func:`sample_matrix_normal`, :func:`log_inverse_wishart_density`,
  :func:`log_matrix_normal_density` are the plain numpy formulas, kept as the references the
  compiled draws and density are tested against;
* :func:`log_likelihood_matrix` evaluates ``log N(y_t; A_k x_t, Sigma_k)`` for every step and state
  (whitened residuals of all states in one matrix product);
* :func:`forward_log_marginal`, :func:`forward_filter`, :func:`backward_sample` are the
  numba-compiled forward algorithm and backward sampling (scaled in probability space with a
  per-step log offset, so they are exact in log space and never underflow).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from math import lgamma

import numba
import numpy as np

from lfud.errors import ConfigError

LOG_2PI = float(np.log(2.0 * np.pi))
LOG_PI = float(np.log(np.pi))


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
        raise ConfigError(f"ar_order must be >= 1, got {order}")
    T = y.shape[0]
    if T <= order:
        raise ValueError(f"sequence of length {T} is too short for AR order {order}")
    targets = y[order:]
    regressors = np.concatenate([y[order - lag : T - lag] for lag in range(1, order + 1)], axis=1)
    return np.ascontiguousarray(targets), np.ascontiguousarray(regressors)


#: the choices of :func:`first_difference_covariance`'s ``junction_pairs``
JUNCTION_PAIRS = ("adjacent", "all")
#: the choices of the prior's ``sigma_shrinkage`` (:func:`shrink_to_diagonal`)
SIGMA_SHRINKAGES = ("none", "ledoit_wolf")


def first_differences(sequences: Sequence[np.ndarray], include_junctions: bool = False, junction_pairs: str = "adjacent") -> tuple[np.ndarray, np.ndarray]:
    """The first differences ``y_t - y_{t-1}`` :func:`first_difference_covariance` is computed from, ``(n, d)``,
    and their weights ``(n,)`` (1, or ``1 / N`` for the jumps of ``junction_pairs="all"``)."""
    if junction_pairs not in JUNCTION_PAIRS:
        raise ValueError(f"junction_pairs must be one of {JUNCTION_PAIRS}, got {junction_pairs!r}")
    arrays = [np.asarray(s, dtype=np.float64) for s in sequences]
    if include_junctions and junction_pairs == "adjacent":
        diffs = np.diff(np.concatenate(arrays, axis=0), axis=0)
    else:
        diffs = np.concatenate([np.diff(y, axis=0) for y in arrays], axis=0)
    weights = np.ones(diffs.shape[0])
    if include_junctions and junction_pairs == "all" and len(arrays) > 1:
        starts, ends = np.stack([y[0] for y in arrays]), np.stack([y[-1] for y in arrays])
        jumps = (starts[None, :, :] - ends[:, None, :])[~np.eye(len(arrays), dtype=bool)]  # end of i -> start of j, i != j
        diffs = np.concatenate([diffs, jumps], axis=0)
        weights = np.concatenate([weights, np.full(jumps.shape[0], 1.0 / len(arrays))])
    return diffs, weights


def first_difference_covariance(sequences: Sequence[np.ndarray], include_junctions: bool = False, ddof: int = 0, junction_pairs: str = "adjacent") -> np.ndarray:
    """Covariance ``(d, d)`` of first differences ``y_t - y_{t-1}``.

    Args:
        sequences: ``(T_i, d)`` arrays.
        include_junctions: also count jumps from the last step of one sequence to the first of another
            as differences (what Niekum's MATLAB code did, by concatenating the sequences; it inflates
            the scale when sequence ends and starts differ). Default: differences within each sequence only.
        ddof: 0 (Hughes, ``cov(x, 1)``) or 1 (MATLAB ``cov``/``var`` default).
        junction_pairs: which jumps: ``"adjacent"``, the ``N - 1`` jumps of the concatenation in the
            given order (Niekum's code; the result depends on the order), or ``"all"``, every one of the
            ``N (N - 1)`` jumps from one sequence's end to another's start, each with weight ``1 / N``:
            the average over all orders of the concatenation's sums (the same total weight, ``N - 1``
            jumps' worth), so that the order of the sequences does not matter.
    """
    return weighted_covariance(*first_differences(sequences, include_junctions, junction_pairs), ddof=ddof)


def weighted_covariance(diffs: np.ndarray, weights: np.ndarray, ddof: int = 0) -> np.ndarray:
    """``(d, d)`` covariance of ``(n, d)`` first differences with weights ``(n,)`` (their sum the sample size)."""
    total = weights.sum()
    if total <= ddof:
        raise ValueError("not enough time steps to compute the covariance of first differences")
    centred = diffs - (weights @ diffs) / total
    return np.atleast_2d((centred.T * weights) @ centred / (total - ddof))


def ledoit_wolf_shrinkage(samples: np.ndarray, weights: np.ndarray | None = None) -> float:
    """Ledoit and Wolf's (2004) shrinkage intensity in ``[0, 1]`` of the covariance of ``samples`` ``(n, d)`` towards
    its own diagonal: their estimate of the ``lambda`` minimising the expected squared (Frobenius) error of
    ``(1 - lambda) S + lambda diag(S)``, computed on the samples scaled to unit variance per column (so the target
    is ``diag(S)``; scikit-learn's ``ledoit_wolf_shrinkage`` of the scaled samples without weights). ``weights``
    ``(n,)`` (default equal): ``S`` is the weighted mean of the centred samples' outer products, and the variance of
    that mean is estimated with the same weights (``sum_k p_k^2 ||x_k x_k' - S||^2``, ``p`` the normalised weights).
    Few samples or weak correlations give a large ``lambda``; 0 for fewer than two non-constant columns."""
    x = np.atleast_2d(np.asarray(samples, dtype=np.float64))
    w = np.ones(x.shape[0]) if weights is None else np.asarray(weights, dtype=np.float64)
    p = w / w.sum()
    x = x[:, np.ptp(x, axis=0) > 0]  # constant columns: nothing to correlate (and no exact zero after centring)
    x = x - p @ x
    x = x / np.sqrt(p @ x**2)
    d = x.shape[1]
    if d < 2:
        return 0.0
    cov = (x.T * p) @ x  # unit diagonal
    distance = (np.sum(cov**2) - d) / d  # ||S - I||^2 / d: how far the target is
    # the estimated variance of S around its mean: sum_k p_k^2 ||x_k x_k' - S||^2 / d
    norms = np.sum(x**2, axis=1)
    spread = (np.sum(p**2 * norms**2) - 2 * np.sum(p**2 * np.einsum("ki,ij,kj->k", x, cov, x)) + np.sum(p**2) * np.sum(cov**2)) / d
    return 0.0 if distance <= 0 else float(min(spread, distance) / distance)


def shrink_to_diagonal(cov: np.ndarray, intensity: float) -> np.ndarray:
    """``(1 - intensity) * cov + intensity * diag(cov)``: the off-diagonals scaled by ``1 - intensity``."""
    return (1.0 - intensity) * cov + intensity * np.diag(np.diag(cov))


# --------------------------------------------------------------------------------- linear algebra


def stable_cholesky(matrix: np.ndarray, what: str = "matrix") -> np.ndarray:
    """Lower Cholesky factor of a symmetric positive (semi)definite ``(n, n)`` matrix.

    Adds jitter ``eps * mean(diag)`` (eps from 1e-12 up to 1e-6) if the plain factorisation fails,
    and raises a ValueError naming ``what`` if even that fails (the matrix is not a covariance).
    """
    sym = np.ascontiguousarray(0.5 * (matrix + matrix.T), dtype=np.float64)
    if not np.all(np.isfinite(sym)):
        raise ValueError(f"{what} has non-finite entries")
    chol, ok = _jittered_cholesky(sym)
    if ok:
        return chol
    if not float(np.mean(np.abs(np.diag(sym)))) > 0.0:
        raise ValueError(f"{what} is not positive definite (diagonal {np.diag(sym)})")
    raise ValueError(f"{what} is not positive definite even with jitter 1e-6 * mean diagonal; eigenvalues {np.linalg.eigvalsh(sym)}")


@numba.njit(cache=True)
def _solve_triangular_kernel(lower: np.ndarray, rhs: np.ndarray, transpose: bool) -> np.ndarray:
    n, cols = rhs.shape
    out = np.empty((n, cols))
    for c in range(cols):
        if transpose:  # L^T x = b, back substitution
            for i in range(n - 1, -1, -1):
                acc = rhs[i, c]
                for p in range(i + 1, n):
                    acc -= lower[p, i] * out[p, c]
                out[i, c] = acc / lower[i, i]
        else:  # L x = b, forward substitution
            for i in range(n):
                acc = rhs[i, c]
                for p in range(i):
                    acc -= lower[i, p] * out[p, c]
                out[i, c] = acc / lower[i, i]
    return out


def solve_triangular(lower: np.ndarray, rhs: np.ndarray, transpose: bool = False) -> np.ndarray:
    """``L^{-1} B`` (or ``L^{-T} B`` if ``transpose``) for lower-triangular ``(n, n)`` ``L`` and ``(n, c)`` (or ``(n,)``) ``B``.

    Compiled: scipy's wrapper costs tens of microseconds of checks per call, more than the solve
    itself for these small matrices, and the sampler calls it thousands of times per sweep.
    """
    rhs = np.asarray(rhs, dtype=np.float64)
    flat = rhs.ndim == 1
    out = _solve_triangular_kernel(np.ascontiguousarray(lower, dtype=np.float64), np.ascontiguousarray(rhs.reshape(rhs.shape[0], -1)), transpose)
    return out[:, 0] if flat else out


def log_multivariate_gamma(x: float, d: int) -> float:
    """``log Gamma_d(x) = d(d-1)/4 log(pi) + sum_{j=0}^{d-1} log Gamma(x - j/2)``."""
    return 0.25 * d * (d - 1) * LOG_PI + sum(lgamma(x - 0.5 * j) for j in range(d))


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
    factor = solve_triangular(bartlett, chol.T).T  # (B^{-1} L^T)^T = L B^{-T}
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
    right = solve_triangular(l_col, z.T, transpose=True).T  # Z L_K^{-1}
    return mean + l_row @ right


def log_inverse_wishart_density(sigma: np.ndarray, dof: float, scale: np.ndarray) -> float:
    """``log IW(sigma; dof, scale)`` for ``(d, d)`` matrices (nats)."""
    d = scale.shape[0]
    l_sigma = stable_cholesky(sigma, "covariance")
    l_scale = stable_cholesky(scale, "inverse-Wishart scale")
    inv_l_sigma = solve_triangular(l_sigma, np.eye(d))
    trace = float(np.sum((inv_l_sigma @ l_scale) ** 2))  # tr(scale sigma^{-1})
    return (
        0.5 * dof * _logdet_from_cholesky(l_scale)
        - 0.5 * dof * d * np.log(2.0)
        - log_multivariate_gamma(0.5 * dof, d)
        - 0.5 * (dof + d + 1) * _logdet_from_cholesky(l_sigma)
        - 0.5 * trace
    )


def log_matrix_normal_density(a: np.ndarray, mean: np.ndarray, row_cov: np.ndarray, col_precision: np.ndarray) -> float:
    """``log MN(a; mean, row_cov, col_precision^{-1})`` for ``(d, m)`` matrices (nats)."""
    d, m = mean.shape
    l_row = stable_cholesky(row_cov, "matrix-normal row covariance")
    l_col = stable_cholesky(col_precision, "matrix-normal column precision")
    white = solve_triangular(l_row, a - mean) @ l_col  # tr(K (A-M)^T Σ^{-1} (A-M)) = |L_row^{-1}(A-M) L_K|^2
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
    def from_data(cls, targets: np.ndarray, regressors: np.ndarray) -> ARStats:
        """Statistics of ``(n, d)`` targets with their ``(n, m)`` regressors."""
        return cls(float(targets.shape[0]), targets.T @ targets, targets.T @ regressors, regressors.T @ regressors)

    @classmethod
    def empty(cls, d: int, m: int) -> ARStats:
        return cls(0.0, np.zeros((d, d)), np.zeros((d, m)), np.zeros((m, m)))

    def __add__(self, other: ARStats) -> ARStats:
        """Statistics of the union of two disjoint sets of steps."""
        return ARStats(self.count + other.count, self.yy + other.yy, self.yx + other.yx, self.xx + other.xx)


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

    def posterior(self, stats: ARStats) -> MNIW:
        """Conjugate update given the statistics of the steps assigned to this state."""
        s_xx = stats.xx + self.col_precision
        s_yx = stats.yx + self.mean @ self.col_precision
        s_yy = stats.yy + self.mean @ self.col_precision @ self.mean.T
        l_xx = stable_cholesky(s_xx, "posterior column precision")
        post_mean = solve_triangular(l_xx, solve_triangular(l_xx, s_yx.T), transpose=True).T  # S_yx S_xx^{-1}
        post_scale = self.scale + s_yy - post_mean @ s_yx.T
        return MNIW(post_mean, s_xx, 0.5 * (post_scale + post_scale.T), self.dof + stats.count)

    def expected_parameters(self) -> tuple[np.ndarray, np.ndarray]:
        """``(E[A] (d, m), E[Sigma] (d, d))``; ``E[Sigma] = S / (n - d - 1)`` needs ``dof > d + 1``."""
        d = self.mean.shape[0]
        return self.mean, self.scale / (self.dof - d - 1.0)

    def sample(self, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """One draw ``(A (d, m), Sigma (d, d))``: Sigma first (Bartlett), then A given Sigma, in one compiled call."""
        d, m = self.dims
        normals = rng.standard_normal((d, d + m))
        chi2 = rng.chisquare(self.dof - np.arange(d))
        return _mniw_draw_kernel(
            np.ascontiguousarray(self.mean, dtype=np.float64), stable_cholesky(self.col_precision, "matrix-normal column precision"),
            stable_cholesky(self.scale, "inverse-Wishart scale"), normals, chi2,
        )

    def log_density(self, a: np.ndarray, sigma: np.ndarray) -> float:
        """``log p(A, Sigma)`` (nats); the compiled equal of ``log_inverse_wishart_density + log_matrix_normal_density``."""
        value = _mniw_log_density_kernel(
            np.ascontiguousarray(a, dtype=np.float64), np.ascontiguousarray(0.5 * (sigma + sigma.T), dtype=np.float64),
            np.ascontiguousarray(self.mean, dtype=np.float64), np.ascontiguousarray(self.col_precision, dtype=np.float64),
            np.ascontiguousarray(self.scale, dtype=np.float64), float(self.dof),
        )
        if np.isnan(value):
            raise ValueError("MNIW log density: sigma, the scale or the column precision is not positive definite")
        return float(value)

    def log_marginal_likelihood(self, stats: ARStats) -> float:
        """``log p(Y | X)`` with ``(A, Sigma)`` integrated out, for the steps summarised by ``stats``."""
        d = self.mean.shape[0]
        s_xx = stats.xx + self.col_precision
        s_yx = stats.yx + self.mean @ self.col_precision
        s_yy = stats.yy + self.mean @ self.col_precision @ self.mean.T
        l_xx = stable_cholesky(s_xx, "posterior column precision")
        post_mean = solve_triangular(l_xx, solve_triangular(l_xx, s_yx.T), transpose=True).T
        post_scale = self.scale + s_yy - post_mean @ s_yx.T
        post_dof = self.dof + stats.count
        prior_logdet_scale, prior_logdet_precision = self._prior_logdets()
        return (
            -0.5 * stats.count * d * LOG_PI
            + log_multivariate_gamma(0.5 * post_dof, d)
            - log_multivariate_gamma(0.5 * self.dof, d)
            + 0.5 * self.dof * prior_logdet_scale
            - 0.5 * post_dof * _logdet_from_cholesky(stable_cholesky(post_scale, "posterior scale"))
            + 0.5 * d * prior_logdet_precision
            - 0.5 * d * _logdet_from_cholesky(l_xx)
        )

    def _prior_logdets(self) -> tuple[float, float]:
        """``(log|scale|, log|col_precision|)``, computed once (split-merge evaluates thousands of marginals per chain)."""
        cached = self.__dict__.get("_logdets")
        if cached is None:
            cached = (_logdet_from_cholesky(stable_cholesky(self.scale)), _logdet_from_cholesky(stable_cholesky(self.col_precision)))
            self.__dict__["_logdets"] = cached
        return cached


# ------------------------------------------------------------------------------- likelihoods


def log_likelihood_matrix(targets: np.ndarray, regressors: np.ndarray, a: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """``log N(y_t; A_k x_t, Sigma_k)`` for every step and state.

    With ``Sigma_k = L_k L_k^T`` the whitened residual is ``L_k^{-1} y_t - L_k^{-1} A_k x_t``, so all
    states are one matrix product ``[Y X] @ W`` with ``W`` ``(d + m, K d)`` (BLAS instead of a loop).

    Args:
        targets: ``(T, d)``; regressors: ``(T, m)``; a: ``(K, d, m)``; sigma: ``(K, d, d)``.
    Returns:
        ``(T, K)`` log densities (nats).
    """
    num_states, (T, d) = a.shape[0], targets.shape
    if num_states == 0:
        return np.zeros((T, 0))
    try:
        chol = np.linalg.cholesky(sigma)  # batched; the jittered per-state path only if one fails
    except np.linalg.LinAlgError:
        chol = np.stack([stable_cholesky(sigma[k], f"covariance of state {k}") for k in range(num_states)])
    inv_chol = np.linalg.inv(chol)  # (K, d, d); triangular and well conditioned after the jitter
    weights = np.concatenate([inv_chol, -inv_chol @ a], axis=2)  # (K, d, d + m)
    white = np.concatenate([targets, regressors], axis=1) @ weights.reshape(num_states * d, -1).T  # (T, K d)
    quad = np.einsum("tkd,tkd->tk", white.reshape(T, num_states, d), white.reshape(T, num_states, d))
    log_det = 2.0 * np.log(np.diagonal(chol, axis1=1, axis2=2)).sum(axis=1)
    return -0.5 * quad - 0.5 * log_det[None, :] - 0.5 * d * LOG_2PI


@numba.njit(cache=True)
def _cholesky_in_place(a: np.ndarray) -> bool:
    """Overwrite the lower triangle of symmetric ``(n, n)`` ``a`` with its Cholesky factor (upper set to 0).

    Returns False (leaving ``a`` partly overwritten) if ``a`` is not numerically positive definite.
    """
    n = a.shape[0]
    for j in range(n):
        s = a[j, j]
        for p in range(j):
            s -= a[j, p] * a[j, p]
        if not s > 0.0:
            return False
        ljj = np.sqrt(s)
        a[j, j] = ljj
        for i in range(j + 1, n):
            s = a[i, j]
            for p in range(j):
                s -= a[i, p] * a[j, p]
            a[i, j] = s / ljj
        for i in range(j):
            a[i, j] = 0.0
    return True


@numba.njit(cache=True)
def _jittered_cholesky(matrix: np.ndarray) -> tuple[np.ndarray, bool]:
    """Lower Cholesky factor of symmetric ``(n, n)`` ``matrix``, adding ``eps * mean(diag)`` jitter (1e-12 .. 1e-6) if needed."""
    n = matrix.shape[0]
    out = matrix.copy()
    if _cholesky_in_place(out):
        return out, True
    scale = 0.0
    for i in range(n):
        scale += abs(matrix[i, i]) / n
    for eps in (1e-12, 1e-10, 1e-8, 1e-6):
        out = matrix.copy()
        for i in range(n):
            out[i, i] += eps * scale
        if _cholesky_in_place(out):
            return out, True
    return out, False


@numba.njit(cache=True)
def _mniw_posterior_draws(
    targets: np.ndarray, regressors: np.ndarray, labels: np.ndarray, mean: np.ndarray, col_precision: np.ndarray,
    scale: np.ndarray, normals: np.ndarray, chi2: np.ndarray, a_out: np.ndarray, sigma_out: np.ndarray,
) -> int:
    """One posterior draw of every state's ``(A_k, Sigma_k)`` (see :func:`sample_mniw_posteriors`).

    Returns -1 on success, else the index of the state whose posterior matrices were not positive definite.
    """
    T, d = targets.shape
    m = regressors.shape[1]
    K = a_out.shape[0]
    s_xx = np.empty((K, m, m))
    s_yx = np.empty((K, d, m))
    s_yy = np.empty((K, d, d))
    mk = mean @ col_precision  # (d, m)
    mkm = mk @ mean.T
    for k in range(K):
        s_xx[k] = col_precision
        s_yx[k] = mk
        s_yy[k] = mkm
    for t in range(T):
        k = labels[t]
        for r in range(m):
            xr = regressors[t, r]
            for c in range(m):
                s_xx[k, r, c] += xr * regressors[t, c]
        for r in range(d):
            yr = targets[t, r]
            for c in range(m):
                s_yx[k, r, c] += yr * regressors[t, c]
            for c in range(d):
                s_yy[k, r, c] += yr * targets[t, c]
    for k in range(K):
        l_xx, ok = _jittered_cholesky(s_xx[k])
        if not ok:
            return k
        # posterior mean M_k = S_yx S_xx^{-1}: per row, solve L L^T m^T = s_yx^T
        post_mean = np.empty((d, m))
        for r in range(d):
            v = s_yx[k, r].copy()
            for i in range(m):
                acc = v[i]
                for p in range(i):
                    acc -= l_xx[i, p] * v[p]
                v[i] = acc / l_xx[i, i]
            for i in range(m - 1, -1, -1):
                acc = v[i]
                for p in range(i + 1, m):
                    acc -= l_xx[p, i] * v[p]
                v[i] = acc / l_xx[i, i]
            post_mean[r] = v
        post_scale = scale + s_yy[k] - post_mean @ s_yx[k].T
        post_scale = 0.5 * (post_scale + post_scale.T)
        l_s, ok = _jittered_cholesky(post_scale)
        if not ok:
            return k
        a_out[k], sigma_out[k] = _mniw_draw_kernel(post_mean, l_xx, l_s, normals[k], chi2[k])
    return -1


@numba.njit(cache=True)
def _mniw_draw_kernel(mean: np.ndarray, l_col: np.ndarray, l_scale: np.ndarray, normals: np.ndarray, chi2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(A, Sigma)`` from MNIW(mean, K = l_col l_col^T, S = l_scale l_scale^T, dof) given its random numbers.

    ``normals`` ``(d, d + m)``: the strict lower triangle of the first ``d`` columns fills the
    Bartlett factor ``B``, the last ``m`` columns are ``Z``; ``chi2`` ``(d,)`` ~ ``chi2(dof - r)``
    give ``B_rr = sqrt(chi2_r)``. ``Sigma = F F^T`` with ``F = L_S B^{-T}`` (so ``Sigma^{-1}`` is
    Wishart(dof, S^{-1})), then ``A = mean + F Z L_K^{-1}`` (``Cov(vec A) = K^{-1} (x) Sigma``).
    """
    d, m = mean.shape
    bartlett = np.zeros((d, d))
    for r in range(d):
        bartlett[r, r] = np.sqrt(chi2[r])
        for c in range(r):
            bartlett[r, c] = normals[r, c]
    f_t = np.empty((d, d))  # F^T = B^{-1} L_S^T, forward substitution column by column
    for c in range(d):
        for i in range(d):
            acc = l_scale[c, i]
            for p in range(i):
                acc -= bartlett[i, p] * f_t[p, c]
            f_t[i, c] = acc / bartlett[i, i]
    factor = f_t.T.copy()
    sigma = factor @ factor.T
    sigma = 0.5 * (sigma + sigma.T)
    right = np.empty((d, m))  # rows of R = Z L_K^{-1} solve L_K^T r^T = z^T (back substitution)
    for r in range(d):
        for i in range(m - 1, -1, -1):
            acc = normals[r, d + i]
            for p in range(i + 1, m):
                acc -= l_col[p, i] * right[r, p]
            right[r, i] = acc / l_col[i, i]
    return mean + factor @ right, sigma


@numba.njit(cache=True)
def _mniw_log_density_kernel(a: np.ndarray, sigma: np.ndarray, mean: np.ndarray, col_precision: np.ndarray, scale: np.ndarray, dof: float) -> float:
    """``log IW(sigma; dof, scale) + log MN(a; mean, sigma, col_precision^{-1})`` (nats); NaN if a matrix is not positive definite."""
    d, m = mean.shape
    l_sigma, ok1 = _jittered_cholesky(sigma)
    l_scale, ok2 = _jittered_cholesky(scale)
    l_col, ok3 = _jittered_cholesky(col_precision)
    if not (ok1 and ok2 and ok3):
        return np.nan
    logdet_sigma = 0.0
    logdet_scale = 0.0
    for r in range(d):
        logdet_sigma += 2.0 * np.log(l_sigma[r, r])
        logdet_scale += 2.0 * np.log(l_scale[r, r])
    logdet_col = 0.0
    for r in range(m):
        logdet_col += 2.0 * np.log(l_col[r, r])
    # tr(S Sigma^{-1}) = |L_sigma^{-1} L_S|^2 and tr(K (A-M)^T Sigma^{-1} (A-M)) = |L_sigma^{-1} (A-M) L_K|^2
    white_scale = np.empty((d, d))
    white_a = np.empty((d, m))
    centred = (a - mean) @ l_col
    for c in range(d):
        for i in range(d):
            acc = l_scale[i, c]
            for p in range(i):
                acc -= l_sigma[i, p] * white_scale[p, c]
            white_scale[i, c] = acc / l_sigma[i, i]
    for c in range(m):
        for i in range(d):
            acc = centred[i, c]
            for p in range(i):
                acc -= l_sigma[i, p] * white_a[p, c]
            white_a[i, c] = acc / l_sigma[i, i]
    log_multigamma = 0.25 * d * (d - 1) * LOG_PI
    for j in range(d):
        log_multigamma += math.lgamma(0.5 * dof - 0.5 * j)
    log_iw = 0.5 * dof * logdet_scale - 0.5 * dof * d * np.log(2.0) - log_multigamma - 0.5 * (dof + d + 1) * logdet_sigma - 0.5 * np.sum(white_scale**2)
    log_mn = -0.5 * d * m * LOG_2PI + 0.5 * d * logdet_col - 0.5 * m * logdet_sigma - 0.5 * np.sum(white_a**2)
    return log_iw + log_mn


def sample_mniw_posteriors(rng: np.random.Generator, prior: MNIW, targets: np.ndarray, regressors: np.ndarray, labels: np.ndarray, num_states: int) -> tuple[np.ndarray, np.ndarray]:
    """Draw ``(A_k, Sigma_k)`` from the MNIW posterior of every state ``k < num_states`` at once.

    Same distribution as ``prior.posterior(stats_k).sample(rng)`` per state (Sigma by Bartlett's
    decomposition, then A given Sigma), in one compiled call; states without steps get prior draws.

    Args:
        targets ``(T, d)``, regressors ``(T, m)``, labels ``(T,)`` ints in ``0..num_states-1``.
    Returns:
        ``a`` ``(num_states, d, m)`` and ``sigma`` ``(num_states, d, d)``.
    """
    d, m = prior.dims
    labels = np.ascontiguousarray(labels, dtype=np.int64)
    counts = np.bincount(labels, minlength=num_states)[:num_states] if labels.size else np.zeros(num_states, dtype=np.int64)
    if labels.size and (labels.min() < 0 or labels.max() >= num_states):
        raise ValueError(f"labels must lie in 0..{num_states - 1}, got range {labels.min()}..{labels.max()}")
    normals = rng.standard_normal((num_states, d, d + m))
    chi2 = rng.chisquare(prior.dof + counts[:, None] - np.arange(d)[None, :])
    a = np.empty((num_states, d, m))
    sigma = np.empty((num_states, d, d))
    failed = _mniw_posterior_draws(
        np.ascontiguousarray(targets), np.ascontiguousarray(regressors), labels, np.ascontiguousarray(prior.mean, dtype=np.float64),
        np.ascontiguousarray(prior.col_precision, dtype=np.float64), np.ascontiguousarray(prior.scale, dtype=np.float64), normals, chi2, a, sigma,
    )
    if failed >= 0:
        raise ValueError(f"the MNIW posterior of state {failed} is not positive definite even with jitter (prior scale or column precision degenerate?)")
    return a, sigma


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
            peak = max(peak, v)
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
            peak = max(peak, v)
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


@numba.njit(cache=True)
def log_sticky_rows_marginal(counts: np.ndarray, alpha: float, kappa: float) -> float:
    """``log p(z | alpha, kappa)`` of the transitions counted in ``(K, K)`` ``counts`` with each row
    ``pi_j ~ Dir(alpha + kappa e_j)`` integrated out (the Dirichlet-multinomial of every row; the first
    state of each sequence is not counted here)."""
    k = counts.shape[0]
    row_total = k * alpha + kappa
    total = 0.0
    lg_alpha, lg_sticky = math.lgamma(alpha), math.lgamma(alpha + kappa)
    for r in range(k):
        n_row = 0.0
        for c in range(k):
            n = counts[r, c]
            n_row += n
            if n > 0.0:
                total += math.lgamma(alpha + kappa + n) - lg_sticky if r == c else math.lgamma(alpha + n) - lg_alpha
        total += math.lgamma(row_total) - math.lgamma(row_total + n_row)
    return total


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
        self.a, self.sigma = sample_mniw_posteriors(rng, self.prior, self.targets, self.regressors, labels, num_states)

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
