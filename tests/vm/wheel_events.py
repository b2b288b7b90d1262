#!/usr/bin/python3
"""Reads a virtual wheel's events from /dev/input/eventN until the device goes away, and prints
their totals as JSON: what the VM test compares with the scroll deltas the daemon emitted.
Usage: wheel_events.py /dev/input/eventN READY_FILE"""
import errno, json, os, struct, sys

EV_SYN, EV_REL, SYN_REPORT = 0, 2, 0
CODES = {6: "hwheel", 8: "wheel", 11: "wheel_hi_res", 12: "hwheel_hi_res"}
EVENT = struct.Struct("llHHi")  # struct input_event on 64-bit Linux

fd = os.open(sys.argv[1], os.O_RDONLY)
open(sys.argv[2], "w").write("ready\n")
totals = {name: 0 for name in CODES.values()}
other, reports, mixed, empty = 0, 0, 0, 0
axes = set()
buf = b""
while True:
    try:
        chunk = os.read(fd, EVENT.size * 64)
    except OSError as e:
        if e.errno == errno.ENODEV:
            break
        raise
    if not chunk:
        break
    buf += chunk
    while len(buf) >= EVENT.size:
        _, _, typ, code, value = EVENT.unpack_from(buf)
        buf = buf[EVENT.size:]
        if typ == EV_SYN and code == SYN_REPORT:
            reports += 1
            mixed += len(axes) > 1
            empty += not axes
            axes = set()
        elif typ == EV_REL and code in CODES:
            totals[CODES[code]] += value
            axes.add("v" if code in (8, 11) else "h")
        else:
            other += 1
print(json.dumps({**totals, "reports": reports, "mixed_reports": mixed,
                  "empty_reports": empty, "other_events": other}))
