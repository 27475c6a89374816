"""VAR emission mathematics and the compiled HMM inner loops, checked against brute force."""

import itertools

import numpy as np
import pytest
from scipy import stats

from lfud.plugins.segmenters.ar_emissions import (
    MNIW,
    ARStats,
    backward_sample,
    forward_filter,
    forward_log_marginal,
    lagged_regressors,
    log_inverse_wishart_density,
    log_likelihood_matrix,
    log_matrix_normal_density,
    sample_inverse_wishart,
    sample_matrix_normal,
    stable_cholesky,
    stats_by_label,
    transition_counts,
)


def _random_spd(rng, d, scale=1.0):
    m = rng.standard_normal((d, d))
    return scale * (m @ m.T + d * np.eye(d))


def _random_prior(rng, d=2, m=4, dof=6.0):
    return MNIW(rng.standard_normal((d, m)), _random_spd(rng, m, 0.3), _random_spd(rng, d), dof)


def test_lagged_regressors_order_two():
    y = np.arange(10.0).reshape(5, 2)  # rows [0,1], [2,3], ..., [8,9]
    targets, regs = lagged_regressors(y, 2)
    np.testing.assert_array_equal(targets, y[2:])
    np.testing.assert_array_equal(regs[0], [2, 3, 0, 1])  # [y_1, y_0]
    np.testing.assert_array_equal(regs[-1], [6, 7, 4, 5])
    with pytest.raises(ValueError, match="too short"):
        lagged_regressors(y[:2], 2)


def test_stats_by_label_matches_direct_sums():
    rng = np.random.default_rng(0)
    y, x = rng.standard_normal((30, 2)), rng.standard_normal((30, 3))
    labels = rng.integers(0, 3, 30)
    for k, s in enumerate(stats_by_label(y, x, labels, 4)):
        sel = labels == k
        assert s.count == sel.sum()
        np.testing.assert_allclose(s.yx, y[sel].T @ x[sel])
        np.testing.assert_allclose(s.xx, x[sel].T @ x[sel])
        np.testing.assert_allclose(s.yy, y[sel].T @ y[sel])


def test_mniw_posterior_of_a_given_sigma_matches_kronecker_regression():
    """Posterior of vec(A) given Sigma, computed by generic Bayesian linear regression on vec(A)."""
    rng = np.random.default_rng(1)
    d, m, n = 2, 3, 20
    prior = _random_prior(rng, d, m)
    y, x = rng.standard_normal((n, d)), rng.standard_normal((n, m))
    post = prior.posterior(ARStats.from_data(y, x))
    sigma = _random_spd(rng, d)
    sigma_inv = np.linalg.inv(sigma)
    # vec is column-major: vec(A x) = (x^T (x) I_d) vec(A)
    precision = np.kron(prior.col_precision, sigma_inv)
    rhs = precision @ prior.mean.flatten(order="F")
    for t in range(n):
        design = np.kron(x[t][None, :], np.eye(d))
        precision = precision + design.T @ sigma_inv @ design
        rhs = rhs + design.T @ sigma_inv @ y[t]
    mean = np.linalg.solve(precision, rhs)
    np.testing.assert_allclose(post.mean.flatten(order="F"), mean, rtol=1e-10)
    np.testing.assert_allclose(np.kron(post.col_precision, sigma_inv), precision, rtol=1e-10)
    assert post.dof == prior.dof + n


def test_mniw_marginal_likelihood_satisfies_bayes_rule_at_any_point():
    """log p(Y) = log p(Y | A, S) + log p(A, S) - log p(A, S | Y) for arbitrary (A, S): checks the IW scale update too."""
    rng = np.random.default_rng(2)
    d, m, n = 2, 4, 15
    prior = _random_prior(rng, d, m)
    y, x = rng.standard_normal((n, d)), rng.standard_normal((n, m))
    stats_ = ARStats.from_data(y, x)
    post = prior.posterior(stats_)
    evidence = prior.log_marginal_likelihood(stats_)
    for _ in range(3):
        a, sigma = rng.standard_normal((d, m)), _random_spd(rng, d, 0.5)
        loglik = log_likelihood_matrix(y, x, a[None], sigma[None]).sum()
        bayes = loglik + prior.log_density(a, sigma) - post.log_density(a, sigma)
        assert bayes == pytest.approx(evidence, rel=1e-9, abs=1e-8)


def test_densities_match_scipy():
    rng = np.random.default_rng(3)
    d, m = 3, 2
    scale, sigma = _random_spd(rng, d), _random_spd(rng, d)
    assert log_inverse_wishart_density(sigma, 7.0, scale) == pytest.approx(stats.invwishart(df=7.0, scale=scale).logpdf(sigma))
    mean, col_prec, a = rng.standard_normal((d, m)), _random_spd(rng, m), rng.standard_normal((d, m))
    cov = np.kron(np.linalg.inv(col_prec), sigma)
    expected = stats.multivariate_normal(mean.flatten(order="F"), cov).logpdf(a.flatten(order="F"))
    assert log_matrix_normal_density(a, mean, sigma, col_prec) == pytest.approx(expected)


def test_inverse_wishart_and_matrix_normal_sampler_moments():
    rng = np.random.default_rng(4)
    d, m, dof, n = 2, 2, 9.0, 20000
    scale, col_prec = _random_spd(rng, d), _random_spd(rng, m, 0.5)
    sigmas = np.stack([sample_inverse_wishart(rng, dof, scale) for _ in range(n)])
    np.testing.assert_allclose(sigmas.mean(0), scale / (dof - d - 1), rtol=0.03, atol=0.03 * np.abs(scale).max() / (dof - d - 1))
    # IW variance of a diagonal entry: 2 s_ii^2 / ((n-d-1)^2 (n-d-3))
    var00 = 2 * scale[0, 0] ** 2 / ((dof - d - 1) ** 2 * (dof - d - 3))
    assert sigmas[:, 0, 0].var() == pytest.approx(var00, rel=0.15)
    mean, row_cov = rng.standard_normal((d, m)), _random_spd(rng, d)
    draws = np.stack([sample_matrix_normal(rng, mean, row_cov, col_prec).flatten(order="F") for _ in range(n)])
    np.testing.assert_allclose(draws.mean(0), mean.flatten(order="F"), atol=0.05 * np.sqrt(np.abs(row_cov).max()))
    expected_cov = np.kron(np.linalg.inv(col_prec), row_cov)
    np.testing.assert_allclose(np.cov(draws, rowvar=False), expected_cov, rtol=0.06, atol=0.03 * np.abs(expected_cov).max())


def test_log_likelihood_matrix_matches_scipy():
    rng = np.random.default_rng(5)
    y, x = rng.standard_normal((6, 2)), rng.standard_normal((6, 2))
    a = rng.standard_normal((3, 2, 2))
    sigma = np.stack([_random_spd(rng, 2) for _ in range(3)])
    out = log_likelihood_matrix(y, x, a, sigma)
    for k in range(3):
        for t in range(6):
            assert out[t, k] == pytest.approx(stats.multivariate_normal(a[k] @ x[t], sigma[k]).logpdf(y[t]))


def test_stable_cholesky_rejects_indefinite():
    with pytest.raises(ValueError, match="test matrix is not positive definite"):
        stable_cholesky(np.array([[1.0, 2.0], [2.0, 1.0]]), "test matrix")
    near_singular = np.array([[1.0, 1.0], [1.0, 1.0]])
    chol = stable_cholesky(near_singular)
    assert np.all(np.isfinite(chol))


def _tiny_hmm(rng, T=4, K_all=4):
    log_lik = rng.normal(size=(T, K_all)) * 3
    states = np.array([0, 2, 3])
    trans = rng.dirichlet(np.ones(3), size=3)
    init = rng.dirichlet(np.ones(3))
    return log_lik, states, trans, init


def _path_log_joint(log_lik, states, trans, init, path):
    lp = np.log(init[path[0]]) + log_lik[0, states[path[0]]]
    for t in range(1, len(path)):
        lp += np.log(trans[path[t - 1], path[t]]) + log_lik[t, states[path[t]]]
    return lp


def test_forward_log_marginal_matches_enumeration():
    rng = np.random.default_rng(6)
    log_lik, states, trans, init = _tiny_hmm(rng)
    log_lik[2] -= 800.0  # far below exp's range: the scaling must keep it exact
    paths = list(itertools.product(range(3), repeat=log_lik.shape[0]))
    brute = np.logaddexp.reduce([_path_log_joint(log_lik, states, trans, init, p) for p in paths])
    assert forward_log_marginal(log_lik, states, trans, init) == pytest.approx(brute, rel=1e-12)
    alphas = np.empty((log_lik.shape[0], 3))
    assert forward_filter(log_lik, states, trans, init, alphas) == pytest.approx(brute, rel=1e-12)
    np.testing.assert_allclose(alphas.sum(1), 1.0)


def test_backward_sampling_draws_the_exact_posterior_over_paths():
    rng = np.random.default_rng(7)
    log_lik, states, trans, init = _tiny_hmm(rng, T=3)
    paths = list(itertools.product(range(3), repeat=3))
    logp = np.array([_path_log_joint(log_lik, states, trans, init, p) for p in paths])
    exact = np.exp(logp - np.logaddexp.reduce(logp))
    alphas = np.empty((3, 3))
    forward_filter(log_lik, states, trans, init, alphas)
    n = 40000
    index = {p: j for j, p in enumerate(paths)}
    freq = np.zeros(len(paths))
    for _ in range(n):
        freq[index[tuple(backward_sample(alphas, trans, rng.random(3)))]] += 1
    freq /= n
    assert np.abs(freq - exact).max() < 4 * np.sqrt(exact.max() / n) + 1e-3


def test_transition_counts():
    counts = transition_counts(np.array([0, 0, 1, 2, 2, 0]), 3)
    expected = np.zeros((3, 3))
    expected[0, 0] = expected[0, 1] = expected[1, 2] = expected[2, 2] = expected[2, 0] = 1
    np.testing.assert_array_equal(counts, expected)


# ------------------------------------------------------------- compiled kernels vs references


def test_solve_triangular_and_multigamma_match_numpy_and_scipy():
    from scipy.special import multigammaln

    from lfud.plugins.segmenters.ar_emissions import (
        log_multivariate_gamma,
        solve_triangular,
    )

    rng = np.random.default_rng(10)
    lower = np.linalg.cholesky(_random_spd(rng, 5))
    rhs = rng.standard_normal((5, 3))
    np.testing.assert_allclose(solve_triangular(lower, rhs), np.linalg.solve(lower, rhs), rtol=1e-12)
    np.testing.assert_allclose(solve_triangular(lower, rhs, transpose=True), np.linalg.solve(lower.T, rhs), rtol=1e-12)
    np.testing.assert_allclose(solve_triangular(lower, rhs[:, 0]), np.linalg.solve(lower, rhs[:, 0]), rtol=1e-12)
    for x, d in ((3.7, 1), (6.2, 3), (20.5, 8)):
        assert log_multivariate_gamma(x, d) == pytest.approx(multigammaln(x, d), rel=1e-12)


def test_mniw_log_density_matches_scipy():
    rng = np.random.default_rng(11)
    prior = _random_prior(rng, 3, 2, dof=7.5)
    a, sigma = rng.standard_normal((3, 2)), _random_spd(rng, 3)
    cov = np.kron(np.linalg.inv(prior.col_precision), sigma)
    expected = stats.invwishart(df=7.5, scale=prior.scale).logpdf(sigma) + stats.multivariate_normal(prior.mean.flatten(order="F"), cov).logpdf(a.flatten(order="F"))
    assert prior.log_density(a, sigma) == pytest.approx(expected, rel=1e-10)


def test_mniw_draw_kernel_is_the_bartlett_construction():
    """Given its random numbers, the compiled draw equals the textbook construction done with numpy."""
    from lfud.plugins.segmenters.ar_emissions import _mniw_draw_kernel

    rng = np.random.default_rng(12)
    d, m = 3, 4
    mean, col_prec, scale = rng.standard_normal((d, m)), _random_spd(rng, m), _random_spd(rng, d)
    normals, chi2 = rng.standard_normal((d, d + m)), rng.chisquare(8.0 - np.arange(d))
    l_col, l_scale = np.linalg.cholesky(col_prec), np.linalg.cholesky(scale)
    a, sigma = _mniw_draw_kernel(mean, l_col, l_scale, normals, chi2)
    bartlett = np.tril(normals[:, :d], -1) + np.diag(np.sqrt(chi2))
    factor = l_scale @ np.linalg.inv(bartlett).T
    np.testing.assert_allclose(sigma, factor @ factor.T, rtol=1e-10)
    np.testing.assert_allclose(a, mean + factor @ normals[:, d:] @ np.linalg.inv(l_col), rtol=1e-10, atol=1e-12)


def test_batched_posterior_draws_equal_per_state_posterior_draws():
    """sample_mniw_posteriors = MNIW.posterior(stats_k) then the Bartlett draw, with the same random numbers."""
    from lfud.plugins.segmenters.ar_emissions import (
        _mniw_draw_kernel,
        sample_mniw_posteriors,
    )

    rng = np.random.default_rng(13)
    d, m, T, K = 2, 4, 40, 3
    prior = _random_prior(rng, d, m, dof=5.0)
    y, x = rng.standard_normal((T, d)), rng.standard_normal((T, m))
    labels = rng.integers(0, K - 1, T)  # state K-1 has no steps: a prior draw
    a, sigma = sample_mniw_posteriors(np.random.default_rng(99), prior, y, x, labels, K)
    replay = np.random.default_rng(99)
    normals = replay.standard_normal((K, d, d + m))
    counts = np.bincount(labels, minlength=K)
    chi2 = replay.chisquare(prior.dof + counts[:, None] - np.arange(d)[None, :])
    for k, s in enumerate(stats_by_label(y, x, labels, K)):
        post = prior.posterior(s)
        ak, sk = _mniw_draw_kernel(post.mean, np.linalg.cholesky(post.col_precision), np.linalg.cholesky(post.scale), normals[k], chi2[k])
        np.testing.assert_allclose(a[k], ak, rtol=1e-9, atol=1e-10)
        np.testing.assert_allclose(sigma[k], sk, rtol=1e-9, atol=1e-10)
    with pytest.raises(ValueError, match="labels must lie in 0..2"):
        sample_mniw_posteriors(rng, prior, y, x, np.full(T, 3), K)


def test_mniw_sample_moments():
    rng = np.random.default_rng(14)
    d, m, dof, n = 2, 2, 9.0, 20000
    prior = MNIW(rng.standard_normal((d, m)), _random_spd(rng, m, 0.5), _random_spd(rng, d), dof)
    draws = [prior.sample(rng) for _ in range(n)]
    sigmas = np.stack([s for _, s in draws])
    mean_sigma = prior.scale / (dof - d - 1)
    np.testing.assert_allclose(sigmas.mean(0), mean_sigma, rtol=0.03, atol=0.03 * np.abs(mean_sigma).max())
    vec_a = np.stack([a.flatten(order="F") for a, _ in draws])
    expected_cov = np.kron(np.linalg.inv(prior.col_precision), mean_sigma)  # E[K^-1 (x) Sigma]
    np.testing.assert_allclose(vec_a.mean(0), prior.mean.flatten(order="F"), atol=0.05 * np.sqrt(np.abs(expected_cov).max()))
    np.testing.assert_allclose(np.cov(vec_a, rowvar=False), expected_cov, rtol=0.08, atol=0.04 * np.abs(expected_cov).max())
