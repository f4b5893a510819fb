"""Observations: what each robot knows, as one flat ``float32`` vector, and its bounds.

Robot ``i``'s observation (``D = 8 + 3 K`` numbers, world units):

=========  ============================  ==============================================
index      value                         bounds
=========  ============================  ==============================================
0, 1       its estimated position        the region's bounding box, widened by the
                                         largest localisation error (``inf``: Gaussian)
2, 3       its velocity of the last      ``[-1, 1]`` (the safe step's: the action, or
           step / ``max_speed``          less where it was clipped)
4, 5       its cell's centroid minus     ``+-`` (region diagonal + largest error)
           its estimated position
6          its cell's area               ``[0, free area]``
7          its cell's mass               ``[0, inf)``
8 + 3 j    neighbour ``j``'s estimated   ``+-`` the communication range (all-to-all:
… 10 + 3 j position minus its own (x,    the widened diagonal); the flag is 1 for a
           y), and a flag                neighbour, 0 for padding
=========  ============================  ==============================================

Neighbours are the ``K`` nearest robots (by estimated position) within communication
range (:meth:`CellSettings.link_ranges`), nearest first; missing slots are zeros.

Examples
--------
>>> import buvc
>>> from buvc.envs.core import Model, reset_state
>>> m = Model.of(buvc.load("paper-6", ["grid.resolution=0.05"]), neighbors=2)
>>> obs = observations(m, reset_state(m, np.random.default_rng(0)))
>>> obs.shape, obs.dtype.name, bool(bounds(m)[0].shape == (14,))
((9, 14), 'float32', True)
"""

from __future__ import annotations

import numpy as np

from buvc.envs.core import EnvState, Model
from buvc.world.localization import error_bounds

BASE = 8  # position (2), velocity (2), centroid offset (2), area, mass


def size(model: Model) -> int:
    """``D``: numbers in one robot's observation."""
    return BASE + 3 * model.neighbors


def _reach(model: Model) -> tuple[float, float]:
    """(largest localisation error, widened region diagonal)."""
    sc = model.scenario
    e = error_bounds(sc.localization, sc.robots.uncertainties)
    err = float(e.max(initial=0.0))
    xmin, ymin, xmax, ymax = sc.environment.bounds
    return err, float(np.hypot(xmax - xmin, ymax - ymin)) + 2 * err


def bounds(model: Model) -> tuple[np.ndarray, np.ndarray]:
    """``(low, high)`` of one robot's observation (``float32``, ``D`` each)."""
    sc = model.scenario
    err, diag = _reach(model)
    xmin, ymin, xmax, ymax = sc.environment.bounds
    rc = sc.cells.link_ranges(sc.robots)
    near = diag if rc is None else float(min(np.max(rc), diag))
    low = [xmin - err, ymin - err, -1.0, -1.0, -diag, -diag, 0.0, 0.0]
    high = [xmax + err, ymax + err, 1.0, 1.0, diag, diag, float(sc.environment.free_area), np.inf]
    low += [-near, -near, 0.0] * model.neighbors
    high += [near, near, 1.0] * model.neighbors
    return np.array(low, np.float32), np.array(high, np.float32)


def neighbor_block(model: Model, estimates: np.ndarray) -> np.ndarray:
    """``(n, 3 K)``: the K nearest neighbours in range of each robot, padded.

    Examples
    --------
    >>> import buvc
    >>> from buvc.envs.core import Model
    >>> m = Model.of(buvc.load("paper-6", ["grid.resolution=0.05"]), neighbors=1)
    >>> neighbor_block(m, np.array(m.scenario.robots.positions))[1].tolist()  # robot 1's
    [-0.6000000238418579, 0.5, 1.0]
    """
    k = model.neighbors
    n = len(estimates)
    out = np.zeros((n, 3 * k), np.float32)
    if k == 0 or n < 2:
        return out
    rel = estimates[None, :, :] - estimates[:, None, :]  # rel[i, j] = p_j - p_i
    dist = np.hypot(rel[..., 0], rel[..., 1])
    np.fill_diagonal(dist, np.inf)
    sc = model.scenario
    rc = sc.cells.link_ranges(sc.robots)
    if rc is not None:
        r = np.broadcast_to(np.asarray(rc, float), (n,))
        dist = np.where(dist <= np.minimum(r[:, None], r[None, :]), dist, np.inf)
    order = np.argsort(dist, axis=1, kind="stable")[:, :k]
    rows = np.arange(n)[:, None]
    ok = np.isfinite(dist[rows, order])
    block = np.concatenate([rel[rows, order], ok[..., None].astype(float)], axis=2)
    block[~ok] = 0.0
    width = block.shape[1]
    out[:, : 3 * width] = block.reshape(n, 3 * width)
    return out


def observations(
    model: Model, state: EnvState, limits: tuple[np.ndarray, np.ndarray] | None = None
) -> np.ndarray:
    """``(n, D)`` every robot's observation (``float32``), clipped to :func:`bounds`
    (``limits``: those bounds, computed once by the caller)."""
    est = state.estimates
    part = state.partition
    speed = model.scenario.controller.max_speed
    vel = state.velocities / speed
    base = np.column_stack([est, vel, part.centroids - est, part.areas, part.masses])
    obs = np.concatenate([base.astype(np.float32), neighbor_block(model, est)], axis=1)
    low, high = bounds(model) if limits is None else limits
    return np.clip(obs, low, high)
