#!/usr/bin/env python3
"""An independent client of the joint controller's system-bus protocol, written from
firmware/protocol/README.md ("The commandable joint") alone, on python-can (Debian's
python3-can) over SocketCAN: it is the supervisor of one commanded joint. It sends its
heartbeat (0x77F, every 100 ms from its receive loop), brings the controller to Operation enabled (RPDO1
Shutdown, Switch on, Enable operation in PP), gives it one profile move (RPDO2 target and
duration, RPDO1 with the new-set-point bit and start counter 0), and reads the joint's TPDO1
status and TPDO2 position, checking their E2E CRC, until target reached. Before enabling it
reads the controller's product code (0x1018 sub 2) by SDO, writes the profile velocity 0x6081
and reads it back (expedited SDO on 0x600 + node, answers on 0x580 + node).

    supervisor_client.py CHANNEL NODE TARGET_RAD DURATION_MS TIMEOUT_S

Prints one line "RESULT ok q_rad=... statusword=0x.... product=0x... " (exit 0), or
"RESULT fail ..." (exit 1).
"""
import struct
import sys
import time

import can


def crc8(data):
    """CRC-8 SAE J1850: poly 0x1D, init 0xFF, xor-out 0xFF."""
    crc = 0xFF
    for b in data:
        crc ^= b
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc ^ 0xFF


def sealed(cob_id, body):
    """E2E: byte 0 = CRC over the Data ID (0xD000 | COB-ID, low byte first) and bytes 1.."""
    data_id = 0xD000 | cob_id
    return bytes([crc8(bytes([data_id & 0xFF, data_id >> 8]) + body)]) + body


def crc_ok(msg):
    data_id = 0xD000 | msg.arbitration_id
    return len(msg.data) >= 2 and msg.data[0] == crc8(bytes([data_id & 0xFF, data_id >> 8]) + bytes(msg.data[1:]))


def main():
    channel, node = sys.argv[1], int(sys.argv[2], 0)
    target, duration_ms, timeout_s = float(sys.argv[3]), int(sys.argv[4]), float(sys.argv[5])
    # Only the joint's own frames (TPDO1, TPDO2, SDO answers), filtered in the kernel: the drive
    # bus carries three frames per millisecond that this client has no use for.
    bus = can.Bus(interface="socketcan", channel=channel,
                  can_filters=[{"can_id": base + node, "can_mask": 0x7FF} for base in (0x180, 0x280, 0x580)])
    beat = {"next": 0.0}

    def heartbeat():  # NMT state Operational (0x05); the joint watches it (0x1016)
        now = time.monotonic()
        if now >= beat["next"]:
            bus.send(can.Message(arbitration_id=0x77F, data=[0x05], is_extended_id=False))
            beat["next"] = now + 0.1
    counters = {0x200: 0, 0x300: 0}  # alive counters of RPDO1 and RPDO2, from 0 after NMT Start

    def send(base, payload_after_counter, high_nibble):
        cob = base + node
        c = counters[base]
        counters[base] = (c + 1) % 15
        body = bytes([c | (high_nibble << 4)]) + payload_after_counter
        bus.send(can.Message(arbitration_id=cob, data=sealed(cob, body), is_extended_id=False))

    def command(controlword, mode=1, start=0, setpoint_id=0):  # RPDO1, DLC 6
        send(0x200, struct.pack("<HbB", controlword, mode, start), setpoint_id)

    def setpoint(q_rad, ms, setpoint_id):  # RPDO2, DLC 8: target 1e-7 rad, duration ms
        send(0x300, struct.pack("<iH", round(q_rad * 1e7), ms), setpoint_id)

    status = {"sw": None, "q": None, "bad_crc": 0}

    def read(seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            heartbeat()
            m = bus.recv(timeout=0.02)
            if m is None:
                continue
            if m.arbitration_id in (0x180 + node, 0x280 + node):
                if not crc_ok(m):
                    status["bad_crc"] += 1
                    continue
                if m.arbitration_id == 0x180 + node:
                    status["sw"] = struct.unpack_from("<H", bytes(m.data), 2)[0]
                else:
                    status["q"] = struct.unpack_from("<i", bytes(m.data), 2)[0] * 1e-7

    def sdo(request, seconds=1.0):
        """One expedited SDO request (8 bytes) and its answer (None: none in time)."""
        bus.send(can.Message(arbitration_id=0x600 + node, data=request, is_extended_id=False))
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            heartbeat()
            m = bus.recv(timeout=0.02)
            if m is not None and m.arbitration_id == 0x580 + node and len(m.data) == 8:
                return bytes(m.data)
        return None

    def sdo_read(index, sub):  # upload: 0x40; answer 0x43/0x47/0x4B/0x4F + value, or 0x80 abort
        a = sdo(bytes([0x40, index & 0xFF, index >> 8, sub, 0, 0, 0, 0]))
        if a is None or (a[0] & 0xE0) != 0x40 or a[1:4] != bytes([index & 0xFF, index >> 8, sub]):
            return None
        return struct.unpack_from("<I", a, 4)[0]

    def sdo_write_u32(index, sub, value):  # download of 4 bytes: 0x23; answer 0x60
        a = sdo(bytes([0x23, index & 0xFF, index >> 8, sub]) + struct.pack("<I", value))
        return a is not None and a[0] == 0x60

    deadline = time.monotonic() + timeout_s
    read(1.0)
    product = sdo_read(0x1018, 2)
    if product is None:
        print("RESULT fail no SDO answer for 0x1018 sub 2 from 0x%03X" % (0x580 + node))
        return 1
    if not sdo_write_u32(0x6081, 0, 500000) or sdo_read(0x6081, 0) != 500000:
        print("RESULT fail the profile velocity 0x6081 was not written and read back by SDO")
        return 1
    if status["sw"] is None:
        print("RESULT fail no status frame (0x%03X) from the joint" % (0x180 + node))
        return 1
    for cw in (0x0006, 0x0007, 0x000F):  # Shutdown, Switch on, Enable operation
        command(cw)
        read(0.3)
    while time.monotonic() < deadline and (status["sw"] & 0x6F) != 0x27:  # Operation enabled
        read(0.2)
    if (status["sw"] & 0x6F) != 0x27:
        print("RESULT fail not Operation enabled: statusword 0x%04X" % status["sw"])
        return 1
    setpoint(target, duration_ms, 1)
    read(0.2)
    command(0x001F, setpoint_id=1)  # Enable operation + new set-point (bit 4), start at once
    read(0.5)
    while time.monotonic() < deadline:
        read(0.2)
        sw, q = status["sw"], status["q"]
        if sw & (1 << 14):
            print("RESULT fail set-point refused: statusword 0x%04X" % sw)
            return 1
        if sw & (1 << 10) and sw & (1 << 12) and q is not None and abs(q - target) < 1e-3:
            print("RESULT ok q_rad=%.6f statusword=0x%04X bad_crc=%d product=0x%X" % (q, sw, status["bad_crc"], product))
            return 0
    print("RESULT fail no target reached within %g s: statusword 0x%04X q %s" % (timeout_s, status["sw"], status["q"]))
    return 1


if __name__ == "__main__":
    sys.exit(main())
