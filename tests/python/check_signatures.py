"""Checks every signed frame of .tlog files with pymavlink's own `check_signature` (run in its own
process: signing needs pymavlink's MAVLink 2 dialect, chosen by MAVLINK20=1 before import).
The check starts from timestamp 0, as a receiver that heard the flight live would have (read a
minute later, a receiver's own clock would call every stream stale).

usage: check_signatures.py KEY_HEX TLOG...   prints per system: accepted, rejected; exit 1 if any
frame was rejected."""

import os
import sys

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402


def check(path, key):
    m = mavutil.mavlink_connection(path, dialect="common")
    m.setup_signing(key, sign_outgoing=False)
    m.mav.signing.timestamp = 0
    accepted, rejected = {}, {}
    size = os.path.getsize(path)
    while True:
        msg = m.recv_msg()
        if msg is None:
            if m.f.tell() >= size:
                break
            continue
        if msg.get_type() == "BAD_DATA":
            raw = bytes(msg.data)
            sysid = raw[5] if len(raw) > 5 and raw[0] == 0xFD else -1
            rejected[sysid] = rejected.get(sysid, 0) + 1
        else:
            s = msg.get_srcSystem()
            accepted[s] = accepted.get(s, 0) + 1
    return accepted, rejected, m.mav.signing.sig_count


def main():
    key = bytes.fromhex(sys.argv[1])
    bad = False
    for path in sys.argv[2:]:
        accepted, rejected, checked = check(path, key)
        print(f"{path}: {checked} signatures checked; accepted by system {accepted}; rejected {rejected}")
        bad = bad or bool(rejected) or checked == 0
    sys.exit(1 if bad else 0)


if __name__ == "__main__":
    main()
