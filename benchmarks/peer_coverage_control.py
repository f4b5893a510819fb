"""Peer side of the grid-engine benchmark: KumarRobotics CoverageControl.

The peer is the PyPI package ``coverage-control`` (tested with 1.3.1: a C++
library with OpenMP, CGAL and pybind11 bindings). Its package ``__init__``
imports torch, torchvision and torch_geometric, which ``pip install
coverage-control`` does *not* install (they are only in its ``nn`` extra). We
therefore never import the package: :func:`load_core` loads its compiled
extension ``coverage_control/_core*.so`` directly, which needs only numpy.

What is timed (see ``benchmarks/README-peer.md`` for the details)
-----------------------------------------------------------------
One call of ``CoverageSystem.GetObjectiveValue()``. In 1.3.1 that calls
``CoverageSystem::ComputeVoronoiCells()``, which builds a new ``Voronoi``
object from the current robot positions every time (nothing is cached):

* it copies the 1024 x 1024 float32 importance map into the new object,
* builds a CGAL Delaunay triangulation of the sites and its dual, and inserts the
  Voronoi edges plus the map's square boundary into a CGAL arrangement,
* locates each site's face (its clipped Voronoi polygon), and
* in an OpenMP loop with ``num_threads(n)`` (one thread per robot), scans the
  pixels of each polygon and sums mass, first moments (centroid) and
  ``sum phi * |q - p_i|^2``,

then returns ``sum_i sum_{q in V_i} phi(q) |q - p_i|^2`` (the locational cost
at the *current* positions). That is one Lloyd iteration's computation without
the move. Set-up (map generation, the ``CoverageSystem`` with its per-robot
maps) and reading the cells back into numpy are outside the timed region.

Conventions of the peer's map (``M = GetWorldMap()``, float32, shape (N, N))
---------------------------------------------------------------------------
* ``M[i, j]`` is pixel ``[i r, (i+1) r] x [j r, (j+1) r]``: the *first* index
  is x (Eigen row-major, "row (x index)"). :func:`peer_density_map` transposes
  to our ``ArrayDensity`` layout (``values[j, k]``, row = y) by default.
* The value is the Gaussians' mass integrated over the pixel (erfc products in
  float32), with a Gaussian skipped for pixels whose *centre* is more than
  ``pTruncationBND`` sigmas from its mean (peer default 2.0; we use 6, see
  :data:`UNTRUNCATED`, unless ``truncation=`` says otherwise), then the whole
  map is multiplied by ``pNorm / max(M)`` (``pNorm`` = 1), so ``max(M) == 1``.
* Voronoi cells are scanned at pixel *centres* ``((i + 0.5) r, (j + 0.5) r)``
  (a pixel belongs to the polygon that contains its centre, to rounding), and
  centroids are ``sum M[i,j] q_ij / sum M[i,j]`` in world units from the
  map's lower-left corner (0, 0). A cell with mass < 1e-10 gets the mean of
  its polygon's vertices instead. Checked: on the peer's own map, a numpy
  nearest-site labelling of pixel centres reproduces its masses and centroids
  bit for bit (``benchmarks/peer_check.py``).

We pass each of our Gaussians ``(mean_xy, sigma, peak)`` (density
``peak * exp(-|q - mean|^2 / (2 sigma^2))``) to the peer as a
``BivariateNormalDistribution(mean, sigma, scale=peak * 2 pi sigma^2)``, so at
resolution 1 its unnormalised pixel values equal ``sum peak * exp(...)`` at the
pixel centres to ~5e-5 relative (pixel integration) plus float32 cancellation
noise of up to ~2e-3 of the maximum. Because that noise and the truncation
are the peer's, use :func:`peer_density_map` (the peer's own array) on our
side to compare like with like.

Run ``python benchmarks/peer_coverage_control.py`` for the timings and
``python benchmarks/peer_check.py`` for the brute-force correctness check.
"""

from __future__ import annotations

import argparse
import glob
import importlib.machinery
import importlib.util
import math
import os
import statistics
import sys
import time
import warnings
from collections.abc import Sequence

import numpy as np

PACKAGE = "coverage_control"
PEER_DEFAULT_TRUNCATION = 2.0
"""The peer's ``Parameters.pTruncationBND`` default (in sigmas)."""
UNTRUNCATED = 6.0
"""Truncation used when ``truncation=None``: exp(-18) ~ 1.5e-8 of the peak at
the cut, far below the peer's float32 noise, so the Gaussians are effectively
whole (a larger value only makes map generation slower)."""

_CORE = None

Gaussian = tuple[Sequence[float], float, float]


# --------------------------------------------------------------------------- loading


def _package_dir() -> str | None:
    """The installed ``coverage_control`` directory, found without importing it."""
    try:
        spec = importlib.util.find_spec(PACKAGE)
    except (ImportError, ValueError):
        return None
    if spec is None or not spec.submodule_search_locations:
        return None
    return list(spec.submodule_search_locations)[0]


def load_core():
    """Load and return the peer's compiled ``coverage_control._core`` module.

    The extension is loaded from its file, bypassing the package ``__init__``
    (which needs torch). It is registered as ``coverage_control._core`` in
    ``sys.modules`` so that a later ``import coverage_control`` (where torch is
    present) reuses it instead of initialising the pybind11 module twice.

    Raises ``ImportError`` when the package is not installed.
    """
    global _CORE
    if _CORE is not None:
        return _CORE
    name = f"{PACKAGE}._core"
    if name in sys.modules:
        _CORE = sys.modules[name]
        return _CORE
    pkg = _package_dir()
    if pkg is None:
        raise ImportError("coverage-control is not installed (pip install coverage-control)")
    suffixes = tuple(importlib.machinery.EXTENSION_SUFFIXES)
    candidates = [p for p in glob.glob(os.path.join(pkg, "_core*")) if p.endswith(suffixes)]
    if not candidates:
        raise ImportError(f"no compiled _core extension in {pkg}")
    spec = importlib.util.spec_from_file_location(name, candidates[0])
    if spec is None or spec.loader is None:
        raise ImportError(f"cannot load {candidates[0]}")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    sys.modules[name] = module
    _CORE = module
    return module


def available() -> bool:
    """Whether the peer's compiled core can be loaded here (no torch needed)."""
    try:
        load_core()
    except Exception:  # noqa: BLE001 - any failure to load means "not available"
        return False
    return True


def peer_version() -> str | None:
    """The installed ``coverage-control`` version, or ``None``."""
    try:
        from importlib.metadata import version

        return version("coverage-control")
    except Exception:  # noqa: BLE001
        return None


# --------------------------------------------------------------------------- world set-up


def _params(core, map_size: int, resolution: float, truncation: float | None):
    p = core.Parameters()
    p.pWorldMapSize = int(map_size)
    p.pRobotMapSize = int(map_size)  # the peer writes robot maps at world indices
    p.pResolution = float(resolution)
    p.pTruncationBND = float(UNTRUNCATED if truncation is None else truncation)
    return p


def _scale(sigma: float, peak: float) -> float:
    """The peer's BND ``scale`` (total mass) for a Gaussian of amplitude ``peak``."""
    return float(peak) * 2.0 * math.pi * float(sigma) ** 2


def _world_idf(core, params, gaussians: Sequence[Gaussian] | None, density_xy=None):
    if density_xy is not None:
        arr = np.ascontiguousarray(density_xy, dtype=np.float32)
        return core.WorldIDF(params, arr)
    if not gaussians:
        raise ValueError("give at least one Gaussian (mean_xy, sigma, peak) or a density array")
    world = core.WorldIDF(params)
    for mean, sigma, peak in gaussians:
        mean = np.asarray(mean, dtype=float).reshape(2)
        if not (sigma > 0 and peak > 0):
            raise ValueError(f"sigma and peak must be positive, got {sigma!r}, {peak!r}")
        world.AddNormalDistribution(
            core.BivariateNormalDistribution(mean, float(sigma), _scale(sigma, peak))
        )
    world.GenerateMap()
    return world


def _to_layout(map_xy: np.ndarray, layout: str) -> np.ndarray:
    if layout == "yx":
        return np.ascontiguousarray(map_xy.T)
    if layout == "xy":
        return np.ascontiguousarray(map_xy)
    raise ValueError("layout must be 'yx' (ours: values[j, k], row = y) or 'xy' (peer's)")


def peer_density_map(
    gaussians: Sequence[Gaussian],
    map_size: int = 1024,
    resolution: float = 1.0,
    *,
    truncation: float | None = None,
    layout: str = "yx",
) -> np.ndarray:
    """The peer's importance map for ``gaussians``, exactly as it uses it.

    Returns a float64 copy of the float32 map after the peer's normalisation
    (``max == 1``). With the default ``layout="yx"``, ``values[j, k]`` belongs
    to pixel ``[k r, (k+1) r] x [j r, (j+1) r]`` (row 0 at the bottom), which is
    the layout of ``buvc.world.density.ArrayDensity``: use
    ``ArrayDensity(values, bounds=(0, 0, map_size * r, map_size * r))``, which
    samples each value at its pixel centre, the point the peer's centroid sums
    use. ``layout="xy"`` returns the peer's own ``[x, y]`` indexing.

    Note that without truncation the float32 erfc differences leave values
    down to about -1e-3 (relative to the max 1) in the far field; they are
    kept, because they are what the peer sums.
    """
    core = load_core()
    params = _params(core, map_size, resolution, truncation)
    world = _world_idf(core, params, gaussians)
    return _to_layout(np.array(world.GetWorldMap(), dtype=np.float64), layout)


def peer_density_info(
    gaussians: Sequence[Gaussian],
    map_size: int = 1024,
    resolution: float = 1.0,
    *,
    truncation: float | None = None,
) -> dict:
    """How the peer's density was built from ``gaussians`` (no big arrays).

    ``mixture_weights[k] = normalization_factor * peak_k`` makes our
    ``MixtureDensity`` (``sum w_k exp(-|q - c_k|^2 / (2 sigma_k^2))``) agree
    with the peer's map at pixel centres up to its pixel integration (~5e-5)
    and float32 noise (~2e-3 of the max), within the truncation radius.
    """
    core = load_core()
    params = _params(core, map_size, resolution, truncation)
    world = _world_idf(core, params, gaussians)
    nf = float(world.GetNormalizationFactor())
    cell_area = float(resolution) ** 2
    return {
        "normalization_factor": nf,
        "map_max": float(np.max(world.GetWorldMap())),
        "bnd_scales": [_scale(s, pk) for _, s, pk in gaussians],
        "truncation_sigmas": float(params.pTruncationBND),
        # a pixel holds the mass over its area, ~ area * density at its centre
        "mixture_weights": [nf * float(pk) * cell_area for _, _, pk in gaussians],
        "bounds": (0.0, 0.0, map_size * float(resolution), map_size * float(resolution)),
        "index_order_of_peer_map": "[x, y]",
        "sample_points": "pixel centres ((i + 0.5) r, (j + 0.5) r)",
        "pixel_value": "nf * sum_k scale_k * integral over the pixel of N(mean_k, sigma_k^2 I)",
    }


# --------------------------------------------------------------------------- timing


def _check_positions(positions, map_size: int, resolution: float) -> np.ndarray:
    pos = np.asarray(positions, dtype=float)
    if pos.ndim != 2 or pos.shape[1] != 2 or len(pos) < 1:
        raise ValueError(f"positions must be (n, 2), got {pos.shape}")
    # The peer clips cells to [0, pWorldMapSize]^2 in world units (not
    # pWorldMapSize * resolution), so a site must lie inside that box.
    if resolution != 1.0:
        warnings.warn(
            "coverage-control clips its cells to [0, map_size]^2 world units while its map "
            "spans map_size * resolution: only resolution == 1 is consistent",
            stacklevel=3,
        )
    hi = min(map_size, map_size * resolution)
    if np.any(pos < 0) or np.any(pos >= hi):
        raise ValueError(f"positions must lie in [0, {hi}) in both coordinates")
    if len(np.unique(pos, axis=0)) != len(pos):
        raise ValueError("positions must be distinct (CGAL cannot split coincident sites)")
    return pos


def _point_vector(core, pos: np.ndarray):
    return core.PointVector([np.array(p, dtype=float) for p in pos])


def build_system(
    positions: np.ndarray,
    gaussians: Sequence[Gaussian] | None,
    map_size: int = 1024,
    resolution: float = 1.0,
    *,
    truncation: float | None = None,
    density_xy: np.ndarray | None = None,
):
    """The peer's ``CoverageSystem`` for these robots and this density (set-up).

    ``density_xy`` (shape (N, N), peer ``[x, y]`` indexing) replaces the
    Gaussians by a given map; the peer then uses it as is, unnormalised.
    """
    core = load_core()
    pos = _check_positions(positions, map_size, resolution)
    params = _params(core, map_size, resolution, truncation)
    world = _world_idf(core, params, gaussians, density_xy)
    system = core.CoverageSystem(params, world, _point_vector(core, pos))
    got = np.array([np.asarray(p).ravel() for p in system.GetRobotPositions(True)])
    if not np.allclose(got, pos, rtol=0, atol=1e-9):
        raise RuntimeError("the peer did not take the robot positions as given")
    return system


def read_cells(system) -> tuple[np.ndarray, np.ndarray]:
    """Centroids (n, 2) and masses (n,) of the system's last computed cells."""
    cells = system.GetVoronoiCells()
    centroids = np.array([np.asarray(c.centroid).ravel() for c in cells], dtype=float)
    masses = np.array([c.mass for c in cells], dtype=float)
    return centroids, masses


def time_peer(
    positions: np.ndarray,
    gaussians: Sequence[Gaussian],
    map_size: int = 1024,
    resolution: float = 1.0,
    repeats: int = 5,
    *,
    warmup: int = 2,
    truncation: float | None = None,
    density_xy: np.ndarray | None = None,
    return_map: bool = False,
    return_polygons: bool = False,
) -> dict:
    """Median wall time of one peer "Voronoi partition + centroids + cost" step.

    Parameters
    ----------
    positions
        (n, 2) robot positions in world units, inside ``[0, map_size)``.
    gaussians
        ``(mean_xy, sigma, peak)`` each; density ``peak exp(-|q-mean|^2/(2 sigma^2))``
        before the peer's normalisation to ``max == 1``.
    map_size, resolution
        The peer's ``pWorldMapSize`` (pixels per side) and ``pResolution``.
        The peer's cells are clipped to ``[0, map_size]^2`` *world* units, so
        only ``resolution == 1`` makes the map and the clip box coincide.
    repeats
        Timed calls; the median is reported.
    warmup
        Untimed calls first (the first calls pay for OpenMP thread start-up).
    truncation
        Gaussian cut-off in sigmas (peer ``pTruncationBND``); ``None`` means
        effectively none (:data:`UNTRUNCATED`); the peer's own default is 2.0.
    density_xy
        Use this (N, N) ``[x, y]`` map instead of the Gaussians.
    return_map
        Also return the peer's map (``"density"``, our ``[y, x]`` layout).
    return_polygons
        Also return each cell's polygon (``"polygons"``, list of (m, 2) arrays).

    Returns
    -------
    dict with ``ms_per_step`` (median ms), ``ms_all`` (each timed call),
    ``cost`` (peer locational cost ``sum phi |q - p_i|^2`` at ``positions``,
    in units of the normalised map), ``centroids`` ((n, 2)), ``masses`` ((n,)),
    ``normalization_factor``, ``setup_s`` and ``ms_set_positions`` (median of
    ``SetGlobalRobotPositions``, which the peer's simulator runs after each
    move; *not* part of ``ms_per_step``).
    """
    if repeats < 1:
        raise ValueError("repeats must be >= 1")
    core = load_core()
    t0 = time.perf_counter()
    system = build_system(
        positions,
        gaussians,
        map_size,
        resolution,
        truncation=truncation,
        density_xy=density_xy,
    )
    setup_s = time.perf_counter() - t0
    for _ in range(max(0, warmup)):
        system.GetObjectiveValue()

    ms_all: list[float] = []
    cost = float("nan")
    for _ in range(repeats):
        start = time.perf_counter_ns()
        cost = system.GetObjectiveValue()  # ComputeVoronoiCells() + sum, recomputed each call
        ms_all.append((time.perf_counter_ns() - start) / 1e6)
    centroids, masses = read_cells(system)

    pv = _point_vector(core, np.asarray(positions, dtype=float))
    ms_set = []
    for _ in range(min(repeats, 3)):
        start = time.perf_counter_ns()
        system.SetGlobalRobotPositions(pv)
        ms_set.append((time.perf_counter_ns() - start) / 1e6)

    out = {
        "ms_per_step": statistics.median(ms_all),
        "ms_all": ms_all,
        "cost": float(cost),
        "centroids": centroids,
        "masses": masses,
        "normalization_factor": float(system.GetWorldIDFObject().GetNormalizationFactor()),
        "setup_s": setup_s,
        "ms_set_positions": statistics.median(ms_set),
        "n": int(len(centroids)),
    }
    if return_polygons:
        out["polygons"] = [
            np.array([np.asarray(v).ravel() for v in c.cell], dtype=float)
            for c in system.GetVoronoiCells()
        ]
    if return_map:
        out["density"] = _to_layout(np.array(system.GetWorldMap(), dtype=np.float64), "yx")
    return out


# --------------------------------------------------------------------------- reference


# --------------------------------------------------------------------------- CLI


def default_gaussians(rng: np.random.Generator, k: int = 4) -> list[Gaussian]:
    """A few Gaussians like the peer's default world: sigma in [40, 50]."""
    means = rng.uniform(0.0, 1024.0, size=(k, 2))
    sigmas = rng.uniform(40.0, 50.0, size=k)
    peaks = rng.uniform(6.0, 10.0, size=k)
    return [(tuple(m), float(s), float(p)) for m, s, p in zip(means, sigmas, peaks, strict=True)]


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, nargs="+", default=[9, 32, 100, 300])
    ap.add_argument("--repeats", type=int, default=5, help="timed calls per run (median)")
    ap.add_argument("--runs", type=int, default=3, help="fresh runs per n (median of medians)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--truncation", type=float, default=None)
    args = ap.parse_args(argv)

    if not available():
        print("coverage-control is not installed: pip install coverage-control", file=sys.stderr)
        return 1
    print(f"coverage-control {peer_version()}  (compiled _core loaded directly, no torch)")
    print(f"cpus: {os.cpu_count()}  OMP_THREAD_LIMIT={os.environ.get('OMP_THREAD_LIMIT', '-')}")

    rng = np.random.default_rng(args.seed)
    gaussians = default_gaussians(rng)
    print(f"{'n':>5} {'ms/step (median)':>17} {'runs':>24} {'set_pos ms':>10} {'setup s':>8}")
    for n in args.n:
        pos = rng.uniform(0.0, 1024.0, size=(n, 2))
        runs = [
            time_peer(pos, gaussians, repeats=args.repeats, truncation=args.truncation)
            for _ in range(args.runs)
        ]
        meds = [r["ms_per_step"] for r in runs]
        print(
            f"{n:>5} {statistics.median(meds):>17.1f} {' '.join(f'{m:.1f}' for m in meds):>24} "
            f"{statistics.median(r['ms_set_positions'] for r in runs):>10.1f} "
            f"{statistics.median(r['setup_s'] for r in runs):>8.2f}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
