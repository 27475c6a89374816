"""Segmentation quality metrics against ground-truth labels.

Every function takes ``true_labels`` and ``est_labels`` as lists of int arrays, one ``(T_i,)``
array per sequence, with equal lengths pairwise. Label values are arbitrary integers; labels are
compared over **all sequences jointly** (a label must keep one meaning across sequences).

* :func:`hamming_distance` / :func:`optimal_label_mapping`: fraction of steps wrong after the optimal
  one-to-one matching of estimated to true labels (Hungarian algorithm on the joint count table;
  estimated labels left unmatched count as errors). Fox/Hughes' ``calcHammingDistance``.
  :func:`pairwise_hamming_distances`: the same distance between every pair of many labellings.
* :func:`nmi` (arithmetic-mean normalisation, sklearn's default) and :func:`ari`: permutation-free.
* :func:`changepoint_scores`: precision / recall / F1 of label-change positions within a tolerance.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.special import comb


def _concatenate_pair(true_labels: Sequence[np.ndarray], est_labels: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    if len(true_labels) != len(est_labels):
        raise ValueError(f"got {len(true_labels)} true and {len(est_labels)} estimated label sequences; they must pair up")
    if len(true_labels) == 0:
        raise ValueError("need at least one label sequence")
    for i, (t, e) in enumerate(zip(true_labels, est_labels)):
        if np.ndim(t) != 1 or np.ndim(e) != 1 or len(t) != len(e):
            raise ValueError(f"sequence {i}: true labels of shape {np.shape(t)} and estimated of shape {np.shape(e)} must be 1-D and equally long")
    true = np.concatenate([np.asarray(t) for t in true_labels])
    est = np.concatenate([np.asarray(e) for e in est_labels])
    if true.size == 0:
        raise ValueError("the label sequences are all empty")
    if not (np.issubdtype(true.dtype, np.integer) and np.issubdtype(est.dtype, np.integer)):
        raise ValueError(f"labels must be integers, got dtypes {true.dtype} and {est.dtype}")
    return true, est


def contingency_table(true_labels: Sequence[np.ndarray], est_labels: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Joint count table over all sequences.

    Returns:
        ``counts`` ``(E, L)`` with ``counts[e, l]`` = steps with estimated label ``est_values[e]``
        and true label ``true_values[l]``, ``est_values`` ``(E,)``, ``true_values`` ``(L,)``.
    """
    true, est = _concatenate_pair(true_labels, est_labels)
    true_values, true_idx = np.unique(true, return_inverse=True)
    est_values, est_idx = np.unique(est, return_inverse=True)
    counts = np.zeros((est_values.size, true_values.size), dtype=np.int64)
    np.add.at(counts, (est_idx, true_idx), 1)
    return counts, est_values, true_values


def optimal_label_mapping(true_labels: Sequence[np.ndarray], est_labels: Sequence[np.ndarray]) -> dict[int, int]:
    """One-to-one map ``estimated label -> true label`` maximising the number of agreeing steps.

    Estimated labels absent from the map are unmatched (more estimated than true labels, or
    the assignment left them out); their steps count as errors in :func:`hamming_distance`.
    """
    counts, est_values, true_values = contingency_table(true_labels, est_labels)
    rows, cols = linear_sum_assignment(-counts)
    return {int(est_values[r]): int(true_values[c]) for r, c in zip(rows, cols)}


def hamming_distance(true_labels: Sequence[np.ndarray], est_labels: Sequence[np.ndarray]) -> float:
    """Fraction of time steps (all sequences together) whose estimated label, after optimal matching, is wrong.

    Example (Hughes' check value): truth ``[1]*50 + [2]*50`` vs estimate ``[5]*33 + [10]*33 + [11]*34`` -> 0.33.
    """
    counts, _, _ = contingency_table(true_labels, est_labels)
    rows, cols = linear_sum_assignment(-counts)
    return float(1.0 - counts[rows, cols].sum() / counts.sum())


def pairwise_hamming_distances(labellings: Sequence[np.ndarray]) -> np.ndarray:
    """:func:`hamming_distance` between every pair of ``n`` labellings of the same steps.

    Args:
        labellings: ``n`` integer arrays ``(T,)`` (each one labelling of all sequences, concatenated).

    Returns:
        ``(n, n)`` symmetric, zero diagonal. Each labelling's values are compacted once and each pair's count
        table is one ``bincount``, so ``n`` samples of many steps cost ``n^2 / 2`` passes over ``T`` and
        small assignment problems, not ``np.unique`` per pair.
    """
    flat = [np.asarray(z) for z in labellings]
    if any(z.ndim != 1 or z.shape != flat[0].shape for z in flat):
        raise ValueError(f"labellings must be 1-D and equally long, got shapes {sorted({z.shape for z in flat})}")
    compacted = [np.unique(z, return_inverse=True) for z in flat]
    codes = [inverse.astype(np.int64) for _, inverse in compacted]
    sizes = [values.size for values, _ in compacted]
    n = len(flat)
    distance = np.zeros((n, n))
    for a in range(n):
        for b in range(a + 1, n):
            counts = np.bincount(codes[a] * sizes[b] + codes[b], minlength=sizes[a] * sizes[b]).reshape(sizes[a], sizes[b])
            rows, cols = linear_sum_assignment(-counts)
            distance[a, b] = distance[b, a] = 1.0 - counts[rows, cols].sum() / flat[a].size
    return distance


def relabel_to_truth(true_labels: Sequence[np.ndarray], est_labels: Sequence[np.ndarray], unmatched: int = -1) -> list[np.ndarray]:
    """Estimated labels mapped through :func:`optimal_label_mapping`; unmatched labels become ``unmatched``."""
    mapping = optimal_label_mapping(true_labels, est_labels)
    return [np.array([mapping.get(int(v), unmatched) for v in e], dtype=np.int64) for e in est_labels]


def entropy(counts: np.ndarray) -> float:
    """Entropy (nats) of the distribution given by ``counts`` (any shape; zeros ignored)."""
    p = counts[counts > 0] / counts.sum()
    return float(-np.sum(p * np.log(p)))


def nmi(true_labels: Sequence[np.ndarray], est_labels: Sequence[np.ndarray]) -> float:
    """Normalised mutual information ``I(T; E) / ((H(T) + H(E)) / 2)`` in [0, 1] (1 if both have one label)."""
    counts, _, _ = contingency_table(true_labels, est_labels)
    n = counts.sum()
    h_true, h_est = entropy(counts.sum(axis=0)), entropy(counts.sum(axis=1))
    if h_true == 0.0 and h_est == 0.0:
        return 1.0
    joint = counts / n
    outer = np.outer(counts.sum(axis=1), counts.sum(axis=0)) / n**2
    mask = joint > 0
    mutual = float(np.sum(joint[mask] * np.log(joint[mask] / outer[mask])))
    return max(0.0, mutual / (0.5 * (h_true + h_est)))


def ari(true_labels: Sequence[np.ndarray], est_labels: Sequence[np.ndarray]) -> float:
    """Adjusted Rand index (Hubert & Arabie 1985): 1 for identical partitions, about 0 for random ones."""
    counts, _, _ = contingency_table(true_labels, est_labels)
    n = counts.sum()
    pairs_joint = comb(counts, 2).sum()
    pairs_est = comb(counts.sum(axis=1), 2).sum()
    pairs_true = comb(counts.sum(axis=0), 2).sum()
    expected = pairs_est * pairs_true / comb(n, 2) if n > 1 else 0.0
    maximum = 0.5 * (pairs_est + pairs_true)
    if maximum == expected:
        return 1.0
    return float((pairs_joint - expected) / (maximum - expected))


def changepoints(labels: np.ndarray) -> np.ndarray:
    """Indices ``t`` (``(C,)`` int) where ``labels[t] != labels[t-1]``."""
    labels = np.asarray(labels)
    return np.flatnonzero(labels[1:] != labels[:-1]) + 1


def changepoint_scores(true_labels: Sequence[np.ndarray], est_labels: Sequence[np.ndarray], tolerance: int) -> tuple[float, float, float]:
    """Precision, recall and F1 of estimated label-change positions, pooled over sequences.

    A true change point is detected if an estimated one lies within ``tolerance`` steps; each
    estimated change point can match at most one true one (optimal one-to-one matching per
    sequence, so a cluster of estimated changes near one true change counts once). A sequence with
    no true and no estimated change contributes nothing. Precision is 1 when nothing was estimated,
    recall 1 when there is nothing to find.
    """
    _concatenate_pair(true_labels, est_labels)
    if tolerance < 0:
        raise ValueError(f"tolerance must be >= 0 steps, got {tolerance}")
    matched = n_true = n_est = 0
    for t, e in zip(true_labels, est_labels):
        cp_true, cp_est = changepoints(t), changepoints(e)
        n_true += cp_true.size
        n_est += cp_est.size
        if cp_true.size and cp_est.size:
            close = np.abs(cp_est[:, None] - cp_true[None, :]) <= tolerance
            rows, cols = linear_sum_assignment(-close.astype(np.int64))
            matched += int(close[rows, cols].sum())
    precision = matched / n_est if n_est else 1.0
    recall = matched / n_true if n_true else 1.0
    f1 = 2 * precision * recall / (precision + recall) if precision + recall > 0 else 0.0
    return float(precision), float(recall), float(f1)
