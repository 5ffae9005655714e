"""The unitree_hg messages as Unitree publishes them: field order and types against a copy
of the published definitions, the CRC against Unitree's bit loop, and the fast wire codec
against Cyclone DDS's own serializer (byte for byte, both ways)."""

from __future__ import annotations

import random
import struct

import numpy as np
import pytest

pytest.importorskip("cyclonedds", reason="the DDS extra (pip install 'contactmimic[deploy]')")

from cyclonedds.idl._type_normalize import get_extended_type_hints

from contactmimic.deploy import unitree_hg as hg

PUBLISHED = {
    # unitree_sdk2_python, unitree_sdk2py/idl/unitree_hg/msg/dds_/_LowCmd_.py (generated
    # by Cyclone's idlc from unitree_sdk2's LowCmd_.idl), and its siblings; IMUState_'s
    # fields as unitree_sdk2's crc32_core(LowState_) packs them (include/unitree/
    # dds_wrapper/common/crc.h).
    "MotorCmd_": [("mode", "uint8"), ("q", "float32"), ("dq", "float32"), ("tau", "float32"),
                  ("kp", "float32"), ("kd", "float32"), ("reserve", "uint32")],
    "MotorState_": [("mode", "uint8"), ("q", "float32"), ("dq", "float32"),
                    ("ddq", "float32"), ("tau_est", "float32"), ("temperature", "int16[2]"),
                    ("vol", "float32"), ("sensor", "uint32[2]"), ("motorstate", "uint32"),
                    ("reserve", "uint32[4]")],
    "IMUState_": [("quaternion", "float32[4]"), ("gyroscope", "float32[3]"),
                  ("accelerometer", "float32[3]"), ("rpy", "float32[3]"),
                  ("temperature", "int16")],
    "LowCmd_": [("mode_pr", "uint8"), ("mode_machine", "uint8"),
                ("motor_cmd", "MotorCmd_[35]"), ("reserve", "uint32[4]"), ("crc", "uint32")],
    "LowState_": [("version", "uint32[2]"), ("mode_pr", "uint8"), ("mode_machine", "uint8"),
                  ("tick", "uint32"), ("imu_state", "IMUState_"),
                  ("motor_state", "MotorState_[35]"), ("wireless_remote", "uint8[40]"),
                  ("reserve", "uint32[4]"), ("crc", "uint32")],
}


def _type_name(t: object) -> str:
    inner = getattr(t, "__metadata__", None)
    if inner:
        t = inner[0]
    sub = getattr(t, "subtype", None)
    if sub is not None:
        return f"{_type_name(sub)}[{t.length}]"  # type: ignore[attr-defined]
    name = getattr(t, "name", None) or getattr(t, "__name__", str(t))
    return str(name).removeprefix("types.")


@pytest.mark.parametrize("name", list(PUBLISHED))
def test_fields_are_the_published_ones(name: str) -> None:
    cls = getattr(hg, name)
    assert cls.__idl_typename__ == f"unitree_hg.msg.dds_.{name}"
    ours = [(k, _type_name(v)) for k, v in get_extended_type_hints(cls).items()]
    assert ours == PUBLISHED[name]


def test_packed_sizes_are_the_sdk_s() -> None:
    assert struct.calcsize(hg.LOWCMD_PACK) == 1004  # "size 1004" (unitree_sdk2py crc.py)
    assert struct.calcsize(hg.LOWSTATE_PACK) == 2092


def test_crc_is_unitree_s_bit_loop() -> None:
    rng = np.random.default_rng(0)
    for n in (1, 7, 250):
        words = rng.integers(0, 2**32, n, dtype=np.uint64).astype(np.uint32)
        assert hg.crc32(words) == hg.crc32_core(words)
    assert hg.crc32_core(np.zeros(1, np.uint32)) == hg.crc32(np.zeros(1, np.uint32))


def _f(rng: random.Random) -> float:
    return float(np.float32(rng.uniform(-3.0, 3.0)))


def random_state(seed: int) -> hg.LowState_:
    rng = random.Random(seed)
    s = hg.LowState_(version=[1, 2], mode_pr=1, mode_machine=5, tick=rng.randrange(2**32))
    s.imu_state = hg.IMUState_([_f(rng) for _ in range(4)], [_f(rng) for _ in range(3)],
                               [_f(rng) for _ in range(3)], [_f(rng) for _ in range(3)], -3)
    s.motor_state = [hg.MotorState_(
        rng.randrange(256), _f(rng), _f(rng), _f(rng), _f(rng), [rng.randrange(-99, 99), 7],
        _f(rng), [rng.randrange(2**32), 3], rng.randrange(2**32),
        [1, 2, 3, rng.randrange(2**32)]) for _ in range(hg.NUM_MOTORS)]
    s.wireless_remote = bytes(rng.randrange(256) for _ in range(40))
    s.reserve = [9, 8, 7, 6]
    s.crc = hg.lowstate_crc(s)
    return s


def random_cmd(seed: int) -> hg.LowCmd_:
    rng = random.Random(seed)
    c = hg.LowCmd_(mode_pr=0, mode_machine=5, motor_cmd=[hg.MotorCmd_(
        1, _f(rng), _f(rng), _f(rng), _f(rng), _f(rng), rng.randrange(2**32))
        for _ in range(hg.NUM_MOTORS)], reserve=[1, 2, 3, 4])
    c.crc = hg.lowcmd_crc(c)
    return c


@pytest.mark.parametrize("make", [random_state, random_cmd])
def test_wire_codec_is_cyclone_s(make: object) -> None:
    for seed in range(3):
        msg = make(seed)  # type: ignore[operator]
        cls = type(msg)
        fast, generic = msg.serialize(), cls.__idl__.serialize(msg)
        assert fast == generic
        assert cls.deserialize(generic) == cls.__idl__.deserialize(fast, has_header=True) == msg


def test_a_changed_field_breaks_the_crc() -> None:
    s = random_state(1)
    s.motor_state[3].q += 0.5
    assert hg.lowstate_crc(s) != s.crc
    c = random_cmd(1)
    c.motor_cmd[0].kp += 1.0
    assert hg.lowcmd_crc(c) != c.crc
