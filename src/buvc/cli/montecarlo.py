"""``buvc montecarlo SCENARIO --trials N``: a seeded safety campaign, locally or on Dask."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from ._common import add_scenario_arguments, load_scenario, whole_number

if TYPE_CHECKING:
    from ..progress import Progress
    from ._common import Subparsers

__all__ = ["register", "run"]


def register(subparsers: Subparsers) -> None:
    """Add the ``montecarlo`` command."""
    p = subparsers.add_parser(
        "montecarlo",
        help="many seeded trials: random starts and noise, true contacts",
        description="Run N seeded trials of a scenario (random starts, localisation noise "
        "from each trial's seed) and count the trials where robots truly touched. Rows go "
        "to DIR/trials.parquet as trials finish.",
    )
    add_scenario_arguments(p)
    p.add_argument(
        "--trials", type=whole_number(1), required=True, metavar="N", help="number of trials"
    )
    p.add_argument(
        "--seed",
        type=whole_number(0),
        default=0,
        metavar="S",
        help="seed of the first trial (trials use S, S+1, ..., S+N-1; default 0)",
    )
    p.add_argument(
        "--workers",
        type=whole_number(1),
        metavar="K",
        help="local worker processes (default: the machine's cores)",
    )
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run the trials on a Dask distributed scheduler (tcp://host:port)",
    )
    p.add_argument(
        "--out", metavar="DIR", help="campaign folder (default: buvc-out/montecarlo-<scenario>)"
    )
    p.add_argument(
        "--resume",
        action="store_true",
        help="keep the trials already in DIR and run only the missing seeds",
    )
    p.add_argument("--json", action="store_true", help="print the aggregate as one JSON object")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(run=run)


def _progress(total: int, label: str, quiet: bool) -> Progress | None:
    if quiet:
        return None
    from ..progress import Progress

    class TrialProgress(Progress):
        def line(self, iteration: int, cost: float, mean_error: float) -> str:
            done = min(max(int(iteration), 0), self.total)
            filled = int(self.width * done / self.total)
            bar = "#" * filled + "." * (self.width - filled)
            return (
                f"{self.label} [{bar}] {done}/{self.total} trials  "
                f"contacts={int(cost)}  converged={int(mean_error)}"
            )

    return TrialProgress(total, label)


def run(args: argparse.Namespace) -> int:
    """Run the campaign, print its aggregate; return the exit status."""
    from buvc.engines.protocol import checked_grid_engine
    from buvc.experiments import montecarlo as mc
    from buvc.experiments.trial_store import TrialStore, campaign_config

    scenario = load_scenario(args)
    checked_grid_engine(scenario)  # memory and the density's mass, before any trial or file
    out = Path(args.out) if args.out else Path("buvc-out") / f"montecarlo-{scenario.name}"
    store = TrialStore(out, campaign_config(scenario, args.overrides), resume=args.resume)
    seeds = range(args.seed, args.seed + args.trials)
    bar = _progress(args.trials, scenario.name, args.quiet)
    counts = {"done": len(store.seeds & set(seeds)), "contacts": 0, "converged": 0}

    def on_row(row: dict) -> None:
        counts["done"] += 1
        counts["contacts"] += bool(row["contact"])
        counts["converged"] += bool(row["converged"])
        if bar is not None:
            bar(counts["done"], counts["contacts"], counts["converged"])

    try:
        campaign = mc.run_trials(
            scenario,
            seeds,
            workers=args.workers,
            scheduler=args.scheduler,
            store=store,
            on_row=on_row,
        )
    except KeyboardInterrupt:
        store.flush()
        if bar is not None:
            bar.close()
        print(
            f"buvc: interrupted; {len(store.seeds)} trials kept in {store.out} "
            "(--resume continues)",
            file=sys.stderr,
        )
        return 130
    finally:
        if bar is not None:
            bar.close()
    store.close()
    summary = campaign.summary()
    summary["parquet"] = str(store.path)
    if args.json:
        print(json.dumps(summary))
    else:
        lo, hi = summary["contact_rate_95"]
        print(
            f"{summary['trials']} trials of {scenario.name} ({scenario.cells.kind} cells, "
            f"{scenario.localization.model} localisation): {summary['contacts']} with a "
            f"true contact (rate {summary['contact_rate']:.4g}, 95 % CI "
            f"[{lo:.3g}, {hi:.3g}], Clopper-Pearson); {summary['converged']} converged"
        )
        print(f"wrote {store.path}")
    return 0
