#!/bin/sh
# A camscroll client in one line of shell: subscribe, then print the JSON lines as they come
# (ignoreeof keeps the request side open; socat ends when the daemon closes the connection).
# Usage: examples/socat.sh [SOCKET]   (needs socat: apt-get install socat)
echo '{"cmd":"subscribe","streams":["scroll","status"]}' | socat -,ignoreeof "UNIX-CONNECT:${1:-${XDG_RUNTIME_DIR:-/run}/camscroll.sock}"
