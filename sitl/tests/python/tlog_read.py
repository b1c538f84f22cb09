"""Read a tlog written by dynsoar-sitl with pymavlink; print counts and whether the
timestamps are monotonic. Usage: tlog_read.py FILE."""
import json
import sys

from pymavlink import mavutil

m = mavutil.mavlink_connection(sys.argv[1])
counts = {}
last_ts = None
monotonic = True
n = 0
first = None
while True:
    msg = m.recv_match()
    if msg is None:
        break
    if msg.get_type() == "BAD_DATA":
        counts["BAD_DATA"] = counts.get("BAD_DATA", 0) + 1
        continue
    ts = msg._timestamp
    if first is None:
        first = ts
    if last_ts is not None and ts < last_ts:
        monotonic = False
    last_ts = ts
    n += 1
    counts[msg.get_type()] = counts.get(msg.get_type(), 0) + 1
print(json.dumps({"n": n, "monotonic": monotonic, "first": first, "last": last_ts, "counts": counts}))
