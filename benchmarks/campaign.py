"""The localisation-error campaign of the README: true contacts against noise level.

For each scenario, noise model, cell kind and noise level ``L`` (:mod:`buvc.experiments.campaign`:
``uniform`` error ``|e_i| <= lambda_i L``; ``drift``, odometry drift reset by fixes,
with the same bound; ``gaussian`` with ``sigma_i = lambda_i L / 2``, where the robust
kind uses the chance constraint of risk ``--delta``), run ``--trials`` seeded Monte
Carlo trials (random starts near the scenario's own, the same starts for every kind
and level) and report the rate of trials with a true contact (Clopper-Pearson 95 %
interval), the whole-space coverage cost at the end and the iterations until that cost
settles (within 2 % of its final value).

    python benchmarks/campaign.py --trials 20 --models uniform,gaussian,drift \
        --out buvc-out/campaign

writes ``OUT/campaign.json``, ``OUT/campaign.md`` (the table) and the figure
``OUT/campaign.png`` (one ``campaign-<model>.png`` per model when there are several;
``--from A.json B.json`` redraws them from earlier runs together); each point keeps its
Parquet rows in ``OUT/<scenario>/<kind>-<model>-<level>/`` so a rerun resumes. ``buvc
paper`` runs a small campaign of its own (a few trials per point); the README's figures
are runs of this script at the sizes it names.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from buvc.experiments import campaign as cp


def run_campaign(
    scenarios,
    levels,
    trials,
    *,
    models=("uniform",),
    resolution=0.1,
    iterations=120,
    delta=0.01,
    workers=None,
    scheduler=None,
    out: Path,
    progress=print,
) -> list[dict]:
    """Every (scenario, model, kind, level) point of the campaign, as summary dicts."""
    cells = []
    for point in cp.grid(
        scenarios,
        levels,
        models=models,
        trials=trials,
        resolution=resolution,
        iterations=iterations,
        delta=delta,
    ):
        c = cp.run_point(point, workers=workers, scheduler=scheduler, out=out)
        cells.append(c)
        progress(
            f"{c['scenario']:16s} {c['model']:8s} {c['kind']:8s} L={c['level']:<5g} "
            f"contacts {c['contacts']:3d}/{c['trials']}  cost {c['coverage_cost']:.4g}  "
            f"settle {c['settle_median']:.0f}  ({c['seconds']:.0f} s)"
        )
    return cells


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenarios", default="paper-2,turtlebot-buvc")
    p.add_argument("--models", default="uniform", help="noise models, comma-separated")
    p.add_argument("--levels", default="0,0.2,0.4,0.8", help="noise levels L, comma-separated")
    p.add_argument("--trials", type=int, default=20)
    p.add_argument("--resolution", type=float, default=0.1)
    p.add_argument("--iterations", type=int, default=120)
    p.add_argument(
        "--delta",
        type=float,
        default=0.01,
        help="gaussian: the robust kind's risk per pair and step",
    )
    p.add_argument("--workers", type=int, default=None)
    p.add_argument("--scheduler", default=None, help="a Dask scheduler address")
    p.add_argument("--out", default="buvc-out/campaign")
    p.add_argument(
        "--from",
        dest="sources",
        nargs="+",
        metavar="JSON",
        help="run nothing: draw the figures and table of earlier campaign.json files",
    )
    args = p.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.sources:
        cells = [c for f in args.sources for c in json.loads(Path(f).read_text())["cells"]]
        for c in cells:  # files written before the models: uniform error
            c.setdefault("model", "uniform")
        names = cp.save(out, cells, {"from": args.sources})
        print(f"wrote {out / 'campaign.md'}, {', '.join(str(out / n) for n in names)}")
        return 0
    t0 = time.perf_counter()
    cells = run_campaign(
        args.scenarios.split(","),
        [float(x) for x in args.levels.split(",")],
        args.trials,
        models=args.models.split(","),
        resolution=args.resolution,
        iterations=args.iterations,
        delta=args.delta,
        workers=args.workers,
        scheduler=args.scheduler,
        out=out,
    )
    meta = {
        "trials": args.trials,
        "resolution": args.resolution,
        "models": args.models,
        "max_iterations": args.iterations,
        "levels": args.levels,
        "delta": args.delta,
        "seconds": round(time.perf_counter() - t0, 1),
    }
    names = cp.save(out, cells, meta)
    print(
        f"wrote {out / 'campaign.json'}, {out / 'campaign.md'}, "
        f"{', '.join(str(out / n) for n in names)} in {meta['seconds']:.0f} s"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
