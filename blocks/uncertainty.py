"""Uncertainty analysis: parameter distributions, Monte Carlo, first-order propagation.

A model is any function ``func(params, shared) -> {output: value}`` of named scalar parameters.
Given a distribution per parameter (independent), `monte_carlo` samples the parameters (seeded)
and evaluates the model at every sample on any `blocks.execution.Backend` through
`blocks.studies.run_study` (so long runs are stored and resumable); `first_order` propagates the
parameter variances through the gradient at the means (mean = f(mu), var = g^T Sigma g, exact for
a linear model); `probability_of_meeting` estimates the probability that an output meets a
requirement (value <= requirement) with a Wilson or Clopper-Pearson confidence interval.
"""

from __future__ import annotations

import dataclasses
import math
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy import special, stats

from blocks.execution import Backend
from blocks.studies import code_version, run_study

__all__ = [
    "Distribution",
    "FirstOrderResult",
    "LogNormal",
    "MonteCarloResult",
    "Normal",
    "ProbabilityEstimate",
    "Triangular",
    "UncertaintyError",
    "Uniform",
    "first_order",
    "monte_carlo",
    "parse_distribution",
    "probability_of_meeting",
    "sample_parameters",
]

Model = Callable[[dict[str, float], Any], Mapping[str, Any]]
Gradient = Callable[[dict[str, float], Any], Mapping[str, Mapping[str, float]]]


class UncertaintyError(ValueError):
    """Invalid distribution, sample request or propagation input; the message names it."""


def _number(owner: str, name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.number):
        raise UncertaintyError(f"{owner}.{name} must be a number, got {value!r}")
    if not math.isfinite(value):
        raise UncertaintyError(f"{owner}.{name} must be finite, got {value!r}")
    return float(value)


class Distribution(ABC):
    """A scalar probability distribution sampled by inverse transform (`ppf`)."""

    @abstractmethod
    def ppf(self, u: np.ndarray) -> np.ndarray:
        """Quantile function at probabilities ``u`` in (0, 1)."""

    @property
    @abstractmethod
    def expected(self) -> float:
        """Mean."""

    @property
    @abstractmethod
    def variance(self) -> float:
        """Variance."""


@dataclass(frozen=True)
class Normal(Distribution):
    """Normal distribution with mean ``mean`` and standard deviation ``std`` (> 0)."""

    mean: float
    std: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "mean", _number("Normal", "mean", self.mean))
        object.__setattr__(self, "std", _number("Normal", "std", self.std))
        if self.std <= 0:
            raise UncertaintyError(f"Normal.std must be > 0, got {self.std}")

    def ppf(self, u: np.ndarray) -> np.ndarray:
        return self.mean + self.std * special.ndtri(u)

    @property
    def expected(self) -> float:
        return self.mean

    @property
    def variance(self) -> float:
        return self.std**2


@dataclass(frozen=True)
class Uniform(Distribution):
    """Uniform distribution on [``low``, ``high``] (low < high)."""

    low: float
    high: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "low", _number("Uniform", "low", self.low))
        object.__setattr__(self, "high", _number("Uniform", "high", self.high))
        if not self.low < self.high:
            raise UncertaintyError(f"Uniform needs low < high, got {self.low} >= {self.high}")

    def ppf(self, u: np.ndarray) -> np.ndarray:
        return self.low + (self.high - self.low) * np.asarray(u)

    @property
    def expected(self) -> float:
        return 0.5 * (self.low + self.high)

    @property
    def variance(self) -> float:
        return (self.high - self.low) ** 2 / 12.0


@dataclass(frozen=True)
class LogNormal(Distribution):
    """Log-normal distribution: ``median * exp(sigma * Z)`` with Z standard normal.

    ``median`` > 0 is the median (the mean is ``median * exp(sigma^2 / 2)``); ``sigma`` > 0 the
    standard deviation of the natural logarithm (0.2 is about a 20% scatter).
    """

    median: float
    sigma: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "median", _number("LogNormal", "median", self.median))
        object.__setattr__(self, "sigma", _number("LogNormal", "sigma", self.sigma))
        if self.median <= 0 or self.sigma <= 0:
            raise UncertaintyError(
                f"LogNormal needs median > 0 and sigma > 0, got {self.median}, {self.sigma}"
            )

    def ppf(self, u: np.ndarray) -> np.ndarray:
        return self.median * np.exp(self.sigma * special.ndtri(u))

    @property
    def expected(self) -> float:
        return self.median * math.exp(0.5 * self.sigma**2)

    @property
    def variance(self) -> float:
        return math.expm1(self.sigma**2) * self.median**2 * math.exp(self.sigma**2)


@dataclass(frozen=True)
class Triangular(Distribution):
    """Triangular distribution on [``low``, ``high``] with peak at ``mode``."""

    low: float
    mode: float
    high: float

    def __post_init__(self) -> None:
        for name in ("low", "mode", "high"):
            object.__setattr__(self, name, _number("Triangular", name, getattr(self, name)))
        if not (self.low <= self.mode <= self.high and self.low < self.high):
            raise UncertaintyError(
                f"Triangular needs low <= mode <= high and low < high, got "
                f"{self.low}, {self.mode}, {self.high}"
            )

    def ppf(self, u: np.ndarray) -> np.ndarray:
        a, c, b = self.low, self.mode, self.high
        u = np.asarray(u, dtype=float)
        split = (c - a) / (b - a)
        left = a + np.sqrt(u * (b - a) * (c - a))
        right = b - np.sqrt((1.0 - u) * (b - a) * (b - c))
        return np.where(u < split, left, right)

    @property
    def expected(self) -> float:
        return (self.low + self.mode + self.high) / 3.0

    @property
    def variance(self) -> float:
        a, c, b = self.low, self.mode, self.high
        return (a * a + b * b + c * c - a * b - a * c - b * c) / 18.0


_KINDS: dict[str, type[Distribution]] = {
    "normal": Normal,
    "uniform": Uniform,
    "lognormal": LogNormal,
    "triangular": Triangular,
}


def parse_distribution(text: str) -> Distribution:
    """A distribution from ``kind:a,b[,c]`` (command-line form).

    ``normal:MEAN,STD``, ``uniform:LOW,HIGH``, ``lognormal:MEDIAN,SIGMA``,
    ``triangular:LOW,MODE,HIGH``.
    """
    if not isinstance(text, str):
        raise UncertaintyError(f"distribution must be a string, got {type(text).__name__}")
    kind, _, args = text.partition(":")
    cls = _KINDS.get(kind.strip().lower())
    if cls is None:
        raise UncertaintyError(
            f"unknown distribution {kind!r} in {text!r}; use one of {sorted(_KINDS)}"
        )
    try:
        values = [float(a) for a in args.split(",")] if args.strip() else []
    except ValueError:
        raise UncertaintyError(f"distribution {text!r}: arguments must be numbers") from None
    n = len(dataclasses.fields(cls))
    if len(values) != n:
        raise UncertaintyError(
            f"distribution {text!r}: {kind} takes {n} numbers, got {len(values)}"
        )
    return cls(*values)


def _check_distributions(distributions: Any) -> dict[str, Distribution]:
    if not isinstance(distributions, Mapping) or not distributions:
        raise UncertaintyError("distributions must be a non-empty mapping of name to Distribution")
    for name, dist in distributions.items():
        if not isinstance(name, str) or not name.isidentifier():
            raise UncertaintyError(f"parameter name must be an identifier, got {name!r}")
        if not isinstance(dist, Distribution):
            raise UncertaintyError(
                f"parameter {name!r}: expected a Distribution, got {type(dist).__name__}"
            )
    return dict(distributions)


def sample_parameters(
    distributions: Mapping[str, Distribution], n: int, seed: int = 0, method: str = "random"
) -> dict[str, np.ndarray]:
    """Draw ``n`` independent samples of every parameter.

    Each parameter has its own random stream, seeded by (seed, its rank in sorted name order),
    so adding a parameter does not change the others' samples. ``method="lhs"`` stratifies each
    parameter's probabilities into ``n`` equal bins (Latin hypercube, random pairing).
    """
    dists = _check_distributions(distributions)
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise UncertaintyError(f"n must be a positive integer, got {n!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise UncertaintyError(f"seed must be a non-negative integer, got {seed!r}")
    if method not in ("random", "lhs"):
        raise UncertaintyError(f"method must be 'random' or 'lhs', got {method!r}")
    tiny = np.finfo(float).tiny
    out = {}
    for rank, name in enumerate(sorted(dists)):
        rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(rank,)))
        u = rng.random(n)
        if method == "lhs":
            u = (rng.permutation(n) + u) / n
        out[name] = dists[name].ppf(np.clip(u, tiny, 1.0 - 2**-53))
    return {name: out[name] for name in dists}


@dataclass(frozen=True)
class ProbabilityEstimate:
    """Estimated probability of meeting a requirement and its confidence interval."""

    probability: float
    low: float
    high: float
    successes: int
    n: int
    confidence: float
    method: str

    def __str__(self) -> str:
        return (
            f"{self.probability:.3f} [{self.low:.3f}, {self.high:.3f}] "
            f"({self.successes}/{self.n}, {100 * self.confidence:g}% {self.method})"
        )


def probability_of_meeting(
    values: Any, requirement: float, confidence: float = 0.95, method: str = "wilson"
) -> ProbabilityEstimate:
    """Probability that ``value <= requirement`` from Monte Carlo values, with an interval.

    Parameters
    ----------
    values : array-like
        Monte Carlo outputs (1-D, finite).
    requirement : float
        Upper bound (same unit as the values).
    confidence : float
        Two-sided confidence level in (0, 1), default 0.95.
    method : {"wilson", "clopper-pearson"}
        Wilson score interval (default; close to nominal coverage) or the exact, conservative
        Clopper-Pearson interval.
    """
    v = np.asarray(values, dtype=float)
    if v.ndim != 1 or v.size == 0 or not np.all(np.isfinite(v)):
        raise UncertaintyError("values must be a non-empty 1-D array of finite numbers")
    req = _number("probability_of_meeting", "requirement", requirement)
    conf = _number("probability_of_meeting", "confidence", confidence)
    if not 0.0 < conf < 1.0:
        raise UncertaintyError(f"confidence must be in (0, 1), got {conf}")
    n, k = v.size, int(np.count_nonzero(v <= req))
    alpha = 1.0 - conf
    if method == "wilson":
        z = special.ndtri(1.0 - alpha / 2)
        p = k / n
        denom = 1.0 + z * z / n
        centre = (p + z * z / (2 * n)) / denom
        half = z / denom * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
        low, high = max(0.0, centre - half), min(1.0, centre + half)
    elif method == "clopper-pearson":
        low = 0.0 if k == 0 else float(stats.beta.ppf(alpha / 2, k, n - k + 1))
        high = 1.0 if k == n else float(stats.beta.ppf(1 - alpha / 2, k + 1, n - k))
    else:
        raise UncertaintyError(f"method must be 'wilson' or 'clopper-pearson', got {method!r}")
    return ProbabilityEstimate(k / n, low, high, k, n, conf, method)


@dataclass(frozen=True)
class MonteCarloResult:
    """Monte Carlo samples and outputs.

    Attributes
    ----------
    samples : dict of str to array (n,)
        Parameter samples.
    outputs : dict of str to array (n, ...)
        Model outputs at each sample.
    key : str
        Study key of the underlying `blocks.studies.run_study`.
    """

    samples: dict[str, np.ndarray]
    outputs: dict[str, np.ndarray]
    key: str = ""
    n: int = field(default=0)

    def mean(self) -> dict[str, np.ndarray]:
        """Sample mean of each output."""
        return {k: v.mean(axis=0) for k, v in self.outputs.items()}

    def std(self) -> dict[str, np.ndarray]:
        """Sample standard deviation (ddof=1) of each output."""
        return {k: v.std(axis=0, ddof=1) for k, v in self.outputs.items()}

    def quantile(self, q: float) -> dict[str, np.ndarray]:
        """Sample quantile ``q`` of each output."""
        return {k: np.quantile(v, q, axis=0) for k, v in self.outputs.items()}

    def probability_of_meeting(
        self, requirements: Mapping[str, float], confidence: float = 0.95, method: str = "wilson"
    ) -> dict[str, ProbabilityEstimate]:
        """`probability_of_meeting` for each named scalar output."""
        out = {}
        for name, req in requirements.items():
            if name not in self.outputs:
                raise UncertaintyError(f"no output {name!r}; outputs are {sorted(self.outputs)}")
            out[name] = probability_of_meeting(self.outputs[name], req, confidence, method)
        return out


@dataclass(frozen=True)
class _ParameterModel:
    """Adapts ``func(params, shared)`` to the study work function ``(point, shared, rng)``."""

    func: Model

    def __call__(self, point: dict[str, float], shared: Any, rng: np.random.Generator):
        return self.func(dict(point), shared)


def monte_carlo(
    func: Model,
    distributions: Mapping[str, Distribution],
    n_samples: int,
    *,
    shared: Any = None,
    seed: int = 0,
    method: str = "random",
    backend: Backend | None = None,
    store_dir: str | Path | None = None,
    chunk_size: int = 16,
    progress: bool | None = None,
    shared_fingerprint: str | None = None,
) -> MonteCarloResult:
    """Monte Carlo of ``func(params, shared) -> {output: value}`` over the distributions.

    Samples come from `sample_parameters` (``seed``, ``method``); the evaluation is a
    `blocks.studies.run_study` on ``backend`` (default serial), stored in ``store_dir`` when
    given and resumed from it. Results do not depend on the backend.
    """
    if not callable(func):
        raise UncertaintyError(f"func must be callable, got {type(func).__name__}")
    samples = sample_parameters(distributions, n_samples, seed, method)
    names = list(samples)
    points = [{k: float(samples[k][i]) for k in names} for i in range(n_samples)]
    name = f"{getattr(func, '__module__', '?')}.{getattr(func, '__qualname__', type(func))}"
    study = run_study(
        _ParameterModel(func),
        points,
        shared,
        backend,
        store_dir=store_dir,
        chunk_size=chunk_size,
        seed=seed,
        progress=progress,
        shared_fingerprint=shared_fingerprint,
        version=f"{name}:{code_version(func)}",
    )
    return MonteCarloResult(samples, study.outputs, study.key, n_samples)


@dataclass(frozen=True)
class FirstOrderResult:
    """First-order (linearized) propagation at the parameter means.

    Attributes
    ----------
    mean : dict of str to float
        ``f(mu)`` per output (no curvature correction).
    std : dict of str to float
        ``sqrt(g^T Sigma g)`` per output, independent parameters.
    gradient : dict of str to dict of str to float
        ``d output / d parameter`` at the means.
    contributions : dict of str to dict of str to float
        Share of each parameter in each output's variance, ``(g_k sigma_k)^2 / var``.
    """

    mean: dict[str, float]
    std: dict[str, float]
    gradient: dict[str, dict[str, float]]
    contributions: dict[str, dict[str, float]]

    def probability_of_meeting(self, requirements: Mapping[str, float]) -> dict[str, float]:
        """Normal-approximation probability ``P(output <= requirement)``."""
        out = {}
        for name, req in requirements.items():
            if name not in self.mean:
                raise UncertaintyError(f"no output {name!r}; outputs are {sorted(self.mean)}")
            s = self.std[name]
            z = (
                (req - self.mean[name]) / s
                if s > 0
                else math.copysign(math.inf, req - self.mean[name])
            )
            out[name] = float(special.ndtr(z))
        return out


def first_order(
    func: Model,
    distributions: Mapping[str, Distribution],
    *,
    gradient: Gradient | None = None,
    shared: Any = None,
    relative_step: float = 1e-3,
) -> FirstOrderResult:
    """First-order propagation: mean = f(mu), var = sum_k (df/dp_k)^2 var_k.

    Parameters
    ----------
    func : callable
        ``func(params, shared) -> {output: float}``.
    distributions : mapping of str to Distribution
        Independent parameters; expanded about their means.
    gradient : callable, optional
        ``gradient(params, shared) -> {output: {parameter: derivative}}`` (analytic). None uses
        central differences with step ``relative_step * std`` of each parameter.
    """
    dists = _check_distributions(distributions)
    mu = {k: d.expected for k, d in dists.items()}
    values = _scalar_outputs(func(dict(mu), shared), "func")
    if gradient is None:
        grad = _central_differences(func, dists, mu, shared, relative_step)
    else:
        grad = {
            o: {p: float(g) for p, g in row.items()}
            for o, row in gradient(dict(mu), shared).items()
        }
    mean, std, share = {}, {}, {}
    for out in values:
        if out not in grad or set(grad[out]) != set(dists):
            raise UncertaintyError(
                f"gradient of output {out!r} must name every parameter {sorted(dists)}"
            )
        terms = {p: (grad[out][p] ** 2) * dists[p].variance for p in dists}
        var = sum(terms.values())
        mean[out], std[out] = values[out], math.sqrt(var)
        share[out] = {p: (t / var if var > 0 else 0.0) for p, t in terms.items()}
    return FirstOrderResult(mean, std, grad, share)


def _scalar_outputs(out: Any, what: str) -> dict[str, float]:
    if not isinstance(out, Mapping) or not out:
        raise UncertaintyError(f"{what} must return a non-empty mapping of output to float")
    result = {}
    for k, v in out.items():
        arr = np.asarray(v, dtype=float)
        if arr.shape != () or not np.isfinite(arr):
            raise UncertaintyError(f"{what}: output {k!r} must be a finite scalar, got {v!r}")
        result[k] = float(arr)
    return result


def _central_differences(func, dists, mu, shared, relative_step) -> dict[str, dict[str, float]]:
    step_factor = _number("first_order", "relative_step", relative_step)
    if step_factor <= 0:
        raise UncertaintyError(f"relative_step must be > 0, got {relative_step}")
    grad: dict[str, dict[str, float]] = {}
    for p, d in dists.items():
        h = step_factor * math.sqrt(d.variance)
        up = _scalar_outputs(func({**mu, p: mu[p] + h}, shared), "func")
        down = _scalar_outputs(func({**mu, p: mu[p] - h}, shared), "func")
        for out in up:
            grad.setdefault(out, {})[p] = (up[out] - down[out]) / (2 * h)
    return grad
