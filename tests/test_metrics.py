"""Segmentation metrics: exact values on hand cases, cross-checks against scikit-learn."""

import numpy as np
import pytest
from sklearn.metrics import adjusted_rand_score, normalized_mutual_info_score

from lfud.metrics import (
    ari,
    changepoint_scores,
    hamming_distance,
    nmi,
    optimal_label_mapping,
    pairwise_hamming_distances,
    relabel_to_truth,
)


def test_hamming_check_value_from_hughes():
    truth = [np.array([1] * 50 + [2] * 50)]
    estimate = [np.array([5] * 33 + [10] * 33 + [11] * 34)]
    assert hamming_distance(truth, estimate) == pytest.approx(0.33)
    mapping = optimal_label_mapping(truth, estimate)
    assert mapping == {5: 1, 11: 2}  # 10 is left unmatched: its 33 steps are errors
    relabelled = relabel_to_truth(truth, estimate)[0]
    assert (relabelled == -1).sum() == 33


def test_hamming_matches_labels_jointly_across_sequences():
    truth = [np.array([0, 0, 1, 1]), np.array([0, 0, 1, 1])]
    consistent = [np.array([7, 7, 3, 3]), np.array([7, 7, 3, 3])]
    swapped = [np.array([7, 7, 3, 3]), np.array([3, 3, 7, 7])]  # perfect per sequence, not jointly
    assert hamming_distance(truth, consistent) == 0.0
    assert hamming_distance(truth, swapped) == pytest.approx(0.5)


def test_pairwise_hamming_equals_hamming_distance_on_every_pair():
    rng = np.random.default_rng(0)
    # label values far apart and negative, different label counts, one labelling a relabelled copy of another
    labellings = [rng.integers(0, k, 300) * 1000 - 7 for k in (1, 2, 5, 9)] + [rng.integers(0, 4, 300)]
    labellings.append(3 - labellings[-1] * 11)
    distance = pairwise_hamming_distances(labellings)
    assert distance.shape == (6, 6) and np.array_equal(distance, distance.T) and np.all(np.diag(distance) == 0)
    for a in range(6):
        for b in range(6):
            assert distance[a, b] == pytest.approx(hamming_distance([labellings[a]], [labellings[b]]), abs=1e-12)
    assert distance[4, 5] == 0.0
    with pytest.raises(ValueError, match="equally long"):
        pairwise_hamming_distances([np.zeros(3, int), np.zeros(4, int)])


def test_nmi_and_ari_match_sklearn():
    rng = np.random.default_rng(0)
    for trial in range(20):
        lengths = rng.integers(1, 40, size=3)
        truth = [rng.integers(0, 4, n) for n in lengths]
        est = [np.where(rng.random(n) < 0.6, t * 3 + 1, rng.integers(0, 6, n)) for n, t in zip(lengths, truth)]
        flat_t, flat_e = np.concatenate(truth), np.concatenate(est)
        assert nmi(truth, est) == pytest.approx(normalized_mutual_info_score(flat_t, flat_e), abs=1e-10)
        assert ari(truth, est) == pytest.approx(adjusted_rand_score(flat_t, flat_e), abs=1e-10)
    same = [np.array([0, 0, 1])]
    assert nmi(same, [np.array([4, 4, 2])]) == pytest.approx(1.0)
    assert ari(same, [np.array([4, 4, 2])]) == pytest.approx(1.0)


def test_changepoint_scores_hand_case():
    truth = [np.array([0] * 10 + [1] * 10 + [2] * 10)]  # changes at 10, 20
    est = [np.array([0] * 12 + [1] * 3 + [3] * 15)]  # changes at 12, 15: only one may match 10
    precision, recall, f1 = changepoint_scores(truth, est, tolerance=2)
    assert (precision, recall) == (0.5, 0.5)
    assert f1 == pytest.approx(0.5)
    assert changepoint_scores(truth, est, tolerance=5)[:2] == (1.0, 1.0)  # 12 -> 10, 15 -> 20
    assert changepoint_scores(truth, est, tolerance=1)[:2] == (0.0, 0.0)


def test_metrics_reject_mismatched_input():
    with pytest.raises(ValueError, match="sequence 0"):
        hamming_distance([np.array([0, 1])], [np.array([0])])
    with pytest.raises(ValueError, match="pair up"):
        nmi([np.array([0])], [])
    with pytest.raises(ValueError, match="integers"):
        ari([np.array([0.5])], [np.array([1])])
