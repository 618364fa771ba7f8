"""Uncertainty analysis on analytic models: distributions, Monte Carlo, first order, intervals."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from blocks.uncertainty import (
    LogNormal,
    Normal,
    Triangular,
    UncertaintyError,
    Uniform,
    first_order,
    monte_carlo,
    probability_of_meeting,
    sample_parameters,
)

DISTRIBUTIONS = {
    "normal": (Normal(2.0, 0.5), stats.norm(2.0, 0.5)),
    "uniform": (Uniform(-1.0, 3.0), stats.uniform(-1.0, 4.0)),
    "lognormal": (LogNormal(1e-3, 0.3), stats.lognorm(0.3, scale=1e-3)),
    "triangular": (Triangular(0.0, 1.0, 4.0), stats.triang(0.25, loc=0.0, scale=4.0)),
}


@pytest.mark.parametrize("name", sorted(DISTRIBUTIONS))
def test_distribution_matches_scipy(name):
    ours, ref = DISTRIBUTIONS[name]
    u = np.linspace(0.001, 0.999, 201)
    np.testing.assert_allclose(ours.ppf(u), ref.ppf(u), rtol=1e-10)
    assert math.isclose(ours.expected, ref.mean(), rel_tol=1e-12)
    assert math.isclose(ours.variance, ref.var(), rel_tol=1e-10)


def test_samples_have_the_distribution_and_are_seeded():
    dists = {k: v[0] for k, v in DISTRIBUTIONS.items()}
    a = sample_parameters(dists, 4000, seed=3)
    b = sample_parameters(dists, 4000, seed=3)
    for k in dists:
        np.testing.assert_array_equal(a[k], b[k])
        assert stats.kstest(a[k], DISTRIBUTIONS[k][1].cdf).pvalue > 1e-3
    fewer = sample_parameters({"uniform": dists["uniform"], "normal": dists["normal"]}, 4000, 3)
    c = sample_parameters(dists, 4000, seed=4)
    assert not np.array_equal(a["normal"], c["normal"])
    assert fewer["normal"].shape == (4000,)


def test_latin_hypercube_is_stratified():
    s = sample_parameters({"x": Uniform(0.0, 1.0), "y": Normal(0, 1)}, 50, seed=1, method="lhs")
    np.testing.assert_array_equal(np.sort(np.floor(s["x"] * 50)), np.arange(50))
    bins = np.floor(stats.norm.cdf(s["y"]) * 50)
    np.testing.assert_array_equal(np.sort(bins), np.arange(50))


def linear(p, shared):
    return {"f": 3.0 * p["a"] - 2.0 * p["b"] + 0.5 * p["c"] + 1.0, "g": p["a"] * 0.0 + 4.0}


def linear_gradient(p, shared):
    return {"f": {"a": 3.0, "b": -2.0, "c": 0.5}, "g": {"a": 0.0, "b": 0.0, "c": 0.0}}


LINEAR_DISTS = {"a": Normal(1.0, 0.2), "b": Uniform(0.0, 1.0), "c": Triangular(-1.0, 0.0, 2.0)}


def test_linear_model_monte_carlo_converges_to_first_order():
    fo = first_order(linear, LINEAR_DISTS, gradient=linear_gradient)
    exact_var = 9 * 0.04 + 4 / 12 + 0.25 * Triangular(-1.0, 0.0, 2.0).variance
    assert math.isclose(fo.std["f"] ** 2, exact_var, rel_tol=1e-12)
    assert math.isclose(fo.mean["f"], 3.0 - 1.0 + 0.5 / 3 + 1.0, rel_tol=1e-12)
    mc = monte_carlo(linear, LINEAR_DISTS, 20000, seed=11, chunk_size=5000)
    n = 20000
    se_mean = math.sqrt(exact_var / n)
    assert abs(mc.mean()["f"] - fo.mean["f"]) < 4 * se_mean
    assert abs(mc.std()["f"] / fo.std["f"] - 1) < 4 / math.sqrt(2 * n) * 1.5
    fd = first_order(linear, LINEAR_DISTS)
    for p in LINEAR_DISTS:
        assert math.isclose(fd.gradient["f"][p], linear_gradient(None, None)["f"][p], rel_tol=1e-8)
    assert fo.std["g"] == 0.0
    assert math.isclose(sum(fo.contributions["f"].values()), 1.0, rel_tol=1e-12)


def exponential(p, shared):
    return {"y": math.exp(p["x"])}


def test_first_order_misses_curvature_that_monte_carlo_sees():
    sigma = 0.5
    fo = first_order(exponential, {"x": Normal(0.0, sigma)})
    assert math.isclose(fo.mean["y"], 1.0) and math.isclose(fo.std["y"], sigma, rel_tol=1e-6)
    mc = monte_carlo(exponential, {"x": Normal(0.0, sigma)}, 20000, seed=2, chunk_size=5000)
    exact = stats.lognorm(sigma)
    assert abs(mc.mean()["y"] - exact.mean()) < 4 * exact.std() / math.sqrt(20000)
    assert mc.mean()["y"] > fo.mean["y"] * 1.1


def test_known_probability_interval_and_coverage():
    rng = np.random.default_rng(0)
    covered = {"wilson": 0, "clopper-pearson": 0}
    trials = 400
    for _ in range(trials):
        x = rng.random(80)
        for method in covered:
            est = probability_of_meeting(x, 0.3, 0.95, method)
            covered[method] += est.low <= 0.3 <= est.high
    assert 0.92 <= covered["wilson"] / trials <= 0.98
    assert covered["clopper-pearson"] / trials >= 0.95
    big = probability_of_meeting(rng.random(100_000), 0.3)
    assert big.low < 0.3 < big.high and big.high - big.low < 0.006


def test_interval_edges_and_reference_values():
    est = probability_of_meeting(np.zeros(10), 1.0, method="clopper-pearson")
    assert est.probability == 1.0 and est.high == 1.0
    assert math.isclose(est.low, 0.025 ** (1 / 10), rel_tol=1e-12)
    none = probability_of_meeting(np.ones(10), 0.0, method="wilson")
    assert none.probability == 0.0 and none.low == 0.0
    z = stats.norm.ppf(0.975)
    assert math.isclose(none.high, z * z / (10 + z * z), rel_tol=1e-12)


def test_first_order_probability_is_normal_cdf():
    fo = first_order(linear, LINEAR_DISTS, gradient=linear_gradient)
    req = fo.mean["f"] + fo.std["f"]
    assert math.isclose(fo.probability_of_meeting({"f": req})["f"], stats.norm.cdf(1.0))


def test_monte_carlo_is_resumable(tmp_path):
    a = monte_carlo(linear, LINEAR_DISTS, 64, seed=5, store_dir=tmp_path, chunk_size=16)
    (tmp_path / "chunk_000001.npz").unlink()
    b = monte_carlo(linear, LINEAR_DISTS, 64, seed=5, store_dir=tmp_path, chunk_size=16)
    np.testing.assert_array_equal(a.outputs["f"], b.outputs["f"])
    np.testing.assert_allclose(b.outputs["f"], linear(b.samples, None)["f"], rtol=1e-14)


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: Normal(0.0, 0.0), "std"),
        (lambda: Normal(float("nan"), 1.0), "mean"),
        (lambda: Uniform(1.0, 1.0), "low < high"),
        (lambda: LogNormal(-1.0, 0.1), "median"),
        (lambda: Triangular(0.0, 2.0, 1.0), "mode"),
        (lambda: Normal("1", 1.0), "mean"),
        (lambda: sample_parameters({"x": 3.0}, 10), "Distribution"),
        (lambda: sample_parameters({"x": Normal(0, 1)}, 0), "n must"),
        (lambda: sample_parameters({"x": Normal(0, 1)}, 5, method="sobol"), "method"),
        (lambda: probability_of_meeting([], 1.0), "non-empty"),
        (lambda: probability_of_meeting([1.0, np.nan], 1.0), "finite"),
        (lambda: probability_of_meeting([1.0], 1.0, confidence=1.0), "confidence"),
        (lambda: probability_of_meeting([1.0], 1.0, method="exact"), "method"),
        (lambda: first_order(linear, LINEAR_DISTS, gradient=lambda p, s: {"f": {"a": 1}}), "every"),
    ],
)
def test_invalid_input_is_named(make, match):
    with pytest.raises(UncertaintyError, match=match):
        make()


def test_parse_distribution():
    from blocks.uncertainty import parse_distribution

    assert parse_distribution("lognormal:0.001,0.3") == LogNormal(0.001, 0.3)
    assert parse_distribution("Triangular: 0, 1, 4") == Triangular(0.0, 1.0, 4.0)
    assert parse_distribution("uniform:2500,3500") == Uniform(2500.0, 3500.0)
    for bad, match in (
        ("gamma:1,2", "unknown"),
        ("normal:1", "takes 2"),
        ("normal:a,b", "numbers"),
        ("uniform:2,1", "low < high"),
    ):
        with pytest.raises(UncertaintyError, match=match):
            parse_distribution(bad)
