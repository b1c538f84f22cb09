"""A ground-station session against dynsoar-sitl with pymavlink.

Usage: session.py GCS_PORT. Prints one JSON object with what was seen:
the first heartbeat, the GUIDED mode change, and WIND / BATTERY_STATUS samples with the
telemetry around them (for the Rust side to check against the library's models).
"""
import json
import sys
import time

from pymavlink import mavutil

port = int(sys.argv[1])
m = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255, source_component=190)
hb = m.wait_heartbeat(timeout=20)
if hb is None:
    print(json.dumps({"error": "no heartbeat"}))
    sys.exit(1)
out = {
    "heartbeat": {
        "type": hb.type,
        "autopilot": hb.autopilot,
        "base_mode": hb.base_mode,
        "custom_mode": hb.custom_mode,
        "srcSystem": hb.get_srcSystem(),
        "srcComponent": hb.get_srcComponent(),
        "mavlink20": m.mavlink20(),
    },
    "mode_before": m.flightmode,
}

m.set_mode_apm("GUIDED")
ack = None
hb_after = None
t0 = time.time()
while time.time() - t0 < 10 and hb_after is None:
    msg = m.recv_match(type=["COMMAND_ACK", "HEARTBEAT"], blocking=True, timeout=1)
    if msg is None:
        continue
    if msg.get_type() == "COMMAND_ACK" and ack is None:
        ack = {"command": msg.command, "result": msg.result}
    elif msg.get_type() == "HEARTBEAT" and ack is not None:
        hb_after = {"custom_mode": msg.custom_mode, "flightmode": m.flightmode}
out["ack"] = ack
out["heartbeat_after"] = hb_after

last = {}
winds = []
batteries = []
t0 = time.time()
while time.time() - t0 < 30 and (len(winds) < 6 or len(batteries) < 12):
    msg = m.recv_match(blocking=True, timeout=1)
    if msg is None:
        continue
    t = msg.get_type()
    if t in ("ATTITUDE", "GLOBAL_POSITION_INT", "VFR_HUD", "SYSTEM_TIME"):
        last[t] = msg.to_dict()
    elif t == "WIND" and "GLOBAL_POSITION_INT" in last:
        winds.append({"wind": msg.to_dict(), "gpi": last["GLOBAL_POSITION_INT"]})
    elif t == "BATTERY_STATUS" and len(last) == 4:
        batteries.append({"battery": msg.to_dict(), **{k.lower(): v for k, v in last.items()}})
out["winds"] = winds
out["batteries"] = batteries
print(json.dumps(out))
