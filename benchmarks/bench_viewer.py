"""The viewer's and the recorder's CPU at real time, RADIC's beside them, and MCAP bytes.

Runs ``run_all.py --mode radic-only --scenario square`` (``--mode hybrid``: the office) at
``--rtf`` (default 1) for ``--sim-seconds`` of sim time, in these variants, taking turns
round by round so that drift in the machine's speed hits them all alike:

* ``base``: the mode alone (RADIC's own CPU, the reference);
* ``picture``: the mode alone without ``--json``, so that the launcher draws the run's
  picture and for it asks RADIC's pose twice per sim second, as it does with ``--record``
  (the share of RADIC's CPU in ``record`` that is the launcher's, not the recorder's);
* ``view``: with ``--view`` (the Foxglove WebSocket server) and no client;
* ``view+client``: with ``--view`` and a ``websockets`` client speaking the Foxglove
  protocol that subscribes to every channel the viewer advertises, and counts what it gets;
* ``record``: with ``--record run.mcap`` (the recorder, serving nothing);
* ``floor``: with ``benchmarks/floor_recorder.py`` instead: plain zenoh-python subscribers
  on the same key expressions as the recorder, each payload written raw with the ``mcap``
  package's writer; the least a Python recorder of this bus does.

CPU is the launcher's ``cpu_percent``: a process's CPU seconds per simulated second x 100,
as a % of one core (so at rtf 1, % of a core in wall time too). The table gives, per
variant, the median over the rounds with the range, of the viewer's (or floor recorder's)
CPU, RADIC's, the simulator's and the reactive layer's; MCAP bytes per sim minute (the
recorder's and the floor's file); what the client received per sim second; and the worst
round's share of ``sim/clock`` (50 Hz) and ``encoders`` (10 Hz) ticks missing from the
file (read from the payloads' stamps). Issue 15's
target: the viewer and the recorder each <= 3 % of a core, RADIC's CPU unchanged when
they run. Each launch hosts its router on a free port.

    .venv/bin/python benchmarks/bench_viewer.py [--sim-seconds 20] [--rounds 2] [--rtf 1]
        [--mode radic-only|hybrid] [--variants base,view,record,...]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from components.viewer.recorder import record_patterns  # noqa: E402
from protocol.schema import read_stamp  # noqa: E402

VARIANTS = ("base", "picture", "view", "view+client", "record", "floor")
SCENARIO = {"radic-only": "square", "hybrid": "office"}
TARGET_CPU = 3.0
"""[% of a core] issue 15's target for the viewer and for the recorder."""


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on right now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Client:
    """A Foxglove WebSocket client on its own thread: subscribes to every advertised
    channel, counts message frames and bytes per topic until the server goes away."""

    def __init__(self, port: int) -> None:
        self.port = port
        self.messages: dict[str, int] = {}
        self.bytes = 0
        self.error: str | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=lambda: asyncio.run(self._run()), daemon=True)
        self._thread.start()

    async def _run(self) -> None:
        import websockets
        from websockets.typing import Subprotocol

        deadline = time.monotonic() + 60.0
        while True:  # the server is up once run_all says alive; retry briefly anyway
            try:
                ws = await websockets.connect(
                    f"ws://127.0.0.1:{self.port}",
                    subprotocols=[Subprotocol("foxglove.sdk.v1")],
                    max_size=None,
                )
                break
            except OSError as exc:
                if time.monotonic() > deadline:
                    self.error = f"cannot connect: {exc}"
                    return
                await asyncio.sleep(0.1)
        topics: dict[int, str] = {}
        try:
            async with ws:
                while not self._stop.is_set():
                    try:
                        frame = await asyncio.wait_for(ws.recv(), 0.5)
                    except TimeoutError:
                        continue
                    if isinstance(frame, str):
                        op = json.loads(frame)
                        if op.get("op") == "advertise":
                            subs = []
                            for ch in op["channels"]:
                                sub_id = len(topics) + 1
                                topics[sub_id] = ch["topic"]
                                subs.append({"id": sub_id, "channelId": ch["id"]})
                            await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                    elif frame[0] == 1:
                        topic = topics.get(int.from_bytes(frame[1:5], "little"), "?")
                        self.messages[topic] = self.messages.get(topic, 0) + 1
                        self.bytes += len(frame)
        except websockets.ConnectionClosed:
            pass

    def stop(self) -> None:
        """End the client and wait for its thread."""
        self._stop.set()
        self._thread.join(5.0)


def _wait_alive(err: Path, proc: subprocess.Popen[str], timeout: float = 120.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.poll() is None:
        if "[run_all] alive:" in err.read_text(errors="replace"):
            return
        time.sleep(0.05)
    raise SystemExit(f"run never became alive:\n{err.read_text(errors='replace')[-3000:]}")


def _floor_launch(tmp: Path, mode: str, out: Path, robot: str) -> Path:
    text = (ROOT / "launch" / f"{mode}.toml").read_text()
    patterns = ",".join(record_patterns(robot))
    text += f"""
[[component]]
name = "floor-recorder"
command = ["{{python}}", "{ROOT / "benchmarks" / "floor_recorder.py"}", "--out", "{out}",
           "--keys", "{patterns}", "{{bus}}"]
start_first = true
optional = true
"""
    path = tmp / f"{mode}-floor.toml"
    path.write_text(text)
    return path


def run(variant: str, a: argparse.Namespace, tmp: Path) -> dict[str, Any]:
    """One launch of ``variant``; its summary plus ``mcap_bytes`` and the client's counts."""
    mcap = tmp / f"{variant}.mcap"
    mcap.unlink(missing_ok=True)
    view_port = free_port()
    cmd = [sys.executable, "run_all.py"]
    if variant == "floor":
        cmd += ["--launch", str(_floor_launch(tmp, a.mode, mcap, "r1"))]
    else:
        cmd += ["--mode", a.mode]
    cmd += ["--scenario", SCENARIO[a.mode], "--rtf", f"{a.rtf:g}"]
    cmd += ["--time-limit", f"{a.sim_seconds:g}", "--port", str(free_port())]
    if variant != "picture":
        cmd.append("--json")
    if variant.startswith("view"):
        cmd += ["--view", "--view-port", str(view_port)]
    if variant == "record":
        cmd += ["--record", str(mcap)]
    err = tmp / f"{variant}.err"
    with err.open("w") as fh:
        env = {**os.environ, "RADIC_RUNS_DIR": str(tmp / "runs")}  # run folders go too
        proc = subprocess.Popen(
            cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=fh, text=True, env=env
        )
    client = None
    try:
        if variant == "view+client":
            _wait_alive(err, proc)
            client = Client(view_port)
        stdout, _ = proc.communicate(timeout=a.sim_seconds / a.rtf + 300)
    finally:
        if proc.poll() is None:
            proc.kill()
        if client is not None:
            client.stop()
    lines = [ln for ln in stdout.splitlines() if ln.startswith("{")]
    if variant == "picture":  # no --json: the summary is the launcher's last console line
        marker = "[run_all] summary: "
        text = err.read_text(errors="replace").splitlines()
        lines = [ln.split(marker, 1)[1] for ln in text if marker in ln]
    if not lines:
        raise SystemExit(f"{variant}: run failed:\n{err.read_text(errors='replace')[-3000:]}")
    out: dict[str, Any] = json.loads(lines[-1])
    out["mcap_bytes"] = mcap.stat().st_size if mcap.exists() else None
    out["lost"] = _lost(mcap) if mcap.exists() else None
    if client is not None:
        out["client"] = {"messages": dict(client.messages), "bytes": client.bytes}
        if client.error:
            print(f"view+client: {client.error}", file=sys.stderr)
    return out


def _lost(path: Path) -> dict[str, float]:
    """Per periodic raw stream of the recording (``sim/clock`` 50 Hz, ``robot/r1/encoders``
    10 Hz), the fraction of its sim-time ticks missing between its first and last message."""
    from mcap.reader import make_reader

    rates = {"sim/clock": 50.0, "robot/r1/encoders": 10.0}
    stamps: dict[str, list[float]] = {k: [] for k in rates}
    with path.open("rb") as fh:
        for _, channel, message in make_reader(fh).iter_messages(topics=list(rates)):
            t = read_stamp(message.data)
            if t is not None:
                stamps[channel.topic].append(t)
    out = {}
    for key, rate in rates.items():
        ts = stamps[key]
        if len(ts) >= 2:
            expected = round((max(ts) - min(ts)) * rate) + 1
            out[key] = max(0.0, 1.0 - len(set(ts)) / expected)
    return out


def _cell(values: list[float]) -> str:
    if not values:
        return f"{'-':>16}"
    return f"{statistics.median(values):6.2f} ({min(values):.2f}-{max(values):.2f})"


def main() -> None:
    """Run the rounds and print the table."""
    ap = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0],
        epilog="Variants: " + ", ".join(VARIANTS) + " (see the module docstring). Each launch "
        "takes sim-seconds / rtf plus a few seconds of start-up.",
    )
    ap.add_argument("--sim-seconds", type=float, default=20.0, help="sim time per run [s]")
    ap.add_argument("--rounds", type=int, default=2, help="runs of each variant (default 2)")
    ap.add_argument("--rtf", type=float, default=1.0, help="real-time factor (default 1)")
    ap.add_argument("--mode", choices=sorted(SCENARIO), default="radic-only")
    ap.add_argument(
        "--variants", default=",".join(VARIANTS), help="comma-separated subset of the variants"
    )
    a = ap.parse_args()
    variants = [v.strip() for v in a.variants.split(",") if v.strip()]
    bad = [v for v in variants if v not in VARIANTS]
    if bad or a.rounds < 1 or not a.rtf > 0 or not a.sim_seconds > 0:
        ap.error(f"unknown variants {bad}" if bad else "need rounds >= 1, rtf > 0, sim-seconds > 0")
    rows: dict[str, list[dict[str, Any]]] = {v: [] for v in variants}
    with tempfile.TemporaryDirectory(prefix="bench_viewer.") as tmpdir:
        tmp = Path(tmpdir)
        for r in range(a.rounds):
            for v in variants:
                rows[v].append(run(v, a, tmp))
                s = rows[v][-1]
                print(f"round {r + 1} {v}: {s['cpu_percent']}", file=sys.stderr, flush=True)
    print(
        f"{a.mode} ({SCENARIO[a.mode]}), rtf {a.rtf:g}, {a.sim_seconds:g} s of sim time, "
        f"{a.rounds} rounds; CPU in % of one core, median (range)"
    )
    print(
        f"{'variant':<12} {'viewer/recorder':>20} {'radic':>20} {'sim':>20} {'reactive':>20}"
        f" {'MCAP MB/sim min':>16} {'client msg/s':>13} {'lost clock/enc %':>17}"
    )
    med: dict[str, float] = {}
    for v, rs in rows.items():

        def cpu(name: str, rs: list[dict[str, Any]] = rs) -> list[float]:
            return [r["cpu_percent"][name] for r in rs if name in r["cpu_percent"]]

        rec = cpu("floor-recorder") if v == "floor" else cpu("viewer")
        if rec:
            med[v] = statistics.median(rec)
        med[f"radic/{v}"] = statistics.median(cpu("radic"))
        mb = [
            r["mcap_bytes"] / r["sim_time_s"] * 60 / 1e6
            for r in rs
            if r.get("mcap_bytes") and r["sim_time_s"] > 0
        ]
        client = [
            sum(r["client"]["messages"].values()) / r["sim_time_s"]
            for r in rs
            if "client" in r and r["sim_time_s"] > 0
        ]
        lost = [r["lost"] for r in rs if r.get("lost")]
        loss = (
            "/".join(
                f"{100 * max(x.get(k, 0.0) for x in lost):.2f}"
                for k in ("sim/clock", "robot/r1/encoders")
            )
            if lost
            else "-"
        )
        print(
            f"{v:<12} {_cell(rec):>20} {_cell(cpu('radic')):>20} {_cell(cpu('sim')):>20}"
            f" {_cell(cpu('reactive')):>20}"
            f" {(f'{statistics.median(mb):.2f}' if mb else '-'):>16}"
            f" {(f'{statistics.median(client):.1f}' if client else '-'):>13} {loss:>17}"
        )
    for v in ("view", "view+client", "record"):
        if v in med:
            verdict = "met" if med[v] <= TARGET_CPU else "not met"
            print(f"{v}: {med[v]:.2f} % of a core (target <= {TARGET_CPU:g} %: {verdict})")
    if "radic/base" in med:
        for v in variants:
            if v != "base":
                d = med[f"radic/{v}"] - med["radic/base"]
                print(f"RADIC with {v}: {d:+.2f} % of a core against base (medians)")
    client_rows = [r for r in rows.get("view+client", []) if "client" in r]
    if client_rows:
        last = client_rows[-1]
        per = ", ".join(
            f"{t} {n / last['sim_time_s']:.1f}/s"
            for t, n in sorted(last["client"]["messages"].items())
        )
        print(f"client received (last round): {per}")


if __name__ == "__main__":
    main()
