"""Autoregressive HMM with a fixed number of states shared by all sequences (``segmenter=arhmm``).

Bayesian, sampled by Gibbs (not EM), with the same VAR(r) emissions and MNIW prior as the BP-AR-HMM
(:mod:`lfud.plugins.segmenters.ar_emissions`), so the two differ only in the prior over which states
each sequence uses: here every sequence may use all ``K`` states, through one transition matrix::

    pi_j ~ Dir(alpha + kappa e_j)   (sticky),   z_1 ~ uniform,   z_t ~ pi_{z_{t-1}}
    y_t = A_{z_t} x_t + e_t,  e_t ~ N(0, Sigma_{z_t}),  (A_k, Sigma_k) ~ MNIW

Sweep: z (blocked FFBS per sequence) -> pi (Dirichlet given all transition counts) -> theta (MNIW
posterior) -> optionally (alpha, kappa) by the same MH as the BP-AR-HMM.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np

from lfud.plugins.segmenters.ar_emissions import (
    MNIW,
    ARGaussianEmissions,
    ARStats,
    forward_log_marginal,
    log_sticky_rows_marginal,
    sample_state_sequence,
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
from lfud.plugins.segmenters.base import SegmenterBase
from lfud.plugins.segmenters.hyperparameters import (
    TransitionRowStats,
    sample_transition_hyperparameters,
)
from lfud.segmentation import Segmentation

_TINY = np.finfo(np.float64).tiny


class ARHMMChain:
    """One Gibbs chain: ``z`` per sequence, one ``(K, K)`` transition matrix ``pi``, ``K`` emission pairs."""

    def __init__(self, rng: np.random.Generator, data: ARSequences, prior: MNIW, settings: ARHMM.Settings) -> None:
        self.rng = rng
        self.data = data
        self.prior = prior
        self.settings = settings
        self.alpha = float(settings.alpha)
        self.kappa = float(settings.kappa)
        self.emissions = ARGaussianEmissions(prior, data.targets, data.regressors)
        self.trace: dict[str, list[float]] = {"alpha": [], "kappa": [], "num_states_used": []}
        self._initialise()

    @property
    def num_states(self) -> int:
        return self.settings.num_states

    def _initialise(self) -> None:
        """Each state's parameters drawn from the MNIW posterior of a random window of the data; uniform-ish pi; then z by FFBS."""
        k = self.num_states
        draws = []
        for _ in range(k):
            i = int(self.rng.integers(self.data.num_sequences))
            steps = self.data.num_steps(i)
            length = min(self.settings.init_window, steps)
            start = int(self.data.offsets[i]) + int(self.rng.integers(0, steps - length + 1))
            rows = slice(start, start + length)
            draws.append(self.prior.posterior(ARStats.from_data(self.data.targets[rows], self.data.regressors[rows])).sample(self.rng))
        self.emissions.a = np.stack([d[0] for d in draws])
        self.emissions.sigma = np.stack([d[1] for d in draws])
        self.log_lik = self.emissions.log_likelihoods()
        self.pi = self._draw_pi(np.zeros((k, k)))
        self.z = [np.zeros(self.data.num_steps(i), dtype=np.int64) for i in range(self.data.num_sequences)]
        self.sample_state_sequences()

    def _draw_pi(self, counts: np.ndarray) -> np.ndarray:
        conc = self.alpha + self.kappa * np.eye(self.num_states) + counts
        weights = np.maximum(self.rng.gamma(conc), _TINY)  # normalised Gamma draws are Dirichlet rows
        return weights / weights.sum(axis=1, keepdims=True)

    def sweep(self) -> None:
        self.sample_state_sequences()
        self.sample_transitions()
        self.sample_emission_parameters()
        if self.settings.sample_transition_hyperparameters:
            s = self.settings
            self.alpha, self.kappa = sample_transition_hyperparameters(
                self.rng, self.alpha, self.kappa, TransitionRowStats.from_matrices([self.pi]),
                (s.alpha_prior_shape, s.alpha_prior_rate), (s.kappa_prior_shape, s.kappa_prior_rate),
                s.alpha_proposal_variance, s.kappa_proposal_variance, s.hyperparameter_mh_iterations,
            )
        self.trace["alpha"].append(self.alpha)
        self.trace["kappa"].append(self.kappa)
        self.trace["num_states_used"].append(float(np.unique(np.concatenate(self.z)).size))

    def sample_state_sequences(self) -> None:
        states = np.arange(self.num_states)
        init = np.full(self.num_states, 1.0 / self.num_states)
        for i in range(self.data.num_sequences):
            self.z[i], _ = sample_state_sequence(self.rng, self.log_lik[self.data.rows(i)], states, self.pi, init)

    def sample_transitions(self) -> None:
        counts = sum(transition_counts(z, self.num_states) for z in self.z)
        self.pi = self._draw_pi(counts)

    def sample_emission_parameters(self) -> None:
        self.emissions.resample(np.concatenate(self.z), self.num_states, self.rng)
        self.log_lik = self.emissions.log_likelihoods()

    def log_likelihood(self) -> float:
        """``sum_i log p(y_i | pi, theta)`` with ``z`` summed out (nats)."""
        states = np.arange(self.num_states)
        init = np.full(self.num_states, 1.0 / self.num_states)
        return float(sum(forward_log_marginal(self.log_lik[self.data.rows(i)], states, self.pi, init) for i in range(self.data.num_sequences)))

    def log_joint(self) -> float:
        """``log p(y, z | alpha, kappa)`` of the current state (nats) with every state's ``(A, Sigma)`` and the
        transition matrix integrated out: the MNIW marginal of each state's steps, the sticky
        Dirichlet-multinomial of the transitions pooled over sequences, a uniform first state per sequence."""
        k = self.num_states
        stats = stats_by_label(self.data.targets, self.data.regressors, np.concatenate(self.z), k)
        data = sum(self.prior.log_marginal_likelihood(st) for st in stats if st.count > 0)
        counts = sum(transition_counts(z, k) for z in self.z)
        return float(data + log_sticky_rows_marginal(counts, self.alpha, self.kappa) - len(self.z) * np.log(k))

    def labels(self) -> list[np.ndarray]:
        return [z.copy() for z in self.z]

    def summary(self) -> dict:
        return {"trace": {k: np.array(v) for k, v in self.trace.items()}, "transition_matrix": self.pi.copy()}


class ARHMM(SegmenterBase):
    """Fixed-K sticky AR-HMM segmenter, Gibbs sampled (``segmenter=arhmm``).

    Args:
        num_states: ``K``, shared by all sequences.
        seed, num_chains, num_iterations, ar_order, n_jobs, progress: as for :class:`~lfud.plugins.segmenters.bparhmm.BPARHMM`.
        alpha, kappa: Dirichlet concentration and sticky weight of each transition row.
        sample_transition_hyperparameters: resample (alpha, kappa) by MH (Gamma hyperpriors below).
        alpha_prior_shape, alpha_prior_rate, kappa_prior_shape, kappa_prior_rate, alpha_proposal_variance,
            kappa_proposal_variance, hyperparameter_mh_iterations: that MH's settings.
        sigma_scale, standardize, diagonal_sigma_scale, sigma_shrinkage, precision_scale, dof_offset, include_junction_differences,
            junction_pairs, difference_ddof: the standardisation and the MNIW prior scaling, exactly as for the BP-AR-HMM
            (and its defaults: ``sigma_scale = 1``, standardised).
        affine: add an intercept to every state's VAR, ``y_t = A_k [x_t; 1] + e_t`` (the last
            column of ``A_k`` is the state's drift; Fox and Niekum use the purely linear model).
        init_window: each state starts from the posterior of a random window of this many steps.
        chain_selection, selection_burn_in, selection_samples_per_chain: how one state sequence is
            picked from the chains, as for the BP-AR-HMM (:func:`~lfud.plugins.segmenters.chains.select_chain`).

    ``diagnostics``: ``log_likelihood_traces`` ``(num_chains, num_iterations)``, ``final_log_likelihoods``,
    ``final_log_joints`` (:meth:`ARHMMChain.log_joint`), ``chain_selection``, ``chosen_chain``, ``chosen_sweep``, ``expected_hamming``, ``medoid_labels``, ``chain_final_labels`` (as for the BP-AR-HMM), ``feature_matrix`` (``(num_sequences, num_labels)`` bool: which labels each
    sequence uses), ``transition_matrix`` ``(K, K)`` of the chosen chain (sampler's state order),
    ``hyperparameter_traces`` (``alpha``, ``kappa``, ``num_states_used``, each ``(num_chains, num_iterations)``),
    ``iterations_per_second`` ``(num_chains,)``, ``wall_seconds``, ``standardization`` (as for the BP-AR-HMM).
    ``log_likelihood`` is in the data's units, as for the BP-AR-HMM.
    """

    def __init__(
        self,
        num_states: int = 12,
        seed: int = 0,
        num_chains: int = 10,
        num_iterations: int = 1000,
        ar_order: int = 1,
        n_jobs: int = 1,
        progress: bool = False,
        alpha: float = 1.0,
        kappa: float = 25.0,
        sample_transition_hyperparameters: bool = False,
        alpha_prior_shape: float = 0.01,
        alpha_prior_rate: float = 0.01,
        kappa_prior_shape: float = 0.01,
        kappa_prior_rate: float = 0.01,
        alpha_proposal_variance: float = 2.0,
        kappa_proposal_variance: float = 10.0,
        hyperparameter_mh_iterations: int = 20,
        sigma_scale: float = 1.0,
        standardize: bool = True,
        diagonal_sigma_scale: bool = False,
        sigma_shrinkage: str = "none",
        precision_scale: float = 0.5,
        dof_offset: float = 2.0,
        include_junction_differences: bool = False,
        junction_pairs: str = "adjacent",
        difference_ddof: int = 0,
        init_window: int = 30,
        affine: bool = False,
        chain_selection: str = "log_likelihood",
        selection_burn_in: float = 0.5,
        selection_samples_per_chain: int = 10,
    ) -> None:
        self._store(locals())

    #: option -> rule (:meth:`~lfud.plugins.segmenters.base.SegmenterBase.check_params`), beside the shared ones
    constraints = {
        **SegmenterBase.constraints,
        "num_states": (lambda v: v >= 1, "must be >= 1"),
        "alpha": (lambda v: v > 0, "must be > 0"),
        "kappa": (lambda v: v >= 0, "must be >= 0"),
    }

    def segment(self, sequences: Sequence[np.ndarray]) -> Segmentation:
        """Segment ``(T_i, D)`` sequences into at most ``num_states`` shared labels."""
        settings = self.settings()  # checked
        standardization, data, prior = model_inputs(sequences, settings)
        # log-likelihoods of the data in its own units (the standardised data's plus the Jacobian)
        to_data_units = standardization.log_jacobian(data.targets.shape[0])
        keep = kept_sweeps(self.chain_selection, self.num_iterations, self.selection_burn_in, self.selection_samples_per_chain)
        start = time.perf_counter()
        results = run_chains(ARHMMChain, {"data": data, "prior": prior, "settings": settings}, self.seed, self.num_chains, self.num_iterations, self.n_jobs, self.progress, keep)
        choice = select_chain(results, self.chain_selection)
        wall = time.perf_counter() - start
        labels, _ = compact_labels(labels_for_all_steps(data, choice.labels))
        segmentation = Segmentation(labels=labels, log_likelihood=choice.log_likelihood + to_data_units)
        segmentation.diagnostics = {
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
            "feature_matrix": segmentation.usage_matrix(),
            "transition_matrix": results[choice.chain].extras["transition_matrix"],  # its final state
            "hyperparameter_traces": {n: np.stack([r.extras["trace"][n] for r in results]) for n in results[0].extras["trace"]},
            "iterations_per_second": np.array([self.num_iterations / r.seconds for r in results]),
            "wall_seconds": wall,
        }
        return segmentation
