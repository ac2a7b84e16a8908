"""The sequencer's bookkeeping (pure): which steps went out under which steps id, and
what RADIC reported about them.

:class:`Follower` numbers the steps messages it makes (:meth:`Follower.send`) and reads
RADIC's events (:meth:`Follower.on_event`), returning the progress lines to print: each
step reached, skipped or stalled with the sim time of the event, and each message's end.
Events about other ids (another sender's) are ignored. Every accepted message ends in
exactly one terminal event (done, superseded, cancelled; rejected when refused), so the
sequencer is finished once each of its messages has had one (:attr:`Follower.finished`);
it failed if any step was skipped or any message did not end ``done``
(:attr:`Follower.failures`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

from components.sequencer.script import Line
from protocol.messages import RadicEvent, Step, Steps

__all__ = ["Follower"]

TERMINAL = ("done", "superseded", "cancelled", "rejected")


@dataclass
class _Sent:
    """One steps message sent: its lines, which steps ended how, and its terminal kind."""

    lines: tuple[Line, ...]
    reached: set[int] = field(default_factory=set)
    skipped: set[int] = field(default_factory=set)
    ended: str | None = None


class Follower:
    """Steps sent and RADIC's reports on them (see the module docstring)."""

    def __init__(self, *, first_id: int = 1) -> None:
        """``first_id``: the steps id of the first message."""
        self.sent: dict[int, _Sent] = {}
        self._next = first_id
        self.failures: list[str] = []
        """Why the sequence did not fully succeed (skipped steps, messages not done)."""

    def send(self, lines: Sequence[Line], *, t: float, append: bool, more: bool = False) -> Steps:
        """The steps message for ``lines`` (stamped t [s of sim time]), under a new id;
        ``more``: further messages follow (see :class:`protocol.messages.Steps`)."""
        plan_id = self._next
        self._next += 1
        self.sent[plan_id] = _Sent(tuple(lines))
        steps = tuple(Step(**ln.entry) for ln in lines)
        return Steps(t=t, plan_id=plan_id, steps=steps, append=append, more=more)

    @property
    def finished(self) -> bool:
        """Whether every message sent has had its terminal event (none sent: False)."""
        return bool(self.sent) and all(s.ended is not None for s in self.sent.values())

    @property
    def steps_total(self) -> int:
        """Steps sent in all."""
        return sum(len(s.lines) for s in self.sent.values())

    @property
    def steps_reached(self) -> int:
        """Steps RADIC reported reached."""
        return sum(len(s.reached) for s in self.sent.values())

    def on_event(self, ev: RadicEvent) -> list[str]:
        """What RADIC's event says about our steps, as lines to print (none for others')."""
        sent = self.sent.get(ev.plan_id)
        if sent is None:
            return []
        head = f"t={ev.t:8.2f} s  steps {ev.plan_id}"
        if ev.kind in ("reached", "skipped", "stalled", "moved") and ev.index is not None:
            if not 0 <= ev.index < len(sent.lines):
                return [f"{head}: {ev.kind} step {ev.index}, which it does not have"]
            ln = sent.lines[ev.index]
            where = f"step {ev.index + 1}/{len(sent.lines)} ({ln.source}:{ln.line} {ln.text})"
            if ev.kind in ("reached", "moved"):
                sent.reached.add(ev.index)
            elif ev.kind == "skipped":
                sent.skipped.add(ev.index)
                self.failures.append(f"{where} skipped: {ev.reason}")
            at = f" at ({ev.x:.2f}, {ev.y:.2f})" if ev.x is not None and ev.y is not None else ""
            return [f"{head} {where}: {ev.kind}{at} ({ev.reason})"]
        if ev.kind in TERMINAL and sent.ended is None:
            sent.ended = ev.kind
            if ev.kind == "done":
                n = len(sent.lines)
                return [
                    f"{head}: done, {len(sent.reached)} of {n} steps reached"
                    + (f", {len(sent.skipped)} skipped" if sent.skipped else "")
                ]
            self.failures.append(f"steps {ev.plan_id} {ev.kind}: {ev.reason}")
            return [f"{head}: {ev.kind} ({ev.reason})"]
        return []
