"""Split-merge moves of the BP-AR-HMM by sequential allocation (after Hughes, Fox, Sudderth, NIPS 2012).

A Metropolis-Hastings move on ``(F, z)`` with the emission parameters ``theta`` and the transition
weights ``eta`` integrated out (``reference/bparhmm.md`` §4). The chain redraws ``eta`` and ``theta``
from their conditionals right after the move, so the composite step leaves the joint posterior
invariant. Target (as a density over *unordered* sets of features, the beta-process view; the
constants shared by both states are dropped)::

    log p(F, z, y) = sum_k [log(gamma c) + log B(m_k, N - m_k + c)]                     (features)
                   + sum_i [-log K_i + sum_{j in f_i} log DirMult(n^(i)_j. ; alpha + kappa e_j)]   (z | F)
                   + sum_k log p(Y_k | X_k)                                             (MNIW marginal)

One trial:

1. anchors: an unordered pair ``i < j`` of sequences, uniformly; ``k_i`` uniform over ``f_i``,
   ``k_j`` uniform over ``f_j``.
2. ``k_i == k_j = k``: propose to **split** ``k`` into ``a`` (anchor ``i`` keeps it) and ``b``
   (anchor ``j`` keeps it). The steps of ``k`` in anchor ``i`` seed ``a``, those in ``j`` seed ``b``;
   then every sequence owning ``k`` (anchors included), in random order, picks
   ``[f_a, f_b] in {[1,0], [0,1], [1,1]}`` (anchors: only pairs keeping their own feature) with
   probability proportional to its ``k``-steps' likelihood under point estimates of ``a`` and ``b``
   (MNIW posterior means given what is allocated so far), and for ``[1,1]`` draws which of its
   ``k``-steps go to ``a`` or ``b`` from a two-state sticky chain over each run of ``k``-steps.
   ``k_i != k_j``: propose to **merge** them into one feature (deterministic).
3. Accept with the MH ratio; the split's proposal probability is the product of the allocation
   choices (summed over the two labellings when both anchors could own either new feature), which
   is replayed exactly for the reverse of a merge.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from math import lgamma, log

import numba
import numpy as np

from lfud.plugins.segmenters.ar_emissions import (
    MNIW,
    ARStats,
    log_likelihood_matrix,
    transition_counts,
)

#: pair choices of a sequence owning the split feature: (owns a, owns b)
_PAIRS = ((True, False), (False, True), (True, True))


@numba.njit(cache=True)
def two_state_runs(log_lik_a: np.ndarray, log_lik_b: np.ndarray, run_id: np.ndarray, stay: float, uniforms: np.ndarray, forced: np.ndarray) -> tuple[np.ndarray, float, float]:
    """Forward-filter backward-sample a/b over runs of steps, each run an independent two-state chain.

    Args:
        log_lik_a, log_lik_b: ``(n,)`` log-likelihoods of the steps under ``a`` and ``b``.
        run_id: ``(n,)`` non-decreasing ints; consecutive equal ids form a run (uniform start,
            ``P(stay) = stay`` within a run).
        uniforms: ``(n,)`` U(0, 1) numbers for the draw; forced: ``(n,)`` int8, ``-1`` to draw, else
            the path to score (0 = a, 1 = b).
    Returns:
        ``(path (n,) int8, log q(path), log marginal)``: the path, its probability under the
        posterior of this chain, and the chain's log marginal likelihood.
    """
    n = log_lik_a.shape[0]
    filt = np.empty((n, 2))
    log_marginal = 0.0
    for t in range(n):
        peak = max(log_lik_a[t], log_lik_b[t])
        ea, eb = np.exp(log_lik_a[t] - peak), np.exp(log_lik_b[t] - peak)
        if t == 0 or run_id[t] != run_id[t - 1]:
            pa, pb = 0.5, 0.5
        else:
            pa = filt[t - 1, 0] * stay + filt[t - 1, 1] * (1.0 - stay)
            pb = filt[t - 1, 0] * (1.0 - stay) + filt[t - 1, 1] * stay
        wa, wb = pa * ea, pb * eb
        norm = wa + wb
        filt[t, 0], filt[t, 1] = wa / norm, wb / norm
        log_marginal += np.log(norm) + peak
    path = np.empty(n, dtype=np.int8)
    log_q = 0.0
    for t in range(n - 1, -1, -1):
        wa, wb = filt[t, 0], filt[t, 1]
        if t < n - 1 and run_id[t + 1] == run_id[t]:
            nxt = path[t + 1]
            wa *= stay if nxt == 0 else 1.0 - stay
            wb *= stay if nxt == 1 else 1.0 - stay
        pa = wa / (wa + wb)
        if forced[t] >= 0:
            path[t] = forced[t]
        else:
            path[t] = 0 if uniforms[t] < pa else 1
        log_q += np.log(pa) if path[t] == 0 else np.log(1.0 - pa)
    return path, log_q, log_marginal


def log_transition_marginal(z: np.ndarray, owned: np.ndarray, alpha: float, kappa: float) -> float:
    """``log p(z_i | f_i)`` with the sticky Dirichlet rows integrated out and a uniform first state.

    Args:
        z: ``(T,)`` feature ids, each in ``owned``; owned: ``(K_i,)`` sorted feature ids of the sequence.
    """
    local = np.searchsorted(owned, z).astype(np.int64)
    return _log_transition_marginal_kernel(local, owned.size, float(alpha), float(kappa))


@numba.njit(cache=True)
def _log_transition_marginal_kernel(local: np.ndarray, k_i: int, alpha: float, kappa: float) -> float:
    counts = transition_counts(local, k_i)
    row_total = k_i * alpha + kappa
    total = -np.log(k_i)
    lg_alpha, lg_sticky = math.lgamma(alpha), math.lgamma(alpha + kappa)
    for r in range(k_i):
        n_row = 0.0
        for c in range(k_i):
            n = counts[r, c]
            n_row += n
            if n > 0.0:
                total += math.lgamma(alpha + kappa + n) - lg_sticky if r == c else math.lgamma(alpha + n) - lg_alpha
        total += math.lgamma(row_total) - math.lgamma(row_total + n_row)
    return total


def log_feature_weight(count: int, num_sequences: int, mass: float, concentration: float) -> float:
    """``log(gamma c B(m, N - m + c))``: the beta-process intensity of one feature owned by ``m`` sequences."""
    return log(mass * concentration) + lgamma(count) + lgamma(num_sequences - count + concentration) - lgamma(num_sequences + concentration)


@dataclass
class SplitState:
    """A proposed (or replayed) split of one feature: per owner sequence its pair and its z."""

    owns: dict[int, tuple[bool, bool]]
    z: dict[int, np.ndarray]  # per owner: (T_l,) with the k-steps relabelled to A_ID / B_ID
    log_q: float


A_ID, B_ID = -1, -2  # temporary ids of the two split features inside a proposal


class SplitMerge:
    """Sequential-allocation split-merge proposals for a :class:`~lfud.plugins.segmenters.bparhmm.BPARHMMChain`.

    Reads and replaces the chain's ``features`` ``(N, K)``, ``z`` and the emission arrays' length
    (new features get placeholder parameters: the chain redraws ``eta`` and ``theta`` next).
    """

    def __init__(self, chain) -> None:
        self.chain = chain
        self.proposed = {"split": 0, "merge": 0}
        self.accepted = {"split": 0, "merge": 0}

    # ------------------------------------------------------------------------ target pieces

    def _log_data(self, rows: np.ndarray) -> float:
        """``log p(Y | X)`` of the steps ``rows`` (indices into the concatenated data) under one feature."""
        if rows.size == 0:
            return 0.0
        ch = self.chain
        return self.chain.collapsed_log_marginal(ARStats.from_data(ch.data.targets[rows], ch.data.regressors[rows]))

    def _point_estimate(self, stats: ARStats) -> tuple[np.ndarray, np.ndarray]:
        """Posterior means ``(E[A] (d, m), E[Sigma] (d, d))`` of one feature given the ``stats`` allocated to it."""
        prior: MNIW = self.chain.prior
        s_xx = stats.xx + prior.col_precision
        s_yx = stats.yx + prior.mean @ prior.col_precision
        s_yy = stats.yy + prior.mean @ prior.col_precision @ prior.mean.T
        mean = np.linalg.solve(s_xx, s_yx.T).T
        scale = prior.scale + s_yy - mean @ s_yx.T
        d = mean.shape[0]
        return mean, 0.5 * (scale + scale.T) / (prior.dof + stats.count - d - 1.0)

    # --------------------------------------------------------------------------- the move

    def trial(self) -> None:
        ch = self.chain
        rng, n_seq = ch.rng, ch.data.num_sequences
        if n_seq < 2:
            return
        i, j = sorted(rng.choice(n_seq, size=2, replace=False).tolist())
        k_i = int(rng.choice(np.flatnonzero(ch.features[i])))
        k_j = int(rng.choice(np.flatnonzero(ch.features[j])))
        if k_i == k_j:
            self._try_split(i, j, k_i)
        else:
            self._try_merge(i, j, k_i, k_j)

    def _owners(self, k: int) -> np.ndarray:
        return np.flatnonzero(self.chain.features[:, k])

    def _allocate(self, i: int, j: int, k: int, z_merged: dict[int, np.ndarray], forced: SplitState | None) -> SplitState:
        """Run (``forced is None``) or replay the sequential allocation of feature ``k``'s steps to a / b.

        ``z_merged``: per owner of ``k`` its ``(T_l,)`` z in the merged state (``k``-steps labelled ``k``).
        """
        ch = self.chain
        rng, data = ch.rng, ch.data
        d, m = ch.prior.dims
        owners = sorted(z_merged)
        k_rows = {l: np.flatnonzero(z_merged[l] == k) for l in owners}
        offsets = {l: int(data.offsets[l]) for l in owners}
        seeds = {i: 0, j: 1}  # anchors not yet allocated keep their k-steps in a (i) / b (j)
        alloc_rows: dict[int, list[np.ndarray]] = {0: [], 1: []}

        def stats_of(which: int) -> ARStats:
            rows = [offsets[l] + k_rows[l] for l, s in seeds.items() if s == which] + alloc_rows[which]
            rows = np.concatenate(rows) if rows else np.zeros(0, dtype=np.int64)
            if rows.size == 0:
                return ARStats.empty(d, m)
            return ARStats.from_data(data.targets[rows], data.regressors[rows])

        stay = (ch.alpha + ch.kappa) / (2.0 * ch.alpha + ch.kappa)
        order = rng.permutation(len(owners)) if forced is None else None
        visit = [owners[o] for o in order] if order is not None else list(forced.z)  # replay in the recorded order
        owns: dict[int, tuple[bool, bool]] = {}
        z_out: dict[int, np.ndarray] = {}
        log_q = 0.0
        for l in visit:
            rows = k_rows[l]
            seeds.pop(l, None)
            allowed = [p for p in _PAIRS if (l != i or p[0]) and (l != j or p[1])]
            if rows.size:
                (a_mean, a_cov), (b_mean, b_cov) = self._point_estimate(stats_of(0)), self._point_estimate(stats_of(1))
                glob = offsets[l] + rows
                ll = log_likelihood_matrix(data.targets[glob], data.regressors[glob], np.stack([a_mean, b_mean]), np.stack([a_cov, b_cov]))
                run_id = np.concatenate([[0], np.cumsum(np.diff(rows) > 1)]).astype(np.int64)
                both_forced = np.full(rows.size, -1, dtype=np.int8)
                if forced is not None and forced.owns[l] == (True, True):
                    both_forced = np.where(forced.z[l][rows] == A_ID, 0, 1).astype(np.int8)
                path, log_q_path, log_both = two_state_runs(ll[:, 0].copy(), ll[:, 1].copy(), run_id, stay, rng.random(rows.size) if forced is None else np.zeros(rows.size), both_forced)
                weights = {(True, False): float(ll[:, 0].sum()), (False, True): float(ll[:, 1].sum()), (True, True): float(log_both)}
            else:
                path, log_q_path = np.zeros(0, dtype=np.int8), 0.0
                weights = {p: 0.0 for p in _PAIRS}
            logw = np.array([weights[p] for p in allowed])
            logp = logw - np.logaddexp.reduce(logw)
            if forced is None:
                choice = allowed[int(rng.choice(len(allowed), p=np.exp(logp)))]
            else:
                choice = forced.owns[l]
                if choice not in allowed:
                    return SplitState({}, {}, -np.inf)
            log_q += float(logp[allowed.index(choice)])
            if choice == (True, True):
                log_q += log_q_path
                to_b = path == 1
            else:
                to_b = np.full(rows.size, choice == (False, True))
            z_new = z_merged[l].copy()
            z_new[rows[~to_b]] = A_ID
            z_new[rows[to_b]] = B_ID
            alloc_rows[0].append(offsets[l] + rows[~to_b])
            alloc_rows[1].append(offsets[l] + rows[to_b])
            owns[l] = choice
            z_out[l] = z_new
        return SplitState(owns, z_out, log_q)

    def _log_target_local(self, owned_by: dict[int, np.ndarray], z_by: dict[int, np.ndarray], feature_owners: dict[int, int], feature_rows: dict[int, np.ndarray]) -> float:
        """The target's terms that differ between the split and merged states: the features in
        ``feature_owners`` (id -> owner count) with their data ``feature_rows``, and ``z | F`` of the sequences in ``owned_by``."""
        ch = self.chain
        n_seq = ch.data.num_sequences
        total = 0.0
        for f, count in feature_owners.items():
            total += log_feature_weight(count, n_seq, ch.gamma, ch.c) + self._log_data(feature_rows[f])
        for l, owned in owned_by.items():
            total += log_transition_marginal(z_by[l], owned, ch.alpha, ch.kappa)
        return total

    def _split_terms(self, i: int, j: int, k: int, z_merged: dict[int, np.ndarray], split: SplitState) -> tuple[float, float]:
        """``(log target of the split state, log target of the merged state)`` (local terms only)."""
        ch = self.chain
        offsets = ch.data.offsets
        merged_owned = {l: np.flatnonzero(ch.features[l]) for l in z_merged}
        merged_rows = {k: np.concatenate([offsets[l] + np.flatnonzero(z_merged[l] == k) for l in z_merged])}
        merged = self._log_target_local(merged_owned, z_merged, {k: len(z_merged)}, merged_rows)
        split_owned, split_z = {}, {}
        for l in z_merged:
            base = [f for f in merged_owned[l] if f != k]
            extra = [A_ID] * split.owns[l][0] + [B_ID] * split.owns[l][1]
            split_owned[l] = np.array(sorted(base + extra), dtype=np.int64)
            split_z[l] = split.z[l]
        rows = {f: np.concatenate([offsets[l] + np.flatnonzero(split.z[l] == f) for l in z_merged]) for f in (A_ID, B_ID)}
        counts = {A_ID: sum(o[0] for o in split.owns.values()), B_ID: sum(o[1] for o in split.owns.values())}
        return self._log_target_local(split_owned, split_z, counts, rows), merged

    def _log_split_proposal(self, i: int, j: int, k: int, z_merged: dict[int, np.ndarray], split: SplitState) -> float:
        """``log q(split | merged)`` summed over the labellings of the two new features the anchors allow."""
        log_q = [split.log_q]
        swapped = SplitState({l: (o[1], o[0]) for l, o in split.owns.items()},
                             {l: np.where(z == A_ID, B_ID, np.where(z == B_ID, A_ID, z)) for l, z in split.z.items()}, 0.0)
        if swapped.owns[i][0] and swapped.owns[j][1]:
            log_q.append(self._allocate(i, j, k, z_merged, swapped).log_q)
        return float(np.logaddexp.reduce(log_q))

    @staticmethod
    def _log_merge_selection(owns_i: tuple[bool, bool], owns_j: tuple[bool, bool], k_owned_i: int, k_owned_j: int) -> float:
        """``log P(anchors pick {a, b} in either order)`` in the split state; ``k_owned_*``: feature counts there."""
        ways = int(owns_i[0] and owns_j[1]) + int(owns_i[1] and owns_j[0])
        return log(ways) - log(k_owned_i) - log(k_owned_j)

    def _try_split(self, i: int, j: int, k: int) -> None:
        ch = self.chain
        self.proposed["split"] += 1
        owners = self._owners(k)
        z_merged = {int(l): ch.z[l] for l in owners}
        split = self._allocate(i, j, k, z_merged, None)
        # the proposal recorded the visiting order in split.z's insertion order, so replays follow it
        log_target_split, log_target_merged = self._split_terms(i, j, k, z_merged, split)
        log_q_split = self._log_split_proposal(i, j, k, z_merged, split)
        k_i, k_j = int(ch.features[i].sum()), int(ch.features[j].sum())
        k_i_split = k_i - 1 + sum(split.owns[i])
        k_j_split = k_j - 1 + sum(split.owns[j])
        log_ratio = (
            log_target_split - log_target_merged
            + self._log_merge_selection(split.owns[i], split.owns[j], k_i_split, k_j_split)
            - (-log(k_i) - log(k_j))
            - log_q_split
        )
        if np.log(ch.rng.random()) < log_ratio:
            self.accepted["split"] += 1
            self._apply_split(k, split)

    def _try_merge(self, i: int, j: int, a: int, b: int) -> None:
        ch = self.chain
        self.proposed["merge"] += 1
        owners = np.union1d(self._owners(a), self._owners(b))
        # the split state as a SplitState (a -> A_ID, b -> B_ID), the merged one with label a
        split = SplitState(
            {int(l): (bool(ch.features[l, a]), bool(ch.features[l, b])) for l in owners},
            {int(l): np.where(ch.z[l] == a, A_ID, np.where(ch.z[l] == b, B_ID, ch.z[l])) for l in owners}, 0.0,
        )
        z_merged = {int(l): np.where((ch.z[l] == a) | (ch.z[l] == b), a, ch.z[l]) for l in owners}
        merged_features = ch.features.copy()
        merged_features[owners, a] = True
        merged_features[:, b] = False
        saved = ch.features
        k_i, k_j = int(saved[i].sum()), int(saved[j].sum())
        k_i_merged, k_j_merged = int(merged_features[i].sum()), int(merged_features[j].sum())
        log_u = np.log(ch.rng.random())
        ch.features = merged_features  # _split_terms and the replay read the merged F
        try:
            order = ch.rng.permutation(len(owners))
            split.z = {int(owners[o]): split.z[int(owners[o])] for o in order}  # replay order: a fresh random one
            log_target_split, log_target_merged = self._split_terms(i, j, a, z_merged, split)
            log_ratio = (
                log_target_merged - log_target_split
                + (-log(k_i_merged) - log(k_j_merged))
                - self._log_merge_selection(split.owns[i], split.owns[j], k_i, k_j)
            )
            # log q(split | merged) <= 0: if the ratio fails even without it, the replay is not needed
            if log_ratio > log_u:
                split.log_q = self._allocate(i, j, a, z_merged, split).log_q
                log_ratio += self._log_split_proposal(i, j, a, z_merged, split) if np.isfinite(split.log_q) else -np.inf
        finally:
            ch.features = saved
        if log_u < log_ratio:
            self.accepted["merge"] += 1
            for l in owners:
                ch.z[l] = z_merged[int(l)]
            ch.features = merged_features
            ch.remove_feature(b)

    def _apply_split(self, k: int, split: SplitState) -> None:
        """Replace feature ``k`` by ``a`` (kept at index ``k``) and ``b`` (appended)."""
        ch = self.chain
        b = ch.num_features
        ch.append_empty_feature()
        for l, (own_a, own_b) in split.owns.items():
            ch.features[l, k] = own_a
            ch.features[l, b] = own_b
            z = split.z[l].copy()
            z[z == A_ID] = k
            z[z == B_ID] = b
            ch.z[l] = z
