#!/usr/bin/env python3
"""Plot a dynsoar tlog (the companion's or the SITL's) to PNG with pymavlink + matplotlib:
height (GLOBAL_POSITION_INT.relative_alt), battery energy consumed (BATTERY_STATUS id 0,
energy_consumed in hJ) and the companion's DS_* NAMED_VALUE_FLOAT values, against the
autopilot's flight time (time_boot_ms).

usage: tools/plot_tlog.py FILE.tlog [-o OUT.png] [--names DS_STATE,DS_VR,...]
"""
import argparse
import collections
import sys

from pymavlink import mavutil


def read(path):
    m = mavutil.mavlink_connection(path)
    t = None
    boot0 = None
    h, e = [], []
    ds = collections.defaultdict(list)
    while True:
        msg = m.recv_match()
        if msg is None:
            break
        typ = msg.get_type()
        if typ in ("ATTITUDE", "GLOBAL_POSITION_INT"):
            b = msg.time_boot_ms * 1e-3
            if boot0 is None:
                boot0 = b
            t = b - boot0
        if t is None:
            continue
        if typ == "GLOBAL_POSITION_INT":
            h.append((t, msg.relative_alt * 1e-3))
        elif typ == "BATTERY_STATUS" and msg.id == 0 and msg.energy_consumed >= 0:
            e.append((t, msg.energy_consumed * 100.0 * 1e-3))
        elif typ == "NAMED_VALUE_FLOAT" and msg.name.startswith("DS_"):
            ds[msg.name].append((t, msg.value))
    return h, e, ds


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("tlog")
    ap.add_argument("-o", "--out", default=None, help="PNG path (default: TLOG.png)")
    ap.add_argument(
        "--names",
        default="DS_STATE,DS_VR,DS_P,DS_P_NET,DS_E_CYC,DS_E_MEAS",
        help="comma-separated DS_* names to plot",
    )
    a = ap.parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    h, e, ds = read(a.tlog)
    names = [n for n in a.names.split(",") if n in ds]
    rows = 2 + len(names)
    fig, axes = plt.subplots(rows, 1, figsize=(11, 2.2 * rows), sharex=True)
    if h:
        axes[0].plot(*zip(*h), lw=0.8)
    axes[0].set_ylabel("h, m")
    if e:
        axes[1].plot(*zip(*e), color="tab:red")
    axes[1].set_ylabel("battery used, kJ")
    for ax, n in zip(axes[2:], names):
        ax.plot(*zip(*ds[n]), ".-", ms=2, lw=0.8)
        ax.set_ylabel(n)
    axes[-1].set_xlabel("flight time, s")
    fig.suptitle(a.tlog)
    fig.tight_layout()
    out = a.out or (a.tlog + ".png")
    fig.savefig(out, dpi=90)
    print(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
