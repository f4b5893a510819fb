"""The Foxglove layout of docs/foxglove-layout.json: a 3D panel and two plots.

Built with the SDK's own layout model (:mod:`foxglove.layouts`), so the file is what
Foxglove imports. The 3D panel looks down on frame ``map`` and shows the live view's
scene topics, and the recording's ROS 2 topics (``/map``, ``/buvc/cells``,
``/buvc/poses``) when a ``--record`` file is open; the plots read ``/buvc/metrics``,
whose fields are the same in both (``buvc_msgs/msg/Metrics``).

``python -m buvc.live.layout > docs/foxglove-layout.json`` writes it (a test keeps the
file in step with this module).

Examples
--------
>>> import json
>>> doc = json.loads(layout_json())
>>> doc["content"]["items"][0]["content"]["panelType"], "/buvc/metrics.cost" in layout_json()
('ThreeDee', True)
"""

from __future__ import annotations

from buvc.live.scene import FRAME, TOPICS


def layout_json() -> str:
    """The layout as Foxglove's JSON (indented, stable)."""
    import json

    import foxglove.layouts as fl

    topics: dict = {
        TOPICS["world"]: fl.BaseRendererSceneUpdateTopicSettings(visible=True),
        TOPICS["scene"]: fl.BaseRendererSceneUpdateTopicSettings(visible=True),
        TOPICS["robots"]: fl.BaseRendererPosesTopicSettings(visible=True, type="arrow"),
        TOPICS["targets"]: fl.BaseRendererPosesTopicSettings(visible=False, type="axis"),
        "/map": fl.BaseRendererRosOccupancyGridTopicSettings(visible=True),
        "/buvc/cells": fl.BaseRendererRosMarkerTopicSettings(visible=True),
        "/buvc/poses": fl.BaseRendererPosesTopicSettings(visible=True, type="arrow"),
    }
    three_d = fl.ThreeDeePanel(
        title="buvc: cells, robots, targets, trails",
        config=fl.ThreeDeeConfig(
            follow_tf=FRAME,
            fixed_frame=FRAME,
            follow_mode="follow-none",
            camera_state=fl.ThreeDeeCameraState(perspective=False, distance=9.0, phi=0.0),
            topics=topics,
        ),
    )
    m = TOPICS["metrics"]

    def plot(title: str, fields: list[tuple[str, str]]):
        return fl.PlotPanel(
            title=title,
            config=fl.PlotConfig(
                paths=[
                    fl.PlotSeries(value=f"{m}.{f}", label=label, enabled=True)
                    for f, label in fields
                ],
                show_legend=True,
                x_axis_val="timestamp",
            ),
        )

    layout = fl.Layout(
        content=fl.SplitContainer(
            direction="row",
            items=[
                fl.SplitItem(proportion=2, content=three_d),
                fl.SplitItem(
                    proportion=1,
                    content=fl.SplitContainer(
                        direction="column",
                        items=[
                            fl.SplitItem(
                                content=plot(
                                    "coverage cost",
                                    [("cost", "cost F"), ("coverage_cost", "whole-space")],
                                )
                            ),
                            fl.SplitItem(
                                content=plot(
                                    "safety (m)",
                                    [
                                        ("min_pair_gap", "smallest pair gap"),
                                        ("min_obstacle_clearance", "smallest wall clearance"),
                                    ],
                                )
                            ),
                        ],
                    ),
                ),
            ],
        )
    )
    return json.dumps(json.loads(layout.to_json()), indent=2, sort_keys=True) + "\n"


if __name__ == "__main__":
    print(layout_json(), end="")
