"""``buvc cells SCENARIO``: the cells of the robots' current positions."""

from __future__ import annotations

import argparse
import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from buvc.config.scenario import Scenario
from buvc.engines.partition import Partition
from buvc.engines.protocol import ENGINES, compute_partition

from ..errors import BuvcError
from . import UsageError
from ._common import add_scenario_arguments, load_scenario, positive_float

if TYPE_CHECKING:
    from ._common import Subparsers

__all__ = ["format_table", "register", "run"]


def register(subparsers: Subparsers) -> None:
    """Add the ``cells`` command."""
    p = subparsers.add_parser(
        "cells",
        help="partition the free space among the robots at their current positions",
        description="Compute every robot's cell, its area, mass, centroid and cost.",
    )
    add_scenario_arguments(p)
    p.add_argument(
        "--engine",
        choices=ENGINES,
        default="grid",
        help="grid (raster, the paper's method) or exact (polygons); default grid",
    )
    p.add_argument(
        "--resolution",
        type=positive_float,
        metavar="H",
        help="grid spacing for the grid engine (default: the scenario's)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument(
        "--plot",
        metavar="FILE",
        help="also draw the cells to an image file (.png, .svg or .pdf, by its suffix)",
    )
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Compute and print the partition; return the exit status."""
    from buvc.config.grid import check_resolution

    from ..preflight import check_exact, check_grid

    scenario = load_scenario(args)
    if args.resolution is not None:
        check_resolution(args.resolution, scenario.environment, key="--resolution")
    if args.engine == "grid":
        check_grid(
            scenario,
            args.resolution,
            key="grid.resolution" if args.resolution is None else "--resolution",
        )
    else:
        check_exact(scenario)
    plot = _plot_function(args.plot) if args.plot else None
    partition = compute_partition(
        scenario, args.engine, args.resolution, labels=bool(args.plot) and args.engine == "grid"
    )
    if args.json:
        print(json.dumps(partition.to_dict()))
    else:
        print(format_table(partition, scenario))
    if plot is not None:
        from ..outputs import atomic_path

        with atomic_path(args.plot) as tmp:
            plot(partition, scenario, tmp)
        if not args.json:
            print(f"wrote {args.plot}")
    return 0


def _plot_function(path: str) -> Callable[[Partition, Scenario, Path], object]:
    """``buvc.viz.plot_cells``, imported lazily; a clean error when it is missing."""
    target = Path(path).expanduser().resolve()
    parent = target.parent
    if not parent.is_dir():
        raise UsageError(f"cells: argument --plot: no such directory: {parent}")
    if target.is_dir():
        raise UsageError(f"cells: argument --plot: {path} is a folder, not an image file")
    if target.suffix.lower() not in (".png", ".svg", ".pdf"):
        raise UsageError(f"cells: argument --plot: {path} must end in .png, .svg or .pdf")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise UsageError(f"cells: argument --plot: cannot write into {parent}")
    try:
        from .. import viz
    except ImportError as e:
        if e.name and e.name.startswith("buvc"):
            raise BuvcError(
                "--plot is not available: this installation has no buvc.viz module"
            ) from None
        raise BuvcError(f"--plot needs matplotlib (pip install 'buvc[plot]'): {e}") from None
    fn = getattr(viz, "plot_cells", None)
    if fn is None:
        raise BuvcError("--plot is not available: buvc.viz has no plot_cells function")
    return fn


def format_table(partition: Partition, scenario: Scenario) -> str:
    """A human-readable table of a partition, one robot per line."""
    head = (
        f"{scenario.name}: {partition.n} robots, {partition.engine} engine, "
        f"{scenario.cells.kind} cells, cost F = {partition.cost:.6g}"
    )
    cols = (
        f"{'id':>4} {'x':>8} {'y':>8} {'area':>9} {'mass':>9} {'cx':>8} {'cy':>8} "
        f"{'error':>9} {'cost':>9}  neighbors"
    )
    rows = [head, cols]
    errors = partition.position_errors
    for i in range(partition.n):
        (x, y), (cx, cy) = partition.positions[i], partition.centroids[i]
        nbrs = ",".join(str(j) for j in partition.neighbors[i]) or "-"
        rows.append(
            f"{i:>4} {x:>8.4f} {y:>8.4f} {partition.areas[i]:>9.5f} "
            f"{partition.masses[i]:>9.5f} {cx:>8.4f} {cy:>8.4f} {errors[i]:>9.2e} "
            f"{partition.costs[i]:>9.5f}  {nbrs}"
        )
    return "\n".join(rows)
