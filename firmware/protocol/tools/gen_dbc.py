#!/usr/bin/env python3
"""Writes firmware/protocol/dservo.dbc: every frame of the dservo drive protocol for joints 1..6
(drive bus) and of the system bus between the supervisor (node 0x7F) and the joint controllers
(nodes 0x41..0x46).

The layouts are those of include/dservo/protocol/*.hpp and README.md. The unit test
tests/protocol/dbc_test.cpp parses the generated file and decodes frames built by the C++
encoders, so a change of layout that is not carried here fails the test.

Usage: gen_dbc.py [--voltage-lsb-uV N] [output]
  output             default: dservo.dbc next to this script's parent folder
  --torque-lsb-uNm N the joint controllers' torque offset resolution 0x2104 in uN m per LSB
                     (1..1000000, default 10000 = 0.01 N m) for KA_TorqueOffset.
  --voltage-lsb-uV N the drives' target voltage resolution 0x2012 in uV per LSB (1..100000,
                     default 1000 = 1 mV). The committed dservo.dbc is the default; a bus whose
                     drives are configured with another resolution (e.g. 20000 for the textbook
                     arm's +-600 V) needs its own DBC, generated with this option, so that
                     CMD_TargetVoltage decodes in volts.
"""
import argparse
import pathlib

JOINTS = range(1, 7)
CONTROLLER_BASE = 0x40


def num(x):
    """A DBC number: integers without exponent, fractions exactly as Python reprs them; a string
    is taken as written (exact decimal extremes such as 214.7483647)."""
    if isinstance(x, str):
        return x
    x = float(x)
    return str(int(x)) if x.is_integer() else repr(x)


def sg(name, start, length, signed=False, factor=1, offset=0, lo=None, hi=None, unit="",
       rx="Vector__XXX", mux=""):
    if lo is None:
        lo = -(1 << (length - 1)) * factor + offset if signed else offset
        hi = ((1 << (length - 1)) - 1) * factor + offset if signed else ((1 << length) - 1) * factor + offset
    sign = "-" if signed else "+"
    mux = f" {mux}" if mux else ""
    return f' SG_ {name}{mux} : {start}|{length}@1{sign} ({num(factor)},{num(offset)}) [{num(lo)}|{num(hi)}] "{unit}" {rx}'


def bo(can_id, name, dlc, tx, signals):
    return "\n".join([f"BO_ {can_id} {name}: {dlc} {tx}"] + signals) + "\n"


SUPERVISOR = 0x7F
I32 = "214.7483647"  # 2147483647 x 1e-7 rad, the symmetric int32 extreme, exactly


def e2e(prefix, rx):
    return [sg(f"{prefix}_Crc", 0, 8, rx=rx), sg(f"{prefix}_AliveCounter", 8, 4, lo=0, hi=14, rx=rx)]


def system_bus(msgs, comments, values, j, c, t_lsb, t_max, lsb_unm):
    """The frames of joint controller j on the system bus (controller_od mappings)."""
    n = CONTROLLER_BASE + j
    sup = "Supervisor"
    def add(base, name, dlc, tx, signals, what):
        cob = base + n
        msgs.append(bo(cob, f"{name}_{c}", dlc, tx, signals))
        comments.append(f'CM_ BO_ {cob} "{what} of joint controller {j} (node 0x{n:02X}), system bus'
                        + (f', E2E protected (CRC-8 SAE J1850 over Data ID 0x{0xD000 | cob:04X} and bytes 1..{dlc - 1})' if base not in (0x080, 0x580, 0x600) else '') + '.";')
        return cob
    add(0x080, "EMCY", 8, c, [sg("EMCY_ErrorCode", 0, 16, rx=sup), sg("EMCY_ErrorRegister", 16, 8, rx=sup),
                              sg("EMCY_ManufacturerData", 24, 40, rx=sup)], "Emergency")
    cob = add(0x180, "SYS_TPDO1_Status", 8, c, e2e("STS", sup) + [
        sg("STS_GapCounter", 12, 4, rx=sup),
        sg("STS_Statusword", 16, 16, rx=sup),
        sg("STS_ModeDisplay", 32, 8, signed=True, rx=sup),
        sg("STS_FollowingError", 40, 16, signed=True, factor=1e-6, lo="-0.032767", hi="0.032767",
           unit="rad", rx=sup),
        sg("STS_ErrorRegister", 56, 8, rx=sup)], "TPDO1 status (own slot, every 0x1800 sub 2 SYNCs)")
    values.append(f'VAL_ {cob} STS_ModeDisplay 0 "None" 1 "ProfilePosition" 8 "CyclicSyncPosition" ;')
    cob = add(0x200, "SYS_RPDO1_Command", 6, sup, e2e("SCMD", c) + [
        sg("SCMD_SetpointId", 12, 4, rx=c),
        sg("SCMD_Controlword", 16, 16, rx=c),
        sg("SCMD_Mode", 32, 8, signed=True, lo=0, hi=8, rx=c),
        sg("SCMD_StartSync", 40, 8, lo=0, hi=240, rx=c)], "RPDO1 command (on change)")
    values.append(f'VAL_ {cob} SCMD_Mode 0 "None" 1 "ProfilePosition" 8 "CyclicSyncPosition" ;')
    add(0x280, "SYS_TPDO2_Position", 8, c, e2e("SPOS", sup) + [
        sg("SPOS_AcceptedSetpointId", 12, 4, rx=sup),
        sg("SPOS_PositionActual", 16, 32, signed=True, factor=1e-7, lo="-214.7483648", hi=I32,
           unit="rad", rx=sup),
        sg("SPOS_ErrorCode", 48, 16, rx=sup)], "TPDO2 position actual and error code (own slot)")
    add(0x300, "SYS_RPDO2_Setpoint", 8, sup, e2e("SSP", c) + [
        sg("SSP_SetpointId", 12, 4, rx=c),
        sg("SSP_TargetPosition", 16, 32, signed=True, factor=1e-7, lo="-" + I32, hi=I32,
           unit="rad", rx=c),
        sg("SSP_Duration", 48, 16, unit="ms", rx=c)], "RPDO2 profile position set-point")
    add(0x400, "SYS_RPDO3_KnotA", 8, sup, e2e("KA", c) + [
        sg("KA_TagLow", 12, 4, rx=c),
        sg("KA_Position", 16, 32, signed=True, factor=1e-7, lo="-" + I32, hi=I32, unit="rad", rx=c),
        sg("KA_TorqueOffset", 48, 16, signed=True, factor=t_lsb, lo=-t_max, hi=t_max, unit="N.m",
           rx=c)], f"RPDO3 stream knot part A (torque offset {lsb_unm} uN m per LSB = 0x2104)")
    add(0x500, "SYS_RPDO4_KnotB", 8, sup, e2e("KB", c) + [
        sg("KB_TagHigh", 12, 4, rx=c),
        sg("KB_Velocity", 16, 32, signed=True, factor=1e-6, lo="-2147.483647", hi="2147.483647",
           unit="rad/s", rx=c),
        sg("KB_Acceleration", 48, 16, signed=True, factor=0.001, lo=-32.767, hi=32.767,
           unit="rad/s^2", rx=c)], "RPDO4 stream knot part B")
    for base, name, tx, rx, what in ((0x580, "SDO_Tx", c, sup, "server to client"),
                                     (0x600, "SDO_Rx", sup, c, "client to server")):
        msgs.append(bo(base + n, f"{name}_{c}", 8, tx, [
            sg("SDO_CommandSpecifier", 0, 8, rx=rx),
            sg("SDO_Index", 8, 16, rx=rx),
            sg("SDO_SubIndex", 24, 8, rx=rx),
            sg("SDO_Data", 32, 32, rx=rx),
        ]))
        comments.append(f'CM_ BO_ {base + n} "Expedited SDO of joint controller {j}, {what}, system bus.";')


def main():
    ap = argparse.ArgumentParser(description="Write the DBC of the dservo drive protocol.")
    ap.add_argument("output", nargs="?",
                    default=str(pathlib.Path(__file__).resolve().parent.parent / "dservo.dbc"))
    ap.add_argument("--voltage-lsb-uV", dest="lsb_uv", type=int, default=1000,
                    help="target voltage resolution 0x2012, uV per LSB (1..100000)")
    ap.add_argument("--torque-lsb-uNm", dest="lsb_unm", type=int, default=10000,
                    help="torque offset resolution 0x2104, uN m per LSB (1..1000000)")
    args = ap.parse_args()
    if not 1 <= args.lsb_uv <= 100000:
        ap.error(f"--voltage-lsb-uV {args.lsb_uv}: allowed range 1..100000")
    if not 1 <= args.lsb_unm <= 1000000:
        ap.error(f"--torque-lsb-uNm {args.lsb_unm}: allowed range 1..1000000")
    t_lsb = args.lsb_unm / 1e6
    t_max = 32767 * args.lsb_unm / 1e6
    out = pathlib.Path(args.output)
    v_lsb = args.lsb_uv / 1e6  # decimal division: 1000 -> 0.001 exactly as written
    v_max = 32767 * args.lsb_uv / 1e6
    drives = [f"Drive{j}" for j in JOINTS]
    ctrls = [f"Controller{j}" for j in JOINTS]
    msgs = []
    comments = []
    values = []

    msgs.append(bo(0x000, "NMT", 2, "Vector__XXX", [
        sg("NMT_Command", 0, 8, lo=1, hi=130, rx=",".join(drives)),
        sg("NMT_NodeId", 8, 8, lo=0, hi=127, rx=",".join(drives)),
    ]))
    comments.append('CM_ BO_ 0 "NMT module control (CiA 301); NMT_NodeId 0 = all nodes.";')
    values.append('VAL_ 0 NMT_Command 1 "Start" 2 "Stop" 128 "EnterPreOperational" '
                  '129 "ResetNode" 130 "ResetCommunication" ;')

    msgs.append(bo(0x080, "SYNC", 1, "Vector__XXX", [
        sg("SYNC_Counter", 0, 8, lo=1, hi=240, rx=",".join(drives + ctrls)),
    ]))
    comments.append('CM_ BO_ 128 "SYNC with counter 1..0x1019 (CiA 301); lockstep cycle number.";')

    for j in JOINTS:
        d, c = f"Drive{j}", f"Controller{j}"
        emcy = 0x080 + j
        msgs.append(bo(emcy, f"EMCY_{d}", 8, d, [
            sg("EMCY_ErrorCode", 0, 16, rx=c),
            sg("EMCY_ErrorRegister", 16, 8, rx=c),
            sg("EMCY_ManufacturerData", 24, 40, rx=c),
        ]))
        comments.append(f'CM_ BO_ {emcy} "Emergency of drive {j}: CiA 301/402 error code, error register 0x1001.";')

        tpdo1 = 0x180 + j
        msgs.append(bo(tpdo1, f"TPDO1_Feedback_{d}", 8, d, [
            sg("FB_Crc", 0, 8, rx=c),
            sg("FB_AliveCounter", 8, 4, lo=0, hi=14, rx=c),
            sg("FB_State", 12, 3, rx=c),
            sg("FB_WarningOrLimit", 15, 1, rx=c),
            sg("FB_Position", 16, 32, signed=True, unit="counts", rx=c),
            sg("FB_Velocity", 48, 16, signed=True, factor=15.625, lo=-511984.375, hi=511984.375,
               unit="counts/s", rx=c),
        ]))
        comments.append(f'CM_ BO_ {tpdo1} "TPDO1 of drive {j}, on every SYNC, E2E protected (CRC-8 SAE J1850 over Data ID 0x{0xD000 | tpdo1:04X} and bytes 1..7); bound to its SYNC cycle: FB_AliveCounter = SYNC_Counter mod 15.";')
        comments.append(f'CM_ SG_ {tpdo1} FB_AliveCounter "The SYNC counter of the cycle mod 15 (0x1019 a multiple of 15); a receiver accepts it only in that cycle.";')
        values.append(f'VAL_ {tpdo1} FB_State 0 "NotReadyToSwitchOn" 1 "SwitchOnDisabled" '
                      '2 "ReadyToSwitchOn" 3 "SwitchedOn" 4 "OperationEnabled" 5 "QuickStopActive" '
                      '6 "FaultReactionActive" 7 "Fault" ;')

        rpdo1 = 0x200 + j
        msgs.append(bo(rpdo1, f"RPDO1_Command_{d}", 6, c, [
            sg("CMD_Crc", 0, 8, rx=d),
            sg("CMD_AliveCounter", 8, 4, lo=0, hi=14, rx=d),
            sg("CMD_SetpointKind", 12, 4, lo=0, hi=1, rx=d, mux="M"),
            sg("CMD_Controlword", 16, 16, rx=d),
            sg("CMD_TargetVoltage", 32, 16, signed=True, factor=v_lsb, lo=-v_max, hi=v_max,
               unit="V", rx=d, mux="m0"),
            sg("CMD_TargetTorque", 32, 16, signed=True, factor=0.1, lo=-3276.7, hi=3276.7,
               unit="%", rx=d, mux="m1"),
        ]))
        comments.append(f'CM_ BO_ {rpdo1} "RPDO1 of drive {j}, every cycle, E2E protected (Data ID 0x{0xD000 | rpdo1:04X}); kind 0 = target voltage 0x2010 (mode -1, {args.lsb_uv} uV per LSB = object 0x2012), 1 = target torque 0x6071 (mode 10, % of rated torque 0x6076).";')
        comments.append(f'CM_ SG_ {rpdo1} CMD_AliveCounter "The SYNC counter of the cycle it answers mod 15; the drive accepts it only in that cycle, once (a repeated or late frame is counted and never acted on).";')
        values.append(f'VAL_ {rpdo1} CMD_SetpointKind 0 "Voltage" 1 "Torque" ;')

        tpdo2 = 0x280 + j
        msgs.append(bo(tpdo2, f"TPDO2_Status_{d}", 7, d, [
            sg("ST_Crc", 0, 8, rx=c),
            sg("ST_AliveCounter", 8, 4, lo=0, hi=14, rx=c),
            sg("ST_Statusword", 16, 16, rx=c),
            sg("ST_ModeDisplay", 32, 8, signed=True, rx=c),
            sg("ST_ErrorCode", 40, 16, rx=c),
        ]))
        comments.append(f'CM_ BO_ {tpdo2} "TPDO2 of drive {j}, on change: statusword 0x6041, mode display 0x6061, error code 0x603F; E2E protected (Data ID 0x{0xD000 | tpdo2:04X}).";')

        for base, name, tx, rx, what in ((0x580, "SDO_Tx", d, c, "server to client"),
                                         (0x600, "SDO_Rx", c, d, "client to server")):
            msgs.append(bo(base + j, f"{name}_{d}", 8, tx, [
                sg("SDO_CommandSpecifier", 0, 8, rx=rx),
                sg("SDO_Index", 8, 16, rx=rx),
                sg("SDO_SubIndex", 24, 8, rx=rx),
                sg("SDO_Data", 32, 32, rx=rx),
            ]))
            comments.append(f'CM_ BO_ {base + j} "Expedited SDO of drive {j}, {what}; SDO_Data holds the value or the abort code.";')

        system_bus(msgs, comments, values, j, c, t_lsb, t_max, args.lsb_unm)

        for node, name, tx, rx in ((j, f"Heartbeat_{d}", d, c),
                                   (CONTROLLER_BASE + j, f"Heartbeat_{c}", c, f"{d},Supervisor")):
            hb = 0x700 + node
            msgs.append(bo(hb, name, 1, tx, [sg("HB_State", 0, 7, lo=0, hi=127, rx=rx),
                                             sg("HB_Toggle", 7, 1, rx=rx)]))
            values.append(f'VAL_ {hb} HB_State 0 "BootUp" 4 "Stopped" 5 "Operational" 127 "PreOperational" ;')

    msgs.append(bo(0x700 + SUPERVISOR, "Heartbeat_Supervisor", 1, "Supervisor", [
        sg("HB_State", 0, 7, lo=0, hi=127, rx=",".join(ctrls)),
        sg("HB_Toggle", 7, 1, rx=",".join(ctrls))]))
    comments.append(f'CM_ BO_ {0x700 + SUPERVISOR} "Heartbeat of the supervisor (node 0x7F) on the system bus; consumed by every joint controller (0x1016).";')
    values.append(f'VAL_ {0x700 + SUPERVISOR} HB_State 0 "BootUp" 4 "Stopped" 5 "Operational" 127 "PreOperational" ;')
    text = ['VERSION "dservo-protocol-1"', "", "NS_ :", "\tCM_", "\tVAL_", "", "BS_:", "",
            "BU_: " + " ".join(ctrls + drives + ["Supervisor"]), "", ""]
    text += msgs
    text += [""] + comments + [""] + values + [""]
    out.write_text("\n".join(text))


if __name__ == "__main__":
    main()
