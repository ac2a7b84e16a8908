"""``python -m experiments plot``: the run picture from an MCAP recording (written here with
the ``mcap`` writer in the recorder's layout) and from a JSON record, checked on its pixels."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from mcap.writer import Writer

from experiments import picture, plot
from protocol import keys
from protocol.messages import Message, Plan, Pose, RadicEvent, Truth, World

SQUARE = [(1.5, 0.0), (1.5, 1.5), (0.0, 1.5), (0.0, 0.0)]
BOX = ((0.6, 0.6), (0.9, 0.6), (0.9, 0.9), (0.6, 0.9))
WALL = ((-1.0, 2.5), (3.0, 2.5), (3.0, 2.7), (-1.0, 2.7))


def _path() -> list[tuple[float, float, float]]:
    """(t, x, y) along the square, 0.1 s apart."""
    out, t = [], 0.0
    corners = [(0.0, 0.0), *SQUARE]
    for (x0, y0), (x1, y1) in zip(corners, corners[1:], strict=False):
        for i in range(30):
            f = i / 30
            out.append((t, x0 + f * (x1 - x0), y0 + f * (y1 - y0) + 0.05 * math.sin(3 * f)))
            t += 0.1
    return out


def write_mcap(path: Path) -> None:
    """A recording in the recorder's layout: one channel per key, message encoding
    msgpack, schema named after the message class, log time = sim time [ns]."""
    r = "r1"
    messages: list[tuple[str, float, Message]] = [
        (
            keys.world(),
            0.0,
            World(t=0.0, bounds=(-1.0, -1.0, 3.0, 3.0), polygons=(WALL,), unknown=(BOX,)),
        ),
        (keys.plan(r), 0.1, Plan(t=0.1, plan_id=1, points=tuple(SQUARE))),
    ]
    for i, (t, x, y) in enumerate(_path()):
        messages.append(
            (keys.truth(r), t, Truth(t=t, x=x, y=y, theta=0.0, collisions=1 if i > 100 else 0))
        )
        messages.append((keys.pose(r), t, Pose(t=t, x=x + 0.05, y=y - 0.05, theta=0.0)))
    for i, t in enumerate((3.0, 6.0, 9.0)):
        messages.append(
            (keys.radic_events(r), t, RadicEvent(t=t, plan_id=1, kind="reached", index=i))
        )
    messages.append(
        (keys.radic_events(r), 11.0, RadicEvent(t=11.0, plan_id=1, kind="skipped", index=3))
    )
    messages.sort(key=lambda m: m[1])
    with path.open("wb") as f:
        w = Writer(f)
        w.start()
        schemas: dict[str, int] = {}
        channels: dict[str, int] = {}
        for key, _, msg in messages:
            name = type(msg).__name__
            if name not in schemas:
                schemas[name] = w.register_schema(name=name, encoding="jsonschema", data=b"{}")
            if key not in channels:
                channels[key] = w.register_channel(
                    topic=key, message_encoding="msgpack", schema_id=schemas[name]
                )
        # a Foxglove channel of the viewer's, which plot skips
        fox = w.register_channel(topic="/scene", message_encoding="json", schema_id=0)
        for key, t, msg in messages:
            ns = int(t * 1e9)
            w.add_message(channel_id=channels[key], log_time=ns, data=msg.encode(), publish_time=ns)
        w.add_message(channel_id=fox, log_time=0, data=b"{}", publish_time=0)
        w.finish()


def pixels(png: Path) -> np.ndarray:
    from matplotlib.image import imread

    img = imread(png)
    assert img.ndim == 3 and img.shape[0] > 300 and img.shape[1] > 300
    return img[:, :, :3]


def assert_drawn(png: Path) -> None:
    """Not blank: plenty of non-white pixels, and the true path's blue among them."""
    rgb = pixels(png)
    ink = (rgb < 0.9).any(axis=2).mean()
    assert ink > 0.02, f"picture looks blank ({ink:.1%} ink)"
    blue = (
        (abs(rgb[:, :, 0] - 0.12) < 0.08) & (abs(rgb[:, :, 1] - 0.47) < 0.08) & (rgb[:, :, 2] > 0.6)
    )
    assert blue.sum() > 200, "no true path (tab:blue) in the picture"


def test_plot_draws_a_recording(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rec = tmp_path / "run.mcap"
    write_mcap(rec)
    messages, bad = plot.read_mcap(rec)
    assert bad == 0 and {k for k, _ in messages} >= {"sim/world", "robot/r1/truth", "robot/r1/pose"}
    pic = picture.from_messages(messages)
    assert pic.unknown and pic.known and len(pic.plan) == 4
    assert len(pic.reached) == 3 and len(pic.skipped) == 1 and len(pic.contacts) == 1
    assert "estimate (pose)" in pic.estimates
    assert plot.main([str(rec)]) == 0
    out = tmp_path / "run.png"
    assert capsys.readouterr().out.strip() == str(out)
    assert_drawn(out)
    # the unknown box is drawn in its own colour (tab:red)
    rgb = pixels(out)
    red = (rgb[:, :, 0] > 0.75) & (rgb[:, :, 1] < 0.55) & (rgb[:, :, 2] < 0.55)
    assert red.sum() > 100


def test_plot_draws_a_json_record(tmp_path: Path) -> None:
    path = _path()
    record = {
        "mode": "radic-only",
        "scenario": "square",
        "summary": {"ok": True, "reached": 4, "total": 4, "sim_time_s": 12.0, "distance_m": 6.1},
        "trajectory": [[t, x, y, 0.0] for t, x, y in path],
        "plan": {"plan_id": 1, "points": [list(p) for p in SQUARE]},
        "events": [
            {"t": 3.0 * (i + 1), "plan_id": 1, "kind": "reached", "index": i} for i in range(4)
        ],
        "estimates": [],
        "picture": {
            "world": {
                "bounds": [-1, -1, 3, 3],
                "known": [list(map(list, WALL))],
                "unknown": [list(map(list, BOX))],
            },
            "estimates": {"estimate (pose)": [[t, x + 0.05, y, 0.0] for t, x, y in path[::5]]},
            "contacts": [],
        },
    }
    rec = tmp_path / "run.json"
    rec.write_text(json.dumps(record))
    out = tmp_path / "pic" / "x.png"
    assert plot.main([str(rec), "--out", str(out)]) == 0
    assert_drawn(out)
    # an old record without the picture's world still draws, from its scenario's file
    del record["picture"]
    pic = picture.from_record(record)
    assert pic.bounds is not None and len(pic.reached) == 4


def test_plot_refuses_what_it_cannot_draw(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "runs.json").write_text("[{}, {}]")
    (tmp_path / "bad.mcap").write_bytes(b"not an mcap at all")
    (tmp_path / "empty.json").write_text('{"summary": {}}')
    for name, needle in [
        ("missing.mcap", "no such file"),
        ("runs.json", "list of 2 records"),
        ("bad.mcap", "not an MCAP"),
        ("empty.json", "nothing to draw"),
    ]:
        assert plot.main([str(tmp_path / name)]) == 2, name
        err = capsys.readouterr().err
        assert needle in err and "Traceback" not in err, (name, err)
