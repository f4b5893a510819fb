"""Monte Carlo safety campaigns: many seeded trials of one scenario.

Trial ``seed`` draws random starts (:func:`random_starts`) and its own
localisation noise (the run's seed), runs the scenario and reduces the run to
one row (:func:`trial`): whether it converged, how long it took, the smallest
*true* pair gap and wall clearance, how many iterations had a true contact, and
the final costs. Everything but ``seconds`` is a function of the scenario and
the seed, so the same seeds give the same rows whether the trials run in this
process, in a local process pool or on a Dask cluster (:func:`run_trials`).

Rows go to a Parquet file as trials finish (:class:`buvc.experiments.trial_store.TrialStore`):
small part files, each written atomically, compacted into ``trials.parquet`` at
the end, so an interrupted campaign keeps every finished trial and ``resume`` runs
only the missing seeds. :func:`aggregate` gives the ``buvc montecarlo --json``
summary, with an exact (Clopper-Pearson) 95 % interval for the contact rate.

Examples
--------
>>> import buvc
>>> sc = buvc.load("paper-2", ["grid.resolution=0.25", "stop.max_iterations=3"])
>>> row = trial(sc, 4)
>>> row["seed"], row["iterations"], row["contacts"]
(4, 3, 0)
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from buvc.config.scenario import Scenario
from buvc.errors import MonteCarloError
from buvc.experiments.trial_store import TrialStore
from buvc.world.localization import describe
from buvc.world.robots import Robots

if TYPE_CHECKING:
    from buvc.engines.protocol import Engine

__all__ = [
    "CONTACT_TOL",
    "Campaign",
    "SETTLED",
    "START_STREAM",
    "START_TRIES",
    "aggregate",
    "clopper_pearson",
    "random_starts",
    "run_trials",
    "settle_iterations",
    "trial",
]

CONTACT_TOL = 1e-9  # a true gap or clearance below -CONTACT_TOL is a contact
START_STREAM = 0x57A7  # random starts use their own stream of the trial's seed
START_TRIES = 2000  # candidate points per robot near the starts (100 at a time)
SETTLED = 0.02  # settled: the coverage cost stays within 2 % of its final value


def random_starts(scenario: Scenario, rng: np.random.Generator) -> np.ndarray:
    """Random start positions for the scenario's team, drawn robot by robot.

    Points are drawn near the scenario's own starts (their bounding box grown
    by four times the largest radius, clipped to the region), so teams that
    start crowded, as in the paper, stay crowded; a robot that does not fit
    there is drawn from the whole region. Every start lies in the free space,
    clear of walls by its radius plus twice the run's wall margin, and clear of
    the robots drawn before it. The starts depend on the seed only, not on the
    cell kind or the noise, so campaigns compare kinds on the same starts.

    Raises
    ------
    MonteCarloError
        When no such point is found for some robot (the team does not fit).
    """
    from buvc.core.iteration import wall_margin

    env = scenario.environment
    team = scenario.robots
    need_wall = team.radii + 2 * wall_margin(scenario)
    need_pair = team.radii + wall_margin(scenario) / 2
    xmin, ymin, xmax, ymax = env.bounds
    lo, hi = np.array([xmin, ymin]), np.array([xmax, ymax])
    grow = 4 * float(team.radii.max(initial=0.0)) + wall_margin(scenario)
    near_lo = np.maximum(team.positions.min(axis=0) - grow, lo)
    near_hi = np.minimum(team.positions.max(axis=0) + grow, hi)
    out = np.zeros((team.n, 2))
    for i in range(team.n):
        for box_lo, box_hi in [(near_lo, near_hi)] * (START_TRIES // 100) + [(lo, hi)] * 10:
            cand = box_lo + rng.random((100, 2)) * (box_hi - box_lo)
            ok = env.clearance(cand) >= need_wall[i]
            if i:
                d = np.hypot(*(cand[:, None, :] - out[None, :i]).transpose(2, 0, 1))
                ok &= (d >= need_pair[i] + need_pair[:i][None, :]).all(axis=1)
            good = np.flatnonzero(ok)
            if len(good):
                break
        if not len(good):
            raise MonteCarloError(
                f"{scenario.name}: no room for a random start of robot {i} "
                f"after {START_TRIES + 1000} tries (too many or too large robots "
                "for the region and the localisation margins)"
            )
        out[i] = cand[good[0]]
    return out


def trial(scenario: Scenario, seed: int, engine: Engine | None = None) -> dict:
    """One trial: random starts and noise from ``seed``, one run, one row.

    ``contacts`` counts the recorded iterations with a true pair gap or a true
    clearance below ``-CONTACT_TOL``; ``contact`` is whether there was any.
    ``settle_iterations`` is the first iteration from which the whole-space
    coverage cost stays within :data:`SETTLED` of its final value (with noise,
    runs rarely meet the stop rule's tolerance, so this is their "iterations").
    """
    from buvc.sim import run

    t0 = time.perf_counter()
    seed = int(seed)
    starts = random_starts(scenario, np.random.default_rng([seed, START_STREAM]))
    team = scenario.robots
    sc = scenario.replace(robots=Robots(starts, team.radii, team.uncertainties))
    res = run(sc, seed=seed, engine=engine)
    bad = (res.pair_gaps < -CONTACT_TOL) | (res.clearances < -CONTACT_TOL)
    loc = res.localization_errors
    cov = res.coverage_costs
    return {
        "seed": seed,
        "converged": bool(res.converged),
        "stalled": bool(res.stalled),
        "iterations": int(res.iterations),
        "settle_iterations": settle_iterations(cov),
        "seconds": time.perf_counter() - t0,
        "min_pair_gap": float(np.min(res.pair_gaps)) if team.n > 1 else float("inf"),
        "min_clearance": float(np.min(res.clearances)),
        "contacts": int(bad.sum()),
        "contact": bool(bad.any()),
        "cost": float(res.costs[-1]),
        "coverage_cost": float(cov[-1]) if cov is not None else float("nan"),
        "mean_position_error": float(res.mean_errors[-1]),
        "max_localization_error": float(loc.max()) if loc is not None and loc.size else 0.0,
    }


def settle_iterations(costs: ArrayLike | None) -> int:
    """First index from which ``costs`` stay within :data:`SETTLED` of the last one.

    Examples
    --------
    >>> settle_iterations([10.0, 5.0, 3.0, 3.05, 3.0])
    2
    """
    c = np.asarray([] if costs is None else costs, float).ravel()
    if not c.size:
        return 0
    off = np.abs(c - c[-1]) > SETTLED * abs(c[-1])
    return int(np.flatnonzero(off)[-1] + 1) if off.any() else 0


# --------------------------------------------------------------------------- running


@dataclass(frozen=True)
class Campaign:
    """The rows of a finished (or interrupted) campaign and how long it took."""

    scenario: Scenario
    rows: tuple[dict, ...]
    seconds: float
    workers: int
    ran: int  # trials run by this call (the others were resumed from the file)
    trial_seconds: float  # simulation time of the trials run by this call

    def summary(self) -> dict:
        """The ``--json`` aggregate (:func:`aggregate`) plus throughput."""
        out = aggregate(self.rows)
        busy = self.seconds * self.workers
        out.update(
            {
                "scenario": self.scenario.name,
                "cell_kind": self.scenario.cells.kind,
                "localization": describe(self.scenario.localization),
                "ran": self.ran,
                "workers": self.workers,
                "seconds": round(self.seconds, 3),
                "trials_per_minute": round(60 * self.ran / self.seconds, 2)
                if self.seconds
                else None,
                # Worker time not spent simulating: scheduling, transfer, writing, idle tail.
                "overhead_share": (
                    round(max(0.0, 1 - self.trial_seconds / busy), 4)
                    if self.ran and busy > 0
                    else None
                ),
            }
        )
        return out


def run_trials(
    scenario: Scenario,
    seeds: Iterable[int],
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    store: TrialStore | None = None,
    on_row: Callable[[dict], None] | None = None,
) -> Campaign:
    """Run the trials of ``seeds`` (skipping those already in ``store``).

    Parameters
    ----------
    scenario
        The experiment (its start positions are replaced by random ones).
    seeds
        One trial per seed.
    workers
        Local processes (default: the machine's cores; 1 runs in this process).
        Ignored with ``scheduler``.
    scheduler
        Address of a Dask distributed scheduler (``tcp://host:port``): the
        trials run on its workers instead.
    store
        Where rows are written as they finish (and where resumed rows come from).
    on_row
        Called with each new row (e.g. a progress bar).
    """
    t0 = time.perf_counter()
    seeds = [int(s) for s in seeds]
    done = store.seeds if store is not None else set()
    todo = [s for s in dict.fromkeys(seeds) if s not in done]
    new: list[dict] = []

    def take(row: dict) -> None:
        new.append(row)
        if store is not None:
            store.add(row)
        if on_row is not None:
            on_row(row)

    if scheduler is not None:
        nworkers = _run_dask(scenario, todo, scheduler, take)
    else:
        nworkers = max(1, int(workers or os.cpu_count() or 1))
        nworkers = min(nworkers, max(len(todo), 1))
        _run_local(scenario, todo, nworkers, take)
    if store is not None:
        store.flush()
        rows = [r for r in store.read_rows() if r["seed"] in set(seeds)]
    else:
        rows = sorted(new, key=lambda r: r["seed"])
    return Campaign(
        scenario,
        tuple(rows),
        time.perf_counter() - t0,
        nworkers,
        len(new),
        float(sum(r["seconds"] for r in new)),
    )


def _run_local(
    scenario: Scenario, seeds: list[int], workers: int, take: Callable[[dict], None]
) -> None:
    if workers == 1:
        from buvc.engines.protocol import make_engine

        eng = make_engine(scenario, "grid")
        for s in seeds:
            take(trial(scenario, s, eng))
        return
    window = 4 * workers  # trials in flight: enough to keep workers busy, few to lose
    with ProcessPoolExecutor(workers) as pool:
        pending = set()
        it = iter(seeds)
        try:
            for s in _take(it, window):
                pending.add(pool.submit(trial, scenario, s))
            while pending:
                finished, pending = wait(pending, return_when=FIRST_COMPLETED)
                for f in finished:
                    take(f.result())
                for s in _take(it, len(finished)):
                    pending.add(pool.submit(trial, scenario, s))
        except BaseException:
            for f in pending:
                f.cancel()
            raise


def _take(it: Iterator[int], k: int) -> list[int]:
    out = []
    for _ in range(k):
        try:
            out.append(next(it))
        except StopIteration:
            break
    return out


def _run_dask(
    scenario: Scenario, seeds: list[int], address: str, take: Callable[[dict], None]
) -> int:
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise MonteCarloError(
            "--scheduler needs dask.distributed (pip install 'buvc[montecarlo]')"
        ) from None
    try:
        client = Client(address, timeout="10s")
    except (OSError, TimeoutError, ValueError) as e:
        raise MonteCarloError(f"cannot reach the Dask scheduler at {address}: {e}") from None
    with client:
        nworkers = max(1, sum(client.nthreads().values()))
        remote = client.scatter(scenario, broadcast=True)
        window = 4 * nworkers
        it = iter(seeds)
        futures = [client.submit(trial, remote, s, pure=False) for s in _take(it, window)]
        queue = as_completed(futures)
        try:
            for f in queue:
                take(f.result())
                f.release()
                for s in _take(it, 1):
                    queue.add(client.submit(trial, remote, s, pure=False))
        except BaseException:
            client.cancel(futures)
            raise
    return nworkers


# --------------------------------------------------------------------------- summary


def clopper_pearson(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """The exact (Clopper-Pearson) interval for a rate of ``k`` events in ``n`` trials.

    Examples
    --------
    >>> lo, hi = clopper_pearson(0, 10_000)
    >>> lo, round(hi, 6)         # "rule of three": about 3 / n
    (0.0, 0.000369)
    """
    from scipy.stats import beta

    if n <= 0:
        return 0.0, 1.0
    a = (1 - confidence) / 2
    lo = 0.0 if k == 0 else float(beta.ppf(a, k, n - k + 1))
    hi = 1.0 if k == n else float(beta.ppf(1 - a, k + 1, n - k))
    return lo, hi


def aggregate(rows: Iterable[dict]) -> dict:
    """The campaign summary of ``buvc montecarlo --json``.

    ``contacts`` counts the trials with any true contact (a pair gap or wall
    clearance below zero); ``contact_rate_95`` is its Clopper-Pearson interval.
    """
    rows = list(rows)
    n = len(rows)
    k = sum(bool(r["contact"]) for r in rows)
    it = np.array([r["iterations"] for r in rows], float)

    def quantiles(values: ArrayLike) -> dict[str, float] | None:
        v = np.asarray(values, float)
        q = (0.0, 0.05, 0.25, 0.5, 0.75, 0.95, 1.0)
        names = ("min", "p05", "p25", "median", "p75", "p95", "max")
        return (
            {m: float(x) for m, x in zip(names, np.quantile(v, q), strict=True)} if v.size else None
        )

    def stat(key: str, fn: Callable[[np.ndarray], float]) -> float | None:
        v = np.array([r[key] for r in rows], float)
        v = v[np.isfinite(v)]
        return float(fn(v)) if v.size else None

    lo, hi = clopper_pearson(k, n)
    return {
        "trials": n,
        "contacts": k,
        "contact_rate": k / n if n else None,
        "contact_rate_95": [lo, hi],
        "contact_rate_95_method": "clopper-pearson",
        "contact_iterations": int(sum(int(r["contacts"]) for r in rows)),
        "converged": int(sum(bool(r["converged"]) for r in rows)),
        "iterations": quantiles(it),
        "settle_iterations": quantiles([r["settle_iterations"] for r in rows]),
        "min_pair_gap": stat("min_pair_gap", np.min),
        "min_clearance": stat("min_clearance", np.min),
        "cost": stat("cost", np.mean),
        "coverage_cost": stat("coverage_cost", np.mean),
        "max_localization_error": stat("max_localization_error", np.max),
        "trial_seconds_mean": stat("seconds", np.mean),
    }
