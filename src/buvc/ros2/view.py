"""What ``buvc ros`` shows each iteration: the cells (``/buvc/cells``, MarkerArray) and
the poses (``/buvc/poses``, PoseArray) for RViz, and, when recording, those, ``/tf`` and
the iteration's metrics (``/buvc/metrics``)."""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from . import msgs
from .frames import PoseEstimate
from .recording import metrics_msg, write_tf
from .topics import CELLS, POSES


def publish_view(
    cells_out: Any,
    poses_out: Any,
    record: Any,
    part: Any,
    targets: np.ndarray,
    poses: Sequence[PoseEstimate | None],
    sample: Any,
    rec: Any,
    namespaces: Sequence[str],
) -> None:
    """Publish the cells of ``part`` with their ``targets`` and the robots' ``poses``;
    record them, ``/tf`` (map -> ``<ns>/base_footprint``) and the metrics of ``sample``
    (the last row of ``rec``) if ``record``."""
    t = time.time()
    cells = msgs.cell_markers(t, list(part.polygons) or [None] * len(targets), targets)
    view = msgs.pose_array(t, [(p.x, p.y, p.heading) for p in poses if p])
    cells_out.write(cells)
    poses_out.write(view)
    if record is None:
        return
    record.write("/buvc/cells", CELLS.typename, cells, t)
    record.write("/buvc/poses", POSES.typename, view, t)
    ns_poses = zip(namespaces, poses, strict=True)
    write_tf(record, t, {f"{n}/base_footprint": (p.x, p.y, p.heading) for n, p in ns_poses if p})
    record.write(
        "/buvc/metrics",
        "buvc_msgs/msg/Metrics",
        metrics_msg(
            t,
            sample.iteration,
            cost=sample.cost,
            mean_position_error=float(np.mean(sample.errors)),
            min_pair_gap=rec.rows["pair_gaps"][-1],
            min_obstacle_clearance=rec.rows["clearances"][-1],
            coverage_cost=rec.rows["coverage_costs"][-1],
            clipped=rec.rows["clipped"][-1],
        ),
        t,
    )


__all__ = ["publish_view"]
