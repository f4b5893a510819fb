"""The actuator guard: the last line of safety between a command and the motors.

Whatever an agent (or a forger) commands, the world (and the ROS 2 bridge) executes
only what :func:`guard_velocities` lets through:

- a non-finite velocity is replaced by "hold still";
- for unicycles the direction may turn at most ``max_turn_rate * dt`` away from the
  heading; the change of velocity is capped at ``max_accel * dt`` (when the scenario
  sets one), then the speed at ``max_speed``;
- the steps of all robots together must keep every pair apart: the distance of two
  robots moving on straight lines during ``dt`` is minimised in closed form
  (:func:`min_distance`), and the steps of a pair that would touch are shortened
  (both, by the same factor, found by bisection) until no pair does. A pair already in
  contact may only move apart. Braking to avoid contact (or to hold still for want of a
  valid command) takes priority over the acceleration limit. Obstacles are handled by
  the world's own :func:`buvc.motion.safe.safe_step` from the true positions.

Each change is recorded by reason (:data:`CLIP_REASONS`); the world counts them into
the summary's ``guard`` entry. A stale command (one not answering the current step) is
never replayed: the world holds the robot still instead.

Examples
--------
>>> import numpy as np
>>> lim = ActuatorLimits(max_speed=1.0, dt=0.1)
>>> pos = np.array([[0.0, 0.0], [0.45, 0.0]]); radii = np.array([0.2, 0.2])
>>> vel, why = guard_velocities(np.array([[3.0, 0.0], [np.nan, 0.0]]), pos, radii, lim)
>>> vel.round(3).tolist(), why
([[0.5, 0.0], [0.0, 0.0]], {'not_finite': 1, 'speed': 1, 'contact': 1})
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Why the guard changed a command.
CLIP_REASONS = ("not_finite", "speed", "accel", "turn", "contact")

_BISECT = 30


@dataclass(frozen=True)
class ActuatorLimits:
    """A robot's physical limits (all robots of a scenario share them).

    Parameters
    ----------
    max_speed
        Largest speed.
    dt
        Control period in seconds.
    max_accel
        Largest change of velocity per second (``None``: no limit).
    max_turn_rate
        Largest heading change per second of a unicycle (``None``: not a unicycle).
    """

    max_speed: float
    dt: float
    max_accel: float | None = None
    max_turn_rate: float | None = None

    @classmethod
    def from_controller(cls, ctrl) -> ActuatorLimits:
        """The limits of a scenario's :class:`~buvc.config.scenario.ControllerSettings`."""
        turn = float(ctrl.max_turn_rate) if ctrl.type == "unicycle" else None
        accel = None if ctrl.max_accel is None else float(ctrl.max_accel)
        return cls(float(ctrl.max_speed), float(ctrl.dt), accel, turn)


def min_distance(p: np.ndarray, s: np.ndarray, q: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Smallest distance between ``p + t s`` and ``q + t u`` for ``t`` in ``[0, 1]``.

    >>> min_distance(np.array([[0.0, 0]]), np.array([[2.0, 0]]),
    ...              np.array([[1.0, 1]]), np.zeros((1, 2))).tolist()
    [1.0]
    """
    d0 = np.asarray(p, float) - np.asarray(q, float)
    dv = np.asarray(s, float) - np.asarray(u, float)
    vv = np.einsum("ij,ij->i", dv, dv)
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.where(vv > 0, -np.einsum("ij,ij->i", d0, dv) / vv, 0.0)
    t = np.clip(np.nan_to_num(t), 0.0, 1.0)
    return np.hypot(*(d0 + t[:, None] * dv).T)


def limit_motion(
    velocities: np.ndarray,
    limits: ActuatorLimits,
    why: dict[str, int],
    *,
    previous: np.ndarray | None = None,
    headings: np.ndarray | None = None,
) -> np.ndarray:
    """``velocities`` made finite and within the turn-rate, acceleration and speed limits
    (each change counted in ``why``); contacts are :func:`separate`'s."""
    vel = np.array(velocities, float, copy=True)
    prev, headings = previous, headings
    bad = ~np.isfinite(vel).all(axis=1)
    vel[bad] = 0.0
    _count(why, "not_finite", bad)
    tol = 1e-9
    if limits.max_turn_rate is not None and headings is not None:
        speed = np.hypot(*vel.T)
        ang = np.arctan2(vel[:, 1], vel[:, 0])
        off = np.angle(np.exp(1j * (ang - headings)))
        cap = limits.max_turn_rate * limits.dt
        over = (speed > tol) & (np.abs(off) > cap * (1 + 1e-6) + 1e-9)
        new = headings + np.clip(off, -cap, cap)
        # Keep only the component along the allowed direction (never a reverse push).
        along = np.maximum(speed * np.cos(off - np.clip(off, -cap, cap)), 0.0)
        vel[over] = (along[:, None] * np.stack([np.cos(new), np.sin(new)], axis=1))[over]
        _count(why, "turn", over)
    if limits.max_accel is not None and prev is not None:
        dv = vel - prev
        cap = limits.max_accel * limits.dt
        norm = np.hypot(*dv.T)
        over = norm > cap * (1 + tol) + tol
        vel[over] = prev[over] + dv[over] * (cap / norm[over])[:, None]
        _count(why, "accel", over)
    speed = np.hypot(*vel.T)
    over = speed > limits.max_speed * (1 + tol) + tol
    vel[over] *= (limits.max_speed * (1 - tol) / speed[over])[:, None]
    _count(why, "speed", over)
    return vel


def _count(why: dict[str, int], reason: str, mask) -> None:
    n = int(np.count_nonzero(mask))
    if n:
        why[reason] = why.get(reason, 0) + n


def _touching(pos, steps, radii, rows):
    """Pairs ``(a, b)`` of ``rows`` whose motion this step ends closer than allowed."""
    i, j = np.triu_indices(len(rows), 1)
    if not len(i):
        return []
    a, b = rows[i], rows[j]
    need = radii[a] + radii[b]
    start = np.hypot(*(pos[a] - pos[b]).T)
    low = min_distance(pos[a], steps[a], pos[b], steps[b])
    # Apart at the start: must stay apart. In contact already: may not get closer.
    bad = np.where(start >= need, low < need, low < start - 1e-12)
    return list(zip(a[bad].tolist(), b[bad].tolist(), strict=True))


def separate(
    velocities: np.ndarray,
    positions: np.ndarray,
    radii: np.ndarray,
    dt: float,
    why: dict[str, int],
    *,
    holding: np.ndarray | None = None,
) -> np.ndarray:
    """``velocities`` shortened (pairwise, by bisection) so that no two robots touch
    during the step; ``holding`` robots (obstacles, wrecks) do not move at all."""
    pos = np.asarray(positions, float)
    radii = np.asarray(radii, float)
    vel = np.array(velocities, float, copy=True)
    if holding is not None:
        vel[np.asarray(holding, bool)] = 0.0
    steps = vel * dt
    rows = np.flatnonzero(np.hypot(*steps.T) > 0)
    everyone = np.arange(len(pos))
    shortened = np.zeros(len(pos), bool)
    for _ in range(len(pos) + 1):
        pairs = _touching(pos, steps, radii, everyone)
        if not pairs:
            break
        for a, b in pairs:
            lo, hi = 0.0, 1.0
            for _ in range(_BISECT):
                mid = 0.5 * (lo + hi)
                if _touching(pos, _scaled(steps, (a, b), mid), radii, np.array([a, b])):
                    hi = mid
                else:
                    lo = mid
            steps[[a, b]] *= lo
            shortened[[a, b]] = True
    else:  # pragma: no cover - every round shrinks; all-zero steps never touch
        steps[:] = 0.0
        shortened[:] = True
    _count(why, "contact", shortened & np.isin(everyone, rows))
    return np.where(shortened[:, None], steps / dt, vel)


def guard_velocities(
    velocities: np.ndarray,
    positions: np.ndarray,
    radii: np.ndarray,
    limits: ActuatorLimits,
    *,
    previous: np.ndarray | None = None,
    headings: np.ndarray | None = None,
    holding: np.ndarray | None = None,
) -> tuple[np.ndarray, dict[str, int]]:
    """The velocities to execute for one step of every robot, and why any changed
    (:func:`limit_motion` then :func:`separate`).

    Parameters
    ----------
    velocities
        ``(n, 2)`` commanded velocities (any values, NaN included).
    positions, radii
        True positions and radii of the same ``n`` robots.
    limits
        The physical limits.
    previous
        ``(n, 2)`` velocities of the previous step (for the acceleration limit).
    headings
        ``(n,)`` headings (for the turn-rate limit of unicycles).
    holding
        ``(n,)`` robots that hold still this step anyway (no command, or a wreck): they
        are obstacles here.

    Returns
    -------
    velocities, reasons
        The safe velocities and ``{reason: robots changed}``.
    """
    why: dict[str, int] = {}
    vel = limit_motion(velocities, limits, why, previous=previous, headings=headings)
    return separate(vel, positions, radii, limits.dt, why, holding=holding), why


def _scaled(steps: np.ndarray, pair: tuple[int, int], factor: float) -> np.ndarray:
    out = steps.copy()
    out[list(pair)] *= factor
    return out
