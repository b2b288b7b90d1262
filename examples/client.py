#!/usr/bin/env python3
"""A camscroll client in Python, standard library only: prints each scroll delta and the
running total. Usage: client.py [SOCKET] (default $XDG_RUNTIME_DIR/camscroll.sock)."""
import json, os, socket, sys

path = sys.argv[1] if len(sys.argv) > 1 else os.path.join(
    os.environ.get("XDG_RUNTIME_DIR", "/run"), "camscroll.sock")
sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
sock.connect(path)
sock.sendall(b'{"cmd":"subscribe","streams":["scroll","status"]}\n')
x = y = 0.0
for line in sock.makefile("r", encoding="utf-8"):
    msg = json.loads(line)
    if msg["type"] == "scroll":
        x, y = x + msg["dx"], y + msg["dy"]
        print(f"scroll {msg['dx']:+.2f} {msg['dy']:+.2f} total {x:+.2f} {y:+.2f}", flush=True)
    elif msg["type"] == "status":
        print(f"status {msg['state']} {msg.get('reason', '')}", flush=True)
