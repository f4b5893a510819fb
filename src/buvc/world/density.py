"""Density functions rho(q) >= 0: how much each point of the region matters.

Every density is a frozen dataclass callable on coordinate arrays,
``rho(x, y) -> array``. ``polynomial_degree`` tells integrators whether the
density is a polynomial (0 constant, 1 linear; ``None`` otherwise), which the
exact engine uses to integrate exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

__all__ = [
    "ArrayDensity",
    "ConstantDensity",
    "Density",
    "GaussianDensity",
    "LinearDensity",
    "MixtureComponent",
    "MixtureDensity",
]


@dataclass(frozen=True)
class ConstantDensity:
    """``rho(q) = value``."""

    value: float = 1.0
    polynomial_degree: int | None = 0

    def __call__(self, x: ArrayLike, y: ArrayLike) -> np.ndarray:
        return np.full(np.broadcast(np.asarray(x), np.asarray(y)).shape, float(self.value))


@dataclass(frozen=True)
class GaussianDensity:
    """The paper's Eq. 24: ``exp(-delta (a (x - xc)^2 + b (y - yc)^2) / 2)``.

    Examples
    --------
    >>> rho = GaussianDensity(center=(3.5, 3.5))
    >>> float(rho(3.5, 3.5))
    1.0
    """

    center: tuple[float, float] = (0.0, 0.0)
    a: float = 1.0
    b: float = 1.0
    delta: float = 1.0
    polynomial_degree: int | None = None

    def __call__(self, x: ArrayLike, y: ArrayLike) -> np.ndarray:
        dx = np.asarray(x, dtype=float) - self.center[0]
        dy = np.asarray(y, dtype=float) - self.center[1]
        return np.exp(-self.delta * (self.a * dx * dx + self.b * dy * dy) / 2.0)

    @property
    def length_scale(self) -> float:
        """The smallest standard deviation, for quadrature step control."""
        return 1.0 / np.sqrt(self.delta * max(self.a, self.b))


@dataclass(frozen=True)
class MixtureComponent:
    center: tuple[float, float]
    sigma: float
    weight: float = 1.0


@dataclass(frozen=True)
class MixtureDensity:
    """``rho(q) = sum_k w_k exp(-|q - c_k|^2 / (2 sigma_k^2))``."""

    components: tuple[MixtureComponent, ...]
    polynomial_degree: int | None = None

    def __call__(self, x: ArrayLike, y: ArrayLike) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        out = np.zeros(np.broadcast(x, y).shape)
        for c in self.components:
            d2 = (x - c.center[0]) ** 2 + (y - c.center[1]) ** 2
            out += c.weight * np.exp(-d2 / (2.0 * c.sigma**2))
        return out

    @property
    def length_scale(self) -> float:
        return min(c.sigma for c in self.components)


@dataclass(frozen=True)
class LinearDensity:
    """``rho(q) = max(0, offset + gradient . q)``.

    It is a polynomial (exactly integrable) only where it is not clipped;
    :meth:`is_positive_on` tells whether that holds on a bounding box.
    """

    gradient: tuple[float, float] = (0.0, 0.0)
    offset: float = 1.0
    polynomial_degree: int | None = 1

    def __call__(self, x: ArrayLike, y: ArrayLike) -> np.ndarray:
        v = (
            self.offset
            + self.gradient[0] * np.asarray(x, float)
            + self.gradient[1] * np.asarray(y, float)
        )
        return np.maximum(v, 0.0)

    def is_positive_on(self, bounds: tuple[float, float, float, float]) -> bool:
        xmin, ymin, xmax, ymax = bounds
        corners = np.array([[xmin, ymin], [xmax, ymin], [xmax, ymax], [xmin, ymax]])
        return bool(np.all(self.offset + corners @ np.asarray(self.gradient) >= 0.0))


@dataclass(frozen=True, eq=False)
class ArrayDensity:
    """Values sampled on a regular grid over ``bounds``, bilinearly interpolated.

    ``values[j, k]`` is the density at the centre of pixel ``(k, j)`` of an
    ``nx x ny`` grid covering ``bounds = (xmin, ymin, xmax, ymax)``: at
    ``x = xmin + (k + 0.5) (xmax - xmin) / nx`` and likewise for ``y``
    (row 0 is the bottom row). Outside the sample centres the edge value holds.
    """

    values: np.ndarray
    bounds: tuple[float, float, float, float]
    polynomial_degree: int | None = None

    def __post_init__(self) -> None:
        v = np.array(self.values, dtype=float)
        v.setflags(write=False)
        object.__setattr__(self, "values", v)

    def __call__(self, x: ArrayLike, y: ArrayLike) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        ny, nx = self.values.shape
        xmin, ymin, xmax, ymax = self.bounds
        fx = np.clip((x - xmin) / (xmax - xmin) * nx - 0.5, 0.0, nx - 1.0)
        fy = np.clip((y - ymin) / (ymax - ymin) * ny - 0.5, 0.0, ny - 1.0)
        k0 = np.minimum(np.floor(fx).astype(int), max(nx - 2, 0))
        j0 = np.minimum(np.floor(fy).astype(int), max(ny - 2, 0))
        k1 = np.minimum(k0 + 1, nx - 1)
        j1 = np.minimum(j0 + 1, ny - 1)
        tx = fx - k0
        ty = fy - j0
        v = self.values
        return (
            v[j0, k0] * (1 - tx) * (1 - ty)
            + v[j0, k1] * tx * (1 - ty)
            + v[j1, k0] * (1 - tx) * ty
            + v[j1, k1] * tx * ty
        )

    @property
    def length_scale(self) -> float:
        ny, nx = self.values.shape
        xmin, ymin, xmax, ymax = self.bounds
        return min((xmax - xmin) / nx, (ymax - ymin) / ny)


Density = ConstantDensity | GaussianDensity | MixtureDensity | LinearDensity | ArrayDensity
