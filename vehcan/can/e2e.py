"""E2E protection of vehcan frames: CRC-8 SAE J1850 over data ID + payload, 4-bit alive counter.

Layout and rules: dbc/E2E.md. Table-driven CRC, ~0.5 us per frame in CPython.
"""
from __future__ import annotations

CRC_POLY = 0x1D
CRC_INIT = 0xFF
CRC_XOR = 0xFF


def _table() -> tuple[int, ...]:
    out = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = ((crc << 1) ^ CRC_POLY) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
        out.append(crc)
    return tuple(out)


_TABLE = _table()


def crc8_j1850(data: bytes | bytearray, crc: int = CRC_INIT) -> int:
    """CRC-8 SAE J1850 (poly 0x1D, init 0xFF, xor-out 0xFF). crc8_j1850(b"123456789") == 0x4B."""
    table = _TABLE
    for b in data:
        crc = table[crc ^ b]
    return crc ^ CRC_XOR


def frame_crc(payload: bytes | bytearray, data_id: int) -> int:
    """CRC of a frame: over the data ID (low byte first) and bytes 1..7 of ``payload``."""
    table = _TABLE
    crc = table[CRC_INIT ^ (data_id & 0xFF)]
    crc = table[crc ^ ((data_id >> 8) & 0xFF)]
    for b in payload[1:8]:
        crc = table[crc ^ b]
    return crc ^ CRC_XOR


def protect(payload: bytearray, data_id: int, counter: int) -> bytearray:
    """Write the alive counter (byte 1, low nibble) and then the CRC (byte 0), in place; returns it."""
    payload[1] = (payload[1] & 0xF0) | (counter & 0x0F)
    payload[0] = frame_crc(payload, data_id)
    return payload


def counter_of(payload: bytes | bytearray) -> int:
    return payload[1] & 0x0F


def crc_ok(payload: bytes | bytearray, data_id: int) -> bool:
    return len(payload) == 8 and payload[0] == frame_crc(payload, data_id)
