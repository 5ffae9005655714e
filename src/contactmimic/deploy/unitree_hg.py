"""Unitree's low-level messages of the G1 (``unitree_hg``), as Unitree publishes them: the
IDL structs ``unitree_hg::msg::dds_::LowCmd_`` / ``LowState_`` / ``MotorCmd_`` /
``MotorState_`` / ``IMUState_`` (unitree_sdk2's IDL, unitree_sdk2_python's generated
``unitree_sdk2py/idl/unitree_hg/msg/dds_``), written here as Cyclone DDS ``IdlStruct``s with
the same type names, field order and types, so they are the same topics on the wire
(``rt/lowcmd``, ``rt/lowstate``), and the CRC Unitree's firmware checks (``crc32_core``
over the packed message, its last word, the ``crc`` field, left out).

Only cyclonedds, numpy and the standard library. (No ``from __future__ import
annotations``: Cyclone DDS reads the field types off the evaluated annotations.)"""

import binascii
import struct
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.annotations import final
from cyclonedds.idl.types import array, float32, int16, uint8, uint32

NUM_MOTORS = 35
"""Motor slots of a unitree_hg message (the G1 29-DoF uses the first 29)."""
TOPIC_LOWCMD = "rt/lowcmd"
TOPIC_LOWSTATE = "rt/lowstate"
TYPE_PREFIX = "unitree_hg.msg.dds_."


def _zeros(n: int, value: float | int = 0) -> list:
    return [value] * n


@final
@dataclass
# typename= is Cyclone DDS's class keyword, which mypy checks against object's
class MotorCmd_(IdlStruct, typename=TYPE_PREFIX + "MotorCmd_"):  # type: ignore[call-arg]
    mode: uint8 = 0
    q: float32 = 0.0
    dq: float32 = 0.0
    tau: float32 = 0.0
    kp: float32 = 0.0
    kd: float32 = 0.0
    reserve: uint32 = 0


@final
@dataclass
# typename= is Cyclone DDS's class keyword, which mypy checks against object's
class MotorState_(IdlStruct, typename=TYPE_PREFIX + "MotorState_"):  # type: ignore[call-arg]
    mode: uint8 = 0
    q: float32 = 0.0
    dq: float32 = 0.0
    ddq: float32 = 0.0
    tau_est: float32 = 0.0
    temperature: array[int16, 2] = field(default_factory=lambda: _zeros(2))
    vol: float32 = 0.0
    sensor: array[uint32, 2] = field(default_factory=lambda: _zeros(2))
    motorstate: uint32 = 0
    reserve: array[uint32, 4] = field(default_factory=lambda: _zeros(4))


@final
@dataclass
# typename= is Cyclone DDS's class keyword, which mypy checks against object's
class IMUState_(IdlStruct, typename=TYPE_PREFIX + "IMUState_"):  # type: ignore[call-arg]
    quaternion: array[float32, 4] = field(default_factory=lambda: [1.0, 0.0, 0.0, 0.0])
    gyroscope: array[float32, 3] = field(default_factory=lambda: _zeros(3, 0.0))
    accelerometer: array[float32, 3] = field(default_factory=lambda: _zeros(3, 0.0))
    rpy: array[float32, 3] = field(default_factory=lambda: _zeros(3, 0.0))
    temperature: int16 = 0


@final
@dataclass
# typename= is Cyclone DDS's class keyword, which mypy checks against object's
class LowCmd_(IdlStruct, typename=TYPE_PREFIX + "LowCmd_"):  # type: ignore[call-arg]
    mode_pr: uint8 = 0
    mode_machine: uint8 = 0
    motor_cmd: array[MotorCmd_, NUM_MOTORS] = field(
        default_factory=lambda: [MotorCmd_() for _ in range(NUM_MOTORS)])
    reserve: array[uint32, 4] = field(default_factory=lambda: _zeros(4))
    crc: uint32 = 0

    def serialize(self, buffer: Any = None, endianness: Any = None,  # Any: IdlStruct's
                  use_version_2: bool | None = None) -> bytes:
        if buffer is not None or endianness is not None or use_version_2:
            return super().serialize(buffer, endianness, use_version_2)
        return _serialize_lowcmd(self)

    @classmethod
    def deserialize(cls, data: bytes, has_header: bool = True,
                    use_version_2: bool | None = None) -> "LowCmd_":
        if _fast(data, has_header):
            return _deserialize_lowcmd(data)
        return super().deserialize(data, has_header, use_version_2)


@final
@dataclass
# typename= is Cyclone DDS's class keyword, which mypy checks against object's
class LowState_(IdlStruct, typename=TYPE_PREFIX + "LowState_"):  # type: ignore[call-arg]
    version: array[uint32, 2] = field(default_factory=lambda: _zeros(2))
    mode_pr: uint8 = 0
    mode_machine: uint8 = 0
    tick: uint32 = 0
    imu_state: IMUState_ = field(default_factory=IMUState_)
    motor_state: array[MotorState_, NUM_MOTORS] = field(
        default_factory=lambda: [MotorState_() for _ in range(NUM_MOTORS)])
    wireless_remote: array[uint8, 40] = field(default_factory=lambda: _zeros(40))
    reserve: array[uint32, 4] = field(default_factory=lambda: _zeros(4))
    crc: uint32 = 0

    def serialize(self, buffer: Any = None, endianness: Any = None,  # Any: IdlStruct's
                  use_version_2: bool | None = None) -> bytes:
        if buffer is not None or endianness is not None or use_version_2:
            return super().serialize(buffer, endianness, use_version_2)
        return _serialize_lowstate(self)

    @classmethod
    def deserialize(cls, data: bytes, has_header: bool = True,
                    use_version_2: bool | None = None) -> "LowState_":
        if _fast(data, has_header):
            return _deserialize_lowstate(data)
        return super().deserialize(data, has_header, use_version_2)


# the CRC ------------------------------------------------------------------------------
LOWCMD_PACK = "<2B2x" + "B3x5fI" * NUM_MOTORS + "5I"
"""The packed (4-byte aligned, little-endian) image the CRC runs over: 1004 bytes."""
LOWSTATE_PACK = "<2I2B2xI" + "13fh2x" + "B3x4f2hf7I" * NUM_MOTORS + "40B5I"
"""2092 bytes."""
CRC_POLY = 0x04C11DB7


def crc32_core(words: np.ndarray) -> int:
    """Unitree's ``crc32_core``: per 32-bit word, most significant bit first, shift the
    register (xor the polynomial when its top bit was set) and xor the polynomial when the
    data bit is set; initial value 0xFFFFFFFF, no final xor. Bit by bit as Unitree writes
    it (the reference of ``crc32``, which gives the same value in C speed)."""
    crc = 0xFFFFFFFF
    for word in np.asarray(words, dtype=np.uint32).tolist():
        bit = 1 << 31
        for _ in range(32):
            crc = ((crc << 1) & 0xFFFFFFFF) ^ CRC_POLY if crc & 0x80000000 \
                else (crc << 1) & 0xFFFFFFFF
            if word & bit:
                crc ^= CRC_POLY
            bit >>= 1
    return crc


_REVERSE_BITS = bytes(int(f"{b:08b}"[::-1], 2) for b in range(256))


def crc32(words: np.ndarray) -> int:
    """``crc32_core`` by zlib's table: the register update above is CRC-32/MPEG-2 over each
    word's bytes, most significant first; zlib's reflected CRC-32 of the bit-reversed bytes,
    its output bit-reversed, is that (without zlib's initial and final inversions)."""
    data = np.asarray(words, dtype=np.uint32).astype(">u4").tobytes().translate(_REVERSE_BITS)
    raw = binascii.crc32(data, 0) ^ 0xFFFFFFFF
    return int(f"{raw:032b}"[::-1], 2)


def _image_words(packed: bytes) -> np.ndarray:
    """The packed message as little-endian words, without the last (the crc field)."""
    return np.frombuffer(packed, dtype="<u4")[:-1]


def lowcmd_values(cmd: LowCmd_, crc: int = 0) -> list[float | int]:
    """The fields of ``cmd`` in IDL order, flattened (``crc`` in place of its own)."""
    out: list[float | int] = [cmd.mode_pr, cmd.mode_machine]
    for m in cmd.motor_cmd:
        out += [m.mode, m.q, m.dq, m.tau, m.kp, m.kd, m.reserve]
    return [*out, *cmd.reserve, crc]


def lowstate_values(s: LowState_, crc: int = 0) -> list[float | int]:
    imu = s.imu_state
    out: list[float | int] = [*s.version, s.mode_pr, s.mode_machine, s.tick, *imu.quaternion,
                              *imu.gyroscope, *imu.accelerometer, *imu.rpy, imu.temperature]
    for m in s.motor_state:
        out += [m.mode, m.q, m.dq, m.ddq, m.tau_est, *m.temperature, m.vol, *m.sensor,
                m.motorstate, *m.reserve]
    return [*out, *s.wireless_remote, *s.reserve, crc]


def lowcmd_crc(cmd: LowCmd_) -> int:
    """The ``crc`` Unitree's firmware expects of ``cmd``."""
    return crc32(_image_words(struct.pack(LOWCMD_PACK, *lowcmd_values(cmd))))


def lowstate_crc(state: LowState_) -> int:
    return crc32(_image_words(struct.pack(LOWSTATE_PACK, *lowstate_values(state))))


# the wire ---------------------------------------------------------------------------
# Cyclone's generic Python serializer takes ~3 ms for a LowState_ (too slow for 500 Hz);
# these fixed layouts write the same bytes (XCDR, little endian: each primitive aligned to
# its size from the start of the data; tests/test_unitree_hg.py checks them against the
# generic serializer). The CDR differs from the C image the CRC runs over: the first motor's
# ``mode`` follows the byte before it (LowCmd_'s ``mode_machine``, LowState_'s IMU int16
# ``temperature``) without the struct padding of C.
LOWCMD_CDR = "<2B" + "Bx5fI" + "B3x5fI" * (NUM_MOTORS - 1) + "5I"
LOWSTATE_CDR = "<2I2B2xI13fh" + "Bx4f2hf7I" + "B3x4f2hf7I" * (NUM_MOTORS - 1) + "40B5I"
_HEADER = b"\x00\x01\x00\x00"
"""The encapsulation header of XCDR1, little endian (what Unitree's SDK writes)."""


def _fast(data: bytes, has_header: bool) -> bool:
    """XCDR1 little endian: the fixed layouts (XCDR2 adds headers to struct arrays)."""
    return has_header and data[:2] == b"\x00\x01"


def _serialize_lowcmd(cmd: LowCmd_) -> bytes:
    return _HEADER + struct.pack(LOWCMD_CDR, *lowcmd_values(cmd, cmd.crc))


def _deserialize_lowcmd(data: bytes) -> LowCmd_:
    v = struct.unpack_from(LOWCMD_CDR, data, 4)
    motors = [MotorCmd_(*v[2 + 7 * i: 9 + 7 * i]) for i in range(NUM_MOTORS)]
    end = 2 + 7 * NUM_MOTORS
    return LowCmd_(v[0], v[1], motors, list(v[end:end + 4]), v[end + 4])


def _serialize_lowstate(s: LowState_) -> bytes:
    return _HEADER + struct.pack(LOWSTATE_CDR, *lowstate_values(s, s.crc))


def _deserialize_lowstate(data: bytes) -> LowState_:
    v = struct.unpack_from(LOWSTATE_CDR, data, 4)
    imu = IMUState_(list(v[5:9]), list(v[9:12]), list(v[12:15]), list(v[15:18]), v[18])
    motors = []
    for i in range(NUM_MOTORS):
        m = v[19 + 15 * i: 34 + 15 * i]
        motors.append(MotorState_(m[0], m[1], m[2], m[3], m[4], [m[5], m[6]], m[7],
                                  [m[8], m[9]], m[10], list(m[11:15])))
    end = 19 + 15 * NUM_MOTORS
    return LowState_([v[0], v[1]], v[2], v[3], v[4], imu, motors, bytes(v[end:end + 40]),
                     list(v[end + 40:end + 44]), v[end + 44])
