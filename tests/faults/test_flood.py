"""Bad input never ends a mission: at least 10,000 malformed and hostile payloads at 500/s or
more, on every key, from an outside client during a hybrid run (``protocol.fuzz``)."""

from __future__ import annotations

from pathlib import Path

from experiments.faults import flood

MAX_LOG_BYTES = 200_000  # rate-limited logging keeps the run's log this small


def test_a_flood_of_bad_input_during_a_hybrid_run_loses_nothing(tmp_path: Path) -> None:
    out = flood(tmp_path, count=10_000, rate=900.0, rtf=3.0)
    log, summary = out.pop("log"), out["summary"]
    print(f"\n{ {k: v for k, v in out.items() if k != 'summary'} }")
    stats = out["flood"]
    assert stats["sent"] >= 10_000 and stats["rate"] >= 500, stats
    assert stats["hostile"] > 0 and stats["malformed"] > 0
    assert out["during_run"], "the run ended before the flood did"
    assert out["died_during_flood"] == [] and not out["restarted_or_died"], log[-4000:]
    assert out["exit"] == 0 and summary["ok"], (summary, log[-4000:])
    assert summary["reached"] == summary["total"] > 0 and summary["failed"] is None
    # in truth too, within twice the referee's epsilon (see experiments.faults._lost)
    assert out["points_lost"] == 0 and out["truth_missed_2eps"] == 0, out["truth_missed"]
    assert out["log_bytes"] < MAX_LOG_BYTES, f"log grew to {out['log_bytes']} bytes"
