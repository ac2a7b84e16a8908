"""Tables (Markdown, ours beside the paper's) and figures (PNG) from run records."""

from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path
from typing import Any

from experiments import paper
from experiments.metrics import COMMON_GOAL_M, median_and_range, time_to_region

Record = dict[str, Any]


def _cell(values: list[float], digits: int = 2) -> str:
    med, lo, hi = median_and_range(values)
    if math.isnan(med):
        return "n/a"
    if len(values) == 1 or lo == hi:
        return f"{med:.{digits}f}"
    return f"{med:.{digits}f} [{lo:.{digits}f}–{hi:.{digits}f}]"


def _group(records: list[Record]) -> dict[str, list[Record]]:
    groups: dict[str, list[Record]] = defaultdict(list)
    for r in records:
        groups[r["condition"]].append(r)
    return groups


def _stat(runs: list[Record], key: str) -> list[float]:
    return [float(r["summary"][key]) for r in runs if key in r["summary"]]


def _cpu(runs: list[Record], system: str) -> list[float]:
    comp = "baseline" if system == "baseline" else "radic"
    return [float(r["summary"].get("cpu_percent", {}).get(comp, math.nan)) for r in runs]


def _region_times(runs: list[Record]) -> list[float]:
    """Each run's :func:`experiments.metrics.time_to_region` to its plan's last point."""
    out = []
    for r in runs:
        pts = (r.get("plan") or {}).get("points") or []
        traj, t0 = r.get("trajectory") or [], r.get("t_motion")
        if pts and traj and isinstance(t0, int | float):
            goal = (float(pts[-1][0]), float(pts[-1][1]))
            out.append(time_to_region(traj, float(t0), goal, COMMON_GOAL_M))
    return [t for t in out if math.isfinite(t)]


def _cte(runs: list[Record]) -> str:
    return f"{_cell(_stat(runs, 'cte_rms_m'), 3)} / {_cell(_stat(runs, 'cte_max_m'), 3)}"


def _reached(runs: list[Record]) -> str:
    """Per run: points the navigator reported reached / total, and in brackets how many
    the ground truth passed in order within the navigator's own tolerance
    (``truth_epsilon_m``; the navigator judges by its own pose estimate, so the two can
    differ)."""
    parts = []
    for r in runs:
        s = r["summary"]
        truth = s.get("truth_reached")
        parts.append(
            f"{s.get('reached', 0)}/{s.get('total', 0)}"
            + (f" ({truth})" if truth is not None else "")
        )
    return ", ".join(parts)


def _ok(runs: list[Record]) -> str:
    return f"{sum(bool(r['summary'].get('ok')) for r in runs)}/{len(runs)}"


def table2_markdown(records: list[Record]) -> str:
    """Our Table 2 beside the paper's: distance, time, CPU, points, cross-track and end error.

    The paper's Table 2 gives distance and time only; its CPU figures are in Tables 3 and 4.
    """
    lines = [
        "| floating points | trajectory | speed (m/s) | dist (m) | paper dist | time (s) "
        "| paper time | %CPU (RADIC) | reached (truth) | skipped | RMS / max cross-track (m) "
        "| end error (m) | contacts | ok |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for runs in _group([r for r in records if r["table"] == "table2"]).values():
        r0 = runs[0]
        pd, pt = paper.TABLE2.get(
            (r0["scenario"], r0["speed"], r0["floating_points"]), (math.nan, math.nan)
        )
        lines.append(
            f"| {'with' if r0['floating_points'] else 'without'} | {r0['scenario']} "
            f"| {r0['speed']:.2f} | {_cell(_stat(runs, 'distance_m'))} | {pd} "
            f"| {_cell(_stat(runs, 'sim_time_s'), 1)} | {pt} "
            f"| {_cell(_cpu(runs, r0['system']), 1)} "
            f"| {_reached(runs)} | {_cell(_stat(runs, 'skipped'), 0)} | {_cte(runs)} "
            f"| {_cell(_stat(runs, 'end_error_m'), 3)} | {_cell(_stat(runs, 'contacts'), 0)} "
            f"| {_ok(runs)} |"
        )
    return "\n".join(lines)


def comparison_markdown(records: list[Record], table: str) -> str:
    """Our Table 3 or 4 beside the paper's: distance, time and CPU (with the paper's), the time
    to first come within :data:`~experiments.metrics.COMMON_GOAL_M` of the last plan point
    (in truth, from the first motion: one tolerance for both navigators, where the time runs
    until each stops at its own), then cross-track, end-point and localization error,
    contacts and plan points, for RADIC and the baseline."""
    source = paper.TABLE3 if table == "table3" else paper.TABLE4
    lines = [
        "| run | speed (m/s) | system | dist (m) | paper | time (s) | paper "
        f"| time to {COMMON_GOAL_M:g} m (s) | %CPU | paper "
        "| RMS / max cross-track (m) | end error (m) | loc. error (m) | contacts | reached (truth) "
        "| skipped | ok |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for runs in _group([r for r in records if r["table"] == table]).values():
        r0 = runs[0]
        key = (
            (r0["scenario"], r0["system"])
            if table == "table3"
            else (r0["scenario"], r0["speed"], r0["system"])
        )
        pd, pt, pc = source.get(key, (math.nan, math.nan, math.nan))
        name = "RADIC (hybrid)" if r0["system"] == "radic" else "CARMEN-style baseline"
        lines.append(
            f"| {r0['scenario']} | {r0['speed']:.2f} | {name} "
            f"| {_cell(_stat(runs, 'distance_m'))} | {pd} "
            f"| {_cell(_stat(runs, 'sim_time_s'), 1)} | {pt} | {_cell(_region_times(runs), 1)} "
            f"| {_cell(_cpu(runs, r0['system']), 1)} | {pc} "
            f"| {_cte(runs)} | {_cell(_stat(runs, 'end_error_m'), 3)} "
            f"| {_cell(_stat(runs, 'loc_error_m'), 3)} | {_cell(_stat(runs, 'contacts'), 0)} "
            f"| {_reached(runs)} | {_cell(_stat(runs, 'skipped'), 0)} | {_ok(runs)} |"
        )
    return "\n".join(lines)


def _axes_path(ax: Any, record: Record, **kw: Any) -> None:
    traj = record.get("trajectory") or []
    if traj:
        ax.plot([p[1] for p in traj], [p[2] for p in traj], **kw)


def _ideal(ax: Any, record: Record, start: tuple[float, float] | None = None) -> None:
    pts = (record.get("plan") or {}).get("points") or []
    traj = record.get("trajectory") or []
    if start is None and traj:
        start = (traj[0][1], traj[0][2])
    if pts and start is not None:
        line = [start, *pts]
        ax.plot([p[0] for p in line], [p[1] for p in line], "k-", lw=1.0, label="ideal path")
        ax.plot([p[0] for p in pts], [p[1] for p in pts], "ks", ms=4, label="plan points")


def _floating(ax: Any, record: Record) -> None:
    from radic.floating import floating_sequence
    from radic.navigation import NavConfig

    pts = (record.get("plan") or {}).get("points") or []
    traj = record.get("trajectory") or []
    if not pts or not traj:
        return
    # the same expansion RADIC applies (type 2 points are placed at run time, so not drawn)
    seq = floating_sequence(
        [tuple(p) for p in pts],
        speed=record["speed"],
        c=NavConfig().floating_c,
        floating=True,
        start=(traj[0][1], traj[0][2]),
    )
    fl = [(p.x, p.y) for p in seq if p.kind in ("incoming", "outgoing")]
    if fl:
        ax.plot(
            [p[0] for p in fl],
            [p[1] for p in fl],
            "o",
            mfc="none",
            mec="tab:purple",
            ms=5,
            label="floating points",
        )


def _legend(ax: Any) -> None:
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7, loc="best")


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def figure4(records: list[Record], path: Path) -> None:
    """Fig. 4: trajectories without (top) and with (bottom) floating points, both speeds."""
    plt = _plt()
    shapes = ["s-shape", "square", "triangle"]
    fig, axes = plt.subplots(2, 3, figsize=(13, 8))
    colours = {0.05: "tab:blue", 0.20: "tab:red"}
    for row, fp in enumerate((False, True)):
        for col, shape in enumerate(shapes):
            ax = axes[row][col]
            runs = [
                r
                for r in records
                if r["table"] == "table2" and r["scenario"] == shape and r["floating_points"] == fp
            ]
            for speed in (0.05, 0.20):
                for i, r in enumerate(x for x in runs if x["speed"] == speed):
                    _axes_path(
                        ax,
                        r,
                        color=colours[speed],
                        lw=1.0,
                        alpha=0.8,
                        label=f"{speed * 100:.0f} cm/s" if i == 0 else None,
                    )
            if runs:
                _ideal(ax, runs[0])
                if fp:
                    _floating(ax, runs[0])
            ax.set_title(f"{shape}, {'with' if fp else 'without'} floating points")
            ax.set_aspect("equal")
            ax.grid(alpha=0.3)
            ax.set_xlabel("x (m)")
            ax.set_ylabel("y (m)")
    for ax in axes.flat:
        _legend(ax)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _cpu_axes(ax: Any, record: Record, comp: str, **kw: Any) -> None:
    from experiments.metrics import cpu_series

    samples = (record.get("cpu") or {}).get(comp) or []
    series = cpu_series([tuple(s) for s in samples])
    if series:
        t0 = record.get("t_ready") or 0.0
        ax.plot([t - t0 for t, _ in series], [c for _, c in series], **kw)


def comparison_figure(records: list[Record], table: str, path: Path, title: str) -> None:
    """Fig. 5 / Fig. 6: trajectories (left) and %CPU over sim time (right), RADIC vs baseline."""
    plt = _plt()
    runs = [r for r in records if r["table"] == table]
    keys = sorted({(r["scenario"], r["speed"]) for r in runs})
    if not keys:
        return
    fig, axes = plt.subplots(len(keys), 2, figsize=(12, 3.6 * len(keys)), squeeze=False)
    colours = {"radic": "tab:blue", "baseline": "tab:orange"}
    names = {"radic": "RADIC", "baseline": "CARMEN-style"}
    for row, (scenario, speed) in enumerate(keys):
        ax, cax = axes[row]
        cell = [r for r in runs if r["scenario"] == scenario and r["speed"] == speed]
        for system in ("radic", "baseline"):
            for i, r in enumerate(x for x in cell if x["system"] == system):
                lab = names[system] if i == 0 else None
                _axes_path(ax, r, color=colours[system], lw=1.0, alpha=0.8, label=lab)
                _cpu_axes(
                    cax,
                    r,
                    "radic" if system == "radic" else "baseline",
                    color=colours[system],
                    lw=1.0,
                    alpha=0.8,
                    label=lab,
                )
        if cell:
            _ideal(ax, cell[0])
            _obstacles(ax, scenario)
        ax.set_title(f"{scenario} at {speed * 100:.0f} cm/s")
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
        _legend(ax)
        cax.set_title("%CPU (CPU s per sim s x 100)")
        cax.set_xlabel("sim time (s)")
        cax.grid(alpha=0.3)
        _legend(cax)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _obstacles(ax: Any, scenario: str) -> None:
    from matplotlib.patches import Polygon as Patch

    from sim.scenario import load_scenario

    try:
        world = load_scenario(scenario).world
    except ValueError:
        return
    for ob in world.obstacles:
        ax.add_patch(
            Patch(ob.polygon, closed=True, fc="0.6" if ob.known else "tab:red", alpha=0.5, ec="k")
        )
