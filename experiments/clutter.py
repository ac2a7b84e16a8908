"""The unknown-clutter benchmark: RADIC (hybrid) against the CARMEN-style baseline.

    python -m experiments clutter [--worlds 20] [--rtf R] [--out DIR] [--only hybrid|baseline]
                                  [--set KEY=VALUE ...]

For each of the first N seeds of ``experiments/clutter_seeds.toml`` it generates the world
(:mod:`experiments.worlds`: boxes left out of the map across the planned route), writes it to
``DIR/worlds/clutter-<seed>.toml`` and runs it through ``run_all.py --json --record`` in
``hybrid`` and ``baseline`` mode (real processes; :func:`experiments.runner.run_one`). The
runs use the scenario as written (odometry error off, the world's seed); ``--set`` adds
overrides to every run (e.g. ``--set odometry_error=true`` for Table 4's conditions).

``DIR`` gets ``clutter.md`` (also printed), ``clutter_worst.png``, ``runs.json`` (every
run's record with its world), ``runs.jsonl`` (one line per finished run, kept if the batch
is interrupted), ``runs.log`` (the runs' stderr) and ``runs/`` (the ``--record`` files).

A run **succeeds** when its summary is ``ok``, it had no contact and the ground truth passed
every plan point in order (``truth_reached == total``). The ground truth cannot count a
plan point RADIC moved clear of an unknown box (radic/navigation.py, "Blocked goals"), so
the report also says whether the robot **arrived**: no contact and its last true position
within the navigator's tolerance (``truth_epsilon_m``) plus ``ARRIVE_SLACK_M`` of the goal
(the navigator stops by its own pose estimate, not by the truth). Medians of time and
distance are over arrived runs; the time ratio over worlds where both systems arrived.

Exit status: 0 when every run finished and was judged (the mission failing is a result),
1 when a run crashed or timed out, 2 for bad input.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from experiments import worlds
from experiments.conditions import Condition
from experiments.metrics import COMMON_GOAL_M, median_and_range, time_to_region
from experiments.runner import Progress, RunSpec, run_one

Record = dict[str, Any]

SEEDS_FILE = Path(__file__).resolve().with_name("clutter_seeds.toml")
"""The benchmark's seeds (``seeds = [...]``)."""

MODES = {"hybrid": "radic", "baseline": "baseline", "hybrid-localized": "radic-loc"}
"""``run_all.py`` mode -> system label (the key of ``DEFAULT_RTF``; RADIC's for radic-loc)."""

DEFAULT_MODES = ("hybrid", "baseline")
"""The systems a run compares unless ``--only`` or ``--localized`` says otherwise."""

SYSTEMS = ("radic", "radic-loc", "baseline")
"""Report order."""

NAMES = {"radic": "RADIC", "radic-loc": "RADIC + localizer", "baseline": "baseline"}

NAVIGATION_COMPONENTS = {
    "radic": ("radic", "planner"),
    "radic-loc": ("radic", "planner", "localizer"),
    "baseline": ("baseline",),
}
"""The components that navigate, per system: their CPU is the cost the paper compares
(the simulator and the reactive layer are the same for every system or not navigation)."""

WORST = 5
"""Worlds in ``clutter_worst.png``."""

ARRIVE_SLACK_M = 0.1
"""Slack [m] beyond the navigator's tolerance for "arrived": a navigator that stopped
within its tolerance by its own estimate may be a few cm further from the goal in truth."""


class ClutterError(ValueError):
    """Bad benchmark input (the seeds file, a flag); the message names file and field."""


# -- seeds and runs -------------------------------------------------------------------------


def load_seeds(path: Path = SEEDS_FILE) -> list[int]:
    """The seeds of ``path`` (a TOML file with ``seeds = [...]``, non-negative, distinct)."""
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ClutterError(f"{path}: cannot read: {exc}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ClutterError(f"{path}: not valid TOML: {exc}") from None
    seeds = data.get("seeds")
    if not isinstance(seeds, list) or not seeds:
        raise ClutterError(f"{path}: field 'seeds': expected a non-empty array of integers")
    for i, s in enumerate(seeds):
        if isinstance(s, bool) or not isinstance(s, int) or s < 0:
            raise ClutterError(
                f"{path}: field 'seeds[{i}]': expected a non-negative integer, got {s!r}"
            )
        if s in seeds[:i]:
            raise ClutterError(f"{path}: field 'seeds[{i}]': duplicate seed {s}")
    return seeds


@dataclass(frozen=True)
class WorldCondition(Condition):
    """A run of a generated world: the scenario's own settings, plus ``sets``."""

    world_seed: int = 0

    @property
    def label(self) -> str:
        """``clutter-<seed>-<system>``."""
        return f"clutter-{self.world_seed}-{self.system}"

    def overrides(self, seed: int) -> list[str]:
        """Only the seed (the world's own) and the extra ``sets``: no forced odometry error."""
        return [f"seed={seed}", *self.sets]


def world_info(world: worlds.GeneratedWorld, file: Path) -> dict[str, Any]:
    """What a record keeps of its world."""
    return {
        "seed": world.seed,
        "kind": world.kind,
        "ideal_m": world.ideal_m,
        "attempt": world.attempt,
        "file": str(file),
        "time_limit": world.scenario["task"]["time_limit"],
        "goal": list(world.scenario["world"]["places"]["goal"]),
    }


def run_world(
    world: worlds.GeneratedWorld,
    file: Path,
    mode: str,
    *,
    rtf: float,
    folder: Path,
    sets: tuple[str, ...],
    log: Any,
) -> Record:
    """One run of one world in ``mode``; its record, with ``world`` added."""
    system = MODES[mode]
    cond = WorldCondition(
        table="clutter",
        scenario=str(file),
        speed=worlds.SPEED,
        system=system,
        mode=mode,
        sets=sets,
        world_seed=world.seed,
    )
    spec = RunSpec(cond, world.seed, rtf, folder / "runs" / f"{cond.label}.json")
    limit = float(world.scenario["task"]["time_limit"])
    # a run that hangs is stopped: twice its sim-time limit on the wall clock, plus start-up
    record = run_one(spec, log=log, timeout=2.0 * limit / rtf + 120.0)
    record["world"] = world_info(world, file)
    record["extra_sets"] = list(sets)
    return record


# -- judging --------------------------------------------------------------------------------


def success(summary: dict[str, Any]) -> bool:
    """``ok``, no contact, and the ground truth passed every plan point in order."""
    total = summary.get("total") or 0
    return (
        bool(summary.get("ok"))
        and summary.get("contacts", 1) == 0
        and total > 0
        and summary.get("truth_reached") == total
    )


def arrived(summary: dict[str, Any]) -> bool:
    """No contact, and the last true position within ``truth_epsilon_m`` +
    :data:`ARRIVE_SLACK_M` of the goal."""
    end, eps = summary.get("end_error_m"), summary.get("truth_epsilon_m")
    return (
        summary.get("contacts", 1) == 0
        and end is not None
        and eps is not None
        and float(end) <= float(eps) + ARRIVE_SLACK_M
    )


def why(summary: dict[str, Any]) -> str:
    """A short reason a run did not succeed ("" if it did)."""
    if success(summary):
        return ""
    parts = []
    if summary.get("contacts"):
        parts.append(f"{summary['contacts']} contact(s)")
    if summary.get("truth_reached") is not None and summary.get("truth_reached") != summary.get(
        "total"
    ):
        parts.append(f"truth {summary['truth_reached']}/{summary.get('total')}")
    failed = summary.get("failed")
    if failed:
        parts.append(str(failed)[:48])
    elif not summary.get("ok"):
        # no failure named: the run ended (time limit) before the navigator was done
        parts.append(f"unfinished, navigator {summary.get('reached', 0)}/{summary.get('total')}")
    if arrived(summary):
        parts.append("arrived")
    return "; ".join(parts) or "no result"


def _num(summary: dict[str, Any], key: str) -> float:
    v = summary.get(key)
    return float(v) if isinstance(v, int | float) and not isinstance(v, bool) else math.nan


def by_world(records: list[Record]) -> dict[int, dict[str, Record]]:
    """Records grouped by world seed, then system (``radic``/``baseline``), seeds in order."""
    out: dict[int, dict[str, Record]] = {}
    for r in records:
        out.setdefault(int(r["world"]["seed"]), {})[r["system"]] = r
    return out


def time_ratio(runs: dict[str, Record]) -> float:
    """RADIC's sim time over the baseline's (NaN without both)."""
    if "radic" not in runs or "baseline" not in runs:
        return math.nan
    t_r = _num(runs["radic"]["summary"], "sim_time_s")
    t_b = _num(runs["baseline"]["summary"], "sim_time_s")
    return t_r / t_b if t_b > 0 else math.nan


def goal_time(record: Record, radius: float = COMMON_GOAL_M) -> float:
    """Sim time [s] from the first motion until the ground truth first came within
    ``radius`` [m] of the goal; NaN when it never did or the record lacks the data."""
    goal = record.get("world", {}).get("goal")
    if goal is None:  # records written before worlds kept their goal
        goal = ((record.get("picture") or {}).get("world") or {}).get("places", {}).get("goal")
    traj, t0 = record.get("trajectory"), record.get("t_motion")
    if goal is None or not traj or not isinstance(t0, int | float):
        return math.nan
    return time_to_region(traj, float(t0), (float(goal[0]), float(goal[1])), radius)


def goal_time_ratio(runs: dict[str, Record]) -> float:
    """RADIC's :func:`goal_time` over the baseline's (NaN without both)."""
    if "radic" not in runs or "baseline" not in runs:
        return math.nan
    t_r, t_b = goal_time(runs["radic"]), goal_time(runs["baseline"])
    return t_r / t_b if t_b > 0 else math.nan


def worst(records: list[Record], n: int = WORST) -> list[int]:
    """Seeds of the ``n`` worst worlds: RADIC's failures first (the baseline's when there is
    no RADIC run), then by largest time ratio RADIC / baseline."""
    groups = by_world(records)
    lead = "radic" if any("radic" in g for g in groups.values()) else "baseline"

    def key(seed: int) -> tuple[int, float, int]:
        runs = groups[seed]
        failed = lead in runs and not success(runs[lead]["summary"])
        ratio = time_ratio(runs)
        return (0 if failed else 1, -(ratio if math.isfinite(ratio) else 0.0), seed)

    return sorted(groups, key=key)[:n]


# -- the report -----------------------------------------------------------------------------


def _f(value: float, digits: int = 2) -> str:
    return "n/a" if not math.isfinite(value) else f"{value:.{digits}f}"


def _median(values: list[float]) -> float:
    return median_and_range(values)[0]


def _max(values: list[float]) -> float:
    return median_and_range(values)[2]


def world_table(records: list[Record]) -> str:
    """Per world: kind, ideal length, and per system success, time, distance, distance /
    ideal; the time ratio RADIC / baseline."""
    groups = by_world(records)
    systems = [s for s in SYSTEMS if any(s in g for g in groups.values())]
    head = "| world | kind | ideal (m) |"
    rule = "|---|---|---|"
    for s in systems:
        name = NAMES[s]
        head += f" {name} success | {name} time (s) | {name} dist (m) | {name} dist/ideal |"
        rule += "---|---|---|---|"
    ratio = "radic" in systems and "baseline" in systems
    if ratio:
        head += " time ratio RADIC/baseline |"
        rule += "---|"
    lines = [head, rule]
    for seed, runs in groups.items():
        info = next(iter(runs.values()))["world"]
        ideal = float(info["ideal_m"])
        row = f"| {seed} | {info['kind']} | {ideal:.2f} |"
        for s in systems:
            if s not in runs:
                row += " – | – | – | – |"
                continue
            summ = runs[s]["summary"]
            ok = "yes" if success(summ) else f"no ({why(summ)})"
            dist = _num(summ, "distance_m")
            row += (
                f" {ok} | {_f(_num(summ, 'sim_time_s'), 1)} | {_f(dist)} "
                f"| {_f(dist / ideal if ideal > 0 else math.nan)} |"
            )
        if ratio:
            row += f" {_f(time_ratio(runs))} |"
        lines.append(row)
    return "\n".join(lines)


def summary_table(records: list[Record]) -> str:
    """Per system: successes, arrivals, median and max time and distance and the median
    distance / ideal over arrived runs, median CPU % per component over all runs."""
    groups = by_world(records)
    lines = [
        "| system | worlds | successes | arrived | median time (s) | max time (s) "
        "| median dist (m) | max dist (m) | median dist/ideal | CPU % per component (median) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for s in SYSTEMS:
        runs = [g[s] for g in groups.values() if s in g]
        if not runs:
            continue
        there = [r for r in runs if arrived(r["summary"])]
        times = [_num(r["summary"], "sim_time_s") for r in there]
        dists = [_num(r["summary"], "distance_m") for r in there]
        rel = [_num(r["summary"], "distance_m") / float(r["world"]["ideal_m"]) for r in there]
        comps: dict[str, list[float]] = {}
        for r in runs:
            for comp, v in (r["summary"].get("cpu_percent") or {}).items():
                comps.setdefault(comp, []).append(float(v))
        cpu = ", ".join(f"{c} {_median(v):.1f}" for c, v in comps.items()) or "n/a"
        lines.append(
            f"| {NAMES[s]} | {len(runs)} | {sum(success(r['summary']) for r in runs)} "
            f"| {len(there)} | {_f(_median(times), 1)} | {_f(_max(times), 1)} "
            f"| {_f(_median(dists))} | {_f(_max(dists))} | {_f(_median(rel))} | {cpu} |"
        )
    return "\n".join(lines)


def ratio_line(records: list[Record]) -> str:
    """The median time ratio RADIC / baseline over the worlds where both arrived."""
    groups = by_world(records)
    there = [
        g
        for g in groups.values()
        if "radic" in g
        and "baseline" in g
        and arrived(g["radic"]["summary"])
        and arrived(g["baseline"]["summary"])
    ]
    both = [time_ratio(g) for g in there]
    if not any("radic" in g and "baseline" in g for g in groups.values()):
        return "Time ratio RADIC / baseline: n/a (one system only)."
    both_ok = sum(
        1
        for g in groups.values()
        if "radic" in g
        and "baseline" in g
        and success(g["radic"]["summary"])
        and success(g["baseline"]["summary"])
    )
    region = [r for r in map(goal_time_ratio, there) if math.isfinite(r)]
    return (
        f"Median time ratio RADIC / baseline: {_f(_median(both))} over the {len(both)} "
        f"world(s) where both arrived (max {_f(_max(both))}); both succeeded in {both_ok}. "
        f"To a common {COMMON_GOAL_M:g} m of the goal (the time each first came that near, "
        f"in truth; the times above run until each navigator stops, at its own tolerance): "
        f"{_f(_median(region))} over {len(region)} (max {_f(_max(region))})."
    )


def navigation_cpu(summary: dict[str, Any], system: str) -> float:
    """CPU % of one core of the components that navigate in ``system`` (see
    :data:`NAVIGATION_COMPONENTS`), summed; NaN when the summary has none of them."""
    cpu = summary.get("cpu_percent") or {}
    parts = [float(cpu[c]) for c in NAVIGATION_COMPONENTS[system] if c in cpu]
    return sum(parts) if parts else math.nan


def cost_line(records: list[Record]) -> str:
    """The paper's point about cost: each system's navigation CPU (median over its runs)
    beside the baseline's."""
    groups = by_world(records)
    med = {}
    for s in SYSTEMS:
        vals = [navigation_cpu(g[s]["summary"], s) for g in groups.values() if s in g]
        vals = [v for v in vals if math.isfinite(v)]
        if vals:
            med[s] = _median(vals)
    if not med:
        return "Navigation CPU: n/a."
    parts = [
        f"{NAMES[s]} ({' + '.join(NAVIGATION_COMPONENTS[s])}) {_f(v, 1)} %" for s, v in med.items()
    ]
    line = "Navigation CPU, median % of one core: " + "; ".join(parts)
    if "baseline" in med and med["baseline"] > 0:
        ratios = [
            f"{NAMES[s]} {_f(v / med['baseline'])}x" for s, v in med.items() if s != "baseline"
        ]
        if ratios:
            line += "; of the baseline's: " + ", ".join(ratios)
    return line + "."


def markdown(records: list[Record]) -> str:
    """The whole report: the per-world table, the summary, the time ratio."""
    rtfs = sorted({float(r["rtf"]) for r in records if "rtf" in r})
    sets = sorted({x for r in records for x in r.get("extra_sets") or []})
    return "\n".join(
        [
            "# Unknown clutter: RADIC (hybrid) vs the CARMEN-style baseline\n",
            "Worlds from experiments/worlds.py (seeds: experiments/clutter_seeds.toml): boxes "
            "left out of the map across the route planned on the known map; ideal = A* path "
            "length on the full static map at the planner's inflation. Success: ok, no contact "
            "and the ground truth passed every plan point in order (truth_reached == total). "
            "Arrived: no contact and the last true position within the navigator's tolerance "
            f"(RADIC 0.15 m, baseline 0.4 m) + {ARRIVE_SLACK_M:g} m of the goal; a plan "
            "point RADIC moved clear of a box (a `moved` event) is never counted by the ground "
            "truth, so RADIC can arrive without success. "
            "Times are sim seconds from the first motion. Medians and maxima of time and "
            "distance are over arrived runs; CPU is % of one core (CPU s per sim s x 100).\n",
            "## Per world\n",
            world_table(records),
            "",
            "## Summary\n",
            summary_table(records),
            "",
            ratio_line(records),
            "",
            cost_line(records),
            "",
            f"Real-time factors: {', '.join(f'{x:g}' for x in rtfs) or 'n/a'}; "
            f"overrides: {', '.join(sets) or 'none'}.",
            "",
        ]
    )


# -- the figure -----------------------------------------------------------------------------


def draw_world(ax: Any, scenario: dict[str, Any]) -> None:
    """Bounds, known (grey) and unknown (red) obstacles, the shuttle's extremes (orange),
    start (green) and goal (star) of a TOML-shaped scenario on matplotlib axes."""
    from matplotlib.patches import Circle, Rectangle
    from matplotlib.patches import Polygon as Patch

    from sim.scenario import Scenario

    spec = Scenario.from_dict(scenario)
    b = spec.world.bounds
    ax.add_patch(Rectangle((b[0], b[1]), b[2] - b[0], b[3] - b[1], fill=False, ec="k", lw=1.5))
    for ob in spec.world.obstacles:
        colour = "0.55" if ob.known else "tab:red"
        ax.add_patch(Patch(ob.polygon, closed=True, fc=colour, ec="k", lw=0.5, alpha=0.8))
    for dyn in spec.world.dynamic:
        w, h = dyn.size
        for x, y in dyn.waypoints:
            ax.add_patch(
                Rectangle((x - w / 2, y - h / 2), w, h, fill=False, ec="tab:orange", ls="--")
            )
        ax.plot(*zip(*dyn.waypoints, strict=False), color="tab:orange", ls=":", lw=1.0)
    robot = spec.robots[0]
    ax.add_patch(Circle(robot.start[:2], robot.params.radius, fill=False, ec="tab:green"))
    goal = spec.world.places.get("goal")
    if goal is not None:
        ax.plot(*goal, marker="*", color="k", ms=12, ls="none")
    ax.set_xlim(b[0] - 0.2, b[2] + 0.2)
    ax.set_ylim(b[1] - 0.2, b[3] + 0.2)
    ax.set_aspect("equal")


def figure_worst(
    records: list[Record], scenarios: dict[int, dict[str, Any]], path: Path, n: int = WORST
) -> list[int]:
    """``clutter_worst.png``: the worst ``n`` worlds with both systems' true trajectories;
    returns their seeds."""
    seeds = worst(records, n)
    if not seeds:
        return []
    import matplotlib

    matplotlib.use("Agg")  # files only: no display needed
    import matplotlib.pyplot as plt

    cols = 1 if len(seeds) == 1 else 2
    rows = math.ceil(len(seeds) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(7 * cols, 4.6 * rows), squeeze=False)
    groups = by_world(records)
    colours = {"radic": "tab:blue", "baseline": "tab:orange"}
    for ax, seed in zip(axes.flat, seeds, strict=False):
        runs = groups[seed]
        if seed in scenarios:
            draw_world(ax, scenarios[seed])
        for s in ("radic", "baseline"):
            if s not in runs:
                continue
            traj = runs[s].get("trajectory") or []
            verdict = "ok" if success(runs[s]["summary"]) else "fail"
            if traj:
                ax.plot(
                    [p[1] for p in traj],
                    [p[2] for p in traj],
                    color=colours[s],
                    lw=1.2,
                    label=f"{NAMES[s]} ({verdict})",
                )
        info = next(iter(runs.values()))["world"]
        ax.set_title(
            f"world {seed} ({info['kind']}, ideal {float(info['ideal_m']):.1f} m), "
            f"time ratio {_f(time_ratio(runs))}",
            fontsize=9,
        )
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7, loc="best")
    for ax in list(axes.flat)[len(seeds) :]:
        ax.axis("off")
    fig.suptitle("Unknown clutter: worst worlds (known obstacles grey, unknown red)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return seeds


def write_outputs(
    folder: Path, records: list[Record], scenarios: dict[int, dict[str, Any]]
) -> list[Path]:
    """``runs.json``, ``clutter.md`` and ``clutter_worst.png`` in ``folder``."""
    runs = folder / "runs.json"
    runs.write_text(json.dumps(records))
    md = folder / "clutter.md"
    md.write_text(markdown(records))
    fig = folder / "clutter_worst.png"
    figure_worst(records, scenarios, fig)
    return [runs, md, fig] if fig.exists() else [runs, md]


# -- the command ----------------------------------------------------------------------------


def generate_worlds(folder: Path, seeds: list[int]) -> list[tuple[worlds.GeneratedWorld, Path]]:
    """The worlds of ``seeds``, each written as a scenario under ``folder/worlds``."""
    (folder / "runs").mkdir(parents=True, exist_ok=True)
    out = []
    for seed in seeds:
        world = worlds.generate(seed)
        out.append((world, worlds.write(world, folder / "worlds" / f"{world.name}.toml")))
    return out


def run_suite(
    folder: Path,
    generated: list[tuple[worlds.GeneratedWorld, Path]],
    modes: list[str],
    rtfs: dict[str, float],
    *,
    rtf: float | None = None,
    sets: tuple[str, ...] = (),
) -> list[Record]:
    """Run every world in every mode (``rtf``, else the system's from ``rtfs``), with a
    progress bar on stderr; every run's record, also appended to ``folder/runs.jsonl`` as it
    ends (an interrupted suite keeps what it measured), logs in ``folder/runs.log``."""
    total = len(generated) * len(modes)
    print(f"experiments clutter: {total} runs -> {folder}", file=sys.stderr)
    bar = Progress(total=total, stream=sys.stderr)
    records: list[Record] = []
    with open(folder / "runs.log", "w") as log, open(folder / "runs.jsonl", "w") as partial:
        for world, file in generated:
            for mode in modes:
                label = f"{world.name} {mode}"
                bar.show(label)
                run_rtf = rtf or rtfs.get(MODES[mode], rtfs["radic"])
                rec = run_world(world, file, mode, rtf=run_rtf, folder=folder, sets=sets, log=log)
                records.append(rec)
                partial.write(json.dumps(rec) + "\n")
                partial.flush()
                bar.step(label)
    return records


def parse_args(argv: list[str] | None, default_rtf: dict[str, float]) -> argparse.Namespace:
    """The ``clutter`` subcommand's command line."""
    p = argparse.ArgumentParser(
        prog="python -m experiments clutter",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=__doc__.split("\n\n", 2)[2],
    )
    p.add_argument(
        "--worlds", type=int, default=20, metavar="N", help="the first N seeds (default: 20)"
    )
    p.add_argument(
        "--rtf",
        type=float,
        help="one real-time factor for every run (default: "
        + ", ".join(f"{v:g} for {NAMES[k]}" for k, v in default_rtf.items())
        + ")",
    )
    p.add_argument(
        "--out",
        type=Path,
        help="output folder (default: results/clutter-<timestamp>)",
    )
    p.add_argument("--only", choices=sorted(MODES), help="run one system only")
    p.add_argument(
        "--localized",
        action="store_true",
        help="also run hybrid-localized (RADIC with the Monte Carlo localizer component)",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a scenario override for every run (repeatable), e.g. odometry_error=true",
    )
    p.add_argument("--seeds-file", type=Path, default=SEEDS_FILE, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.rtf is not None and not (args.rtf > 0 and math.isfinite(args.rtf)):
        p.error(f"--rtf must be positive, got {args.rtf}")
    if args.worlds < 1:
        p.error(f"--worlds must be >= 1, got {args.worlds}")
    return args


def main(argv: list[str] | None = None, *, default_rtf: dict[str, float] | None = None) -> int:
    """Generate the worlds, run them, write and print the report."""
    rtfs = default_rtf or {"radic": 8.0, "baseline": 4.0}
    args = parse_args(argv, rtfs)
    from sim.scenario import ScenarioError, load_scenario, parse_set_args

    try:
        seeds = load_seeds(args.seeds_file)
        if args.worlds > len(seeds):
            raise ClutterError(
                f"{args.seeds_file}: field 'seeds': --worlds {args.worlds} asks for more "
                f"than its {len(seeds)} seeds"
            )
        overrides = parse_set_args(args.set)
    except (ClutterError, ScenarioError) as exc:
        print(f"experiments clutter: error: {exc}", file=sys.stderr)
        return 2
    folder = args.out or Path("results") / f"clutter-{time.strftime('%Y%m%d-%H%M%S')}"
    generated = generate_worlds(folder, seeds[: args.worlds])
    try:  # a bad --set fails here, once, rather than in every run
        load_scenario(generated[0][1], overrides)
    except ScenarioError as exc:
        print(f"experiments clutter: error: {exc}", file=sys.stderr)
        return 2
    modes = (
        [args.only]
        if args.only
        else [*DEFAULT_MODES, *(["hybrid-localized"] if args.localized else [])]
    )
    records = run_suite(folder, generated, modes, rtfs, rtf=args.rtf, sets=tuple(args.set))
    files = write_outputs(folder, records, {w.seed: w.scenario for w, _ in generated})
    print(markdown(records))
    for f in files:
        print(f)
    broken = [r for r in records if r.get("exit_code") not in (0, 1)]
    if broken:
        print(
            f"experiments clutter: {len(broken)} of {len(records)} runs did not finish "
            f"(see {folder / 'runs.log'})",
            file=sys.stderr,
        )
    return 1 if broken else 0
