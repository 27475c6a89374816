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

1. anchors: an unordered pair ``i < j`` of sequences, uniformly; ``k_i`` uniform over ``f_i``;
   ``k_j`` over ``f_j`` either uniformly (``selection="uniform"``) or by Hughes'
   ``'splitBias+margLik'`` (``selection="split_bias_marglik"``, :meth:`SplitMerge.partner_distribution`):
   ``k_j = k_i`` (a split) with weight twice the total of the others, each other ``k`` in proportion to
   ``p(Y_ki u Y_k) / (p(Y_ki) p(Y_k))`` (collapsed MNIW marginals of the features' current data), mixed
   99 : 1 with uniform so no reverse move is ever unlikely to the point of being impossible.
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
   is replayed exactly for the reverse of a merge. The selection probabilities of step 1 enter both
   directions: a merge of ``{a, b}`` is selected by ``(k_i, k_j) = (a, b)`` or ``(b, a)`` (summed), its
   reverse split by ``k_i = k_j`` = the merged feature, each evaluated in the state it starts from
   (the split state's new features with the data the allocation gave them).

Annealing (Hughes' ``doAnneal``): the whole log Hastings term (selection and allocation) is
multiplied by the chain's ``inverse_temperature`` in [0, 1]; below 1 the move does not leave the
posterior invariant, so a schedule must reach 1 well before the samples that are kept.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import lgamma, log

import numba
import numpy as np

from lfud.errors import ConfigError
from lfud.plugins.segmenters.ar_emissions import (
    MNIW,
    ARStats,
    log_likelihood_matrix,
    log_sticky_rows_marginal,
    stats_by_label,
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


def normalized_log_weights(log_weights: np.ndarray) -> np.ndarray:
    """``(n,)`` log-probabilities ``log w - log sum w`` of ``(n,)`` log-weights, computed from the largest so
    that weights of 1e9 nats (the log-likelihoods of long runs under tiny noise covariances) keep their
    differences; ``exp`` of the result sums to 1 to rounding of the differences, not of the weights."""
    shifted = log_weights - np.max(log_weights)
    return shifted - np.log(np.sum(np.exp(shifted)))


def log_transition_marginal(z: np.ndarray, owned: np.ndarray, alpha: float, kappa: float) -> float:
    """``log p(z_i | f_i)`` with the sticky Dirichlet rows integrated out and a uniform first state.

    Args:
        z: ``(T,)`` feature ids, each in ``owned``; owned: ``(K_i,)`` sorted feature ids of the sequence.
    """
    local = np.searchsorted(owned, z).astype(np.int64)
    return -log(owned.size) + log_sticky_rows_marginal(transition_counts(local, owned.size), float(alpha), float(kappa))


def log_feature_weight(count: int, num_sequences: int, mass: float, concentration: float) -> float:
    """``log(gamma c B(m, N - m + c))``: the beta-process intensity of one feature owned by ``m`` sequences."""
    return log(mass * concentration) + lgamma(count) + lgamma(num_sequences - count + concentration) - lgamma(num_sequences + concentration)


def posterior_mean(prior: MNIW, stats: ARStats) -> tuple[np.ndarray, np.ndarray]:
    """Posterior means ``(E[A] (d, m), E[Sigma] (d, d))`` of one feature under ``prior`` given its ``stats``."""
    return prior.posterior(stats).expected_parameters()


@dataclass
class SplitState:
    """A proposed (or replayed) split of one feature: per owner sequence its pair and its z."""

    owns: dict[int, tuple[bool, bool]]
    z: dict[int, np.ndarray]  # per owner: (T_l,) with the k-steps relabelled to A_ID / B_ID
    log_q: float


A_ID, B_ID = -1, -2  # temporary ids of the two split features inside a proposal

#: how the second anchor's feature is chosen (module docstring, step 1)
SELECTIONS = ("uniform", "split_bias_marglik")
_UNIFORM_MIX = 0.01  # Hughes: 1 % uniform in the data-driven selection keeps reverse moves possible


class SplitMerge:
    """Sequential-allocation split-merge proposals for a :class:`~lfud.plugins.segmenters.bparhmm.BPARHMMChain`.

    Reads and replaces the chain's ``features`` ``(N, K)``, ``z`` and the emission arrays' length
    (new features get placeholder parameters: the chain redraws ``eta`` and ``theta`` next).
    """

    def __init__(self, chain, selection: str = "uniform") -> None:
        if selection not in SELECTIONS:
            raise ConfigError(f"split-merge selection must be one of {SELECTIONS}, got {selection!r}")
        self.chain = chain
        self.selection = selection
        self.proposed = {"split": 0, "merge": 0}
        self.accepted = {"split": 0, "merge": 0}
        #: ``ARStats -> log p(Y | X)`` that ranks merge partners; None: the chain's collapsed marginal
        #: (tests swap in another to check the selection's Hastings terms with the likelihood off)
        self.selection_log_marginal = None
        self._stats: dict[int, ARStats] = {}  # feature id -> ARStats of its steps, for the trial under way
        self._log_ml: dict = {}  # cache of collapsed marginals by feature id (or id pair), same trial

    # ------------------------------------------------------------------------ target pieces

    def _log_data(self, rows: np.ndarray) -> float:
        """``log p(Y | X)`` of the steps ``rows`` (indices into the concatenated data) under one feature."""
        if rows.size == 0:
            return 0.0
        ch = self.chain
        return self.chain.collapsed_log_marginal(ARStats.from_data(ch.data.targets[rows], ch.data.regressors[rows]))

    # ------------------------------------------------------------------- feature selection

    def _feature_log_ml(self, key) -> float:
        """Collapsed ``log p(Y_k | X_k)`` of feature ``key`` (an id, or a pair of ids for their union), cached per trial."""
        value = self._log_ml.get(key)
        if value is None:
            stats = self._stats[key[0]] + self._stats[key[1]] if isinstance(key, tuple) else self._stats[key]
            score = self.selection_log_marginal or self.chain.collapsed_log_marginal
            value = self._log_ml[key] = score(stats) if stats.count > 0 else 0.0
        return value

    def partner_distribution(self, a: int, owned_j: np.ndarray) -> np.ndarray:
        """``(K_j,)`` probabilities of ``k_j`` over ``owned_j`` (feature ids of anchor ``j``) given ``k_i = a``.

        ``"uniform"``: ``1 / K_j``. ``"split_bias_marglik"``: ``k_j = a`` (if owned) gets twice the
        total weight of the others, each other ``k`` the weight ``exp(log p(Y_a u Y_k) - log p(Y_a) -
        log p(Y_k))``; then 99 % of that plus 1 % uniform. Needs ``self._stats`` for every id involved.
        """
        k_j = owned_j.size
        if self.selection == "uniform":
            return np.full(k_j, 1.0 / k_j)
        is_a = owned_j == a
        others = ~is_a
        q = np.zeros(k_j)
        if others.any():
            ratio = np.array([self._feature_log_ml((a, int(k))) - self._feature_log_ml(a) - self._feature_log_ml(int(k)) if o else -np.inf
                              for k, o in zip(owned_j, others)])
            q[others] = np.exp(ratio[others] - ratio[others].max())
            q[is_a] = 2.0 * q.sum()
        else:
            q[is_a] = 1.0
        return (1.0 - _UNIFORM_MIX) * q / q.sum() + _UNIFORM_MIX / k_j

    def _log_partner(self, a: int, b: int, owned_j: np.ndarray) -> float:
        """``log q(k_j = b | k_i = a)``."""
        if self.selection == "uniform":
            return -log(owned_j.size)
        if a == b:  # the split choice does not depend on the data: 2/3 of the mass (or all if j owns only a)
            q = 1.0 if owned_j.size == 1 else 2.0 / 3.0
            return log((1.0 - _UNIFORM_MIX) * q + _UNIFORM_MIX / owned_j.size)
        return float(np.log(self.partner_distribution(a, owned_j)[np.flatnonzero(owned_j == b)[0]]))

    def _log_select_split(self, owned_i: np.ndarray, owned_j: np.ndarray, k: int) -> float:
        """``log P(k_i = k_j = k)`` for anchors owning ``owned_i``, ``owned_j``."""
        return -log(owned_i.size) + self._log_partner(k, k, owned_j)

    def _log_select_merge(self, owned_i: np.ndarray, owned_j: np.ndarray, x: int, y: int) -> float:
        """``log P({k_i, k_j} = {x, y})``: either order proposes the same merged state."""
        terms = [-log(owned_i.size) + self._log_partner(p, q, owned_j) for p, q in ((x, y), (y, x)) if p in owned_i and q in owned_j]
        return float(np.logaddexp.reduce(terms))

    def _refresh_stats(self) -> None:
        """Per-feature statistics of the current ``z`` (only the data-driven selection reads them)."""
        self._log_ml = {}
        if self.selection == "uniform":
            self._stats = {}
            return
        ch = self.chain
        per = stats_by_label(ch.data.targets, ch.data.regressors, np.concatenate(ch.z), ch.num_features)
        self._stats = dict(enumerate(per))

    def _temper(self, log_hastings: float) -> float:
        """Hughes' annealing: the log Hastings term times the chain's inverse temperature (an impossible reverse stays impossible)."""
        if log_hastings == -np.inf:
            return -np.inf
        return getattr(self.chain, "inverse_temperature", 1.0) * log_hastings

    # --------------------------------------------------------------------------- the move

    def trial(self) -> None:
        ch = self.chain
        rng, n_seq = ch.rng, ch.data.num_sequences
        if n_seq < 2:
            return
        i, j = sorted(rng.choice(n_seq, size=2, replace=False).tolist())
        k_i = int(rng.choice(np.flatnonzero(ch.features[i])))
        self._refresh_stats()
        owned_j = np.flatnonzero(ch.features[j])
        if self.selection == "uniform":
            k_j = int(rng.choice(owned_j))  # the original draw, so uniform runs keep their random stream
        else:
            k_j = int(owned_j[rng.choice(owned_j.size, p=self.partner_distribution(k_i, owned_j))])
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
                (a_mean, a_cov), (b_mean, b_cov) = posterior_mean(ch.prior, stats_of(0)), posterior_mean(ch.prior, stats_of(1))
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
            logp = normalized_log_weights(np.array([weights[p] for p in allowed]))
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
    def _split_owned(owned: np.ndarray, k: int, owns: tuple[bool, bool]) -> np.ndarray:
        """A sequence's feature ids in the split state: ``k`` replaced by ``A_ID`` / ``B_ID`` as ``owns`` says."""
        return np.array([f for f in owned if f != k] + [A_ID] * owns[0] + [B_ID] * owns[1], dtype=np.int64)

    def _try_split(self, i: int, j: int, k: int) -> None:
        ch = self.chain
        self.proposed["split"] += 1
        owners = self._owners(k)
        z_merged = {int(l): ch.z[l] for l in owners}
        split = self._allocate(i, j, k, z_merged, None)
        # the proposal recorded the visiting order in split.z's insertion order, so replays follow it
        log_target_split, log_target_merged = self._split_terms(i, j, k, z_merged, split)
        log_q_split = self._log_split_proposal(i, j, k, z_merged, split)
        owned_i, owned_j = np.flatnonzero(ch.features[i]), np.flatnonzero(ch.features[j])
        split_i, split_j = self._split_owned(owned_i, k, split.owns[i]), self._split_owned(owned_j, k, split.owns[j])
        if self.selection != "uniform":  # the reverse merge is selected in the split state: a and b with their new data
            rows = {f: np.concatenate([ch.data.offsets[l] + np.flatnonzero(split.z[l] == f) for l in z_merged]) for f in (A_ID, B_ID)}
            for f in (A_ID, B_ID):
                self._stats[f] = ARStats.from_data(ch.data.targets[rows[f]], ch.data.regressors[rows[f]])
        log_hastings = self._log_select_merge(split_i, split_j, A_ID, B_ID) - self._log_select_split(owned_i, owned_j, k) - log_q_split
        log_ratio = log_target_split - log_target_merged + self._temper(log_hastings)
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
        owned_i, owned_j = np.flatnonzero(saved[i]), np.flatnonzero(saved[j])
        log_select = self._log_select_split(np.flatnonzero(merged_features[i]), np.flatnonzero(merged_features[j]), a) - self._log_select_merge(owned_i, owned_j, a, b)
        log_u = np.log(ch.rng.random())
        ch.features = merged_features  # _split_terms and the replay read the merged F
        try:
            order = ch.rng.permutation(len(owners))
            split.z = {int(owners[o]): split.z[int(owners[o])] for o in order}  # replay order: a fresh random one
            log_target_split, log_target_merged = self._split_terms(i, j, a, z_merged, split)
            log_ratio = log_target_merged - log_target_split + self._temper(log_select)
            # log q(split | merged) <= 0 and the temperature factor is >= 0: if the ratio fails even
            # without that term, the replay is not needed
            if log_ratio > log_u:
                split.log_q = self._allocate(i, j, a, z_merged, split).log_q
                log_ratio += self._temper(self._log_split_proposal(i, j, a, z_merged, split) if np.isfinite(split.log_q) else -np.inf)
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
