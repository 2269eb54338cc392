"""Codec: round trips, golden files, and rejection of everything malformed."""

import contextlib
import math
from dataclasses import fields, replace
from pathlib import Path

import msgpack
import numpy as np
import pytest
from _messages import samples
from hypothesis import given, settings
from hypothesis import strategies as st

from cloverleaf.protocol.codec import ProtocolError, decode, encode
from cloverleaf.protocol.keys import Keys
from cloverleaf.protocol.messages import PlanMsg
from cloverleaf.protocol.transport import MemoryBus, MemoryTransport, key_matches

GOLDEN = Path(__file__).parent / "golden"
SAMPLES = samples()


def same(a, b):
    assert type(a) is type(b)
    for f in fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray):
            np.testing.assert_array_equal(x, y)
        else:
            assert x == y, f.name


@pytest.mark.parametrize("name", sorted(SAMPLES))
def test_round_trip(name):
    msg = SAMPLES[name]
    same(decode(encode(msg)), msg)


@pytest.mark.parametrize("path", sorted(GOLDEN.glob("v*_*.bin")), ids=lambda p: p.name)
def test_golden_files_still_decode(path):
    name = path.stem.split("_", 1)[1]
    same(decode(path.read_bytes()), SAMPLES[name])


def test_a_plan_carries_the_estimates_it_was_made_on():
    msg = replace(SAMPLES["plan"], estimates=(("tgt1", (10.0, -5.0, 1.5, 0.0)), ("tgt2", (0.0, 0.0, 0.0, 0.0))))
    same(decode(encode(msg)), msg)
    raw = msgpack.unpackb(encode(msg))
    for bad in ([["tgt1", [1.0, 2.0]]], [["bad key", [0.0, 0.0, 0.0, 0.0]]], "tgt1", [["tgt1", [float("nan")] * 4]]):
        with pytest.raises(ProtocolError, match="estimates"):
            decode(msgpack.packb({**raw, "estimates": bad}))


def test_a_plan_carries_the_covariances_of_its_estimates():
    msg = replace(SAMPLES["plan"], estimates=(("tgt1", (10.0, -5.0, 1.5, 0.0)),),
                  estimate_cov=(("tgt1", (400.0, -30.0, 225.0)),))
    same(decode(encode(msg)), msg)
    raw = msgpack.unpackb(encode(msg))
    del raw["estimate_cov"]  # an agent from before the field: still a plan, with none
    assert decode(msgpack.packb(raw)).estimate_cov == ()
    for bad in ([["tgt1", [1.0, 2.0]]], [["bad key", [1.0, 0.0, 1.0]]], "tgt1", [["tgt1", [float("inf")] * 3]],
                [["tgt1", [1.0, 0.0, 1.0]]] * 65):
        with pytest.raises(ProtocolError, match="estimate_cov"):
            decode(msgpack.packb({**raw, "estimate_cov": bad}))


def test_a_tick_says_how_many_fixes_came_before_it():
    msg = replace(SAMPLES["tick"], fixes=12)
    same(decode(encode(msg)), msg)
    raw = msgpack.unpackb(encode(msg))
    del raw["fixes"]  # a simulator from before the field (the golden file too): nothing to wait for
    assert decode(msgpack.packb(raw)).fixes == 0
    for bad in (-1, 1.5, "12", True, 1 << 62):
        with pytest.raises(ProtocolError, match="fixes"):
            decode(msgpack.packb({**raw, "fixes": bad}))


def test_golden_files_cover_every_type():
    assert {p.stem.split("_", 1)[1] for p in GOLDEN.glob("v1_*.bin")} == set(SAMPLES)


def test_plan_survives_as_a_plan():
    plan = SAMPLES["plan"].to_plan()
    back = decode(encode(PlanMsg.from_plan(plan, sender="uav1", seq=1, cycle=0, round=0)))
    x1, _ = plan.sample(17.3)
    x2, _ = back.to_plan().sample(17.3)
    np.testing.assert_allclose(x1, x2)


@pytest.mark.parametrize("name", sorted(SAMPLES))
def test_every_truncation_is_rejected(name):
    data = encode(SAMPLES[name])
    for n in range(len(data)):
        with pytest.raises(ProtocolError):
            decode(data[:n])


def raw(name, **changes):
    body = msgpack.unpackb(encode(SAMPLES[name]))
    body.update(changes)
    return msgpack.packb(body)


@pytest.mark.parametrize(
    "data, words",
    [
        (raw("tick", v=2), "unsupported protocol version"),
        (raw("tick", v=True), "unsupported protocol version"),
        (raw("tick", type="launch_missiles"), "unknown message type"),
        (raw("tick", cycle="7"), "must be an integer"),
        (raw("tick", cycle=-1), "out of range"),
        (raw("tick", extra=1), "unknown field"),
        (raw("state", state=[1.0, 2.0, 3.0]), "shape"),
        (raw("state", state=[1.0, float("nan"), 3.0, 4.0]), "NaN or infinity"),
        (raw("state", t_s=float("inf")), "not finite"),
        (raw("state", vehicle="../uav1"), "identifier"),
        (raw("plan", states=[[0.0] * 4] * 10), "disagree"),
        (raw("plan", t_nodes_s=list(range(11))[::-1]), "increase"),
        (raw("plan", alt_m=-1.0), "positive"),
        (raw("plan", fallback=1), "boolean"),
        (raw("status", state="dancing"), "status state"),
        (msgpack.packb([1, 2, 3]), "must be a map"),
        (b"\xc1", "not a msgpack message"),
    ],
)
def test_specific_errors(data, words):
    with pytest.raises(ProtocolError, match=words):
        decode(data)


def test_missing_field_is_named():
    body = msgpack.unpackb(encode(SAMPLES["tick"]))
    del body["cycle"]
    with pytest.raises(ProtocolError, match=r"missing field.*cycle"):
        decode(msgpack.packb(body))


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=600))
def test_random_bytes_raise_only_protocol_errors(data):
    with contextlib.suppress(ProtocolError):
        decode(data)


@settings(max_examples=300, deadline=None)
@given(st.sampled_from(sorted(SAMPLES)), st.integers(0, 10_000), st.integers(0, 255))
def test_single_byte_mutations_raise_only_protocol_errors(name, pos, value):
    data = bytearray(encode(SAMPLES[name]))
    data[pos % len(data)] = value
    try:
        msg = decode(bytes(data))
    except ProtocolError:
        return
    # a mutation that still decodes must still be a valid message of a known type
    assert type(msg).__name__.endswith("Msg")
    for f in fields(msg):
        v = getattr(msg, f.name)
        if isinstance(v, float):
            assert math.isfinite(v)


def test_keys_are_prefixed_by_mission():
    a, b = Keys("alpha"), Keys("bravo")
    assert a.plan("uav1") == "cloverleaf/alpha/plan/uav1"
    assert not key_matches(b.plan(), a.plan("uav1"))
    assert key_matches(a.plan(), a.plan("uav1"))
    assert key_matches("cloverleaf/**", a.tick())
    with pytest.raises(ValueError):
        Keys("bad/name")


def test_memory_transport_delivers_by_key():
    bus = MemoryBus()
    a, b = MemoryTransport(bus), MemoryTransport(bus)
    got = []
    b.subscribe(Keys("m").plan(), lambda k, p: got.append((k, p)))
    a.publish(Keys("m").plan("uav1"), b"x")
    a.publish(Keys("m").tick(), b"y")
    assert got == [("cloverleaf/m/plan/uav1", b"x")]


def test_plan_msg_size_is_small():
    assert len(encode(SAMPLES["plan"])) < 1200
    assert replace(SAMPLES["plan"], fallback=True).fallback


def test_status_carries_safe_loiters_and_old_statuses_still_decode():
    from dataclasses import replace

    msg = replace(SAMPLES["status"], safe_loiters=3)
    assert decode(encode(msg)).safe_loiters == 3
    old = msgpack.unpackb(encode(SAMPLES["status"]))
    old.pop("safe_loiters")  # a version-1 status from before the field
    assert decode(msgpack.packb(old)).safe_loiters == 0


def test_a_zenoh_config_file_is_respected_and_the_command_line_overrides_it(tmp_path):
    from cloverleaf.protocol.zenoh_transport import ZenohSettings, build_config

    f = tmp_path / "z.json5"
    f.write_text('{mode: "peer", scouting: {multicast: {enabled: true}}, transport: {link: {tx: {lease: 5000}}}}')
    cfg = build_config(ZenohSettings(mode="client", config_file=str(f), lease_ms=1000, mode_given=False))
    assert cfg.get_json("mode") == '"peer"' and cfg.get_json("scouting/multicast/enabled") == "true"
    assert cfg.get_json("transport/link/tx/lease") == "5000"
    explicit = build_config(ZenohSettings(mode="client", config_file=str(f), lease_ms=1000, mode_given=True))
    assert explicit.get_json("mode") == '"client"'
    bare = tmp_path / "bare.json5"
    bare.write_text("{}")
    cfg = build_config(ZenohSettings(mode="client", config_file=str(bare), lease_ms=1000, mode_given=False))
    assert cfg.get_json("mode") == '"client"' and cfg.get_json("scouting/multicast/enabled") == "false"
    assert cfg.get_json("transport/link/tx/lease") == "1000"  # cloverleaf's default where the file is silent


def test_a_gimballed_plan_round_trips_and_a_malformed_gimbal_is_refused():
    from cloverleaf.kernel.gimbal import Gimbal

    g = Gimbal(pan_min_rad=-1.0, pan_max_rad=1.0)
    plan = replace(samples()["plan"], gimbal=g.pack(), aim=(10.0, 20.0, 0.5, 0.0))
    back = decode(encode(plan))
    assert back.gimbal == g.pack() and back.aim == (10.0, 20.0, 0.5, 0.0)
    assert back.to_plan().gimbal == g and back.to_plan().aim == (10.0, 20.0, 0.5, 0.0)
    fixed = decode(encode(samples()["plan"]))
    assert fixed.gimbal == () and fixed.to_plan().gimbal is None and fixed.to_plan().aim is None
    for bad in ((1.0, 2.0), (3.0, -1.0, 1.0, 1.0, 0.25), (0.5, 1.0, -1.0, 1.0, 0.25), (0.5, -1.0, 1.0, 1.0, 0.0)):
        with pytest.raises(ProtocolError, match="gimbal"):
            decode(encode(replace(plan, gimbal=bad)))
    with pytest.raises(ProtocolError, match="aim"):
        decode(encode(replace(plan, aim=(1.0, 2.0))))
