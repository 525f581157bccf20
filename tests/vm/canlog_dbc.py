#!/usr/bin/env python3
"""Checks a `candump -L` log of the dservo bus against the DBC (firmware/protocol/dservo.dbc).

    canlog_dbc.py --dbc DBC LOG        exit 0: every frame passes; 1: violations (one a line)

A frame passes when
  - its line parses as `(seconds) interface ID#DATA` with an 11-bit id and a classic payload;
  - its id is a BO_ of the DBC and its DLC is the BO_'s;
  - every signal (multiplexed ones only under their multiplexer value) decodes, with the
    DBC's start bit, length, byte order, sign, factor and offset, to a value in [min|max];
  - in an E2E-protected message (the project's layout: a *_Crc signal at 0|8 and a
    *_AliveCounter at 8|4), byte 0 is the CRC-8 SAE J1850 over Data ID 0xD000 | COB-ID (low
    byte, high byte) then bytes 1..DLC-1, and the alive counter is the previous frame's of the
    same id + 1 modulo 15 (a boot-up of the sending node starts a new sequence);
  - except the drive bus's cyclic frames (FB_AliveCounter of TPDO1, CMD_AliveCounter of
    RPDO1), which are bound to their SYNC cycle: after a SYNC with counter s their counter is
    s mod 15, at most one frame per id and cycle (an RPDO1 may also be late, with the counter
    of one of the 7 cycles before; a TPDO1 never is: it goes out right after its SYNC).

Only what the project's DBC uses is implemented: Intel byte order (@1) and simple
multiplexing (one `M` signal, `m<k>` signals). A Motorola (@0) signal or an extended
multiplexer is refused when the DBC is read, rather than decoded wrongly.

The module is also imported by joint_fw_vm_check.py, which compares the decoded frames with
what dservo-fw says it did.
"""
import argparse
import re
import sys

BO_RE = re.compile(r"^BO_\s+(\d+)\s+(\w+)\s*:\s*(\d+)\s+(\w+)\s*$")
SG_RE = re.compile(
    r"^\s+SG_\s+(\w+)\s*(M|m\d+)?\s*:\s*(\d+)\|(\d+)@([01])([+-])\s*"
    r"\(([^,]+),([^)]+)\)\s*\[([^|]+)\|([^\]]+)\]\s*\"([^\"]*)\"\s*(.*)$")
# candump -L: "(1700000000.000000) vcan0 181#0011223344556677"; FD frames use "##", remote
# frames "R": neither is part of this protocol, so they do not match and are reported.
LOG_RE = re.compile(r"^\((\d+\.\d+)\)\s+(\S+)\s+([0-9A-Fa-f]{3}|[0-9A-Fa-f]{8})#([0-9A-Fa-f]*)\s*$")

CRC8_POLY = 0x1D
ALIVE_MODULO = 15
BOUND_COUNTERS = {"FB_AliveCounter", "CMD_AliveCounter"}  # bound to the SYNC cycle
BOUND_LATE = 7  # cycles a bound frame may be late (protocol/e2e.hpp kBoundLateCycles)
DATA_ID_TAG = 0xD000


class DbcError(Exception):
    pass


class Signal:
    def __init__(self, name, mux, start, length, intel, signed, factor, offset, lo, hi, unit):
        self.name, self.start, self.length = name, start, length
        self.intel, self.signed = intel, signed
        self.factor, self.offset, self.lo, self.hi, self.unit = factor, offset, lo, hi, unit
        self.is_multiplexer = mux == "M"
        self.mux_value = int(mux[1:]) if mux and mux != "M" else None

    def raw(self, data):
        """The raw integer of an Intel signal: bit `start` is bit (start % 8) of byte start // 8."""
        word = int.from_bytes(bytes(data), "little")
        v = (word >> self.start) & ((1 << self.length) - 1)
        if self.signed and v & (1 << (self.length - 1)):
            v -= 1 << self.length
        return v

    def physical(self, data):
        return self.raw(data) * self.factor + self.offset

    def in_range(self, value):
        # The DBC writes its limits in decimal (655.34); raw * 0.02 may differ in the last bit.
        eps = abs(self.factor) * 1e-6 + 1e-12
        return self.lo - eps <= value <= self.hi + eps


class Message:
    def __init__(self, can_id, name, dlc, sender):
        self.id, self.name, self.dlc, self.sender = can_id, name, dlc, sender
        self.signals = []

    def multiplexer(self):
        for s in self.signals:
            if s.is_multiplexer:
                return s
        return None

    def e2e(self):
        """(crc signal, counter signal) if the message has the project's E2E layout, else None."""
        crc = next((s for s in self.signals if s.name.endswith("_Crc")), None)
        cnt = next((s for s in self.signals if s.name.endswith("_AliveCounter")), None)
        if crc and cnt and (crc.start, crc.length, cnt.start, cnt.length) == (0, 8, 8, 4):
            return crc, cnt
        return None

    def decode(self, data):
        """{signal name: physical value} for the signals present under the multiplexer value."""
        mux = self.multiplexer()
        mux_value = mux.raw(data) if mux else None
        out = {}
        for s in self.signals:
            if s.mux_value is not None and s.mux_value != mux_value:
                continue
            out[s.name] = s.physical(data)
        return out


def parse_number(text, where):
    try:
        return float(text)
    except ValueError:
        raise DbcError(f"{where}: not a number: {text!r}")


def parse_dbc(text, path="DBC"):
    """{can id: Message} from the BO_/SG_ lines; other sections (CM_, VAL_, ...) are skipped."""
    messages = {}
    current = None
    for n, line in enumerate(text.splitlines(), 1):
        where = f"{path}:{n}"
        if line.startswith("BO_ "):
            m = BO_RE.match(line)
            if not m:
                raise DbcError(f"{where}: unreadable BO_ line: {line.strip()}")
            can_id = int(m.group(1))
            if can_id in messages:
                raise DbcError(f"{where}: BO_ {can_id} defined twice")
            current = Message(can_id, m.group(2), int(m.group(3)), m.group(4))
            messages[can_id] = current
        elif line.lstrip().startswith("SG_ "):
            m = SG_RE.match(line)
            if not m:
                raise DbcError(f"{where}: unreadable SG_ line: {line.strip()}")
            if current is None:
                raise DbcError(f"{where}: SG_ outside a BO_")
            name, mux = m.group(1), m.group(2)
            start, length = int(m.group(3)), int(m.group(4))
            if m.group(5) != "1":
                raise DbcError(f"{where}: {name}: Motorola byte order (@0) is not supported")
            if length < 1 or start + length > 8 * current.dlc:
                raise DbcError(f"{where}: {name}: bits {start}..{start + length - 1} outside "
                               f"the {current.dlc}-byte frame")
            current.signals.append(Signal(
                name, mux, start, length, True, m.group(6) == "-",
                parse_number(m.group(7), where), parse_number(m.group(8), where),
                parse_number(m.group(9), where), parse_number(m.group(10), where), m.group(11)))
            if sum(1 for s in current.signals if s.is_multiplexer) > 1:
                raise DbcError(f"{where}: {current.name}: more than one multiplexer signal")
        elif line.strip() and not line.startswith((" ", "\t")):
            current = None  # a new section ends the BO_ block
    for msg in messages.values():
        if any(s.mux_value is not None for s in msg.signals) and msg.multiplexer() is None:
            raise DbcError(f"{path}: {msg.name}: multiplexed signals without a multiplexer")
    return messages


def crc8_sae_j1850(data, crc=0xFF):
    """CRC-8 SAE J1850: polynomial 0x1D, initial 0xFF, not reflected, final XOR 0xFF."""
    for b in data:
        crc ^= b
        for _ in range(8):
            crc = ((crc << 1) ^ CRC8_POLY) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc ^ 0xFF


def e2e_crc(can_id, data):
    data_id = DATA_ID_TAG | (can_id & 0x7FF)
    return crc8_sae_j1850([data_id & 0xFF, data_id >> 8] + list(data[1:]))


def sender_node(message):
    """The node id of a BO_'s transmitter by the project's naming (DriveN = N, ControllerN =
    0x40 + N), or None (NMT, SYNC: no single producer)."""
    m = re.match(r"^(Drive|Controller)(\d+)$", message.sender)
    if not m:
        return None
    return int(m.group(2)) + (0x40 if m.group(1) == "Controller" else 0)


class Frame:
    def __init__(self, lineno, t_s, can_id, data, message, signals):
        self.lineno, self.t_s, self.id, self.data = lineno, t_s, can_id, data
        self.message, self.signals = message, signals

    @property
    def name(self):
        return self.message.name


def check_log(messages, lines, path="LOG"):
    """Decodes every line; returns (frames that decoded, violations as 'path:line: why')."""
    frames, errors = [], []
    last_counter = {}  # can id -> alive counter of the previous frame of that id
    sync_counter = None  # the counter of the last SYNC (None: none with a counter yet)
    bound_seen = set()  # ids of the bound frames already seen since that SYNC
    for n, raw_line in enumerate(lines, 1):
        line = raw_line.rstrip("\n")
        if not line.strip():
            continue
        where = f"{path}:{n}"
        m = LOG_RE.match(line)
        if not m:
            errors.append(f"{where}: not a classic candump -L frame: {line!r}")
            continue
        id_text, hex_data = m.group(3), m.group(4)
        if len(hex_data) % 2 or len(hex_data) > 16:
            errors.append(f"{where}: payload {hex_data!r} is not 0..8 whole bytes")
            continue
        data = list(bytes.fromhex(hex_data))
        if len(id_text) == 8:
            errors.append(f"{where}: extended id {id_text} is not in the DBC (11-bit ids only)")
            continue
        can_id = int(id_text, 16)
        msg = messages.get(can_id)
        if msg is None:
            errors.append(f"{where}: id 0x{can_id:03X} is not described by the DBC")
            continue
        if len(data) != msg.dlc:
            errors.append(f"{where}: {msg.name}: DLC {len(data)}, the DBC says {msg.dlc}")
            continue
        signals = msg.decode(data)
        for s in msg.signals:
            if s.name in signals and not s.in_range(signals[s.name]):
                errors.append(f"{where}: {msg.name}.{s.name} = {signals[s.name]:g} outside "
                              f"[{s.lo:g}|{s.hi:g}]")
        e2e = msg.e2e()
        if e2e:
            crc_sig, cnt_sig = e2e
            want = e2e_crc(can_id, data)
            if data[0] != want:
                errors.append(f"{where}: {msg.name}: E2E CRC 0x{data[0]:02X}, expected 0x{want:02X}")
            elif cnt_sig.name in BOUND_COUNTERS:
                counter = cnt_sig.raw(data)
                if sync_counter is not None:
                    want_counter = sync_counter % ALIVE_MODULO
                    behind = (want_counter - counter) % ALIVE_MODULO
                    late_ok = cnt_sig.name == "CMD_AliveCounter" and 1 <= behind <= BOUND_LATE
                    if counter != want_counter and not late_ok:
                        errors.append(f"{where}: {msg.name}: alive counter {counter} after SYNC "
                                      f"{sync_counter} (expected {want_counter}: bound to the "
                                      f"cycle)")
                    elif counter == want_counter and can_id in bound_seen:
                        errors.append(f"{where}: {msg.name}: alive counter {counter} twice after "
                                      f"SYNC {sync_counter} (one frame per cycle)")
                    if counter == want_counter:
                        bound_seen.add(can_id)
            else:
                counter = cnt_sig.raw(data)
                prev = last_counter.get(can_id)
                if prev is not None and counter != (prev + 1) % ALIVE_MODULO:
                    errors.append(f"{where}: {msg.name}: alive counter {counter} after {prev} "
                                  f"(expected {(prev + 1) % ALIVE_MODULO})")
                last_counter[can_id] = counter
        if msg.name == "SYNC" and len(data) == 1:
            sync_counter = data[0]
            bound_seen = set()
        # A boot-up (heartbeat state 0) of a node: its protected streams start over.
        if msg.name.startswith("Heartbeat_") and data and data[0] == 0:
            node = sender_node(msg)
            for other_id, other in messages.items():
                if other.e2e() and sender_node(other) == node:
                    last_counter.pop(other_id, None)
        frames.append(Frame(n, float(m.group(1)), can_id, data, msg, signals))
    return frames, errors


def load(dbc_path, log_path):
    with open(dbc_path) as f:
        messages = parse_dbc(f.read(), dbc_path)
    with open(log_path) as f:
        frames, errors = check_log(messages, f.readlines(), log_path)
    return messages, frames, errors


def main(argv=None):
    ap = argparse.ArgumentParser(description="Check a candump -L log against the dservo DBC.")
    ap.add_argument("--dbc", required=True)
    ap.add_argument("log")
    args = ap.parse_args(argv)
    try:
        _, frames, errors = load(args.dbc, args.log)
    except (DbcError, OSError) as e:
        print(f"canlog_dbc: {e}", file=sys.stderr)
        return 2
    for e in errors:
        print(e)
    ids = sorted({f.id for f in frames})
    print(f"canlog_dbc: {len(frames)} frames decoded, {len(ids)} ids, {len(errors)} violations")
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
