"""The campaign figure: true contacts and the price of robustness against noise level.

One column per scenario, three rows: the share of trials with a true contact
(with its Clopper-Pearson 95 % interval), the whole-space coverage cost at the
end and the iterations until that cost settles, each against the noise level
``L`` (:mod:`buvc.experiments.campaign`), one line per cell kind.
"""

from __future__ import annotations

from collections.abc import Sequence

from .style import new_figure, rc, save_png

COLOURS = {
    "voronoi": "tab:gray",
    "buffered": "tab:blue",
    "buvc": "tab:orange",
    "robust": "tab:green",
}
MARKERS = {"voronoi": "s", "buffered": "^", "buvc": "o", "robust": "D"}
LEVEL_AXIS = {
    "uniform": "noise level L (uniform error, |e_i| ≤ λ_i L)",
    "drift": "noise level L (odometry drift reset by fixes, |e_i| ≤ λ_i L)",
    "gaussian": "noise level L (Gaussian error, σ_i = λ_i L / 2)",
}


def plot_campaign(cells: Sequence[dict], path, title: str | None = None, dpi: float = 100) -> None:
    """Draw ``cells`` (:func:`buvc.experiments.campaign.run_point` summaries of one noise model).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> cells = [{"scenario": "s", "kind": k, "level": lv, "model": "uniform",
    ...           "trials": 4, "contacts": 0, "contact_rate": 0.0,
    ...           "contact_rate_95": [0.0, 0.6], "coverage_cost": 1.0 + lv,
    ...           "settle_median": 10.0} for k in ("buvc", "robust") for lv in (0.0, 0.2)]
    >>> with tempfile.TemporaryDirectory() as d:
    ...     plot_campaign(cells, pathlib.Path(d) / "c.png")
    ...     (pathlib.Path(d) / "c.png").read_bytes()[:4]
    b'\\x89PNG'
    """
    import textwrap

    import matplotlib

    columns = list(dict.fromkeys((c["scenario"], c.get("model", "uniform")) for c in cells))
    kinds = [k for k in COLOURS if any(c["kind"] == k for c in cells)]
    models = list(dict.fromkeys(m for _, m in columns))
    several = len(models) > 1
    with matplotlib.rc_context(rc()):
        fig = new_figure((max(4.6 * len(columns) + 0.6, 7.0), 8.8), dpi)
        axes = fig.subplots(3, len(columns), squeeze=False, sharex="col")
        for col, (name, model) in enumerate(columns):
            mine = [
                c for c in cells if c["scenario"] == name and c.get("model", "uniform") == model
            ]
            top = max((c["level"] for c in mine), default=1.0) or 1.0
            for k, kind in enumerate(kinds):
                rows = sorted((c for c in mine if c["kind"] == kind), key=lambda c: c["level"])
                if not rows:
                    continue
                # Side by side at each level, so that equal rates do not hide each other.
                x = [c["level"] + (k - (len(kinds) - 1) / 2) * 0.015 * top for c in rows]
                rate = [c["contact_rate"] for c in rows]
                err = [
                    [r - c["contact_rate_95"][0] for r, c in zip(rate, rows, strict=True)],
                    [c["contact_rate_95"][1] - r for r, c in zip(rate, rows, strict=True)],
                ]
                style = {
                    "color": COLOURS[kind],
                    "marker": MARKERS[kind],
                    "label": kind,
                    "markersize": 5,
                    "linewidth": 1.4,
                }
                axes[0, col].errorbar(x, rate, yerr=err, capsize=3, elinewidth=0.9, **style)
                axes[1, col].plot(x, [c["coverage_cost"] for c in rows], **style)
                axes[2, col].plot(x, [c["settle_median"] for c in rows], **style)
            per = "/".join(str(n) for n in sorted({c["trials"] for c in mine}))
            what = name
            if several:
                what += f", {model}"
            if model == "gaussian":
                delta = sorted({float(c["delta"]) for c in mine if c.get("delta") is not None})
                if len(delta) == 1:
                    what += f" (robust: δ = {delta[0]:g})"
            axes[0, col].set_title(f"{what}\n{per} trials per point", fontsize=9.5)
            axes[0, col].set_ylim(-0.03, 1.03)
            axes[2, col].set_xlabel(LEVEL_AXIS.get(model, "noise level L"), fontsize=8)
            for ax in axes[:, col]:
                ax.grid(alpha=0.3)
                ax.tick_params(labelsize=8)
        axes[0, 0].set_ylabel("trials with a true contact")
        axes[1, 0].set_ylabel("coverage cost at the end")
        axes[2, 0].set_ylabel("iterations until the\ncost settles (median)")
        axes[1, 0].legend(title="cells", fontsize=8, title_fontsize=8, loc="upper left")
        label = "localisation error" if several else f"{models[0]} localisation error"
        text = title or (
            f"True contacts and the price of robustness under {label} "
            "(bars: Clopper-Pearson 95 % intervals)"
        )
        width = int(16 * max(4.6 * len(columns) + 0.6, 7.0))
        fig.suptitle("\n".join(textwrap.wrap(text, width)), fontsize=10.5)
        save_png(fig, path)
