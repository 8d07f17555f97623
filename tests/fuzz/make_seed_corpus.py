#!/usr/bin/python3
"""Writes the hand-made seed inputs of the Modbus fuzz corpus (hostile and
valid frames). Run from anywhere; files land in corpus/modbus_frames/ beside
this script. Fuzzer findings are added to the same folder by libFuzzer
(fuzz_modbus_frames corpus/modbus_frames) and kept as regression inputs."""
import os
import struct

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "corpus", "modbus_frames")


def mbap(tid, pdu, unit=1, length=None, proto=0):
    ln = len(pdu) + 1 if length is None else length
    return struct.pack(">HHHB", tid, proto, ln & 0xFFFF, unit) + bytes(pdu)


def rd(fc, addr, qty):
    return bytes([fc]) + struct.pack(">HH", addr, qty)


def wr1(addr, value):
    return bytes([6]) + struct.pack(">HH", addr, value)


def wrn(addr, values, bc=None):
    body = b"".join(struct.pack(">H", v) for v in values)
    return bytes([0x10]) + struct.pack(">HHB", addr, len(values), len(body) if bc is None else bc) + body


SEEDS = {
    "read_block_fc04": (1, mbap(1, rd(4, 0, 122))),
    "read_mirror_fc03": (1, mbap(2, rd(3, 1000, 122))),
    "read_writable_fc03": (1, mbap(3, rd(3, 0, 10))),
    "smuggled_write": (1, mbap(4, rd(4, 0, 1) + wr1(0, 1))),
    "smuggled_fc16": (1, mbap(4, rd(3, 0, 1) + wrn(0, [3, 7]))),
    "bad_protocol": (1, mbap(5, rd(4, 0, 1), proto=1)),
    "length_0": (1, mbap(6, b"", length=0)),
    "length_1": (1, mbap(6, b"", length=1)),
    "length_255": (1, mbap(6, b"\x04" * 254, length=255)),
    "length_ffff": (1, mbap(6, b"", length=0xFFFF)),
    "truncated_header": (1, b"\x00\x01\x00"),
    "truncated_body": (1, mbap(7, rd(4, 0, 1))[:-2]),
    "fc16_bytecount_short": (1, mbap(8, wrn(0, [1, 2], bc=2))),
    "fc16_bytecount_long": (1, mbap(8, wrn(0, [1], bc=200))),
    "fc16_qty0": (1, mbap(8, bytes([0x10, 0, 0, 0, 0, 0]))),
    "fc16_qty124": (1, mbap(8, wrn(0, list(range(124))))),
    "write_mirror": (1, mbap(9, wr1(1000, 1))),
    "write_illegal_value": (1, mbap(9, wr1(0, 0xFFFF))),
    "write_readonly_client": (0, mbap(9, wr1(0, 1))),
    "unknown_fc": (1, mbap(10, bytes([0x5A, 1, 2, 3]))),
    "exception_bit_request": (1, mbap(10, bytes([0x84, 0, 0, 0, 1]))),
    "fc11": (1, mbap(11, bytes([0x11]))),
    "fc11_extra": (1, mbap(11, bytes([0x11, 0]))),
    "fc2b_basic": (1, mbap(12, bytes([0x2B, 0x0E, 1, 0]))),
    "fc2b_specific_bad": (1, mbap(12, bytes([0x2B, 0x0E, 4, 0x80]))),
    "fc2b_canopen": (1, mbap(12, bytes([0x2B, 0x0D, 0, 0, 0, 0]))),
    "fc2b_short": (1, mbap(12, bytes([0x2B]))),
    "unit_filtered": (3, mbap(13, rd(4, 0, 1), unit=7)),
    "read_qty_0": (1, mbap(14, rd(4, 0, 0))),
    "read_qty_126": (1, mbap(14, rd(4, 0, 126))),
    "read_wrap": (1, mbap(14, rd(3, 0xFFFF, 125))),
    "trigger_handshake": (1, mbap(20, wr1(0, 1)) + mbap(21, wr1(1, 77)) + mbap(22, wr1(0, 3)) + mbap(23, rd(4, 0, 122))
                          + mbap(24, wr1(0, 1)) + mbap(25, rd(4, 2, 1))),
    "buffered_ack": (5, mbap(30, wr1(0, 0x20)) + b"".join(mbap(31 + i, wr1(0, 0x20 | (4 if i % 2 else 0))) for i in range(20))
                     + mbap(60, rd(4, 0, 122))),
    "watchdog_clear": (1, mbap(70, wr1(2, 1)) + mbap(71, rd(4, 0, 4)) * 5 + mbap(72, wr1(0, 8)) + mbap(73, wrn(0, [0x11, 5, 9]))),
    "pipelined_then_garbage": (1, mbap(80, rd(4, 0, 1)) + mbap(81, rd(4, 1, 1)) + b"\xde\xad\xbe\xef"),
}


def main():
    os.makedirs(OUT, exist_ok=True)
    for name, (mode, data) in SEEDS.items():
        with open(os.path.join(OUT, "seed_" + name), "wb") as f:
            f.write(bytes([mode]) + data)
    print(f"{len(SEEDS)} seeds in {OUT}")


if __name__ == "__main__":
    main()
