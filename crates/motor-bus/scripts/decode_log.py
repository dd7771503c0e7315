#!/usr/bin/env python3
"""Decode a candump -L session log against the copycat DBC with cantools.

usage: decode_log.py DBC LOG [--quiet]

Prints every frame decoded (unless --quiet) and a summary; exits 1 if any frame of the log
has no message in the DBC or fails to decode, or if the DBC's MIT bit layout does not match
the golden frame of can-motor-protocol.md. Needs python3 and `pip install cantools`.
"""
import re
import sys
from collections import Counter

import cantools

LINE = re.compile(r"^\((\d+)\.(\d{6})\)\s+(\S+)\s+([0-9A-Fa-f]{3}|[0-9A-Fa-f]{8})#(R\d?|[0-9A-Fa-f.]*)")
CAN_ERR_FLAG = 0x20000000
SPECIAL = {0xFC: "ENTER_MOTOR_MODE", 0xFD: "EXIT_MOTOR_MODE", 0xFE: "SET_ZERO"}


def layout_check(db):
    """MIT_CMD_01 is an AK80-9 in mit-22: the doc's golden frame must decode to its values."""
    try:
        msg = db.get_message_by_name("MIT_CMD_01")
    except KeyError:
        return True
    golden = bytes([0x8A, 0x3D, 0x85, 0x10, 0xA4, 0x33, 0x38, 0x71])
    want = {"p_des": 1.0, "v_des": 2.0, "kp": 20.0, "kd": 1.0, "t_ff": 1.0}
    got = msg.decode(golden, decode_choices=False)
    for name, value in want.items():
        sig = msg.get_signal_by_name(name)
        if abs(got[name] - value) > abs(sig.scale) * 1.0001:
            print(f"layout check FAILED: {name} decodes to {got[name]}, expected {value}")
            return False
    return True


def main(argv):
    args = [a for a in argv[1:] if not a.startswith("--")]
    quiet = "--quiet" in argv
    if len(args) != 2:
        print(__doc__)
        return 2
    db = cantools.database.load_file(args[0])
    ok = layout_check(db)
    counts, undecoded, errors, special = Counter(), 0, 0, 0
    with open(args[1]) as f:
        for n, line in enumerate(f, 1):
            line = line.strip()
            if not line:
                continue
            m = LINE.match(line)
            if not m:
                print(f"{args[1]}:{n}: not a candump -L line: {line}")
                undecoded += 1
                continue
            can_id = int(m.group(4), 16)
            payload = m.group(5)
            if can_id & CAN_ERR_FLAG:
                errors += 1
                if not quiet:
                    print(f"{line}  -> error frame, class {can_id & 0x1FFFFFFF:#x}")
                continue
            data = b"" if payload.startswith("R") else bytes.fromhex(payload.replace(".", ""))
            if len(data) == 8 and data[:7] == b"\xff" * 7 and data[7] in SPECIAL:
                special += 1
                counts[SPECIAL[data[7]]] += 1
                if not quiet:
                    print(f"{line}  -> motor {can_id}: {SPECIAL[data[7]]}")
                continue
            try:
                msg = db.get_message_by_frame_id(can_id)
                values = msg.decode(data, decode_choices=True, allow_truncated=True)
            except Exception as e:  # unknown id or undecodable payload
                print(f"{args[1]}:{n}: cannot decode {line}: {e}")
                undecoded += 1
                continue
            counts[msg.name] += 1
            if not quiet:
                shown = ", ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in values.items())
                print(f"{line}  -> {msg.name}: {shown}")
    total = sum(counts.values())
    print(f"decoded: {total} frames ({special} special MIT frames), error frames: {errors}, undecoded: {undecoded}")
    for name, c in sorted(counts.items()):
        print(f"  {name}: {c}")
    print("layout check: " + ("ok" if ok else "FAILED"))
    return 0 if ok and undecoded == 0 else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv))
