"""A picture of one run: the map, the unknown obstacles, the plan, the true and estimated
trajectories, the points reached and any contacts, as a PNG.

Two halves. The data, :class:`RunPicture` (map-frame metres throughout), is built by pure
functions from what a run leaves: :func:`from_record` from the launcher's record (the
``--record FILE.json`` file, or the same dict in memory at the end of a run), and
:func:`from_messages` from a recording's decoded bus messages (``python -m experiments plot
run.mcap``, see :mod:`experiments.plot`). :func:`draw` renders one with matplotlib's Agg
canvas (no pyplot, no display, no global state), imported only when called.

What is drawn:

* known obstacles grey, obstacles left out of the map (unknown to the planner, §5.3) red
  and hatched, moving obstacles purple at their first pose with their route dotted;
* the final plan as a dashed black line from the start through its points (squares);
  earlier plans faint;
* the ground truth blue, each pose estimate (RADIC's pose query, a localizer's, the
  baseline's: whatever the run has) dashed in its own colour;
* plan points reached filled green, reached after being moved clear of an obstacle green
  diamonds at the point actually reached, skipped orange crosses, contacts red stars.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from protocol import keys
from protocol.messages import Message, Plan, Pose, RadicEvent, Truth, World

Point = tuple[float, float]
Polygon = list[Point]


@dataclass
class RunPicture:
    """What a run's picture shows; every coordinate is map frame [m]."""

    title: str = "run"
    subtitle: str = ""
    bounds: tuple[float, float, float, float] | None = None
    known: list[Polygon] = field(default_factory=list)
    unknown: list[Polygon] = field(default_factory=list)
    dynamic: list[Polygon] = field(default_factory=list)
    routes: list[list[Point]] = field(default_factory=list)
    """Moving obstacles' waypoint routes (centre of the box)."""
    places: dict[str, Point] = field(default_factory=dict)
    start: Point | None = None
    plan: list[Point] = field(default_factory=list)
    old_plans: list[list[Point]] = field(default_factory=list)
    truth: list[Point] = field(default_factory=list)
    estimates: dict[str, list[Point]] = field(default_factory=dict)
    """Pose estimate paths by label."""
    reached: list[Point] = field(default_factory=list)
    moved: list[Point] = field(default_factory=list)
    skipped: list[Point] = field(default_factory=list)
    contacts: list[Point] = field(default_factory=list)

    def is_empty(self) -> bool:
        """Whether there is nothing to draw (no map, no path, no plan)."""
        return (
            self.bounds is None
            and not self.known
            and not self.unknown
            and not self.truth
            and not self.plan
            and not any(self.estimates.values())
        )


def _pt(p: Sequence[Any]) -> Point:
    return (float(p[0]), float(p[1]))


def _poly(poly: Iterable[Sequence[Any]]) -> Polygon:
    return [_pt(p) for p in poly]


def world_dict(world: Any) -> dict[str, Any]:
    """The picture's plain-data form of a scenario's world (``sim.scenario.WorldSpec``):
    ``bounds``, ``known``/``unknown``/``dynamic`` polygons, ``routes``, ``places``. It goes
    into the launcher's JSON record, so a record draws without its scenario file."""
    from sim.scenario import box_polygon

    dynamic, routes = [], []
    for d in world.dynamic:
        dynamic.append([list(p) for p in box_polygon(d.waypoints[0], d.size)])
        route = [list(p) for p in d.waypoints]
        routes.append(route + [route[0]] if d.loop and len(route) > 2 else route)
    return {
        "bounds": list(world.bounds),
        "known": [[list(p) for p in o.polygon] for o in world.obstacles if o.known],
        "unknown": [[list(p) for p in o.polygon] for o in world.obstacles if not o.known],
        "dynamic": dynamic,
        "routes": routes,
        "places": {k: list(v) for k, v in world.places.items()},
    }


def _apply_world(pic: RunPicture, world: Mapping[str, Any]) -> None:
    bounds = world.get("bounds")
    if bounds is not None and len(bounds) == 4:
        b = [float(v) for v in bounds]
        pic.bounds = (b[0], b[1], b[2], b[3])
    pic.known = [_poly(p) for p in world.get("known") or []]
    pic.unknown = [_poly(p) for p in world.get("unknown") or []]
    pic.dynamic = [_poly(p) for p in world.get("dynamic") or []]
    pic.routes = [_poly(r) for r in world.get("routes") or []]
    pic.places = {str(k): _pt(v) for k, v in (world.get("places") or {}).items()}


def _scenario_world(record: Mapping[str, Any]) -> dict[str, Any] | None:
    """The world of the record's scenario (name and ``--set`` overrides), or None if it
    cannot be loaded (a scenario file that is gone, no scenario)."""
    name = record.get("scenario")
    if not name:
        return None
    from sim.scenario import ScenarioError, load_scenario, parse_set_args

    try:
        scenario = load_scenario(name, parse_set_args(list(record.get("sets") or [])))
    except (ScenarioError, ValueError, OSError):
        return None
    return world_dict(scenario.world)


def _title(record: Mapping[str, Any]) -> tuple[str, str]:
    mode = record.get("mode") or "run"
    scenario = record.get("scenario") or ""
    title = f"{mode}: {scenario}" if scenario else str(mode)
    s = record.get("summary") or {}
    if not s:
        return title, ""
    parts = ["ok" if s.get("ok") else "NOT ok"]
    if s.get("total"):
        parts.append(f"{s.get('reached', 0)}/{s['total']} points")
    if s.get("skipped"):
        parts.append(f"{s['skipped']} skipped")
    parts.append(f"{s.get('sim_time_s', 0):.1f} s")
    parts.append(f"{s.get('distance_m', 0):.2f} m")
    parts.append(f"{s.get('contacts', 0)} contacts")
    if s.get("failed"):
        parts.append(str(s["failed"])[:80])
    return title, ", ".join(parts)


def _marks(
    pic: RunPicture, points: Sequence[Point], plan_id: Any, events: Iterable[Mapping[str, Any]]
) -> None:
    """Reached, moved and skipped marks for ``plan_id``'s ``points`` from event dicts."""
    for ev in events:
        if ev.get("plan_id") != plan_id or "kind" not in ev:
            continue
        kind, index = ev.get("kind"), ev.get("index")
        point = points[index] if isinstance(index, int) and 0 <= index < len(points) else None
        if kind == "reached" and point is not None:
            pic.reached.append(point)
        elif kind == "moved" and ev.get("x") is not None and ev.get("y") is not None:
            pic.moved.append((float(ev["x"]), float(ev["y"])))
        elif kind == "skipped" and point is not None:
            pic.skipped.append(point)


def from_record(record: Mapping[str, Any]) -> RunPicture:
    """The picture of a launcher record (the ``--record FILE.json`` layout: ``trajectory``
    [[t, x, y, theta]], ``plan`` {plan_id, points}, ``events``, ``estimates``, ``summary``,
    and the launcher's ``picture`` extras: ``world``, ``estimates`` {label: samples},
    ``estimate_label`` (the key of ``estimates``), ``contacts`` [[t, x, y]]). Without a
    ``picture.world`` the scenario named in the record is loaded, if it can be."""
    pic = RunPicture()
    pic.title, pic.subtitle = _title(record)
    extras = record.get("picture") or {}
    world = extras.get("world") or _scenario_world(record)
    if world:
        _apply_world(pic, world)
    traj = record.get("trajectory") or []
    pic.truth = [_pt(s[1:3]) for s in traj]
    pic.start = pic.truth[0] if pic.truth else None
    plan = record.get("plan") or {}
    pic.plan = [_pt(p) for p in plan.get("points") or []]
    _marks(pic, pic.plan, plan.get("plan_id"), record.get("events") or [])
    if record.get("estimates"):
        label = str(extras.get("estimate_label") or "estimate")
        pic.estimates[label] = [_pt(s[1:3]) for s in record["estimates"]]
    for label, samples in (extras.get("estimates") or {}).items():
        if samples:
            pic.estimates[str(label)] = [_pt(s[1:3]) for s in samples]
    pic.contacts = [_pt(c[1:3]) for c in extras.get("contacts") or []]
    return pic


def from_messages(
    messages: Iterable[tuple[str, Message]], *, robot: str | None = None, title: str = "recording"
) -> RunPicture:
    """The picture of a recording's decoded bus messages, ``(key, message)`` in time order:
    ``sim/world`` for the map, and for ``robot`` (default: the first robot with a
    ``truth``) its truth (path and contacts), plans, progress events and every ``Pose``
    stream (RADIC's pose query replies, a localizer's, the baseline's) as an estimate."""
    world: World | None = None
    truths: dict[str, list[Truth]] = {}
    plans: dict[str, list[Plan]] = {}
    events: dict[str, list[dict[str, Any]]] = {}
    poses: dict[str, dict[str, list[Point]]] = {}
    for key, msg in messages:
        if isinstance(msg, World):
            world = world or msg
            continue
        split = keys.robot_leaf(key)
        if split is None:
            continue
        rid, leaf = split
        if isinstance(msg, Truth):
            truths.setdefault(rid, []).append(msg)
        elif isinstance(msg, Plan):
            plans.setdefault(rid, []).append(msg)
        elif isinstance(msg, RadicEvent):
            events.setdefault(rid, []).append(msg.to_dict())
        elif isinstance(msg, Pose) and msg.frame == "map":
            poses.setdefault(rid, {}).setdefault(f"estimate ({leaf})", []).append((msg.x, msg.y))
    if robot is None:
        robot = min(truths) if truths else min(plans or poses or {keys.DEFAULT_ROBOT: 0})
    pic = RunPicture(title=title, subtitle=f"robot {robot}")
    if world is not None:
        pic.bounds = world.bounds
        pic.known = [_poly(p) for p in world.polygons]
        pic.unknown = [_poly(p) for p in world.unknown]
        pic.dynamic = [_poly(p) for p in world.dynamic]
    collisions = 0
    for msg in truths.get(robot, []):
        pic.truth.append((msg.x, msg.y))
        if msg.collisions > collisions:
            pic.contacts.append((msg.x, msg.y))
        collisions = max(collisions, msg.collisions)
    pic.start = pic.truth[0] if pic.truth else None
    robot_plans = [p for p in plans.get(robot, []) if p.points]
    if robot_plans:
        final = robot_plans[-1]
        pic.plan = [_pt(p) for p in final.points]
        seen = {final.plan_id}
        for p in reversed(robot_plans[:-1]):
            if p.plan_id not in seen:
                seen.add(p.plan_id)
                pic.old_plans.append([_pt(q) for q in p.points])
        _marks(pic, pic.plan, final.plan_id, events.get(robot, []))
    pic.estimates = poses.get(robot, {})
    return pic


_EST_COLOURS = ("tab:orange", "tab:green", "tab:brown", "tab:pink")


def draw(pic: RunPicture, path: Path, *, dpi: int = 100) -> Path:
    """Render ``pic`` as a PNG at ``path`` (its folder is made); returns ``path``."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Polygon as Patch
    from matplotlib.patches import Rectangle

    fig = Figure(figsize=(9.0, 7.0), dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    if pic.bounds is not None:
        x0, y0, x1, y1 = pic.bounds
        ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, ec="k", lw=1.5))
    for i, poly in enumerate(pic.known):
        ax.add_patch(
            Patch(
                poly,
                closed=True,
                fc="0.55",
                ec="0.25",
                label="obstacle (mapped)" if i == 0 else None,
            )
        )
    for i, poly in enumerate(pic.unknown):
        ax.add_patch(
            Patch(
                poly,
                closed=True,
                fc="tab:red",
                alpha=0.55,
                ec="darkred",
                hatch="//",
                label="obstacle (unknown to the map)" if i == 0 else None,
            )
        )
    for i, poly in enumerate(pic.dynamic):
        ax.add_patch(
            Patch(
                poly,
                closed=True,
                fc="none",
                ec="tab:purple",
                lw=1.5,
                label="moving obstacle (start)" if i == 0 else None,
            )
        )
    for route in pic.routes:
        ax.plot([p[0] for p in route], [p[1] for p in route], ":", color="tab:purple", lw=1.0)
    for name, (x, y) in pic.places.items():
        ax.plot([x], [y], "+", color="0.35", ms=6)
        ax.annotate(
            name, (x, y), xytext=(3, 3), textcoords="offset points", fontsize=7, color="0.3"
        )
    for i, old in enumerate(pic.old_plans):
        ax.plot(
            [p[0] for p in old],
            [p[1] for p in old],
            "-",
            color="0.6",
            lw=0.8,
            alpha=0.6,
            label="earlier plans" if i == 0 else None,
        )
    if pic.plan:
        line = ([pic.start] if pic.start is not None else []) + pic.plan
        ax.plot([p[0] for p in line], [p[1] for p in line], "k--", lw=1.0, label="plan")
        ax.plot([p[0] for p in pic.plan], [p[1] for p in pic.plan], "ks", ms=5, mfc="white")
    if pic.truth:
        ax.plot(
            [p[0] for p in pic.truth],
            [p[1] for p in pic.truth],
            "-",
            color="tab:blue",
            lw=1.6,
            label="true path",
        )
    for (label, path_xy), colour in zip(pic.estimates.items(), _EST_COLOURS * 4, strict=False):
        if path_xy:
            ax.plot(
                [p[0] for p in path_xy],
                [p[1] for p in path_xy],
                "--",
                color=colour,
                lw=1.2,
                label=label,
            )
    if pic.start is not None:
        ax.plot(
            [pic.start[0]], [pic.start[1]], "^", color="tab:green", ms=9, mec="k", label="start"
        )
    if pic.truth:
        end = pic.truth[-1]
        ax.plot([end[0]], [end[1]], "o", color="tab:blue", ms=7, mec="k", label="end (truth)")
    if pic.reached:
        ax.plot(
            *zip(*pic.reached, strict=True), "o", color="tab:green", ms=9, mec="k", label="reached"
        )
    if pic.moved:
        ax.plot(
            *zip(*pic.moved, strict=True),
            "D",
            color="tab:green",
            ms=7,
            mec="k",
            label="reached (moved)",
        )
    if pic.skipped:
        ax.plot(
            *zip(*pic.skipped, strict=True),
            "x",
            color="tab:orange",
            ms=10,
            mew=2.5,
            label="skipped",
        )
    if pic.contacts:
        ax.plot(*zip(*pic.contacts, strict=True), "*", color="red", ms=16, mec="k", label="contact")
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(pic.title + (f"\n{pic.subtitle}" if pic.subtitle else ""), fontsize=10)
    if pic.bounds is not None:
        x0, y0, x1, y1 = pic.bounds
        pad = 0.03 * max(x1 - x0, y1 - y0)
        ax.set_xlim(x0 - pad, x1 + pad)
        ax.set_ylim(y0 - pad, y1 + pad)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
    # fixed margins, legend on the right: tight_layout would cost one more full draw
    fig.subplots_adjust(left=0.08, right=0.74, bottom=0.08, top=0.91)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    return path
