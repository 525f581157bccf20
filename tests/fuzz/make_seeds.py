#!/usr/bin/env python3
"""Writes the generated part of the seed corpus (tests/fuzz/corpus/): valid frames of every
kind in the byte format each frame harness reads (fuzz_support.hpp, Bytes::frame), the
shipped YAML files for the readers, and a few tables. Run from the repository root:
    python3 tests/fuzz/make_seeds.py
The regression inputs of findings (corpus/*/regress-*) are kept by hand, not generated."""
import os
import random
import shutil
import struct

ROOT = os.path.dirname(os.path.abspath(__file__))
CORPUS = os.path.join(ROOT, "corpus")
REPO = os.path.dirname(os.path.dirname(ROOT))


def crc8(data):
    crc = 0xFF
    for b in data:
        crc ^= b
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc ^ 0xFF


def frame(can_id, data, length=None):
    data = list(data) + [0] * (8 - len(data))
    return struct.pack("<HB", can_id, len(data) if length is None else length) + bytes(data[:8])


def sealed(can_id, payload):
    """An E2E-protected frame: payload from byte 1 on; byte 0 gets the CRC."""
    data_id = 0xD000 | can_id
    body = list(payload)
    crc = crc8([data_id & 0xFF, data_id >> 8] + body)
    return frame(can_id, [crc] + body, 1 + len(body))


def write(harness, name, blob):
    d = os.path.join(CORPUS, harness)
    os.makedirs(d, exist_ok=True)
    with open(os.path.join(d, name), "wb") as f:
        f.write(blob)


def main():
    rnd = random.Random(12)
    # NMT, SYNC, heartbeat: a start, a reset, SYNCs with counters, heartbeats of each state.
    seq = bytes([5, 3]) + struct.pack("<I", 1000)
    for cs in (0x01, 0x02, 0x80, 0x81, 0x82):
        seq += bytes([0]) + frame(0x000, [cs, 5]) + bytes([10])
    for c in (1, 2, 240):
        seq += bytes([0]) + frame(0x080, [c]) + bytes([10])
    for st in (0x00, 0x04, 0x05, 0x7F):
        seq += bytes([0]) + frame(0x705, [st]) + bytes([200])
    write("fuzz_nmt", "seed-sequence", seq)
    write("fuzz_nmt", "seed-sync-no-counter", bytes([0, 0, 0, 0, 0, 0]) + bytes([0]) + frame(0x080, [], 0) + bytes([1]))
    # EMCY: a few error codes and registers.
    emcy = b""
    for code, reg in ((0x8130, 0x11), (0x2310, 0x03), (0xFF00, 0x81), (0x0000, 0x00)):
        emcy += bytes([0]) + frame(0x081, [code & 0xFF, code >> 8, reg, 1, 2, 3, 4, 5])
    write("fuzz_emcy", "seed-codes", emcy)
    # SDO: uploads and downloads of dictionary objects, responses, an abort.
    sdo = bytes([1])
    for cs, idx, sub, val in ((0x40, 0x1000, 0, 0), (0x2F, 0x6060, 0, 0xFF), (0x2B, 0x1017, 0, 250),
                              (0x23, 0x2012, 0, 20000), (0x22, 0x2011, 0, 1000), (0x80, 0x1017, 0, 0x05040000)):
        sdo += bytes([1]) + frame(0x601, [cs, idx & 0xFF, idx >> 8, sub] + list(struct.pack("<I", val)))
    for cs in (0x43, 0x4B, 0x60, 0x80):
        sdo += bytes([2]) + frame(0x581, [cs, 0x17, 0x10, 0, 100, 0, 0, 0])
    write("fuzz_sdo", "seed-transfers", sdo)
    # Cyclic: node 3, overflow 30. Per SYNC cycle (counter s, a = s mod 15) the bound TPDO1 and
    # RPDO1 of the cycle, a TPDO2 change every fifth, a duplicate and a late frame now and then,
    # then the next SYNC (0xE1: with e2e_open_cycle, 0xE0: without); the unbound streams after.
    cyc = bytes([2, 2, 1])
    s = 1
    for k in range(40):
        a = s % 15
        pos = struct.pack("<i", 1000 * k - 7000)
        vel = struct.pack("<h", 300 * k - 3000)
        fb = sealed(0x183, [a | (4 << 4)] + list(pos) + list(vel))
        cyc += bytes([0]) + fb
        cmd = sealed(0x203, [a] + [0x0F, 0x00] + list(struct.pack("<h", 50 * k)))
        cyc += bytes([1]) + cmd
        if k % 7 == 3:
            cyc += bytes([1]) + cmd  # a duplicate: repeated
        if k % 9 == 4:
            cyc += bytes([0]) + sealed(0x183, [((s - 2) % 15) | (4 << 4)] + list(pos) + list(vel))  # late
        if k % 5 == 0:
            cyc += bytes([2]) + sealed(0x283, [(k // 5) % 15, 0x37, 0x02, 0xFF, 0, 0])
        cyc += bytes([0xE1 if k % 2 == 0 else 0xE0])
        s = s % 30 + 1
    for k in range(20):
        cyc += bytes([3]) + sealed(0x183, [(k % 15) | (4 << 4)] + list(struct.pack("<i", k)) + [0, 0])
        cyc += bytes([4]) + sealed(0x203, [(k % 15)] + [0x0F, 0x00] + list(struct.pack("<h", 50 * k)))
    write("fuzz_cyclic", "seed-streams", cyc)
    # CiA 402: the enabling sequence, a quick stop, a fault and its reset.
    cia = struct.pack("<HB", 0x0237, 4)
    for b, cw in ((0x51, 0x0000), (0x51, 0x0006), (0x51, 0x0007), (0x51, 0x000F), (0x51, 0x0002),
                  (0x71, 0x0000), (0x5F, 0x000F), (0x51, 0x0000), (0x51, 0x0080), (0x51, 0x0006)):
        cia += bytes([b]) + struct.pack("<H", cw)
    write("fuzz_cia402", "seed-sequences", cia)
    # Servo: random configurations and inputs.
    for i in range(6):
        write("fuzz_servo", f"seed-random-{i}", bytes(rnd.randrange(256) for _ in range(400)))
    # Readers: the shipped files.
    for src, harness in (("firmware/app/examples", "fuzz_fw_config"), ("host_sim/scenarios", "fuzz_scenario"),
                         ("host_sim/models", "fuzz_model")):
        for name in sorted(os.listdir(os.path.join(REPO, src))):
            if name.endswith(".yaml"):
                d = os.path.join(CORPUS, harness)
                os.makedirs(d, exist_ok=True)
                shutil.copyfile(os.path.join(REPO, src, name), os.path.join(d, "seed-" + name))
    # The system bus's frames: node 0x42 (byte 0x41), status max_delta 2, after NMT Start; one
    # frame of each kind with the right id, length and CRC flags (0x38) and a plausible body.
    sysf = bytes([0x41, 2, 1])
    bodies = {0x200: [0x10, 0x0F, 0x00, 0x08, 0x00], 0x300: [0x10, 0x40, 0x42, 0x0F, 0x00, 0xE8, 0x03],
              0x400: [0x50, 0x40, 0x42, 0x0F, 0x00, 0x07, 0x00], 0x500: [0x00, 0xE8, 0x03, 0x00, 0x00, 0x05, 0x00],
              0x180: [0x00, 0x37, 0x02, 0x08, 0x10, 0x00, 0x00], 0x280: [0x10, 0x40, 0x42, 0x0F, 0x00, 0x00, 0x00]}
    for k, (base, body) in enumerate(bodies.items()):
        for counter in range(3):
            b = list(body)
            b[0] = (b[0] & 0xF0) | counter
            sysf += bytes([0x38 | k]) + frame(base + 0x42, [0] + b, 1 + len(b))
    write("fuzz_system_frames", "seed-each-kind", sysf)
    # Joint and drive in a closed loop: a clean run in each scalar set (the script ends at once),
    # and runs with a few bus faults after start-up (pass = 0x00; drop 0x01, corrupt 0x02,
    # duplicate 0x03, replay 0x04, inject 0x05, NMT 0x06, fault reset 0x07 in the low nibble).
    for scalar in range(3):
        write("fuzz_joint_drive", f"seed-clean-{scalar}", bytes([scalar]))
        script = bytes([0, 0]) * 150
        for op in (0x01, 0x11, 0x02, 0x12, 0x03, 0x13, 0x04, 0x06, 0x07):
            script += bytes([op, 0x21]) + bytes([0, 0]) * 20
        write("fuzz_joint_drive", f"seed-faults-{scalar}", bytes([scalar]) + script)
    # The set-point stream: P = 2, O = 240, W = 3, from SYNC 1; a knot for 4 cycles ahead on the
    # even grid, SYNCs in between (op 2: knot, part A first; op 0: SYNC + 1).
    st = bytes([1, 15, 2, 0])
    for i in range(60):
        if i % 2 == 0:
            st += bytes([2, 4]) + struct.pack("<iihh", 1000 * i, 2000, 5, -7)
        st += bytes([0])
    write("fuzz_stream", "seed-grid", st)
    st_rest = bytes([1, 15, 2, 0]) + bytes([0x12, 4]) + struct.pack("<iihh", 5, 0, 0, 0) + bytes([0]) * 20
    write("fuzz_stream", "seed-rest", st_rest)
    # The command port (command_port_fuzz.cpp's script): a PP move and a CSP stream from power-on
    # (op 5: SYNC + 1 with the drive ready and at rest; op 3: supervisor heartbeat; op 0: RPDO1
    # controlword, mode, start, id; op 1: RPDO2 id, target, duration; op 2: knot tag, A, B; the
    # two bytes after each PDO pick the twin's corrupted byte).
    def cp_sync():
        return bytes([5, 0, 0x05]) + struct.pack("<h", 0)

    def cp_cmd(cw, mode, start=0, sid=0):
        return bytes([0]) + struct.pack("<HbBB", cw, mode, start, sid) + bytes([1, 0x20])

    def cp_enable(mode):
        b = cp_sync() + bytes([3])
        for cw in (0x06, 0x07, 0x0F):
            b += cp_cmd(cw, mode) + cp_sync()
        return b + cp_sync()

    pp = bytes([2, 3, 0xFF, 250]) + cp_enable(1)
    pp += bytes([1, 1]) + struct.pack("<iH", 3000000, 300) + bytes([2, 0x11]) + cp_sync()
    pp += cp_cmd(0x1F, 1, 0, 1) + cp_sync() * 40 + cp_cmd(0x0F, 1, 0, 1) + cp_sync() * 5
    write("fuzz_command_port", "seed-pp-move", pp)
    csp = bytes([2, 3, 0xFF, 250]) + cp_enable(8)
    sync = 5
    for i in range(30):
        if i % 4 == 0:
            tag = sync + 9
            csp += bytes([2, tag]) + struct.pack("<ih", 10000 * i, 100) + struct.pack("<ih", 2000, 0)
            csp += bytes([3, 0x40])
        csp += cp_sync()
        sync += 1
    write("fuzz_command_port", "seed-csp-stream", csp + cp_sync() * 30)
    # The stream file of `dservo stream`: first byte 0x01 = joints 1,2,3 at P = 1 ms, 0x04 = joint 1 at P = 4 ms.
    write("fuzz_stream_file", "seed-three-joints", bytes([0x01]) +
          b"# three joints\nt_s,q1_rad,qd1_rad_s,qdd1_rad_s2,tau1_Nm,q2_rad,qd2_rad_s,qdd2_rad_s2,q3_rad,qd3_rad_s,qdd3_rad_s2\n"
          b"0,0,0,0,1.5,0.1,0,0,-0.2,0,0\n0.001,0.0001,0.2,3,1.4,0.1,0,0,-0.2,0,0\n0.002,0.0002,0,0,1.3,0.1,0,0,-0.2,0,0\n")
    write("fuzz_stream_file", "seed-crlf-any-order", bytes([0x04]) +
          b"qdd1_rad_s2,t_s,q1_rad,qd1_rad_s\r\n0,0,0.5,0\r\n-2,0.004,0.51,0.1\r\n0,0.008,0.52,0\r\n")
    write("fuzz_ff_table", "seed-table", bytes([1]) + b"# planned\nt_s,d_Nm\n0,0.5\n0.001,-1.25\n0.002,3\n")
    write("fuzz_ff_table", "seed-crlf", bytes([0]) + b"t_s,d_Nm\r\n0,1e3\r\n0.0001,-1e4\r\n")


if __name__ == "__main__":
    main()
