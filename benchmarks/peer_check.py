"""Is the peer's answer what we think it is? A brute-force check of coverage-control.

On the peer's own density map, a numpy nearest-site labelling of pixel centres
(:func:`brute_force_cells`) is compared with the peer's masses, centroids and cost
(:func:`correctness_check`), and a moved robot must move the centroids
(:func:`recompute_check`, against a cached result). The peer's conventions are in
``benchmarks/peer_coverage_control.py``.

Run ``python benchmarks/peer_check.py [--seed S] [--truncation T]``.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

import numpy as np

from peer_coverage_control import (
    _point_vector,
    available,
    build_system,
    default_gaussians,
    load_core,
    read_cells,
    time_peer,
)


def brute_force_cells(
    density_xy: np.ndarray, positions: np.ndarray, resolution: float = 1.0
) -> dict:
    """Nearest-robot labelling of pixel centres and weighted centroids (numpy).

    ``density_xy[i, j]`` is the weight of the pixel centre
    ``((i + 0.5) r, (j + 0.5) r)``. Ties go to the lower robot index. A cell
    whose mass is below 1e-10 (the peer's ``kEps`` rule, which also catches the
    tiny negative masses its float32 noise can give far from every Gaussian)
    gets the unweighted mean of its pixel centres; the peer instead uses the
    mean of its polygon's *vertices* (``CGAL::centroid`` of the point range),
    so such cells do not agree (tens of pixels apart).
    """
    from scipy.spatial import cKDTree

    m = np.asarray(density_xy, dtype=np.float64)
    nx, ny = m.shape
    pos = np.asarray(positions, dtype=float)
    xs = (np.arange(nx) + 0.5) * resolution
    ys = (np.arange(ny) + 0.5) * resolution
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    pts = np.column_stack([gx.ravel(), gy.ravel()])
    dist, lab = cKDTree(pos).query(pts)
    w = m.ravel()
    n = len(pos)
    mass = np.bincount(lab, weights=w, minlength=n)
    mx = np.bincount(lab, weights=w * pts[:, 0], minlength=n)
    my = np.bincount(lab, weights=w * pts[:, 1], minlength=n)
    count = np.bincount(lab, minlength=n).astype(float)
    ux = np.bincount(lab, weights=pts[:, 0], minlength=n)
    uy = np.bincount(lab, weights=pts[:, 1], minlength=n)
    with np.errstate(invalid="ignore", divide="ignore"):
        cen = np.column_stack([mx / mass, my / mass])
        uni = np.column_stack([ux / count, uy / count])
    empty = ~(mass >= 1e-10)
    cen[empty] = uni[empty]
    cost = float(np.sum(w * dist**2))
    return {"centroids": cen, "masses": mass, "cost": cost, "labels": lab.reshape(nx, ny)}


def correctness_check(n: int = 9, seed: int = 0, truncation: float | None = None) -> dict:
    """Peer centroids vs. :func:`brute_force_cells` on the peer's own map."""
    rng = np.random.default_rng(seed)
    gaussians = default_gaussians(rng)
    pos = rng.uniform(0.0, 1024.0, size=(n, 2))
    res = time_peer(
        pos,
        gaussians,
        repeats=1,
        warmup=0,
        truncation=truncation,
        return_map=True,
        return_polygons=True,
    )
    ref = brute_force_cells(res["density"].T, pos, 1.0)
    dc = np.linalg.norm(res["centroids"] - ref["centroids"], axis=1)
    massive = ref["masses"] >= 1e-10
    dm = np.abs(res["masses"] - ref["masses"]) / np.maximum(np.abs(ref["masses"]), 1e-300)
    # the other convention: weights at pixel corners (i r, j r) instead of centres;
    # |corner - p| = |centre - (p + r/2)|, so shift the sites and the result back
    corner = brute_force_cells(res["density"].T, pos + 0.5, 1.0)
    dcc = np.linalg.norm(res["centroids"] - (corner["centroids"] - 0.5), axis=1)[massive]
    return {
        "n": n,
        "positions": pos,
        "gaussians": gaussians,
        "max_centroid_diff": float(dc[massive].max(initial=0.0)),
        "mean_centroid_diff": float(dc[massive].mean()) if massive.any() else 0.0,
        "massless_cells": int((~massive).sum()),
        "max_centroid_diff_massless": float(dc[~massive].max(initial=0.0)),
        # the peer's rule for massless cells: mean of the polygon's vertices
        "massless_vertex_mean_diff": max(
            (
                float(np.abs(res["centroids"][i] - res["polygons"][i].mean(axis=0)).max())
                for i in np.flatnonzero(~massive)
            ),
            default=0.0,
        ),
        "max_mass_rel_diff": float(dm[massive].max(initial=0.0)),
        "max_mass_abs_diff": float(np.abs(res["masses"] - ref["masses"]).max()),
        "cost_rel_diff": abs(res["cost"] - ref["cost"]) / ref["cost"],
        "max_centroid_diff_if_corner_based": float(dcc.max()),
        "peer": res,
        "ref": ref,
    }


def recompute_check(n: int = 9, seed: int = 0) -> float:
    """Move one robot by 50 units between two timed calls: do the centroids follow?

    Returns the largest centroid change; 0 would mean a cached result.
    """
    core = load_core()
    rng = np.random.default_rng(seed)
    gaussians = default_gaussians(rng)
    pos = rng.uniform(100.0, 900.0, size=(n, 2))
    system = build_system(pos, gaussians)
    system.GetObjectiveValue()
    before, _ = read_cells(system)
    moved = pos.copy()
    moved[0] += 50.0
    system.SetGlobalRobotPositions(_point_vector(core, moved))
    system.GetObjectiveValue()
    after, _ = read_cells(system)
    return float(np.abs(after - before).max())


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--truncation", type=float, default=None)
    args = ap.parse_args(argv)
    if not available():
        print("coverage-control is not installed: pip install coverage-control", file=sys.stderr)
        return 1
    c = correctness_check(9, args.seed, args.truncation)
    print("correctness, n=9, peer map, pixel-centre brute force:")
    print(
        f"  max |centroid diff| = {c['max_centroid_diff']:.3g} "
        f"(mean {c['mean_centroid_diff']:.3g}) over cells with mass >= 1e-10"
    )
    print(
        f"  massless cells (mass < 1e-10): {c['massless_cells']}; their peer centroid is "
        f"the mean of the polygon's vertices (max diff "
        f"{c['massless_vertex_mean_diff']:.3g}), vs pixel mean "
        f"{c['max_centroid_diff_massless']:.3g}"
    )
    print(
        f"  max relative mass diff = {c['max_mass_rel_diff']:.3g}, "
        f"max absolute = {c['max_mass_abs_diff']:.3g}"
    )
    print(f"  relative cost diff = {c['cost_rel_diff']:.3g}")
    print(
        f"  (if corner-based instead: max |centroid diff| = "
        f"{c['max_centroid_diff_if_corner_based']:.3g})"
    )
    print(f"  recompute check: centroids move by {recompute_check():.3g} when robot 0 moves")

    return 0


if __name__ == "__main__":
    raise SystemExit(main())
