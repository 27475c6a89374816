"""What the AR-HMM and BP-AR-HMM samplers share around the model: data, prior scaling, chains.

* :class:`ARSequences`: the input sequences validated and turned into VAR(r) targets/regressors,
  concatenated (``(T_total, d)`` / ``(T_total, d*r)``) with per-sequence offsets.
* :func:`standardize_sequences`: the input made independent of its units (each dimension centred and
  divided by the standard deviation of its first differences), dimensions that never move dropped.
* :func:`build_mniw_prior`: the MNIW prior scaled from the data (covariance of first differences).
* :func:`model_inputs`: both, and the VAR(r) view, from a segmenter's options: what ``segment`` starts with.
* :func:`run_chains`: independent seeded chains, in-process or in parallel processes.
* :func:`select_chain`: the model's own choice of one state sequence from the chains: the chain with
  the highest final log-likelihood (Fox, Niekum) or log-joint, the kept sample with the smallest expected
  Hamming distance to all other kept samples (Hughes), or the per-step majority of the kept samples
  aligned to that sample (:func:`aligned_majority`).
* :func:`labels_for_all_steps`: give the first ``r`` steps of each sequence the label of step ``r``.
"""

from __future__ import annotations

import sys
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.optimize import linear_sum_assignment

from lfud.errors import check_rules
from lfud.metrics import pairwise_hamming_distances
from lfud.plugins.segmenters.ar_emissions import (
    MNIW,
    first_difference_covariance,
    first_differences,
    lagged_regressors,
    ledoit_wolf_shrinkage,
    shrink_to_diagonal,
    weighted_covariance,
)
from lfud.plugins.segmenters.base import SegmenterBase
from lfud.segmentation import SequenceError
from lfud.workers import run_in_workers


@dataclass
class ARSequences:
    """VAR(r) view of a list of sequences.

    Attributes:
        order: AR order ``r``.
        lengths: ``(N,)`` original lengths ``T_i``.
        targets: ``(sum_i (T_i - r), d)`` concatenated targets.
        regressors: ``(sum_i (T_i - r), d*r [+ 1])`` concatenated lagged regressors (with a last
            column of ones when the model is affine, ``y_t = A [y_{t-1}; ...; 1] + e``).
        offsets: ``(N + 1,)`` row offsets: sequence ``i`` is rows ``offsets[i]:offsets[i+1]``.
    """

    order: int
    lengths: np.ndarray
    targets: np.ndarray
    regressors: np.ndarray
    offsets: np.ndarray

    @classmethod
    def from_sequences(cls, sequences: Sequence[np.ndarray], order: int, affine: bool = False) -> ARSequences:
        arrays = validate_sequences(sequences, order)
        pairs = [lagged_regressors(y, order) for y in arrays]
        if affine:
            pairs = [(t, np.concatenate([x, np.ones((x.shape[0], 1))], axis=1)) for t, x in pairs]
        steps = np.array([p[0].shape[0] for p in pairs])
        return cls(
            order=order,
            lengths=np.array([y.shape[0] for y in arrays]),
            targets=np.ascontiguousarray(np.concatenate([p[0] for p in pairs])),
            regressors=np.ascontiguousarray(np.concatenate([p[1] for p in pairs])),
            offsets=np.concatenate([[0], np.cumsum(steps)]),
        )

    @property
    def num_sequences(self) -> int:
        return int(self.lengths.size)

    @property
    def dim(self) -> int:
        return int(self.targets.shape[1])

    def rows(self, i: int) -> slice:
        """Rows of sequence ``i`` in the concatenated arrays."""
        return slice(int(self.offsets[i]), int(self.offsets[i + 1]))

    def num_steps(self, i: int) -> int:
        """Number of modelled steps ``T_i - r`` of sequence ``i``."""
        return int(self.offsets[i + 1] - self.offsets[i])


def validate_sequences(sequences: Sequence[np.ndarray], order: int) -> list[np.ndarray]:
    """Check the input of ``segment``: a non-empty list of finite ``(T_i, D)`` arrays, same D, ``T_i > order``."""
    if isinstance(sequences, np.ndarray) and sequences.ndim == 2:
        raise ValueError("segment() takes a list of (T_i, D) arrays, got a single 2-D array; wrap it in a list")
    raw = [np.asarray(s) for s in sequences]
    for i, y in enumerate(raw):
        if np.iscomplexobj(y) or not (np.issubdtype(y.dtype, np.number) or y.dtype == bool):
            raise SequenceError(i, f"must hold real numbers, got dtype {y.dtype}")
    arrays = [y.astype(np.float64) for y in raw]
    if not arrays:
        raise ValueError("segment() needs at least one sequence, got none")
    dim = None
    for i, y in enumerate(arrays):
        if y.ndim != 2:
            raise SequenceError(i, f"must be a (T, D) array, got shape {y.shape}")
        if dim is None:
            dim = y.shape[1]
        elif y.shape[1] != dim:
            raise SequenceError(i, f"has {y.shape[1]} dimensions, sequence 0 has {dim}")
        if y.shape[0] <= order:
            raise SequenceError(i, f"has length {y.shape[0]}, which is not longer than the AR order {order} (ar_order; at least {order + 1} steps needed)")
        if not np.all(np.isfinite(y)):
            bad = np.argwhere(~np.isfinite(y))[0]
            raise SequenceError(i, f"contains a non-finite value at step {bad[0]}, dimension {bad[1]}")
    return arrays


#: a dimension whose range within every sequence is at most this fraction of its magnitude is still
#: (relative, so that the test does not depend on the data's units; rounding-level motion is still)
STILL_RELATIVE_RANGE = 1e-12
#: data whose means are within this of 0 and first-difference scales within this of 1 is already
#: standardised (lfud's preprocessing output): re-standardising would change it only by rounding
STANDARDIZED_TOLERANCE = 1e-9


@dataclass(frozen=True)
class Standardization:
    """How ``segment`` rescaled its input before modelling it: ``y_model = (y[:, kept] - mean) / scale``.

    Attributes:
        kept: ``(D,)`` bool, the input dimensions modelled (the others never move in any sequence).
        mean: ``(D_kept,)`` mean of the kept dimensions over all steps of all sequences (data units).
        scale: ``(D_kept,)`` standard deviation of their first differences (data units per step);
            all ones when standardisation is off.
    """

    kept: np.ndarray
    mean: np.ndarray
    scale: np.ndarray

    def log_jacobian(self, num_targets: int) -> float:
        """``log |d y_model / d y|`` summed over ``num_targets`` modelled steps: added to a log-likelihood
        of the standardised data it gives the log-likelihood (density) of the data in its own units."""
        return -float(num_targets) * float(np.sum(np.log(self.scale)))


def standardize_sequences(
    sequences: Sequence[np.ndarray], order: int, *, standardize: bool = True,
    include_junction_differences: bool = False, junction_pairs: str = "adjacent",
) -> tuple[list[np.ndarray], Standardization]:
    """Validate ``(T_i, D)`` sequences, drop the dimensions that never move, and (``standardize``)
    centre each kept dimension by its mean and divide it by the standard deviation of its first
    differences (ddof 1; differences across sequence junctions as the prior counts them, ``junction_pairs``
    of :func:`~lfud.plugins.segmenters.ar_emissions.first_difference_covariance`). Labels then
    do not depend on the data's units: scaling or shifting a dimension changes nothing but rounding.
    Data already standardised (up to :data:`STANDARDIZED_TOLERANCE`) is returned as given.

    Returns:
        The ``(T_i, D_kept)`` modelled sequences and the :class:`Standardization` that made them.
    Raises:
        SequenceError: a bad sequence (see :func:`validate_sequences`); ValueError: no dimension moves.
    Warns:
        UserWarning: naming the dimensions dropped because they are constant in every sequence
        (they tell the segmenter nothing, and would make the noise prior singular).
    """
    arrays = validate_sequences(sequences, order)
    still = np.all([np.ptp(y, axis=0) <= STILL_RELATIVE_RANGE * np.max(np.abs(y), axis=0) for y in arrays], axis=0)
    if still.all():
        raise ValueError(f"no dimension of the {len(arrays)} sequences ever moves: nothing to segment")
    if still.any():
        warnings.warn(f"dimension(s) {np.flatnonzero(still).tolist()} of the input never move in any sequence: "
                      "dropped before segmenting (they carry no information)", UserWarning, stacklevel=3)
    kept = ~still
    arrays = [y[:, kept] for y in arrays]
    if not standardize:
        dims = int(kept.sum())
        return arrays, Standardization(kept=kept, mean=np.zeros(dims), scale=np.ones(dims))
    mean = np.concatenate(arrays).mean(axis=0)
    # ddof 1, as lfud's preprocessing (lfud.preprocess.first_difference_scale): its output is then
    # recognised as standardised below and modelled bit for bit as given
    cov = first_difference_covariance(arrays, include_junctions=include_junction_differences, ddof=1, junction_pairs=junction_pairs)
    scale = np.sqrt(np.diag(cov))
    # a kept dimension can still have no spread of differences (it moves only across junctions
    # that are not counted): leave it unscaled rather than divide by zero
    scale = np.where(scale > 0, scale, 1.0)
    if np.all(np.abs(mean) <= STANDARDIZED_TOLERANCE) and np.all(np.abs(scale - 1.0) <= STANDARDIZED_TOLERANCE):
        return arrays, Standardization(kept=kept, mean=np.zeros_like(mean), scale=np.ones_like(scale))
    return [(y - mean) / scale for y in arrays], Standardization(kept=kept, mean=mean, scale=scale)


def model_inputs(sequences: Sequence[np.ndarray], options: Any) -> tuple[Standardization, ARSequences, MNIW]:
    """What a sampled segmenter's ``segment`` models, from its input and its options (``ar_order``,
    ``affine``, ``standardize`` and the prior scaling ones): the standardisation, the VAR(r) view of
    the standardised data and the MNIW prior scaled from it."""
    arrays, standardization = standardize_sequences(
        sequences, options.ar_order, standardize=options.standardize,
        include_junction_differences=options.include_junction_differences, junction_pairs=options.junction_pairs,
    )
    data = ARSequences.from_sequences(arrays, options.ar_order, options.affine)
    prior = build_mniw_prior(
        arrays, options.ar_order, options.sigma_scale, options.precision_scale, options.dof_offset,
        options.diagonal_sigma_scale, options.include_junction_differences, options.difference_ddof, options.affine,
        options.junction_pairs, options.sigma_shrinkage,
    )
    return standardization, data, prior


def check_prior_scaling(sigma_scale: float, precision_scale: float, dof_offset: float, sigma_shrinkage: str = "none") -> None:
    """The options of :func:`build_mniw_prior` that need no data (their rules: :attr:`SegmenterBase.constraints`)."""
    check_rules(SegmenterBase.constraints, dof_offset=dof_offset, sigma_scale=sigma_scale, precision_scale=precision_scale, sigma_shrinkage=sigma_shrinkage)


def build_mniw_prior(
    sequences: Sequence[np.ndarray],
    order: int,
    sigma_scale: float,
    precision_scale: float,
    dof_offset: float,
    diagonal_sigma: bool,
    include_junction_differences: bool,
    difference_ddof: int,
    affine: bool = False,
    junction_pairs: str = "adjacent",
    sigma_shrinkage: str = "none",
) -> MNIW:
    """MNIW prior with ``M = 0``, ``K = precision_scale * I``, ``dof = d + dof_offset`` and
    ``E[Sigma] = sigma_scale * cov(first differences)`` (off-diagonals zeroed if ``diagonal_sigma``;
    with ``sigma_shrinkage="ledoit_wolf"`` scaled by ``1 - lambda``, Ledoit and Wolf's estimate of the shrinkage
    towards the diagonal from the same differences: :func:`~lfud.plugins.segmenters.ar_emissions.ledoit_wolf_shrinkage`).
    ``affine``: ``A`` has one more column, the intercept, with the same prior precision.
    ``junction_pairs``: which jumps between sequences count (:func:`~lfud.plugins.segmenters.ar_emissions.first_difference_covariance`).

    The IW scale is ``(dof - d - 1) * E[Sigma]`` (Fox's ``nu_delta``; equal to Hughes' direct
    ``Scoef * cov`` at ``dof_offset = 2``). Needs ``dof_offset > 1`` so the mean exists.
    """
    d = np.asarray(sequences[0]).shape[1]
    check_prior_scaling(sigma_scale, precision_scale, dof_offset, sigma_shrinkage)
    diffs, weights = first_differences(sequences, include_junction_differences, junction_pairs)
    cov = weighted_covariance(diffs, weights, ddof=difference_ddof)
    if diagonal_sigma:
        cov = np.diag(np.diag(cov))
    elif sigma_shrinkage == "ledoit_wolf":
        cov = shrink_to_diagonal(cov, ledoit_wolf_shrinkage(diffs, weights))
    # A dimension that never moves would give a singular scale: floor its variance (relative to the others).
    diag = np.diag(cov).copy()
    floor = 1e-6 * max(float(diag.max()), 1e-12)
    cov = cov + np.diag(np.maximum(floor - diag, 0.0))
    dof = d + dof_offset
    m = d * order + int(affine)
    return MNIW(
        mean=np.zeros((d, m)),
        col_precision=precision_scale * np.eye(m),
        scale=(dof - d - 1) * sigma_scale * cov,
        dof=dof,
    )


def labels_for_all_steps(data: ARSequences, modelled_labels: Sequence[np.ndarray]) -> list[np.ndarray]:
    """Pad each ``(T_i - r,)`` label array to ``(T_i,)``: the first ``r`` steps get the label of step ``r``."""
    return [np.concatenate([np.full(data.order, z[0]), z]).astype(np.int64) for z in modelled_labels]


def compact_labels(labels: Sequence[np.ndarray]) -> tuple[list[np.ndarray], np.ndarray]:
    """Relabel to ``0..K-1`` in order of first appearance (sequence by sequence).

    Returns the relabelled arrays and ``(K,)`` the original label of each new label.
    """
    flat = np.concatenate(labels)
    _, first = np.unique(flat, return_index=True)
    originals = flat[np.sort(first)]
    lookup = {int(v): n for n, v in enumerate(originals)}
    return [np.array([lookup[int(v)] for v in lab], dtype=np.int64) for lab in labels], originals


# ----------------------------------------------------------------------------------- chains


@dataclass
class ChainResult:
    """Outcome of one chain.

    Attributes:
        labels: per sequence ``(T_i - r,)`` final state labels (the sampler's own feature ids).
        log_likelihood_trace: ``(num_iterations,)`` ``log p(y | F, pi, theta)`` after each sweep.
        final_log_joint: the chain's collapsed ``log p(y, z, ...)`` after its last sweep (its
            ``log_joint()``; computed once, not per sweep: on Mocap6 it costs 7 % of a sweep), or None
            where the chain was not run by :func:`run_one_chain`.
        extras: sampler-specific final state and traces (feature matrix, hyperparameter traces ...).
        seconds: wall time of the sweeps.
        samples: ``(sweep, per-sequence labels)`` after each kept sweep (for :func:`select_chain`'s expected-Hamming rule).
    """

    labels: list[np.ndarray]
    log_likelihood_trace: np.ndarray
    extras: dict[str, Any] = field(default_factory=dict)
    seconds: float = 0.0
    samples: list[tuple[int, list[np.ndarray]]] = field(default_factory=list)
    final_log_joint: float | None = None

    @property
    def final_log_likelihood(self) -> float:
        return float(self.log_likelihood_trace[-1])


def run_one_chain(
    chain_factory: Callable[..., Any], factory_kwargs: dict, seed: np.random.SeedSequence, num_iterations: int, position: int, progress: bool,
    keep_sweeps: Sequence[int] = (),
) -> ChainResult:
    """Build one chain and run ``num_iterations`` sweeps; keep the labels after the (0-based) sweeps in ``keep_sweeps``."""
    chain = chain_factory(rng=np.random.default_rng(seed), **factory_kwargs)
    keep = set(int(k) for k in keep_sweeps)
    samples: list[tuple[int, list[np.ndarray]]] = []
    trace = np.empty(num_iterations)
    sweeps: Any = range(num_iterations)
    if progress:
        from tqdm.auto import tqdm

        # into a log file rather than a terminal, redraw every 30 s, not ten times a second
        sweeps = tqdm(sweeps, desc=f"chain {position}", position=position, leave=False, mininterval=0.1 if sys.stderr.isatty() else 30.0)
    start = time.perf_counter()
    for it in sweeps:
        chain.sweep()
        trace[it] = chain.log_likelihood()
        if it in keep:
            samples.append((it, chain.labels()))
    seconds = time.perf_counter() - start
    return ChainResult(labels=chain.labels(), log_likelihood_trace=trace, extras=chain.summary(), seconds=seconds, samples=samples, final_log_joint=chain.log_joint())


def check_chain_counts(num_chains: int, num_iterations: int, n_jobs: int) -> None:
    """The counts of :func:`run_chains`: each at least 1."""
    check_rules(SegmenterBase.constraints, num_chains=num_chains, num_iterations=num_iterations, n_jobs=n_jobs)


def run_chains(
    chain_factory: Callable[..., Any],
    factory_kwargs: dict,
    seed: int,
    num_chains: int,
    num_iterations: int,
    n_jobs: int,
    progress: bool,
    keep_sweeps: Sequence[int] = (),
) -> list[ChainResult]:
    """Run ``num_chains`` independent chains of ``num_iterations`` sweeps each (``keep_sweeps``: see :func:`run_one_chain`).

    ``chain_factory(rng=Generator, **factory_kwargs)`` builds a chain with ``sweep()``,
    ``log_likelihood()``, ``log_joint()``, ``labels()`` and ``summary()``. Chain ``c`` is seeded with child ``c``
    of ``SeedSequence(seed)``, so results do not depend on ``n_jobs``. ``n_jobs > 1`` runs chains in
    that many worker processes (:func:`lfud.workers.run_in_workers`; ``chain_factory`` and
    ``factory_kwargs`` must then be picklable, the factory importable at module level).
    """
    check_chain_counts(num_chains, num_iterations, n_jobs)
    seeds = np.random.SeedSequence(seed).spawn(num_chains)
    if n_jobs == 1 or num_chains == 1:
        return [run_one_chain(chain_factory, factory_kwargs, s, num_iterations, c, progress, keep_sweeps) for c, s in enumerate(seeds)]
    jobs = [(run_one_chain, (chain_factory, factory_kwargs, s, num_iterations, c, progress, tuple(keep_sweeps))) for c, s in enumerate(seeds)]
    return run_in_workers(jobs, n_jobs)


def kept_sweeps(rule: str, num_iterations: int, burn_in: float, samples_per_chain: int) -> np.ndarray:
    """0-based sweeps at which each chain's labels are kept for :func:`select_chain`'s ``rule``: none for
    ``"log_likelihood"`` and ``"log_joint"``; for ``"min_expected_hamming"`` and ``"aligned_majority"``
    ``samples_per_chain`` evenly spaced sweeps after the first ``burn_in`` fraction, the last sweep always among them."""
    check_rules(SegmenterBase.constraints, chain_selection=rule)
    if rule in ("log_likelihood", "log_joint"):
        return np.zeros(0, dtype=np.int64)
    check_rules(SegmenterBase.constraints, selection_burn_in=burn_in, selection_samples_per_chain=samples_per_chain)
    first = int(burn_in * num_iterations)
    return np.unique(np.linspace(num_iterations - 1, first, samples_per_chain).round().astype(np.int64))


def match_labels(reference: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """``labels`` renamed to ``reference``'s labels by the one-to-one matching with the most agreeing steps
    (the matching of :func:`~lfud.metrics.hamming_distance`).

    Args:
        reference, labels: ``(T,)`` int labels ``0..K_ref-1`` and ``0..K-1`` of the same steps.
    Returns:
        ``(T,)`` int: each step's label renamed to the reference label it is matched to; the steps of labels
        left unmatched (``K > K_ref``) get -1.
    """
    k_ref, k = int(reference.max()) + 1, int(labels.max()) + 1
    counts = np.bincount(labels * k_ref + reference, minlength=k * k_ref).reshape(k, k_ref)
    rows, cols = linear_sum_assignment(-counts)
    rename = np.full(k, -1, dtype=np.int64)
    rename[rows] = cols
    return rename[labels]


def aligned_majority(pool: Sequence[np.ndarray], reference: np.ndarray, max_rounds: int = 20) -> np.ndarray:
    """The per-step majority label of ``pool``, every labelling matched to the estimate first.

    Starting from ``reference``, each round renames every labelling of the pool to the current estimate's
    labels (:func:`match_labels`; steps of its unmatched labels do not vote), takes each step's most voted
    label (ties: the smallest) and relabels the result ``0..K-1``; it stops when the estimate no longer
    changes, or after ``max_rounds`` rounds (Stephens-style relabelling). Neither step can raise the
    estimate's summed Hamming distance to the pool (the vote minimises it for fixed matchings, the
    matching for a fixed estimate; the steps of a labelling's unmatched labels disagree with any estimate),
    so the result is never farther from the pool than ``reference``, and never has more labels.

    Args:
        pool: ``n`` labellings ``(T,)``, each int ``0..K_j-1`` (every labelling of all sequences, concatenated).
        reference: ``(T,)`` int ``0..K-1``, the starting estimate (the pool's medoid, for :func:`select_chain`).
    Returns:
        ``(T,)`` int ``0..K'-1``, ``K' <= K``.
    """
    estimate = np.asarray(reference, dtype=np.int64)
    steps = np.arange(estimate.size)
    for _ in range(max_rounds):
        votes = np.zeros((int(estimate.max()) + 1, estimate.size), dtype=np.int64)
        for labels in pool:
            matched = match_labels(estimate, labels)
            voting = matched >= 0
            votes[matched[voting], steps[voting]] += 1
        new = np.unique(votes.argmax(axis=0), return_inverse=True)[1].astype(np.int64)
        if np.array_equal(new, estimate):
            break
        estimate = new
    return estimate


@dataclass
class ChainChoice:
    """The state sequence :func:`select_chain` picked.

    Attributes:
        chain: index of the chain it comes from; sweep: its 0-based sweep (for ``"aligned_majority"``: those
            of the medoid the majority started from); labels: per sequence ``(T_i - r,)``.
        log_likelihood: the chain's ``log p(y | ...)`` after that sweep (the medoid's, for a majority).
        expected_hamming: ``(num_kept,)`` mean Hamming distance of every kept sample to the others
            (chain-major, sweeps ascending), or None under the final-state rules.
        consensus: the labels are a majority of the kept samples, not one chain's state (so no chain's
            features or parameters belong to them); their values are the medoid's feature ids they were
            matched to.
        medoid_labels: per sequence ``(T_i - r,)``, the kept sample with the smallest expected Hamming
            distance (the ``"min_expected_hamming"`` pick), or None under the final-state rules.
    """

    chain: int
    sweep: int
    labels: list[np.ndarray]
    log_likelihood: float
    expected_hamming: np.ndarray | None = None
    consensus: bool = False
    medoid_labels: list[np.ndarray] | None = None


def select_chain(results: Sequence[ChainResult], rule: str = "log_likelihood") -> ChainChoice:
    """Pick one state sequence from independent chains by the model's own criterion, never by labels.

    * ``"log_likelihood"``: the final state of the chain with the highest final log-likelihood
      (Fox's toolbox as Niekum used it).
    * ``"log_joint"``: the final state of the chain with the highest final collapsed joint
      log-probability (``ChainResult.final_log_joint``: the data, the state sequences and the features with
      the parameters integrated out; Hughes' ``logPr.all``): the most probable of the chains' final
      segmentations under the model, which pays for every extra state.
    * ``"min_expected_hamming"``: among all kept samples of all chains (``ChainResult.samples``), the
      one whose mean Hamming distance (after optimal one-to-one matching of labels, over all
      sequences jointly) to all the other kept samples is smallest: the minimum-Bayes-risk estimate
      under Hamming loss among the samples, with the pooled samples standing in for the posterior
      (Hughes' ``selectStateSeqMinExpectedHamDist.m``; he splits the samples into a 9/10 reference set
      and a test set at random, here every sample is scored against all others, so the choice is
      deterministic).
    * ``"aligned_majority"``: the per-step majority label of the same kept samples, each aligned to that
      medoid and then to the majority until it stops changing (:func:`aligned_majority`): a labelling
      that need not be any sample's, at least as close to the pool as the medoid in mean Hamming distance
      (the risk the previous rule minimises over the samples only). Its labels take the medoid's values.
    """
    check_rules(SegmenterBase.constraints, chain_selection=rule)
    if rule == "log_likelihood":
        finals = np.array([r.final_log_likelihood for r in results])
        c = int(np.argmax(finals))
        return ChainChoice(c, results[c].log_likelihood_trace.size - 1, results[c].labels, float(finals[c]))
    if rule == "log_joint":
        if any(r.final_log_joint is None for r in results):
            raise ValueError("log_joint needs each chain's final log-joint: run the chains with run_chains")
        c = int(np.argmax([r.final_log_joint for r in results]))
        return ChainChoice(c, results[c].log_likelihood_trace.size - 1, results[c].labels, results[c].final_log_likelihood)
    pool = [(c, sweep, labels) for c, r in enumerate(results) for sweep, labels in r.samples]
    if not pool:
        raise ValueError(f"{rule} needs kept samples: run the chains with keep_sweeps")
    flat = [np.concatenate(labels) for _, _, labels in pool]
    distance = pairwise_hamming_distances(flat)
    expected = distance.sum(axis=1) / max(len(pool) - 1, 1)
    best = int(np.argmin(expected))
    c, sweep, labels = pool[best]
    log_likelihood = float(results[c].log_likelihood_trace[sweep])
    if rule == "min_expected_hamming":
        return ChainChoice(c, sweep, labels, log_likelihood, expected, medoid_labels=labels)
    compacted = [np.unique(z, return_inverse=True) for z in flat]
    codes = [inverse.astype(np.int64).ravel() for _, inverse in compacted]
    majority = aligned_majority(codes, codes[best])
    # the majority's labels are a subset of the medoid's in number: each is matched to one of the medoid's values
    values = compacted[best][0][match_labels(codes[best], majority)]
    ends = np.cumsum([z.size for z in labels])[:-1]
    return ChainChoice(c, sweep, np.split(values, ends), log_likelihood, expected, consensus=True, medoid_labels=labels)
