"""Codec: round trips, rejection of each class of bad input, and plain-msgpack readability."""

from __future__ import annotations

import dataclasses
import math

import msgpack
import numpy as np
import pytest

from protocol import errors
from protocol import messages as m

SAMPLES: list[m.Message] = [
    m.Clock(t=1.5),
    m.CmdVel(t=2.0, v=0.2, w=-0.1),
    m.Encoders(t=2.0, left=-12, right=9876),
    m.Sonar(t=3.0, angles=(1.57, 0.87), ranges=(0.5, 5.0), fov=0.26, range_min=0.1, range_max=5.0),
    m.Scan(
        t=3.0,
        angle_min=-1.5708,
        angle_increment=0.01745,
        range_min=0.02,
        range_max=8.0,
        ranges=tuple(float(i) / 10 for i in range(181)),
    ),
    m.Truth(t=4.0, x=1.0, y=-2.0, theta=0.3, collisions=2),
    m.Goal(t=5.0, place="kitchen"),
    m.Goal(t=5.0, x=1.0, y=2.5),
    m.Plan(t=6.0, plan_id=3, points=((0.0, 0.0), (1.5, 0.0)), speed=0.2),
    m.Plan(t=6.0, plan_id=4, points=((0.0, 0.0),)),
    m.Pose(t=7.0, x=1.0, y=2.0, theta=-3.0),
    m.PoseRequest(t=7.0),
    m.RadicStatus(t=8.0, plan_id=3, active=2, remaining=3, reached=1, skipped=0),
    m.RadicStatus(t=8.0, plan_id=3, active=None, remaining=0, reached=4, skipped=0),
    m.RadicEvent(t=9.0, plan_id=3, kind="skipped", index=2, reason="timeout after 30 s"),
    m.PlannerEvent(t=9.5, kind="failed", reason="goal (9, 9) is outside the map"),
    m.World(
        t=0.0,
        bounds=(-1.0, -1.0, 5.0, 5.0),
        polygons=(((0.0, 0.0), (1.0, 0.0), (1.0, 1.0)),),
        unknown=(((2.0, 2.0), (2.4, 2.0), (2.4, 2.4), (2.0, 2.4)),),
    ),
    m.Compass(t=10.0, theta=1.0),
    m.FieldStrength(t=11.0, strength=0.7, distance=0.4),
    m.Fault(t=12.0, component="radic", input="robot/r1/plan", failures=3, reason="boom"),
    m.Obstacles(t=13.0, points=((1.05, 2.25), (1.15, 2.25)), resolution=0.1),
    m.RadicEvent(t=14.0, plan_id=2, kind="moved", index=1, reason="within", x=1.0, y=0.5),
    m.RadicMemory(
        t=15.0,
        plan_id=2,
        active=((1.0, 0.5),),
        blocked=((2.0, 0.5), (3.0, 0.5)),
        floating=((2.0, 0.5),),
        repulsors=((0.2, 0.1, 0.8),),
    ),
    m.RadicVectors(t=16.0, reactive=(0.5, -0.1), goal=(2.9, 0.4), result=(3.4, 0.3), q=0.7),
    m.Steps(
        t=18.0,
        plan_id=1,
        steps=(
            m.Step(kind="goto", place="field-1", x=4.2, y=0.8),
            m.Step(kind="face", heading=1.57),
            m.Step(kind="seek"),
        ),
        append=True,
    ),
    m.Landmarks(
        t=17.0,
        landmarks=(m.Landmark(id="post-a", x=1.25, y=-0.5), m.Landmark(id="L1", x=3.0, y=0.75)),
        age=(0.0, 2.5),
    ),
]


def test_every_message_type_has_a_sample() -> None:
    assert {type(s).__name__ for s in SAMPLES} == set(m.MESSAGE_TYPES)


@pytest.mark.parametrize("msg", SAMPLES, ids=lambda s: type(s).__name__)
def test_round_trip(msg: m.Message) -> None:
    assert type(msg).decode(msg.encode()) == msg


@pytest.mark.parametrize("msg", SAMPLES, ids=lambda s: type(s).__name__)
def test_plain_msgpack_reads_what_encode_writes(msg: m.Message) -> None:
    plain = msgpack.unpackb(msg.encode())
    assert isinstance(plain, dict)
    assert plain == msg.to_dict()
    # and a foreign client's plain map decodes back to the same message
    assert type(msg).decode(msgpack.packb(plain)) == msg


def test_float32_bytes_decode_like_arrays() -> None:
    ranges = np.array([0.5, 1.25, 7.75], dtype="<f4")
    fields = dict(t=1.0, angle_min=-1.0, angle_increment=1.0, range_min=0.0, range_max=8.0)
    as_bytes = m.Scan.decode(msgpack.packb({**fields, "ranges": ranges.tobytes()}))
    as_list = m.Scan.decode(msgpack.packb({**fields, "ranges": ranges.tolist()}))
    assert as_bytes == as_list
    assert as_bytes.ranges == (0.5, 1.25, 7.75)


def test_unknown_fields_are_ignored() -> None:
    data = msgpack.packb({"t": 1.0, "v": 0.1, "w": 0.0, "extra": "from a newer sender"})
    assert m.CmdVel.decode(data) == m.CmdVel(t=1.0, v=0.1, w=0.0)


def test_optional_fields_may_be_absent() -> None:
    plan = m.Plan.decode(msgpack.packb({"t": 0, "plan_id": 1, "points": [[0, 0]]}))
    assert plan.frame == "map" and plan.speed is None


def test_numpy_values_are_accepted_on_construction() -> None:
    scan = m.Scan(
        t=np.float64(1.0),
        angle_min=-1.0,
        angle_increment=0.5,
        range_min=0.0,
        range_max=8.0,
        ranges=np.ones(5),
    )
    assert scan.ranges == (1.0,) * 5 and isinstance(scan.t, float)


def _raises(exc: type[errors.ProtocolError], data: bytes, cls: type[m.Message], field: str | None):
    with pytest.raises(exc) as info:
        cls.decode(data)
    text = str(info.value)
    assert text.startswith(cls.__name__)
    if field is not None:
        assert f"field '{field}" in text
        assert info.value.field == field  # type: ignore[attr-defined]
    assert isinstance(info.value, errors.ProtocolError)


def test_rejects_non_msgpack() -> None:
    _raises(errors.NotMsgpack, b"\xc1\xc1garbage", m.CmdVel, None)


def test_rejects_non_map() -> None:
    _raises(errors.NotMsgpack, msgpack.packb([1.0, 0.1, 0.0]), m.CmdVel, None)


def test_rejects_wrong_type() -> None:
    _raises(errors.WrongType, msgpack.packb({"t": 1.0, "v": "fast", "w": 0.0}), m.CmdVel, "v")
    _raises(
        errors.WrongType, msgpack.packb({"t": 1.0, "left": 1.5, "right": 2}), m.Encoders, "left"
    )
    _raises(errors.WrongType, msgpack.packb({"t": 1.0, "v": True, "w": 0.0}), m.CmdVel, "v")


def test_rejects_missing_field() -> None:
    _raises(errors.MissingField, msgpack.packb({"t": 1.0, "v": 0.1}), m.CmdVel, "w")


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_rejects_non_finite(bad: float) -> None:
    _raises(errors.NotFinite, msgpack.packb({"t": 1.0, "v": bad, "w": 0.0}), m.CmdVel, "v")
    plan = {"t": 1.0, "plan_id": 1, "points": [[0.0, 0.0], [bad, 1.0]]}
    _raises(errors.NotFinite, msgpack.packb(plan), m.Plan, "points")
    ranges = np.array([1.0, bad], dtype="<f4").tobytes()
    scan = dict(
        t=1.0, angle_min=0.0, angle_increment=1.0, range_min=0.0, range_max=8.0, ranges=ranges
    )
    _raises(errors.NotFinite, msgpack.packb(scan), m.Scan, "ranges")


def test_rejects_mismatched_arrays() -> None:
    sonar = dict(t=1.0, angles=[0.0, 1.0], ranges=[1.0], fov=0.2, range_min=0.1, range_max=5.0)
    _raises(errors.LengthMismatch, msgpack.packb(sonar), m.Sonar, "ranges")
    plan = {"t": 1.0, "plan_id": 1, "points": [[0.0, 0.0, 0.0]]}
    _raises(errors.LengthMismatch, msgpack.packb(plan), m.Plan, "points")


def test_rejects_oversize() -> None:
    data = m.Plan(t=0.0, plan_id=1, points=[(0.0, 0.0)] * 1000).encode()
    with pytest.raises(errors.PayloadTooLarge, match="Plan"):
        m.Plan.decode(data, max_size=1000)
    huge = b"\x00" * (m.MAX_PAYLOAD + 1)
    with pytest.raises(errors.PayloadTooLarge):
        m.CmdVel.decode(huge)


def test_rejects_bad_values() -> None:
    event = {"t": 1.0, "plan_id": 1, "kind": "exploded"}
    _raises(errors.BadValue, msgpack.packb(event), m.RadicEvent, "kind")
    plan = {"t": 1.0, "plan_id": 1, "points": [[0, 0]], "frame": "odom"}
    _raises(errors.BadValue, msgpack.packb(plan), m.Plan, "frame")


def test_negative_ranges_are_rejected_naming_the_element() -> None:
    scan = dict(
        t=1.0, angle_min=0.0, angle_increment=0.1, range_min=0.0, range_max=8.0, ranges=[1.0]
    )
    sonar = dict(t=1.0, angles=[0.0, 1.0], fov=0.2, range_min=0.0, range_max=5.0)
    for cls, fields in ((m.Scan, scan), (m.Sonar, sonar)):
        for ranges in ([1.0, -0.25], np.array([1.0, -0.25], dtype="<f4").tobytes()):
            with pytest.raises(errors.BadValue) as info:
                cls.decode(msgpack.packb({**fields, "ranges": ranges}))
            assert info.value.field == "ranges" and info.value.where == "ranges[1]"
            assert str(info.value).startswith(cls.__name__) and "-0.25 is below 0.0" in str(
                info.value
            )
        # a range of exactly 0 is a reading, not an error
        zero = cls.decode(msgpack.packb({**fields, "ranges": [0.0, 0.0]}))
        assert zero.ranges == (0.0, 0.0)
    with pytest.raises(errors.BadValue, match="Sonar: field 'ranges\\[0\\]'"):
        m.Sonar(t=0.0, angles=(0.0,), ranges=(-1.0,), fov=0.1, range_min=0.0, range_max=5.0)


@pytest.mark.parametrize("speed", [0, 0.0, -0.2])
def test_plan_speed_must_be_positive(speed: float) -> None:
    plan = {"t": 1.0, "plan_id": 1, "points": [[0.0, 0.0]], "speed": speed}
    _raises(errors.BadValue, msgpack.packb(plan), m.Plan, "speed")
    with pytest.raises(errors.BadValue, match="not above 0.0"):
        m.Plan(t=1.0, plan_id=1, points=((0.0, 0.0),), speed=speed)


def test_empty_plans_still_decode() -> None:
    # an empty plan cancels the current one (RADIC); the codec must let it through.
    plan = m.Plan.decode(msgpack.packb({"t": 1.0, "plan_id": 2, "points": [], "speed": 0.1}))
    assert plan.points == () and plan.speed == 0.1


def test_bounds_are_declared_on_numbers_and_number_arrays_only() -> None:
    with pytest.raises(TypeError, match="Bad.points"):

        @m.message
        class Bad(m.Message):
            points: tuple[m.Point, ...] = dataclasses.field(metadata={"min": 0.0})

    assert "Bad" not in m.MESSAGE_TYPES


def test_goal_needs_exactly_one_form() -> None:
    for payload in ({"t": 1.0}, {"t": 1.0, "place": "k", "x": 1.0, "y": 1.0}, {"t": 1.0, "x": 1.0}):
        with pytest.raises(errors.MissingField, match="Goal"):
            m.Goal.decode(msgpack.packb(payload))


def test_construction_validates_too() -> None:
    with pytest.raises(errors.NotFinite, match="CmdVel: field 'w'"):
        m.CmdVel(t=0.0, v=0.0, w=math.nan)


def test_rejects_implausible_sensor_messages() -> None:
    scan = dict(
        t=1.0, angle_min=0.0, angle_increment=0.1, range_min=0.1, range_max=8.0, ranges=[1.0]
    )
    _raises(errors.BadValue, msgpack.packb({**scan, "range_max": -1.0}), m.Scan, "range_max")
    _raises(errors.BadValue, msgpack.packb({**scan, "range_min": 9.0}), m.Scan, "range_max")
    _raises(errors.LengthMismatch, msgpack.packb({**scan, "ranges": []}), m.Scan, "ranges")
    sonar = dict(t=1.0, angles=[0.0], ranges=[1.0], fov=0.2, range_min=0.1, range_max=5.0)
    _raises(errors.BadValue, msgpack.packb({**sonar, "fov": -0.1}), m.Sonar, "fov")
    _raises(
        errors.LengthMismatch,
        msgpack.packb({**sonar, "angles": [], "ranges": []}),
        m.Sonar,
        "angles",
    )


def test_the_fast_path_accepts_exactly_what_the_reference_decoder_accepts():
    """msgspec's path may only ever accept, and must agree with the Python reference
    decoder on every payload: mutate every field of every sample into odd values."""
    import math
    import random

    import msgpack

    from protocol.errors import ProtocolError
    from protocol.messages import _decode_fast

    odd = [
        None,
        True,
        False,
        0,
        -1,
        7,
        2**63,
        -(2**63),
        1.5,
        -0.0,
        math.nan,
        math.inf,
        -math.inf,
        "x",
        "",
        b"\x00\x00\x80?",
        b"\x00\x00\xc0\x7f",
        [],
        [1, 2.5],
        [[1, 2]],
        [[1, "a"]],
        [math.nan],
        [1e308, 1e308],
        {"a": 1},
        [True],
        list(range(3)),
    ]
    rng = random.Random(4)
    checked = 0
    for sample in SAMPLES:
        cls = type(sample)
        base = sample.to_dict()
        payloads = [base]
        for name in base:
            for value in odd:
                payloads.append({**base, name: value})
            payloads.append({k: v for k, v in base.items() if k != name})
        for _ in range(40):
            d = dict(base)
            for name in rng.sample(sorted(base), k=min(2, len(base))):
                d[name] = rng.choice(odd)
            d[rng.choice(["extra", "zz"])] = rng.choice(odd)
            payloads.append(d)
        for d in payloads:
            data = msgpack.packb(d, use_bin_type=True)
            try:
                ref = cls._decode_checked(data)
            except ProtocolError as exc:
                ref = exc
            try:
                fast = _decode_fast(cls, cls.__fast__, data)
            except ProtocolError as exc:  # a constraint, after the types were accepted
                assert type(exc) is type(ref), (cls.__name__, d, exc, ref)
                continue
            if fast is None:
                continue
            checked += 1
            assert not isinstance(ref, Exception), (cls.__name__, d, ref)
            assert fast == ref, (cls.__name__, d)
    assert checked > 200
