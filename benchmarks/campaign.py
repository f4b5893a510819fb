"""The localisation-error campaign of the README: true contacts against noise level.

For each scenario, cell kind and noise level ``R_u`` (uniform localisation error of
radius ``lambda_i R_u``), run ``--trials`` seeded Monte Carlo trials
(:func:`buvc.montecarlo.run_trials`: random starts near the scenario's own, the
same starts for every kind and level) and report the rate of trials with a true
contact (Clopper-Pearson 95 % interval), the whole-space coverage cost at the end
and the iterations until that cost settles (within 2 % of its final value).

    python benchmarks/campaign.py --trials 20 --levels 0,0.2,0.4,0.8 --out buvc-out/campaign

writes ``OUT/campaign.json``, ``OUT/campaign.md`` (the table) and ``OUT/campaign.png``
(the figure; ``--from A.json B.json`` redraws both from earlier runs together); each
(scenario, kind, level) keeps its Parquet rows in ``OUT/<scenario>/<kind>-<level>/``
so a rerun resumes. Too long for ``buvc paper``'s
default run: the README's figure is one run of this script at the size it names.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import buvc
from buvc import montecarlo as mc

KINDS = ("voronoi", "buffered", "buvc", "robust")
COLOURS = {"voronoi": "tab:gray", "buffered": "tab:blue", "buvc": "tab:orange",
           "robust": "tab:green"}


def run_campaign(scenarios, levels, trials, *, resolution, iterations, workers=None,
                 scheduler=None, out: Path, progress=print) -> list[dict]:
    """Every (scenario, kind, level) cell of the campaign, as summary dicts."""
    cells = []
    for name in scenarios:
        for kind in KINDS:
            for level in levels:
                over = [f"grid.resolution={resolution}", f"stop.max_iterations={iterations}",
                        f"cells.kind={kind}", "localization.model=uniform",
                        f"localization.bound={level}"]
                sc = buvc.load(name, over)
                store = mc.TrialStore(out / sc.name / f"{kind}-{level:g}",
                                      mc.campaign_config(sc, over), resume=True)
                camp = mc.run_trials(sc, range(trials), workers=workers, scheduler=scheduler,
                                     store=store)
                store.close()
                s = camp.summary()
                cell = {"scenario": sc.name, "kind": kind, "level": level,
                        "trials": s["trials"], "contacts": s["contacts"],
                        "contact_rate": s["contact_rate"],
                        "contact_rate_95": s["contact_rate_95"],
                        "min_pair_gap": s["min_pair_gap"], "min_clearance": s["min_clearance"],
                        "coverage_cost": s["coverage_cost"],
                        "settle_median": s["settle_iterations"]["median"],
                        "seconds": s["seconds"], "ran": s["ran"],
                        "overhead_share": s["overhead_share"]}
                cells.append(cell)
                progress(f"{sc.name:16s} {kind:8s} R_u={level:<5g} contacts {s['contacts']:3d}/"
                         f"{s['trials']}  cost {s['coverage_cost']:.4g}  "
                         f"settle {cell['settle_median']:.0f}  ({s['seconds']:.0f} s)")
    return cells


def table(cells) -> str:
    """The campaign as a Markdown table."""
    lines = ["| scenario | kind | R_u | contacts / trials | contact rate (95 % CI) "
             "| min true gap | coverage cost | settle iterations (median) |",
             "|---|---|---:|---:|---|---:|---:|---:|"]
    for c in cells:
        lo, hi = c["contact_rate_95"]
        lines.append(f"| {c['scenario']} | {c['kind']} | {c['level']:g} | {c['contacts']} / "
                     f"{c['trials']} | {c['contact_rate']:.2f} [{lo:.2f}, {hi:.2f}] | "
                     f"{c['min_pair_gap']:.3f} | {c['coverage_cost']:.3f} | "
                     f"{c['settle_median']:.0f} |")
    return "\n".join(lines) + "\n"


def figure(cells, path: Path) -> None:
    """Contact rate, coverage cost and settling iterations against ``R_u``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(dict.fromkeys(c["scenario"] for c in cells))
    fig, axes = plt.subplots(3, len(names), figsize=(5 * len(names), 9.5), squeeze=False,
                             sharex="col")
    for col, name in enumerate(names):
        top = max(c["level"] for c in cells) or 1.0
        for k, kind in enumerate(KINDS):
            rows = [c for c in cells if c["scenario"] == name and c["kind"] == kind]
            # Side by side at each level, so equal rates do not hide each other.
            x = [c["level"] + (k - 1.5) * 0.012 * top for c in rows]
            rate = [c["contact_rate"] for c in rows]
            err = [[r - c["contact_rate_95"][0] for r, c in zip(rate, rows, strict=True)],
                   [c["contact_rate_95"][1] - r for r, c in zip(rate, rows, strict=True)]]
            style = {"color": COLOURS[kind], "marker": "o", "label": kind}
            axes[0, col].errorbar(x, rate, yerr=err, capsize=3, **style)
            axes[1, col].plot(x, [c["coverage_cost"] for c in rows], **style)
            axes[2, col].plot(x, [c["settle_median"] for c in rows], **style)
        trials = max(c["trials"] for c in cells if c["scenario"] == name)
        axes[0, col].set_title(f"{name} ({trials} trials per point)")
        axes[0, col].set_ylabel("trials with a true contact")
        axes[0, col].set_ylim(-0.03, 1.03)
        axes[1, col].set_ylabel("whole-space coverage cost (end)")
        axes[2, col].set_ylabel("iterations until the cost settles")
        axes[2, col].set_xlabel("localisation error bound R_u (error ≤ λ_i R_u)")
        for ax in axes[:, col]:
            ax.grid(alpha=0.3)
    axes[0, 0].legend(title="cells")
    fig.suptitle("True contacts and the price of robustness under uniform localisation error"
                 "\n(bars: Clopper-Pearson 95 % intervals)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenarios", default="paper-2,turtlebot-buvc")
    p.add_argument("--levels", default="0,0.2,0.4,0.8", help="R_u values, comma-separated")
    p.add_argument("--trials", type=int, default=20)
    p.add_argument("--resolution", type=float, default=0.1)
    p.add_argument("--iterations", type=int, default=120)
    p.add_argument("--workers", type=int, default=None)
    p.add_argument("--scheduler", default=None, help="a Dask scheduler address")
    p.add_argument("--out", default="buvc-out/campaign")
    p.add_argument("--from", dest="sources", nargs="+", metavar="JSON",
                   help="run nothing: draw the figure and table of earlier campaign.json files")
    args = p.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.sources:
        cells = [c for f in args.sources for c in json.loads(Path(f).read_text())["cells"]]
        (out / "campaign.md").write_text(table(cells))
        figure(cells, out / "campaign.png")
        print(f"wrote {out / 'campaign.md'}, {out / 'campaign.png'}")
        return 0
    t0 = time.perf_counter()
    cells = run_campaign(args.scenarios.split(","), [float(x) for x in args.levels.split(",")],
                         args.trials, resolution=args.resolution, iterations=args.iterations,
                         workers=args.workers, scheduler=args.scheduler, out=out)
    meta = {"trials": args.trials, "resolution": args.resolution,
            "max_iterations": args.iterations, "levels": args.levels,
            "seconds": round(time.perf_counter() - t0, 1)}
    (out / "campaign.json").write_text(json.dumps({"settings": meta, "cells": cells}, indent=1))
    (out / "campaign.md").write_text(table(cells))
    figure(cells, out / "campaign.png")
    print(f"wrote {out / 'campaign.json'}, {out / 'campaign.md'}, {out / 'campaign.png'} "
          f"in {meta['seconds']:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
