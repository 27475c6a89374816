"""Beta-process autoregressive HMM (BP-AR-HMM) segmenter.

Fox, Sudderth, Jordan, Willsky (NIPS 2009; AOAS 2014), with Hughes et al.'s (NIPS 2012)
data-driven birth proposals as an option. Model (``reference/bparhmm.md`` §1)::

    F ~ IBP(gamma, c)                          feature matrix, f_ik = 1: sequence i may use state k
    eta_jk^(i) ~ Gamma(alpha + kappa d_jk, 1)  pi_j^(i) = eta_j^(i) restricted to f_i, normalised
    z_1^(i) ~ uniform over f_i,  z_t^(i) ~ pi^(i)_{z_{t-1}}
    y_t = A_{z_t} x_t + e_t,  e_t ~ N(0, Sigma_{z_t}),  (A_k, Sigma_k) ~ MNIW

One MCMC sweep follows Fox's order (``IBPHMMinference.m``): features (shared-feature MH flips with
``z`` summed out by the forward algorithm, then one reversible-jump birth/death of a unique feature
per sequence; all flips of a sequence in one compiled call) -> state sequences (blocked
forward-filter backward-sample) -> optionally split-merge trials on ``(F, z)`` with ``eta`` and
``theta`` integrated out (:mod:`~lfud.plugins.segmenters.split_merge`; uniform or Hughes'
``splitBias+margLik`` feature selection, optionally annealed) -> optionally Hughes' zDD birth/death
with ``z_i`` redrawn, also collapsed (:meth:`BPARHMMChain.sample_unique_feature_with_z`) -> transition weights (Dirichlet
rows given the counts, row sums from their prior law; see :meth:`BPARHMMChain.sample_transition_weights`)
-> emission parameters (conjugate MNIW, all features in one compiled call) -> IBP mass (Gibbs;
optionally the IBP concentration by MH) -> (alpha, kappa) by MH.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence
from math import log

import numpy as np

from lfud.errors import ConfigError
from lfud.plugins.segmenters.ar_emissions import (
    MNIW,
    ARGaussianEmissions,
    ARStats,
    forward_log_marginal,
    forward_log_marginal_from_weights,
    log_likelihood_matrix,
    restricted_transition_matrix,
    sample_state_sequence,
    shrink_to_diagonal,
    stats_by_label,
    transition_counts,
)
from lfud.plugins.segmenters.chains import (
    ARSequences,
    compact_labels,
    kept_sweeps,
    labels_for_all_steps,
    model_inputs,
    run_chains,
    select_chain,
)
from lfud.plugins.segmenters.base import SegmenterBase, is_number
from lfud.plugins.segmenters.feature_flips import scaled_emissions, shared_feature_flips
from lfud.plugins.segmenters.hyperparameters import (
    TransitionRowStats,
    log_ibp_prior,
    sample_ibp_concentration,
    sample_ibp_mass,
    sample_noise_scale,
    sample_noise_shrinkage,
    sample_transition_hyperparameters,
)
from lfud.plugins.segmenters.split_merge import (
    SELECTIONS,
    SplitMerge,
    log_transition_marginal,
    posterior_mean,
)
from lfud.segmentation import Segmentation

_TINY = np.finfo(np.float64).tiny


def p_birth(num_unique: int, num_owned: int) -> float:
    """Probability of proposing a birth (vs a death) for a sequence with ``num_unique`` unique features
    among ``num_owned``: 1/2, or 1 when no death is possible (no unique feature, or only one feature)."""
    return 0.5 if (num_unique >= 1 and num_owned >= 2) else 1.0


def collapsed_log_joint(data: ARSequences, prior: MNIW, z: Sequence[np.ndarray], features: np.ndarray,
                        alpha: float, kappa: float, gamma: float, ibp_concentration: float) -> float:
    """``log p(y, z, F | alpha, kappa, gamma, c)`` (nats, the modelled data's units) of any state sequences
    ``z`` (per sequence ``(T_i - r,)`` feature ids) with ``(N, K)`` bool ``features`` (each sequence's ``z``
    within its row), every feature's ``(A, Sigma)`` and every sequence's transition rows integrated out:
    see :meth:`BPARHMMChain.log_joint`. Lets a segmentation from elsewhere be scored under this model."""
    stats = stats_by_label(data.targets, data.regressors, np.concatenate(z), features.shape[1])
    fit = sum(prior.log_marginal_likelihood(st) for st in stats if st.count > 0)
    states = sum(log_transition_marginal(zi, np.flatnonzero(features[i]), alpha, kappa) for i, zi in enumerate(z))
    return float(fit + states + log_ibp_prior(features, gamma, ibp_concentration))


class BPARHMMChain:
    """State and moves of one BP-AR-HMM Markov chain.

    State: ``features`` ``(N, K)`` bool; ``emissions`` (``K`` VAR parameter pairs); ``eta``
    ``(N, K, K)`` unnormalised transition weights (entries outside ``f_i`` are prior draws, the
    Gamma representation of Fox's sampler); ``z`` per sequence ``(T_i - r,)`` feature ids;
    hyperparameters ``alpha``, ``kappa``, ``gamma``, ``c`` and the noise prior's ``sigma_scale`` and
    ``sigma_shrinkage`` (``prior.scale = sigma_scale * unit scale``, the unit scale the given prior's at
    ``sigma_scale = 1`` with its off-diagonals scaled by ``1 - sigma_shrinkage``). ``log_lik`` ``(T_total, K)`` caches
    the emission log-likelihoods under the current parameters.

    ``emissions`` may be replaced (tests use a flat likelihood to check that the feature moves leave
    the IBP prior invariant).
    """

    def __init__(self, rng: np.random.Generator, data: ARSequences, prior: MNIW, settings: BPARHMM.Settings, emissions: ARGaussianEmissions | None = None) -> None:
        self.rng = rng
        self.data = data
        self.prior = prior
        self.settings = settings
        self.emissions = emissions if emissions is not None else ARGaussianEmissions(prior, data.targets, data.regressors)
        self.alpha = float(settings.alpha)
        self.kappa = float(settings.kappa)
        self.gamma = float(settings.gamma)
        self.c = float(settings.ibp_concentration)
        self.sigma_scale = float(settings.sigma_scale)
        self.sigma_shrinkage = 0.0
        self._unshrunk_noise_scale = prior.scale / self.sigma_scale  # the IW scale at sigma_scale = 1, sigma_shrinkage = 0
        self._unit_noise_scale = self._unshrunk_noise_scale  # the IW scale at sigma_scale = 1
        # a diagonal scale (e.g. diagonal_sigma_scale) has nothing to shrink: lambda would only wander over its flat prior
        self._shrinkable = bool(np.count_nonzero(self._unshrunk_noise_scale - np.diag(np.diag(self._unshrunk_noise_scale))))
        self.trace: dict[str, list[float]] = {name: [] for name in ("alpha", "kappa", "gamma", "ibp_concentration", "sigma_scale", "sigma_shrinkage", "num_features")}
        self.moves = {"flips_proposed": 0, "flips_accepted": 0, "births_proposed": 0, "births_accepted": 0, "deaths_proposed": 0, "deaths_accepted": 0,
                      "z_births_proposed": 0, "z_births_accepted": 0, "z_deaths_proposed": 0, "z_deaths_accepted": 0}
        self.split_merge = SplitMerge(self, settings.split_merge_selection) if settings.split_merge else None
        self.iteration = 0  # sweeps done; drives the annealing schedule
        self.inverse_temperature = self._inverse_temperature(0)
        self._initialise()

    # ------------------------------------------------------------------------ initial state

    def _initialise(self) -> None:
        if self.settings.init_shared_features > 0:
            self._initialise_shared()
        else:
            self._initialise_blocks()

    def _initialise_shared(self) -> None:
        """``init_shared_features`` features, each drawn from the posterior of a random window of the data,
        offered to every sequence; ``z`` by FFBS; each sequence keeps the features its ``z`` uses."""
        n_seq, k = self.data.num_sequences, self.settings.init_shared_features
        for _ in range(k):
            i = int(self.rng.integers(n_seq))
            steps = self.data.num_steps(i)
            length = min(self.settings.init_window, steps)
            start = int(self.data.offsets[i]) + int(self.rng.integers(0, steps - length + 1))
            self.emissions.insert(*self._window_posterior(slice(start, start + length)).sample(self.rng))
        self.log_lik = self.emissions.log_likelihoods()
        self.features = np.ones((n_seq, k), dtype=bool)
        self.z = [np.zeros(self.data.num_steps(i), dtype=np.int64) for i in range(n_seq)]
        self.eta = self._prior_eta((n_seq, k, k))
        self.sample_state_sequences()
        used = np.zeros((n_seq, k), dtype=bool)
        for i, z in enumerate(self.z):
            used[i, np.unique(z)] = True
        keep = np.flatnonzero(used.any(axis=0))
        remap = np.full(k, -1)
        remap[keep] = np.arange(keep.size)
        self.z = [remap[z] for z in self.z]
        self.features = used[:, keep]
        self.emissions.resample(np.concatenate(self.z), keep.size, self.rng)
        self.log_lik = self.emissions.log_likelihoods()
        self.sample_transition_weights()

    def _initialise_blocks(self) -> None:
        """Each sequence cut into ``init_blocks`` equal blocks, each block its own unique feature."""
        n_seq, blocks = self.data.num_sequences, self.settings.init_blocks
        if blocks < 1:
            raise ConfigError(f"init_blocks must be >= 1, got {blocks}")
        self.z = []
        for i in range(n_seq):
            steps = self.data.num_steps(i)
            per_block = min(blocks, steps)
            self.z.append(i * blocks + (np.arange(steps) * per_block) // steps)
        num_features = n_seq * blocks
        used = np.zeros(num_features, dtype=bool)
        used[np.concatenate(self.z)] = True
        keep = np.flatnonzero(used)  # a sequence shorter than init_blocks leaves some blocks empty
        remap = np.full(num_features, -1)
        remap[keep] = np.arange(keep.size)
        self.z = [remap[z] for z in self.z]
        self.features = np.zeros((n_seq, keep.size), dtype=bool)
        for i, z in enumerate(self.z):
            self.features[i, np.unique(z)] = True
        self.emissions.resample(np.concatenate(self.z), keep.size, self.rng)
        self.log_lik = self.emissions.log_likelihoods()
        self.sample_transition_weights()

    # --------------------------------------------------------------------------------- helpers

    @property
    def num_features(self) -> int:
        return int(self.features.shape[1])

    def _transition_matrix(self, i: int, states: np.ndarray) -> np.ndarray:
        return restricted_transition_matrix(self.eta[i], states)

    def _sequence_log_marginal(self, i: int, states: np.ndarray, log_lik: np.ndarray | None = None, eta: np.ndarray | None = None) -> float:
        """``log p(y_i | f_i = states, eta_i, theta)`` with ``z_i`` summed out."""
        log_lik = self.log_lik[self.data.rows(i)] if log_lik is None else log_lik
        return forward_log_marginal_from_weights(log_lik, states, self.eta[i] if eta is None else eta)

    def _prior_eta(self, shape: tuple[int, ...]) -> np.ndarray:
        """Draws from the prior ``Gamma(alpha + kappa d_jk, 1)``; ``shape`` ends in ``(K, K)``."""
        conc = np.full(shape, self.alpha) + self.kappa * np.eye(shape[-1])
        return np.maximum(self.rng.gamma(conc), _TINY)

    def log_likelihood(self) -> float:
        """``sum_i log p(y_i | f_i, eta_i, theta)`` under the current state (nats)."""
        return float(sum(self._sequence_log_marginal(i, np.flatnonzero(self.features[i])) for i in range(self.data.num_sequences)))

    def log_joint(self) -> float:
        """``log p(y, z, F | alpha, kappa, gamma, c)`` of the current state (nats), every feature's ``(A, Sigma)``
        and every sequence's transition rows integrated out (Hughes' ``calcJointLogPr_BPHMMState``): the MNIW
        marginal of each feature's steps, ``log p(z_i | f_i)`` (sticky Dirichlet-multinomial, uniform first
        state) of each sequence and the IBP's ``log P([F])``. Unlike :meth:`log_likelihood`, whose sampled
        parameters fit better the more features there are, it pays for every feature and every switch."""
        return collapsed_log_joint(self.data, self.prior, self.z, self.features, self.alpha, self.kappa, self.gamma, self.c)

    # ---------------------------------------------------------------------------------- sweep

    def _inverse_temperature(self, iteration: int) -> float:
        """Hughes' linear schedule (``doAnneal = 'Lin'``): 0 before ``anneal_start``, 1 from ``anneal_end`` on."""
        s = self.settings
        if s.anneal == "none" or iteration >= s.anneal_end:
            return 1.0
        if iteration < s.anneal_start:
            return 0.0
        return (iteration - s.anneal_start) / (s.anneal_end - s.anneal_start)

    def sweep(self) -> None:
        """One MCMC iteration in Fox's order; the optional split-merge trials (on ``(F, z)`` with
        ``eta`` and ``theta`` integrated out) come right after ``z``, so the Gibbs draws of ``eta`` and
        ``theta`` that follow are their conditionals given the moved ``(F, z)``. With annealing on,
        the split-merge Hastings terms are tempered by ``inverse_temperature`` (valid MCMC once it is 1)."""
        self.inverse_temperature = self._inverse_temperature(self.iteration)
        self.iteration += 1
        self.sample_features()
        self.sample_state_sequences()
        if self.split_merge is not None:
            for _ in range(self.settings.split_merge_trials):
                self.split_merge.trial()
        if self.settings.unique_z_moves:  # Hughes: ceil(N/2) random sequences per sweep
            n_seq = self.data.num_sequences
            for i in self.rng.choice(n_seq, size=(n_seq + 1) // 2, replace=False):
                self.sample_unique_feature_with_z(int(i))
        self.sample_transition_weights()
        self.sample_emission_parameters()
        self.sample_hyperparameters()

    # ----------------------------------------------------------------------- 1. features

    def sample_features(self) -> None:
        """For each sequence in random order: MH flips of its shared features, then one birth/death."""
        for i in self.rng.permutation(self.data.num_sequences):
            log_marginal = self._sample_shared_features(int(i))
            self._sample_unique_feature(int(i), log_marginal)

    def _sample_shared_features(self, i: int) -> float:
        """MH on ``f_ik`` for every feature another sequence also has; prior ``P(f_ik = 1) = m_-ik / (N + c - 1)``.

        All flips of the sequence run in one compiled call (:func:`shared_feature_flips`) with the
        visiting order and the uniforms drawn here from the chain's generator. Returns
        ``log p(y_i | f_i, eta_i, theta)`` of the final ``f_i``.
        """
        owned = self.features[i].copy()
        others = (self.features.sum(axis=0) - owned).astype(np.int64)
        log_lik = np.ascontiguousarray(self.log_lik[self.data.rows(i)])
        emit, peaks = scaled_emissions(log_lik)
        order = self.rng.permutation(self.num_features).astype(np.int64)
        log_uniforms = np.log(self.rng.random(self.num_features))
        log_marginal, proposed, accepted = shared_feature_flips(
            emit, peaks, log_lik, self.eta[i], owned, others, self.data.num_sequences, self.c, order, log_uniforms,
        )
        self.moves["flips_proposed"] += proposed
        self.moves["flips_accepted"] += accepted
        self.features[i] = owned
        return float(log_marginal)

    def _birth_window(self, i: int) -> slice | None:
        """Rows of a random window of sequence ``i`` for the data-driven proposal (Hughes): length ``L ~ U{min..max}``."""
        if self.settings.birth_proposal == "prior":
            return None
        steps = self.data.num_steps(i)
        low, high = self.settings.birth_window_min, self.settings.birth_window_max
        low, high = min(low, steps), min(high, steps)
        length = int(self.rng.integers(low, high + 1))
        start = int(self.data.offsets[i]) + int(self.rng.integers(0, steps - length + 1))
        return slice(start, start + length)

    def _window_posterior(self, window: slice) -> MNIW:
        return self.prior.posterior(ARStats.from_data(self.emissions.targets[window], self.emissions.regressors[window]))

    def _log_prior_over_proposal(self, a: np.ndarray, sigma: np.ndarray, window_posterior: MNIW | None) -> float:
        """``log p0(theta) - log q(theta)`` with ``q = w p0 + (1 - w) p(theta | window)``; 0 for prior proposals."""
        if window_posterior is None:
            return 0.0
        w = self.settings.birth_prior_weight
        log_p0 = self.prior.log_density(a, sigma)
        log_post = window_posterior.log_density(a, sigma)
        log_q = np.logaddexp(np.log(w) + log_p0, np.log1p(-w) + log_post) if w > 0 else log_post
        return float(log_p0 - log_q)

    def _propose_theta(self, window_posterior: MNIW | None) -> tuple[np.ndarray, np.ndarray]:
        if window_posterior is None or self.rng.random() < self.settings.birth_prior_weight:
            return self.prior.sample(self.rng)
        return window_posterior.sample(self.rng)

    def _unique_features(self, i: int) -> tuple[np.ndarray, np.ndarray, float]:
        """Sequence ``i``'s ``(K,)`` feature row, the ``(u,)`` indices of its unique features, and the
        Poisson rate ``gamma c / (c + N - 1)`` of unique features per sequence (birth/death and zDD)."""
        f = self.features[i]
        unique = np.flatnonzero(f & (self.features.sum(axis=0) == 1))
        return f, unique, self.gamma * self.c / (self.c + self.data.num_sequences - 1.0)

    def _sample_unique_feature(self, i: int, current: float | None = None) -> None:
        """Reversible-jump birth of a new feature or death of one of sequence ``i``'s unique features.

        The unique features of ``i`` are a Poisson process with rate ``lam = gamma c / (c + N - 1)``
        and marks ``theta ~ p0``; birth with probability 1/2 (1 if no death is possible), death
        uniform over unique features, never of the last feature. Birth acceptance ratio (Geyer &
        Moller 1994): ``p(y|new)/p(y|cur) * lam/(u+1) * p_death(new)/p_birth(cur) * p0(theta*)/q(theta*)``.
        """
        f, unique, lam = self._unique_features(i)
        num_unique, num_owned = unique.size, int(f.sum())

        window = self._birth_window(i)
        window_posterior = self._window_posterior(window) if window is not None else None
        rows = self.data.rows(i)
        states = np.flatnonzero(f)
        if current is None:  # else: the caller's log p(y_i | f_i, eta_i, theta) of the current state
            current = self._sequence_log_marginal(i, states)
        if self.rng.random() < p_birth(num_unique, num_owned):
            self.moves["births_proposed"] += 1
            a, sigma = self._propose_theta(window_posterior)
            k_new = self.num_features
            column = self.emissions.log_likelihood_column(a, sigma, rows)
            log_lik_i = np.concatenate([self.log_lik[rows], column[:, None]], axis=1)
            eta_i = np.empty((k_new + 1, k_new + 1))
            eta_i[:k_new, :k_new] = self.eta[i]
            # the new feature's row and column from the prior Gamma(alpha + kappa d_jk, 1)
            eta_i[k_new, :k_new] = self.rng.gamma(self.alpha, size=k_new)
            eta_i[:k_new, k_new] = self.rng.gamma(self.alpha, size=k_new)
            eta_i[k_new, k_new] = self.rng.gamma(self.alpha + self.kappa)
            np.maximum(eta_i, _TINY, out=eta_i)
            proposed = self._sequence_log_marginal(i, np.append(states, k_new), log_lik_i, eta_i)
            log_ratio = (
                proposed - current + log(lam) - log(num_unique + 1)
                + log(1.0 - p_birth(num_unique + 1, num_owned + 1))
                - log(p_birth(num_unique, num_owned))
                + self._log_prior_over_proposal(a, sigma, window_posterior)
            )
            if np.log(self.rng.random()) < log_ratio:
                self.moves["births_accepted"] += 1
                self._add_feature(i, a, sigma, eta_i)
        else:
            self.moves["deaths_proposed"] += 1
            k = int(self.rng.choice(unique))
            proposed = self._sequence_log_marginal(i, states[states != k])
            log_ratio = (
                proposed - current - log(lam) + log(num_unique)
                + log(p_birth(num_unique - 1, num_owned - 1))
                - log(1.0 - p_birth(num_unique, num_owned))
                - self._log_prior_over_proposal(self.emissions.a[k], self.emissions.sigma[k], window_posterior)
            )
            if np.log(self.rng.random()) < log_ratio:
                self.moves["deaths_accepted"] += 1
                self.remove_feature(k)

    # ------------------------------------------------ 1c. unique feature with z resampled (zDD)

    def _collapsed_feature_stats(self, z_i: np.ndarray, i: int, num_features: int) -> list[ARStats]:
        """Per-feature statistics of all the data with sequence ``i``'s labels replaced by ``(T_i,)`` ``z_i``."""
        z = np.concatenate([z_i if l == i else self.z[l] for l in range(self.data.num_sequences)])
        return stats_by_label(self.data.targets, self.data.regressors, z, num_features)

    def _z_proposal(self, i: int, states: np.ndarray, params: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
        """``(log_lik (T_i, K), trans (K, K))`` of the FFBS proposal over ``states`` (the features of the
        proposed ``f_i``): emissions at the point estimates ``params`` (one ``(A, Sigma)`` per state),
        transitions at the prior mean of the sticky rows (``alpha + kappa e_j``, normalised)."""
        rows = self.data.rows(i)
        log_lik = log_likelihood_matrix(self.data.targets[rows], self.data.regressors[rows], np.stack([p[0] for p in params]), np.stack([p[1] for p in params]))
        k = states.size
        trans = (self.alpha + self.kappa * np.eye(k)) / (k * self.alpha + self.kappa)
        return log_lik, trans

    @staticmethod
    def _log_path_probability(log_lik: np.ndarray, trans: np.ndarray, local: np.ndarray) -> float:
        """``log q(z | y)`` of the ``(T,)`` path ``local`` (column indices) under FFBS of the HMM (uniform start)."""
        k = trans.shape[0]
        joint = -np.log(k) + log_lik[np.arange(local.size), local].sum() + np.log(trans[local[:-1], local[1:]]).sum()
        return float(joint - forward_log_marginal(log_lik, np.arange(k), trans, np.full(k, 1.0 / k)))

    def sample_unique_feature_with_z(self, i: int) -> None:
        """Hughes' zDD move (``sampleSingleFeat_UniqueRJStateSeq.m``): reversible-jump birth or death of a
        unique feature of sequence ``i`` that also redraws ``z_i``, on ``(F, z)`` with ``theta`` and ``eta``
        integrated out (so it must be followed by the draws of ``eta`` and ``theta``, as in :meth:`sweep`).

        Proposal: birth/death choice and the unique-feature prior as in :meth:`_sample_unique_feature`;
        the born feature's point estimate is the posterior mean given a random window of sequence ``i``
        (the window, drawn independently of the state, serves both directions); ``z_i'`` by FFBS under the
        posterior means of the kept features given the current data and the prior-mean transitions. The
        reverse move's FFBS (posterior means given the proposed state) scores the current ``z_i``.
        The Hastings term is tempered like split-merge's when annealing.
        """
        f, unique, lam = self._unique_features(i)
        num_unique, num_owned = unique.size, int(f.sum())

        owned = np.flatnonzero(f)
        k_all = self.num_features
        window = self._birth_window(i)
        born = self._window_posterior(window) if window is not None else self.prior
        born_mean = posterior_mean(born, ARStats.empty(*self.prior.dims))  # the window posterior's (or the prior's) mean
        stats_now = self._collapsed_feature_stats(self.z[i], i, k_all)

        def means(stats: list[ARStats], ids: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
            return [posterior_mean(self.prior, stats[k]) if k < len(stats) else born_mean for k in ids]

        birth = self.rng.random() < p_birth(num_unique, num_owned)
        if birth:
            self.moves["z_births_proposed"] += 1
            new_owned = np.append(owned, k_all)  # the born feature gets id K
            ll_fwd, tr_fwd = self._z_proposal(i, new_owned, means(stats_now, new_owned))
            z_new, _ = sample_state_sequence(self.rng, ll_fwd, np.arange(new_owned.size), tr_fwd, np.full(new_owned.size, 1.0 / new_owned.size))
            log_q_fwd = self._log_path_probability(ll_fwd, tr_fwd, z_new) + log(p_birth(num_unique, num_owned))
            z_new = new_owned[z_new]
            stats_new = self._collapsed_feature_stats(z_new, i, k_all + 1)
            ll_rev, tr_rev = self._z_proposal(i, owned, means(stats_new, owned))
            log_q_rev = self._log_path_probability(ll_rev, tr_rev, np.searchsorted(owned, self.z[i])) + log(1.0 - p_birth(num_unique + 1, num_owned + 1))
            log_prior = log(lam) - log(num_unique + 1)
            touched = new_owned
        else:
            self.moves["z_deaths_proposed"] += 1
            k = int(self.rng.choice(unique))
            new_owned = owned[owned != k]
            ll_fwd, tr_fwd = self._z_proposal(i, new_owned, means(stats_now, new_owned))
            z_new, _ = sample_state_sequence(self.rng, ll_fwd, np.arange(new_owned.size), tr_fwd, np.full(new_owned.size, 1.0 / new_owned.size))
            log_q_fwd = self._log_path_probability(ll_fwd, tr_fwd, z_new) + log(1.0 - p_birth(num_unique, num_owned))
            z_new = new_owned[z_new]
            stats_new = self._collapsed_feature_stats(z_new, i, k_all)
            # the reverse birth re-creates k from the window: its point estimate is the window's, the others' from the proposed state
            reverse_means = [born_mean if kk == k else posterior_mean(self.prior, stats_new[kk]) for kk in owned]
            ll_rev, tr_rev = self._z_proposal(i, owned, reverse_means)
            log_q_rev = self._log_path_probability(ll_rev, tr_rev, np.searchsorted(owned, self.z[i])) + log(p_birth(num_unique - 1, num_owned - 1))
            log_prior = -log(lam) + log(num_unique)
            touched = owned
        data_new = sum(self.collapsed_log_marginal(stats_new[kk]) for kk in touched if stats_new[kk].count > 0)
        data_now = sum(self.collapsed_log_marginal(stats_now[kk]) for kk in touched if kk < k_all and stats_now[kk].count > 0)
        log_target = (data_new - data_now + log_prior
                      + log_transition_marginal(z_new, np.sort(new_owned), self.alpha, self.kappa)
                      - log_transition_marginal(self.z[i], owned, self.alpha, self.kappa))
        log_hastings = log_q_rev - log_q_fwd
        log_ratio = log_target + (self.inverse_temperature * log_hastings if np.isfinite(log_hastings) else log_hastings)
        if np.log(self.rng.random()) < log_ratio:
            if birth:
                self.moves["z_births_accepted"] += 1
                self.append_empty_feature()
                self.features[i, k_all] = True
                self.z[i] = z_new
            else:
                self.moves["z_deaths_accepted"] += 1
                self.features[i, k] = False
                self.z[i] = z_new
                self.remove_feature(k)

    def _add_feature(self, i: int, a: np.ndarray, sigma: np.ndarray, eta_i: np.ndarray) -> None:
        """Append feature ``K`` owned by sequence ``i`` only; other sequences get prior transition weights for it."""
        k_new = self.num_features
        self.features = np.concatenate([self.features, np.zeros((self.data.num_sequences, 1), dtype=bool)], axis=1)
        self.features[i, k_new] = True
        self.emissions.insert(a, sigma)
        eta = self._prior_eta((self.data.num_sequences, k_new + 1, k_new + 1))
        eta[:, :k_new, :k_new] = self.eta
        eta[i] = eta_i
        self.eta = eta
        self.log_lik = np.concatenate([self.log_lik, self.emissions.log_likelihood_column(a, sigma)[:, None]], axis=1)

    def remove_feature(self, k: int) -> None:
        """Delete feature ``k`` everywhere (no sequence owns it any more); later feature ids in ``z`` shift down by one."""
        self.z = [np.where(z > k, z - 1, z) for z in self.z]
        self.features = np.delete(self.features, k, axis=1)
        self.emissions.delete(k)
        self.eta = np.delete(np.delete(self.eta, k, axis=1), k, axis=2)
        self.log_lik = np.delete(self.log_lik, k, axis=1)

    def append_empty_feature(self) -> None:
        """Append a feature owned by nobody, with placeholder (prior mean) parameters and transition
        weights; used by split-merge, after which ``eta`` and ``theta`` are redrawn from their conditionals."""
        d = self.prior.dims[0]
        k = self.num_features
        self.features = np.concatenate([self.features, np.zeros((self.data.num_sequences, 1), dtype=bool)], axis=1)
        self.emissions.insert(self.prior.mean.copy(), self.prior.scale / (self.prior.dof - d - 1.0))
        eta = np.ones((self.data.num_sequences, k + 1, k + 1))
        eta[:, :k, :k] = self.eta
        self.eta = eta
        self.log_lik = np.concatenate([self.log_lik, np.zeros((self.log_lik.shape[0], 1))], axis=1)

    def collapsed_log_marginal(self, stats: ARStats) -> float:
        """``log p(Y | X)`` of the steps summarised by ``stats`` with one feature's ``(A, Sigma)`` integrated out (split-merge's data term)."""
        return self.prior.log_marginal_likelihood(stats)

    # --------------------------------------------------------------------- 2. state sequences

    def sample_state_sequences(self) -> None:
        """Blocked FFBS of each ``z_i`` over the features of sequence ``i``."""
        for i in range(self.data.num_sequences):
            states = np.flatnonzero(self.features[i])
            trans = self._transition_matrix(i, states)
            self.z[i], _ = sample_state_sequence(self.rng, self.log_lik[self.data.rows(i)], states, trans, np.full(states.size, 1.0 / states.size))

    # ------------------------------------------------------------------ 3. transition weights

    def sample_transition_weights(self) -> None:
        """Draw ``eta`` from its conditional given ``z`` and ``F``.

        Over the features of sequence ``i`` the rows ``pi_j = eta_j / sum`` are
        ``Dir(alpha + kappa e_j + n_j)``, but the row sums keep their *prior* law
        ``Gamma(K_i alpha + kappa)``: the likelihood of ``z`` depends on ``eta`` only through the
        normalised rows. Drawing ``Gamma(alpha + kappa d_jk + n_jk)`` for every slot (Fox's
        ``sample_dist.m``) would inflate the sums by the counts, so a feature that a flip switches on
        would get far too small transition weights. Slots outside ``f_i`` are prior draws.
        """
        k = self.num_features
        eta = self._prior_eta((self.data.num_sequences, k, k))
        for i, z in enumerate(self.z):
            states = np.flatnonzero(self.features[i])
            counts = transition_counts(np.searchsorted(states, z), states.size)
            rows = self.rng.gamma(self.alpha + self.kappa * np.eye(states.size) + counts)
            rows = np.maximum(rows, _TINY) / np.maximum(rows, _TINY).sum(axis=1, keepdims=True)
            sums = self.rng.gamma(states.size * self.alpha + self.kappa, size=states.size)
            eta[i][np.ix_(states, states)] = np.maximum(rows * sums[:, None], _TINY)
        self.eta = eta

    # ----------------------------------------------------------------- 4. emission parameters

    def sample_emission_parameters(self) -> None:
        """MNIW posterior draw of every feature's ``(A_k, Sigma_k)``; refresh the log-likelihood cache."""
        self.emissions.resample(np.concatenate(self.z), self.num_features, self.rng)
        self.log_lik = self.emissions.log_likelihoods()

    # -------------------------------------------------------------------- 5-6. hyperparameters

    def sample_hyperparameters(self) -> None:
        """IBP mass (Gibbs), optionally IBP concentration (MH), then (alpha, kappa) by MH given pi, then
        optionally the noise prior's ``sigma_scale`` and ``sigma_shrinkage`` (Gibbs given every feature's ``Sigma_k``)."""
        s = self.settings
        n_seq = self.data.num_sequences
        if s.sample_ibp_concentration:
            self.c = sample_ibp_concentration(self.rng, self.c, self.gamma, self.features, (s.ibp_concentration_prior_shape, s.ibp_concentration_prior_rate), 2.0, 10)
        if s.sample_ibp_mass:
            self.gamma = sample_ibp_mass(self.rng, self.num_features, n_seq, self.c, (s.gamma_prior_shape, s.gamma_prior_rate))
        if s.sample_transition_hyperparameters:
            owned = [np.flatnonzero(self.features[i]) for i in range(n_seq)]
            pis = [self._transition_matrix(i, st) for i, st in enumerate(owned)]
            stats = TransitionRowStats.from_matrices(pis)
            self.alpha, self.kappa = sample_transition_hyperparameters(
                self.rng, self.alpha, self.kappa, stats, (s.alpha_prior_shape, s.alpha_prior_rate), (s.kappa_prior_shape, s.kappa_prior_rate),
                s.alpha_proposal_variance, s.kappa_proposal_variance, s.hyperparameter_mh_iterations,
            )
            self._rescale_eta(owned, pis)
        if s.sample_sigma_scale:
            prior = (s.sigma_scale_prior_shape, s.sigma_scale_prior_shape / s.sigma_scale)  # mean: the configured sigma_scale
            self.set_sigma_scale(sample_noise_scale(self.rng, self.emissions.sigma, self._unit_noise_scale, self.prior.dof, prior))
        if s.sample_sigma_shrinkage and self._shrinkable:
            self.set_sigma_shrinkage(sample_noise_shrinkage(self.rng, self.emissions.sigma, self.sigma_scale * self._unshrunk_noise_scale, self.prior.dof))
        for name, value in (("alpha", self.alpha), ("kappa", self.kappa), ("gamma", self.gamma), ("ibp_concentration", self.c),
                            ("sigma_scale", self.sigma_scale), ("sigma_shrinkage", self.sigma_shrinkage), ("num_features", self.num_features)):
            self.trace[name].append(float(value))

    def set_sigma_scale(self, value: float) -> None:
        """Make the noise prior ``E[Sigma_k] = value * cov(first differences)``, for every move that uses it
        (births, split-merge, the emission draws); the cached log-likelihoods depend on theta only."""
        self.sigma_scale = float(value)
        self.prior = dataclasses.replace(self.prior, scale=self.sigma_scale * self._unit_noise_scale)
        self.emissions.prior = self.prior

    def set_sigma_shrinkage(self, value: float) -> None:
        """Scale the off-diagonals of the noise prior's unit scale (the given prior's) by ``1 - value``, for every move that uses it."""
        self.sigma_shrinkage = float(value)
        self._unit_noise_scale = shrink_to_diagonal(self._unshrunk_noise_scale, self.sigma_shrinkage)
        self.set_sigma_scale(self.sigma_scale)

    def _rescale_eta(self, owned: list[np.ndarray], pis: list[np.ndarray]) -> None:
        """Redraw ``eta`` given ``pi`` under the new (alpha, kappa): row sums ``~ Gamma(K_i alpha + kappa)``, other slots from the prior.

        (alpha, kappa) were sampled given the normalised rows only, so the row scales and the
        weights outside ``f_i`` must be redrawn from their conditional to keep the chain exact.
        """
        eta = self._prior_eta(self.eta.shape)
        for i, (states, pi) in enumerate(zip(owned, pis)):
            scales = self.rng.gamma(states.size * self.alpha + self.kappa, size=states.size)
            eta[i][np.ix_(states, states)] = np.maximum(pi * scales[:, None], _TINY)
        self.eta = eta

    # ----------------------------------------------------------------------------- outputs

    def labels(self) -> list[np.ndarray]:
        return [z.copy() for z in self.z]

    def summary(self) -> dict:
        return {
            "features": self.features.copy(),
            "trace": {k: np.array(v) for k, v in self.trace.items()},
            "moves": {**self.moves, **({f"{kind}s_{what}": getattr(self.split_merge, what)[kind] for kind in ("split", "merge") for what in ("proposed", "accepted")} if self.split_merge else {})},
            "alpha": self.alpha,
            "kappa": self.kappa,
            "gamma": self.gamma,
            "ibp_concentration": self.c,
            "inverse_temperature": self.inverse_temperature,
        }


class BPARHMM(SegmenterBase):
    """Beta-process AR-HMM segmenter (``segmenter=bparhmm``); MCMC as in Fox et al. 2009/2014, with
    Hughes et al.'s data-driven births and split-merge.

    The defaults are ``conf/segmenter/bparhmm.yaml``'s (which adds only the app's ``n_jobs: 2``,
    ``progress: true``). The sampler's moves were chosen on the whiteboard demonstrations, the
    pipeline's own data (``tools/results/segmentation_whiteboard_selection.md``): 15 shared initial
    features (the 2-blocks-per-sequence start leaves unmerged per-sequence states: 14 labels for 8
    phases); split-merge on with 2 trials per sweep (Hughes: 5; on the whiteboard 2 and 5 scored the
    same, 0.395 vs 0.406 median Hamming over 3 seeds, at half the cost); Hughes' data-driven births and
    hyperpriors. The noise prior was then chosen on the segmentation panel
    (``tools/bench_segmentation_panel.py``: Mocap6, Hughes' sets, the whiteboard and two re-recordings,
    six MetaWorld tasks through the pipeline and raw; ``tools/results/segmentation_panel_screening.md``)
    as the screened setting whose worst set is best, with replay success on validation configurations
    as the constraint: ``E[Sigma] = 2 * cov(first differences)`` with the differences across sequence
    junctions (``sigma_scale = 2``, ``include_junction_differences``: Fox's and Niekum's scaling) and the
    full covariance (Niekum keeps its diagonal only, ``diagonal_sigma_scale``: at 4 seeds per set
    the diagonal's worst set was 1.50 times the best of ``arhmm`` and Niekum's preset, the full
    covariance's 1.30, the whiteboard sets 4 against 7-8 labels for 8 phases; on the whiteboard alone
    ``sigma_scale = 1`` had been best of {0.5, 1, 2, 4}). Last the chain rule, on the panel at the apps' 10
    chains and 4 seeds per set: ``chain_selection = "min_expected_hamming"`` (worst set 1.09 times the best
    other, at or below it on 14 of 18 sets; the likelihood rule 1.58, 9 of 18; validation replay 120 / 120 on
    the whiteboard and 314 / 320 on four MetaWorld tasks against the likelihood rule's 120 / 120 and
    312 / 320); then, from the same pool, ``chain_selection = "aligned_majority"`` (worst set 1.02, at or
    below the best other on 14 of 18 sets, the medoid 1.09 and 14 of 18; ``tools/results/pick_rules_panel.md``;
    validation replay 120 / 120 and 312 / 320, the medoid's 120 / 120 and 314 / 320). ``split_merge_selection``, ``anneal*`` and ``unique_z_moves`` are kept for the
    benchmarks (``tools/bench_mocap6.py --set``) and stay off: none gained there.

    Args:
        seed: root seed; chain ``c`` uses child ``c`` of ``numpy.random.SeedSequence(seed)``.
        num_chains: independent chains; one state sequence of theirs is returned (``chain_selection``).
        num_iterations: sweeps per chain.
        ar_order: VAR order ``r``; the first ``r`` steps of each sequence get the label of step ``r``.
        n_jobs: chains run in this many worker processes (:func:`lfud.workers.run_in_workers`; 1: in-process).
        progress: show a tqdm bar per chain.
        alpha, kappa, gamma, ibp_concentration: initial transition concentration, sticky weight,
            IBP mass and IBP concentration ``c``.
        alpha_prior_shape, alpha_prior_rate, kappa_prior_shape, kappa_prior_rate, gamma_prior_shape,
            gamma_prior_rate, ibp_concentration_prior_shape, ibp_concentration_prior_rate: Gamma
            hyperpriors (shape, rate).
        alpha_proposal_variance, kappa_proposal_variance: variances of the Gamma random-walk MH proposals.
        hyperparameter_mh_iterations: MH rounds for (kappa, alpha) per sweep.
        sample_transition_hyperparameters, sample_ibp_mass, sample_ibp_concentration: which
            hyperparameters are resampled (the rest stay at their initial values).
        sigma_scale: ``E[Sigma_k] = sigma_scale * cov(first differences)`` under the prior.
        sample_sigma_scale: treat ``sigma_scale`` as unknown, with a Gamma prior of mean ``sigma_scale``
            and shape ``sigma_scale_prior_shape``, and Gibbs-sample it every sweep given the features'
            noise covariances (:func:`~lfud.plugins.segmenters.hyperparameters.sample_noise_scale`), so
            that the data set the noise prior's scale. Its trace is in ``hyperparameter_traces``.
            Off by default: the data choose a far smaller scale (whiteboard: about 1e-5), and the
            segmentations are finer (better on the whiteboard sets, far worse on the short
            MetaWorld demonstrations; ``tools/results/segmentation_panel_screening.md``).
        sigma_scale_prior_shape: that Gamma prior's shape (1: exponential).
        sample_sigma_shrinkage: treat the shrinkage of that covariance's off-diagonals towards its diagonal as
            unknown: ``E[Sigma_k]``'s off-diagonals (those ``sigma_shrinkage`` gives) scaled by ``1 - lambda``,
            ``lambda`` uniform on ``0, 0.05, ..., 1``, starting at 0, and Gibbs-sampled every sweep given the
            features' noise covariances (:func:`~lfud.plugins.segmenters.hyperparameters.sample_noise_shrinkage`), so
            that the states' own covariances, not the pooled differences', say how correlated the prior's noise is.
            Its trace is ``hyperparameter_traces["sigma_shrinkage"]``. Off by default. With ``diagonal_sigma_scale`` there is
            nothing to shrink: lambda is not drawn and stays 0.
        standardize: model each dimension centred and divided by the standard deviation of its
            first differences (the scale the noise prior uses, Fox's and Niekum's preprocessing), so
            that the labels do not depend on the data's units (:func:`~lfud.plugins.segmenters.chains.standardize_sequences`).
            Off, ``precision_scale`` is in the data's units: on data of tiny scale (e.g. 1e-6) it
            pulls every ``A_k`` to 0 and the states merge. Dimensions that never move in any
            sequence are dropped with a warning either way.
        diagonal_sigma_scale: zero the off-diagonals of that covariance (Niekum).
        sigma_shrinkage: ``"none"`` or ``"ledoit_wolf"``: scale its off-diagonals by ``1 - lambda``, Ledoit and
            Wolf's estimate from the same differences of the best shrinkage towards the diagonal (few or weakly
            correlated differences: near the diagonal; many, strongly correlated ones: near the full covariance;
            :func:`~lfud.plugins.segmenters.ar_emissions.ledoit_wolf_shrinkage`). Ignored with ``diagonal_sigma_scale``.
        precision_scale: column precision ``K = precision_scale * I`` of the matrix-normal prior on
            ``A_k``, in standardised units (in the data's when ``standardize`` is off).
        dof_offset: inverse-Wishart degrees of freedom ``d + dof_offset``.
        include_junction_differences: count the jumps between concatenated sequences as first
            differences, in the standardisation's scale and the noise prior's (Fox's and Niekum's code).
            The jumps from one demonstration's end to the next one's start broaden the noise prior in
            proportion to how much the demonstrations' start and end points differ, which keeps the
            fine, configuration-specific dynamics of each demonstration from taking states of their
            own: on the segmentation panel it alone lowered the worst set's ratio to the best of
            ``arhmm`` and Niekum's preset from 2.32 to 1.76 (raw MetaWorld at 80 Hz: 13-20 labels for
            4-6 phases without it), and 1.41 with ``sigma_scale = 2`` diagonal. The scale then depends
            on the order of the sequences (which pairs are adjacent). False: differences within
            sequences only (the default before the panel).
        junction_pairs: which jumps count: ``"adjacent"``, the ``N - 1`` of the sequences concatenated
            in the given order (Niekum's code), or ``"all"``, every end-to-start jump between two
            sequences weighted ``1 / N`` (the average over all orders, so the order does not matter;
            :func:`~lfud.plugins.segmenters.ar_emissions.first_difference_covariance`).
        difference_ddof: 0 or 1, the ddof of that covariance.
        affine: add an intercept to every state's VAR, ``y_t = A_k [x_t; 1] + e_t`` (the last
            column of ``A_k`` is the state's drift; Fox and Niekum use the purely linear model).
        init_blocks: each sequence starts cut into this many equal blocks, each its own feature
            (Fox, Niekum, Hughes), unless ``init_shared_features`` > 0.
        init_shared_features: if > 0, start instead from this many features drawn from the
            posteriors of random windows (``init_window`` steps) of the data, offered to every
            sequence; the initial ``z`` is sampled by FFBS and each sequence keeps the features it uses.
        init_window: window length of that initialisation.
        birth_proposal: ``"data_driven"`` (Hughes: theta* from the posterior of a random window of
            the sequence, mixed with the prior) or ``"prior"`` (Fox).
        birth_window_min, birth_window_max: window length range of the data-driven proposal (steps).
        birth_prior_weight: weight of the prior in the data-driven proposal mixture.
        split_merge: add Hughes et al.'s (2012) sequential-allocation split-merge move
            (:mod:`lfud.plugins.segmenters.split_merge`) after the ``z`` step of every sweep.
        split_merge_trials: split-merge proposals per sweep.
        split_merge_selection: how split-merge picks the second anchor's feature: ``"uniform"`` or
            ``"split_bias_marglik"`` (Hughes' ``'splitBias+margLik'``: a split of the first anchor's
            feature with probability ~2/3 when both anchors own it, else a merge partner in proportion
            to the marginal-likelihood ratio of merged vs separate features; see ``split_merge``).
        anneal: ``"none"`` or ``"linear"`` (Hughes' ``doAnneal = 'Lin'``): the split-merge Hastings term
            is multiplied by an inverse temperature that is 0 before sweep ``anneal_start`` and rises
            linearly to 1 at sweep ``anneal_end``. Until then the chain is **not** a valid MCMC for the
            posterior (it greedily accepts merges/splits that raise the joint), so ``anneal_end`` must be
            well below ``num_iterations``; it must be smaller, or a ValueError is raised.
        anneal_start, anneal_end: the schedule's sweeps (``0 <= anneal_start < anneal_end``).
        unique_z_moves: add Hughes' zDD move (``doSampleUniqueZ``): after split-merge, on ceil(N/2)
            random sequences, a birth/death of a unique feature that also redraws the sequence's ``z``
            (data-driven point estimate of the born feature, ``theta`` and ``eta`` integrated out).

        chain_selection: how one state sequence is picked from the chains (:func:`~lfud.plugins.segmenters.chains.select_chain`):
            ``"log_likelihood"`` (the final state of the chain with the highest final log-likelihood;
            Fox, Niekum), ``"log_joint"`` (the final state of the chain with the highest collapsed joint
            log-probability ``log p(y, z, F)``, :meth:`BPARHMMChain.log_joint`; Hughes' ``logPr.all``) or
            ``"min_expected_hamming"`` (Hughes: of the samples kept after
            ``selection_burn_in`` (a fraction of ``num_iterations``), ``selection_samples_per_chain``
            per chain, the one with the smallest mean Hamming distance to all the others: the
            minimum-risk estimate under Hamming loss, which uses no label, only the chains' agreement)
            or ``"aligned_majority"`` (the default: the per-step majority of the same samples, each matched to that
            medoid's labels: :func:`~lfud.plugins.segmenters.chains.aligned_majority`; not one chain's
            state, so ``log_likelihood`` is the medoid's and ``feature_matrix`` the labels' use).

    ``segment`` returns a :class:`Segmentation` whose ``log_likelihood`` is the chosen sample's
    ``sum_i log p(y_i | f_i, pi_i, theta)``, a density of the data in its own units (of the kept
    dimensions: the standardised data's plus the log-Jacobian), and whose ``diagnostics`` hold:

    * ``log_likelihood_traces``: ``(num_chains, num_iterations)`` per-sweep log-likelihoods;
    * ``final_log_likelihoods``: ``(num_chains,)``; ``chain_selection``: the rule that picked;
      ``chosen_chain``, ``chosen_sweep`` (0-based): int;
    * ``final_log_joints``: ``(num_chains,)`` each chain's collapsed joint log-probability after its last
      sweep (:meth:`BPARHMMChain.log_joint`, in the data's units like the log-likelihoods);
    * ``chain_final_labels``: per chain, per sequence ``(T_i,)`` labels of its final state (the
      sampler's own feature ids, not the output labels);
    * ``expected_hamming``: ``(num_chains * kept,)`` mean Hamming distance of each kept sample to the
      others (chain-major), or None under ``"log_likelihood"`` and ``"log_joint"``;
    * ``medoid_labels``: per sequence ``(T_i,)`` the kept sample with the smallest expected Hamming distance
      (the sampler's own feature ids; the labels under ``"min_expected_hamming"``, the majority's start
      under ``"aligned_majority"``), or None under the final-state rules;
    * ``feature_matrix``: ``(num_sequences, num_labels)`` bool, the chosen chain's F restricted to the
      features that label some step, column ``k`` = output label ``k`` (for a sample before the last
      sweep, whose F is not kept, and for a majority: which labels each sequence uses);
    * ``num_features``: features in the chosen chain's F (may exceed ``num_labels``: owned but unused;
      None for a sample before the last sweep; for a majority, its medoid's chain and sweep);
    * ``hyperparameter_traces``: dict name -> ``(num_chains, num_iterations)`` for ``alpha``,
      ``kappa``, ``gamma``, ``ibp_concentration``, ``sigma_scale``, ``sigma_shrinkage``, ``num_features``;
    * ``move_counts``: per chain, proposed/accepted flips, births, deaths, zDD births/deaths (and splits, merges);
    * ``iterations_per_second``: ``(num_chains,)`` sweeps per second per chain; ``wall_seconds``: total;
    * ``standardization``: the :class:`~lfud.plugins.segmenters.chains.Standardization` applied (kept
      dimensions, their mean and scale in data units).
    """

    def __init__(
        self,
        seed: int = 0,
        num_chains: int = 10,
        num_iterations: int = 1000,
        ar_order: int = 1,
        n_jobs: int = 1,
        progress: bool = False,
        alpha: float = 1.0,
        kappa: float = 25.0,
        gamma: float = 5.0,
        ibp_concentration: float = 1.0,
        alpha_prior_shape: float = 0.01,
        alpha_prior_rate: float = 0.01,
        kappa_prior_shape: float = 0.01,
        kappa_prior_rate: float = 0.01,
        gamma_prior_shape: float = 0.01,
        gamma_prior_rate: float = 0.01,
        ibp_concentration_prior_shape: float = 0.01,
        ibp_concentration_prior_rate: float = 0.01,
        alpha_proposal_variance: float = 2.0,
        kappa_proposal_variance: float = 10.0,
        hyperparameter_mh_iterations: int = 20,
        sample_transition_hyperparameters: bool = True,
        sample_ibp_mass: bool = True,
        sample_ibp_concentration: bool = False,
        sigma_scale: float = 2.0,
        sample_sigma_scale: bool = False,
        sigma_scale_prior_shape: float = 1.0,
        sample_sigma_shrinkage: bool = False,
        standardize: bool = True,
        diagonal_sigma_scale: bool = False,
        sigma_shrinkage: str = "none",
        precision_scale: float = 0.5,
        dof_offset: float = 2.0,
        include_junction_differences: bool = True,
        junction_pairs: str = "adjacent",
        difference_ddof: int = 0,
        init_blocks: int = 2,
        init_shared_features: int = 15,
        init_window: int = 30,
        affine: bool = False,
        birth_proposal: str = "data_driven",
        birth_window_min: int = 15,
        birth_window_max: int = 100,
        birth_prior_weight: float = 0.5,
        split_merge: bool = True,
        split_merge_trials: int = 2,
        split_merge_selection: str = "uniform",
        anneal: str = "none",
        anneal_start: int = 50,
        anneal_end: int = 500,
        unique_z_moves: bool = False,
        chain_selection: str = "aligned_majority",
        selection_burn_in: float = 0.5,
        selection_samples_per_chain: int = 10,
    ) -> None:
        self._store(locals())

    #: option -> rule (:meth:`~lfud.plugins.segmenters.base.SegmenterBase.check_params`), beside the shared ones
    constraints = {
        **SegmenterBase.constraints,
        "birth_proposal": (lambda v: v in ("data_driven", "prior"), "must be 'data_driven' or 'prior'"),
        "split_merge_trials": (lambda v: v >= 0, "must be >= 0"),
        "split_merge_selection": (lambda v: v in SELECTIONS, f"must be one of {SELECTIONS}"),
        "anneal": (lambda v: v in ("none", "linear"), "must be 'none' or 'linear'"),
        "birth_prior_weight": (lambda v: 0.0 <= v < 1.0, "must be in [0, 1)"),
        **{name: (lambda v: is_number(v) and v > 0, "must be a number > 0") for name in ("alpha", "kappa", "gamma", "ibp_concentration", "sigma_scale_prior_shape")},
    }

    def _check_together(self) -> None:
        if not 1 <= self.birth_window_min <= self.birth_window_max:
            raise ConfigError(f"need 1 <= birth_window_min <= birth_window_max, got {self.birth_window_min}, {self.birth_window_max}")
        if self.anneal != "none":
            if not 0 <= self.anneal_start < self.anneal_end:
                raise ConfigError(f"need 0 <= anneal_start < anneal_end, got {self.anneal_start}, {self.anneal_end}")
            if self.anneal_end >= self.num_iterations:
                raise ConfigError(f"anneal_end ({self.anneal_end}) must be below num_iterations ({self.num_iterations}): "
                                 "annealed split-merge is not a valid MCMC until the inverse temperature reaches 1")

    def segment(self, sequences: Sequence[np.ndarray]) -> Segmentation:
        """Segment ``(T_i, D)`` sequences into labels shared across sequences (see class docstring)."""
        settings = self.settings()  # checked
        standardization, data, prior = model_inputs(sequences, settings)
        # log-likelihoods of the data in its own units (the standardised data's plus the Jacobian)
        to_data_units = standardization.log_jacobian(data.targets.shape[0])
        keep = kept_sweeps(self.chain_selection, self.num_iterations, self.selection_burn_in, self.selection_samples_per_chain)
        start = time.perf_counter()
        results = run_chains(BPARHMMChain, {"data": data, "prior": prior, "settings": settings}, self.seed, self.num_chains, self.num_iterations, self.n_jobs, self.progress, keep)
        choice = select_chain(results, self.chain_selection)
        wall = time.perf_counter() - start
        labels, originals = compact_labels(labels_for_all_steps(data, choice.labels))
        best = results[choice.chain]
        # the chosen chain's F is kept only after its last sweep, and describes the labels only when they are that state
        final = choice.sweep == self.num_iterations - 1
        labels_are_final_state = final and not choice.consensus
        trace_names = best.extras["trace"].keys()
        segmentation = Segmentation(
            labels=labels,
            log_likelihood=choice.log_likelihood + to_data_units,
            diagnostics={
                "log_likelihood_traces": np.stack([r.log_likelihood_trace for r in results]) + to_data_units,
                "final_log_likelihoods": np.array([r.final_log_likelihood for r in results]) + to_data_units,
                "final_log_joints": np.array([r.final_log_joint for r in results]) + to_data_units,
                "standardization": standardization,
                "chain_final_labels": [labels_for_all_steps(data, r.labels) for r in results],
                "chain_selection": self.chain_selection,
                "chosen_chain": choice.chain,
                "chosen_sweep": choice.sweep,
                "expected_hamming": choice.expected_hamming,
                "medoid_labels": None if choice.medoid_labels is None else labels_for_all_steps(data, choice.medoid_labels),
                "num_features": int(best.extras["features"].shape[1]) if final else None,
                "hyperparameter_traces": {n: np.stack([r.extras["trace"][n] for r in results]) for n in trace_names},
                "move_counts": [r.extras["moves"] for r in results],
                "iterations_per_second": np.array([self.num_iterations / r.seconds for r in results]),
                "wall_seconds": wall,
            },
        )
        # an earlier sweep's F was not kept, and a majority is no chain's state: its columns are known only through use
        segmentation.diagnostics["feature_matrix"] = best.extras["features"][:, originals] if labels_are_final_state else segmentation.usage_matrix()
        return segmentation
