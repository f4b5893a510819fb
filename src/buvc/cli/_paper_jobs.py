"""The work of ``buvc paper`` in worker processes: one run, one campaign point, the pool.

Each job writes its result into a hidden temporary folder that then replaces its
final folder (:func:`swap_in`), so a run's folder is always one whole run or
absent; :func:`remove_partial` clears what stopped jobs left. :func:`run_pool` runs
the jobs in forked processes and ends them at once on Ctrl-C or SIGTERM.

Examples
--------
>>> folder_name("paper-5", "project", "paper"), folder_name("paper-5", "paper", "paper")
('paper-5-project', 'paper-5')
"""

from __future__ import annotations

import multiprocessing
import os
import shutil
import signal
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from buvc.experiments.campaign import Point

__all__ = [
    "campaign_job",
    "folder_name",
    "remove_partial",
    "run_job",
    "run_pool",
    "swap_in",
]


def folder_name(name: str, strategy: str, own: str) -> str:
    """A run's folder: the scenario's name, with the strategy when not the file's own."""
    return name if strategy == own else f"{name}-{strategy}"


def run_job(job: tuple[str, str, str, bool, bool]) -> dict:
    """Run one scenario with one strategy and write its folder (a worker process).

    The files are written into a hidden temporary folder that then replaces
    the run's folder, so a folder is always one whole run (or absent).
    """
    import numpy as np

    from buvc.experiments.report import WALL_SCENARIO
    from buvc.experiments.variants import LAMBDA_VARIANTS, load, rank_correlation

    from ..sim import run as simulate

    name, strategy, out, figures, animations = job
    scenario = load(name, [f"obstacle_strategy={strategy}"])
    result = simulate(scenario)
    own = load(name).obstacle_strategy  # its file's default: the plain folder name
    final = Path(out) / folder_name(name, strategy, own)
    folder = Path(tempfile.mkdtemp(prefix=f".{final.name}.", suffix=".tmp", dir=out))
    result.save(folder)
    summary = result.summary()
    summary["substituted_steps"] = int(result.substituted.sum())
    entry = {
        "scenario": name,
        "strategy": strategy,
        "summary": summary,
        "dt": scenario.controller.dt,
    }
    if name in LAMBDA_VARIANTS:
        lam = scenario.robots.uncertainties
        order = np.argsort(lam, kind="stable")
        area, mass = result.areas[-1], result.masses[-1]
        entry["extra"] = {
            "density": type(scenario.density).__name__.removesuffix("Density").lower(),
            "rho_area": rank_correlation(lam, area),
            "rho_mass": rank_correlation(lam, mass),
            "areas_by_lambda": area[order].tolist(),
            "masses_by_lambda": mass[order].tolist(),
        }
    if name == WALL_SCENARIO and result.hidden_areas is not None:
        entry["extra"] = {  # the run's own hidden_area series, first and last rows
            "robots_substituted": int(result.substituted.any(axis=0).sum()),
            "hidden_area_start": float(result.hidden_areas[0].sum()),
            "hidden_area_end": float(result.hidden_areas[-1].sum()),
        }
    if figures:
        result.plot(folder / "figure.png")
        entry["figure"] = f"{final.name}/figure.png"
        if animations:
            result.animate(folder / "animation.gif")
            entry["animation"] = f"{final.name}/animation.gif"
    swap_in(folder, final)
    return entry


def nonconvex_job(job: tuple[str, str, bool]) -> dict:
    """One run of the non-convex tables (a worker process): ``(scenario, strategy,
    visibility)``, no folder written; its row (:func:`buvc.experiments.nonconvex.measure`)."""
    from buvc.experiments.nonconvex import measure
    from buvc.experiments.variants import load

    from ..sim import run as simulate

    name, strategy, visibility = job
    vis = "true" if visibility else "false"
    result = simulate(load(name, [f"obstacle_strategy={strategy}", f"cells.visibility={vis}"]))
    return {"nonconvex": measure(name, strategy, visibility, result)}


def campaign_job(point: Point) -> dict:
    """One point of the report's campaign (a worker process): its summary."""
    from buvc.experiments.campaign import run_point

    return {"campaign": run_point(point)}


def _worker_init() -> None:
    # Ctrl-C reaches the whole process group: only the parent handles it, and
    # stops the workers with SIGTERM (default action: end at once).
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def swap_in(folder: Path, final: Path) -> None:
    """Make ``folder``, a finished temporary folder beside ``final``, the folder ``final``.

    ``folder`` gets a plain folder's permissions (``mkdtemp`` makes it private); an
    earlier ``final`` is first moved into a hidden ``.NAME.*.old`` folder, removed
    after the rename (:func:`remove_partial` puts it back if a stop falls between).
    """
    mask = os.umask(0o022)
    os.umask(mask)
    folder.chmod(0o777 & ~mask)
    trash = None
    if final.exists():
        trash = Path(tempfile.mkdtemp(prefix=f".{final.name}.", suffix=".old", dir=final.parent))
        final.rename(trash / "run")
    folder.rename(final)
    if trash is not None:
        shutil.rmtree(trash, ignore_errors=True)


def remove_partial(out: Path) -> None:
    """Remove the temporary folders of runs that were stopped."""
    for tmp in out.glob(".*.tmp"):
        shutil.rmtree(tmp, ignore_errors=True)
    for old in out.glob(".*.old"):
        final = out / old.name[1:].rsplit(".", 2)[0]
        if (old / "run").is_dir() and not final.exists():  # stopped between the renames
            (old / "run").rename(final)
        shutil.rmtree(old, ignore_errors=True)


def run_pool(
    work: Iterable[tuple[Callable[[Any], dict], Any]],
    workers: int,
    done: Callable[[int, dict], None],
) -> BaseException | None:
    """Run ``work`` (``(function, argument)`` pairs) in ``workers`` processes, calling
    ``done(k, result)`` as each finishes; return ``None``, or the
    :class:`~buvc.cli.Interrupted` / ``BrokenProcessPool`` that stopped it.

    :class:`concurrent.futures.ProcessPoolExecutor` notices a worker that dies
    (``BrokenProcessPool``) where ``multiprocessing.Pool`` would wait for it
    forever. On an interrupt the workers are ended at once with SIGTERM.
    """
    from concurrent.futures import FIRST_COMPLETED, wait
    from concurrent.futures.process import BrokenProcessPool, ProcessPoolExecutor

    from . import Interrupted

    pool = ProcessPoolExecutor(
        workers, mp_context=multiprocessing.get_context("fork"), initializer=_worker_init
    )
    stopped: BaseException | None = None
    pending: set = set()
    try:
        pending = {pool.submit(fn, arg) for fn, arg in work}
        k = 0
        while pending:
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for f in finished:
                k += 1
                done(k, f.result())
    except (Interrupted, BrokenProcessPool) as e:
        stopped = e
    finally:
        if stopped is not None or pending:
            # End the workers now (the executor would let each finish its task first).
            for proc in list(getattr(pool, "_processes", {}).values()):
                if proc.is_alive():
                    proc.terminate()
        pool.shutdown(wait=True, cancel_futures=True)
    return stopped
