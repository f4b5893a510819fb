"""Localisation error: where robots *think* they are, and how wrong that can be.

A scenario's ``localization`` section (docs/method.md, "Localisation error and
robust cells") chooses a model of the error ``e_i = p_hat_i - p_i`` between a
robot's estimated position ``p_hat_i`` and its true position ``p_i``:

* ``exact`` (default): no error;
* ``uniform``: each iteration a fresh point of the disc of radius
  ``lambda_i * bound`` (the paper's ``R^u`` as ``bound``);
* ``gaussian``: each iteration a fresh ``N(0, sigma_i^2 I)``, ``sigma_i = sigma``
  (times ``lambda_i`` when ``scale_by_uncertainty``);
* ``drift``: odometry: a random walk whose step is a point of the disc of radius
  ``lambda_i * drift``, reset every ``period`` iterations by a fix (a ``uniform``
  draw of radius ``lambda_i * bound``).

Robots plan on estimates; safety is measured on true positions. The draws come
from one :class:`numpy.random.Generator` seeded from the run's seed, so a run
is reproducible. The ``robust`` cell kind widens each buffer by the error
bounds :func:`robust_margins` gives.

Examples
--------
>>> loc = LocalizationSettings(model="uniform", bound=0.1)
>>> lam = np.array([0.5, 1.0])
>>> error_bounds(loc, lam).tolist()
[0.05, 0.1]
>>> state = start(loc, lam, generator(loc, seed=7))
>>> bool((np.hypot(*state.errors.T) <= error_bounds(loc, lam)).all())
True
"""

from __future__ import annotations

from dataclasses import dataclass
from statistics import NormalDist

import numpy as np
from numpy.typing import ArrayLike

__all__ = [
    "LocalizationSettings",
    "LocalizationState",
    "MODELS",
    "STREAM",
    "advance",
    "chance_factor",
    "describe",
    "error_bounds",
    "generator",
    "robust_margins",
    "scales",
    "start",
]

MODELS = ("exact", "uniform", "gaussian", "drift")
STREAM = 0x10CA  # keeps the noise stream apart from other uses of the same seed


@dataclass(frozen=True)
class LocalizationSettings:
    """The ``localization`` section of a scenario.

    Attributes
    ----------
    model
        One of :data:`MODELS`.
    bound
        ``uniform``: ``R^u``, the error is at most ``lambda_i * bound``;
        ``drift``: the same bound for the error right after a fix.
    sigma
        ``gaussian``: the standard deviation per axis (before ``lambda_i``).
    scale_by_uncertainty
        Multiply every size by the robot's ``lambda_i`` (default ``True``).
    delta
        ``robust`` cells with ``gaussian`` error: the allowed probability that
        one pair's true discs cross its buffer in one step.
    drift, period
        ``drift``: the random walk's step bound and the iterations between fixes.
    seed
        Seed of the noise (``None``: the run's seed).
    """

    model: str = "exact"
    bound: float = 0.0
    sigma: float = 0.0
    scale_by_uncertainty: bool = True
    delta: float = 0.01
    drift: float = 0.0
    period: int = 10
    seed: int | None = None

    @property
    def noisy(self) -> bool:
        """Whether estimates can differ from true positions."""
        if self.model == "gaussian":
            return self.sigma > 0
        if self.model == "drift":
            return self.bound > 0 or self.drift > 0
        return self.model == "uniform" and self.bound > 0


@dataclass(frozen=True, eq=False)
class LocalizationState:
    """The current errors ``(n, 2)`` and the iteration they belong to."""

    errors: np.ndarray
    iteration: int = 0


def scales(settings: LocalizationSettings, uncertainties: ArrayLike) -> np.ndarray:
    """Per robot, the factor on every error size: ``lambda_i`` or 1."""
    lam = np.asarray(uncertainties, float)
    return lam.copy() if settings.scale_by_uncertainty else np.ones_like(lam)


def error_bounds(settings: LocalizationSettings, uncertainties: ArrayLike) -> np.ndarray:
    """Per robot, the largest error the model can produce (``inf`` for ``gaussian``).

    ``drift``: a fix is off by at most ``lambda_i * bound`` and each of the
    ``period - 1`` steps until the next fix adds at most ``lambda_i * drift``.

    Examples
    --------
    >>> loc = LocalizationSettings(model="drift", bound=0.02, drift=0.01, period=5)
    >>> [round(float(x), 12) for x in error_bounds(loc, [1.0])]
    [0.06]
    """
    s = scales(settings, uncertainties)
    if settings.model == "exact":
        return np.zeros_like(s)
    if settings.model == "uniform":
        return s * settings.bound
    if settings.model == "drift":
        return s * (settings.bound + settings.drift * (settings.period - 1))
    return np.where(s * settings.sigma > 0, np.inf, 0.0)


def chance_factor(delta: float) -> float:
    """``Phi^-1(1 - delta)``: the margin in standard deviations for risk ``delta``.

    Examples
    --------
    >>> round(chance_factor(0.01), 4)
    2.3263
    """
    return NormalDist().inv_cdf(1.0 - float(delta))


def robust_margins(
    settings: LocalizationSettings, uncertainties: ArrayLike
) -> tuple[np.ndarray, np.ndarray]:
    """Per robot, ``(pair, wall)``: how much the ``robust`` kind grows its radius.

    Bounded models: both are the error bound ``E_i``, so a buffer between two
    robots is ``r_i + r_j + E_i + E_j`` wide and walls are kept ``r_i + E_i``
    away. ``gaussian``: the chance-constrained margins for risk ``delta`` with
    ``z = Phi^-1(1 - delta)``: walls ``z sigma_i``; pairs
    ``z sqrt(sigma_i^2 + sigma_max^2) / 2``, whose sum over a pair is at least
    the B-UAVC margin ``z sqrt(sigma_i^2 + sigma_j^2)`` and equal to it when
    every ``sigma`` is the same (docs/method.md).

    Examples
    --------
    >>> loc = LocalizationSettings(model="gaussian", sigma=0.1, delta=0.05)
    >>> pair, wall = robust_margins(loc, [1.0, 1.0])
    >>> round(float(pair.sum()), 4), round(float(wall[0]), 4)   # z sqrt(2) sigma, z sigma
    (0.2326, 0.1645)
    """
    if settings.model != "gaussian":
        e = error_bounds(settings, uncertainties)
        return e, e.copy()
    sig = scales(settings, uncertainties) * settings.sigma
    z = chance_factor(settings.delta)
    pair = z * np.sqrt(sig**2 + float(sig.max(initial=0.0)) ** 2) / 2
    return pair, z * sig


def generator(settings: LocalizationSettings, seed: int | None = 0) -> np.random.Generator:
    """The noise generator: from ``settings.seed``, else the run's ``seed``."""
    s = settings.seed if settings.seed is not None else (0 if seed is None else seed)
    return np.random.default_rng([int(s), STREAM])


def _disc(rng: np.random.Generator, radius: np.ndarray) -> np.ndarray:
    """One uniform point of the disc of ``radius[i]`` per robot."""
    n = len(radius)
    u = rng.random((n, 2))
    rad = radius * np.sqrt(u[:, 0])
    ang = 2 * np.pi * u[:, 1]
    return np.column_stack([rad * np.cos(ang), rad * np.sin(ang)])


def start(
    settings: LocalizationSettings, uncertainties: ArrayLike, rng: np.random.Generator
) -> LocalizationState:
    """The errors at iteration 0 (for ``drift``: the first fix)."""
    s = scales(settings, uncertainties)
    return LocalizationState(_draw(settings, s, rng, None, 0), 0)


def advance(
    settings: LocalizationSettings,
    uncertainties: ArrayLike,
    state: LocalizationState,
    rng: np.random.Generator,
) -> LocalizationState:
    """The errors of the next iteration.

    Examples
    --------
    >>> loc = LocalizationSettings(model="drift", bound=0.001, drift=0.01, period=3)
    >>> rng = generator(loc, 1)
    >>> st = start(loc, [1.0], rng)
    >>> st = advance(loc, [1.0], advance(loc, [1.0], st, rng), rng)   # iteration 2
    >>> fix = advance(loc, [1.0], st, rng)                             # 3: a fix
    >>> bool(np.hypot(*st.errors[0]) <= 0.021), bool(np.hypot(*fix.errors[0]) <= 0.001)
    (True, True)
    """
    s = scales(settings, uncertainties)
    k = state.iteration + 1
    return LocalizationState(_draw(settings, s, rng, state.errors, k), k)


def _draw(
    settings: LocalizationSettings,
    s: np.ndarray,
    rng: np.random.Generator,
    previous: np.ndarray | None,
    k: int,
) -> np.ndarray:
    n = len(s)
    if settings.model == "exact":
        return np.zeros((n, 2))
    if settings.model == "uniform":
        return _disc(rng, s * settings.bound)
    if settings.model == "gaussian":
        return rng.standard_normal((n, 2)) * (s * settings.sigma)[:, None]
    if previous is None or k % settings.period == 0:
        return _disc(rng, s * settings.bound)
    return previous + _disc(rng, s * settings.drift)


def describe(settings: LocalizationSettings) -> dict:
    """The settings as a plain JSON-able mapping (for summaries and Parquet metadata)."""
    return {
        "model": settings.model,
        "bound": settings.bound,
        "sigma": settings.sigma,
        "scale_by_uncertainty": settings.scale_by_uncertainty,
        "delta": settings.delta,
        "drift": settings.drift,
        "period": settings.period,
        "seed": settings.seed,
    }
