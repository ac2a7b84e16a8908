"""The Foxglove layout shipped as ``components/viewer/layout.json``, built with the SDK's
layout types so that it stays in the app's format.

``python -m components.viewer.layout`` prints it; ``--write`` rewrites the shipped file
(a test checks the two agree). In the Foxglove app: Layouts -> Import from file.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import foxglove.layouts as fl

from components.viewer.convert import MAP
from components.viewer.core import SCAN, TOPICS

LAYOUT_FILE = Path(__file__).resolve().parent / "layout.json"


def layout() -> fl.Layout:
    """A top-down 3D view of every viewer topic in the map frame, beside the log."""
    topics: dict[str, Any] = {
        topic: fl.BaseRendererSceneUpdateTopicSettings(visible=True)
        for topic, schema in TOPICS.items()
        if schema == "SceneUpdate"
    }
    topics[SCAN] = fl.BaseRendererLaserScanTopicSettings(visible=True)
    three_d = fl.ThreeDeePanel(
        title="radic: world, plan, goal memory, robot, sensors, commands",
        config=fl.ThreeDeeConfig(
            fixed_frame=MAP,
            follow_tf=MAP,
            follow_mode="follow-none",
            camera_state=fl.ThreeDeeCameraState(
                perspective=False, distance=16.0, target_offset=(4.0, 3.0, 0.0)
            ),
            topics=topics,
        ),
    )
    log = fl.LogPanel(
        title="radic: status, events, faults",
        config=fl.LogConfig(topic_to_render="/log", show_name=True, show_level=True),
    )
    return fl.Layout(
        content=fl.SplitContainer(
            direction="row",
            items=[fl.SplitItem(proportion=3, content=three_d), fl.SplitItem(content=log)],
        )
    )


def layout_json() -> str:
    """The layout as the JSON text of the shipped file (indented, newline at the end)."""
    return json.dumps(json.loads(layout().to_json()), indent=2) + "\n"


if __name__ == "__main__":
    if sys.argv[1:] == ["--write"]:
        LAYOUT_FILE.write_text(layout_json())
        print(LAYOUT_FILE)
    else:
        sys.stdout.write(layout_json())
