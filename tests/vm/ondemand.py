#!/usr/bin/python3
"""The camera on demand, measured from outside the daemon: which of its file descriptors point
at the device (/proc/PID/fd), what its clients hear, and how long each change took. Prints what
it found as one JSON object, for tests/vm/main.rs (it asserts; this only measures).

Usage: ondemand.py MODE CAMSCROLL SOCKET PID CLOSE_S [DEVICE_PREFIX]
  MODE subscriber    no client consumes, then a subscriber comes and goes (CYCLES times), then
                     pause and resume with a subscriber
  MODE wheel         the virtual wheel is the consumer (--uinput): open with no client, closed
                     by `ctl pause`, open again on `ctl resume`, then `ctl toggle` twice
  MODE wheel-paused  the wheel with scroll.start_paused: closed from the start, `ctl toggle`
                     opens it, `ctl toggle` closes it
DEVICE_PREFIX: what a descriptor of the source points at (default /dev/video)."""
import json, os, socket, subprocess, sys, threading, time

MODE, CAMSCROLL, SOCK, PID = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])
CLOSE_S = float(sys.argv[5])
PREFIX = sys.argv[6] if len(sys.argv) > 6 else "/dev/video"
CYCLES = 5
LIMIT = 20.0  # a hang bound for every wait: the test judges the times


def fds():
    """What the daemon's descriptors of the source point at."""
    found = []
    for fd in os.listdir(f"/proc/{PID}/fd"):
        try:
            target = os.readlink(f"/proc/{PID}/fd/{fd}")
        except OSError:
            continue
        if target.startswith(PREFIX):
            found.append(target)
    return found


def until(cond, t0=None, limit=LIMIT):
    """Polls cond every 10 ms; seconds from t0 (default now) until it held, or None."""
    t0 = time.monotonic() if t0 is None else t0
    while time.monotonic() - t0 < limit:
        if cond():
            return round(time.monotonic() - t0, 3)
        time.sleep(0.01)
    return None


def stays(cond, seconds):
    """Whether cond holds at every 50 ms sample for that long."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < seconds:
        if not cond():
            return False
        time.sleep(0.05)
    return True


def ctl(*args):
    """`camscroll ctl ARGS`: its exit status and output."""
    p = subprocess.run([CAMSCROLL, "ctl", "--socket", SOCK, *args], capture_output=True,
                       text=True, timeout=LIMIT)
    return {"rc": p.returncode, "out": p.stdout.strip(), "err": p.stderr.strip()}


def ctl_until(r, action, cond, key):
    """`ctl ACTION` into r[action...], and into r[key] the seconds from sending it until cond."""
    t0 = time.monotonic()
    r[action] = ctl(action)
    r[key] = until(cond, t0)


def status():
    return json.loads(ctl("status")["out"])


def brief(st):
    """The on-demand fields of a status snapshot."""
    keys = ("state", "source_open", "consumers", "clients", "scrolls", "frames")
    return {k: st.get(k) for k in keys}


class Client:
    """A connection whose messages a thread stamps (time.monotonic()) and keeps."""

    def __init__(self):
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        self.sock.connect(SOCK)
        self.msgs = []
        self.lock = threading.Lock()
        self.thread = threading.Thread(target=self.read, daemon=True)
        self.thread.start()
        self.wait(lambda m: m["type"] == "hello")

    def read(self):
        buf = b""
        while True:
            try:
                chunk = self.sock.recv(65536)
            except OSError:
                return
            if not chunk:
                return
            buf += chunk
            *done, buf = buf.split(b"\n")
            now = time.monotonic()
            with self.lock:
                self.msgs.extend((now, json.loads(l)) for l in done if l.strip())

    def send(self, obj):
        self.sock.sendall(json.dumps(obj).encode() + b"\n")
        return time.monotonic()

    def wait(self, pred, since=0.0, limit=LIMIT):
        """The first (time, message) after `since` that pred accepts."""
        t0 = time.monotonic()
        while time.monotonic() - t0 < limit:
            with self.lock:
                for t, m in self.msgs:
                    if t >= since and pred(m):
                        return t, m
            time.sleep(0.005)
        return None, None

    def states(self):
        with self.lock:
            return [m["state"] for _, m in self.msgs if m["type"] == "status"]

    def close(self):
        self.sock.shutdown(socket.SHUT_RDWR)
        self.sock.close()


def is_open():
    return bool(fds())


def is_closed():
    return not fds()


def tracking(m):
    return m["type"] == "motion" and m["state"] == "tracking"


def cycle(n):
    """One subscriber: subscribe, the first motion line, the first tracking one, leave."""
    c = Client()
    t0 = c.send({"cmd": "subscribe", "streams": ["motion", "status"]})
    r = {"opened_after_s": until(is_open)}
    t1, _ = c.wait(lambda m: m["type"] == "motion", t0)
    t2, _ = c.wait(tracking, t0)
    r["first_motion_s"] = t1 and round(t1 - t0, 3)
    r["first_tracking_s"] = t2 and round(t2 - t0, 3)
    _, starting = c.wait(lambda m: m["type"] == "status" and m["state"] == "starting", t0, 1.0)
    r["starting_reason"] = starting and starting.get("reason")
    if n == 0:
        time.sleep(1.0)
        r["status_subscribed"] = brief(status())
        r["fds_subscribed"] = fds()
    c.close()
    r["closed_after_leave_s"] = until(is_closed)
    r["states"] = c.states()
    return r


def socket_pause_resume(r, subscriber=None):
    """Pause and resume sent over the socket (`ctl` spends most of its time starting): from
    the command to the device closed, to it open, and to the subscriber's tracking motion."""
    ctrl = Client()
    t0 = ctrl.send({"cmd": "pause"})
    r["socket_pause_closed_s"] = until(is_closed, t0)
    time.sleep(0.5)
    t0 = ctrl.send({"cmd": "resume"})
    r["socket_resume_open_s"] = until(is_open, t0)
    if subscriber:
        t1, _ = subscriber.wait(tracking, t0)
        r["socket_resume_tracking_s"] = t1 and round(t1 - t0, 3)
    ctrl.close()


def subscriber():
    r = {"closed_after_start_s": until(is_closed)}
    r["fds_idle"] = fds()
    r["status_idle"] = brief(status())
    # A client that connects, asks `get` and subscribes to `status` alone opens nothing.
    watcher = Client()
    watcher.send({"cmd": "subscribe", "streams": ["status"]})
    watcher.send({"cmd": "get"})
    r["closed_with_status_client"] = stays(is_closed, CLOSE_S + 1.0)
    r["cycles"] = [cycle(n) for n in range(CYCLES)]
    # Pause and resume while a subscriber stays.
    c = Client()
    t0 = c.send({"cmd": "subscribe", "streams": ["motion", "status"]})
    c.wait(tracking, t0)
    ctl_until(r, "pause", is_closed, "closed_after_pause_s")
    r["closed_while_paused"] = stays(is_closed, CLOSE_S + 1.0)
    r["status_paused"] = brief(status())
    t0 = time.monotonic()
    ctl_until(r, "resume", is_open, "opened_after_resume_s")
    t1, _ = c.wait(tracking, t0)
    r["tracking_after_resume_s"] = t1 and round(t1 - t0, 3)
    socket_pause_resume(r, c)
    r["subscriber_states"] = c.states()
    c.close()
    r["closed_after_last_leave_s"] = until(is_closed)
    r["watcher_states"] = watcher.states()
    watcher.close()
    return r


def wheel():
    """The wheel consumes: open with no client at all."""
    time.sleep(CLOSE_S + 1.0)
    r = {"fds_no_client": fds()}
    first = status()
    time.sleep(1.0)
    r["status_no_client"] = brief(first)
    r["status_no_client_later"] = brief(status())
    ctl_until(r, "pause", is_closed, "closed_after_pause_s")
    r["closed_while_paused"] = stays(is_closed, CLOSE_S + 1.0)
    r["status_paused"] = brief(status())
    t0 = time.monotonic()
    ctl_until(r, "resume", is_open, "opened_after_resume_s")
    r["tracking_after_resume_s"] = until(lambda: status()["state"] == "tracking", t0)
    r["open_after_resume"] = stays(is_open, CLOSE_S + 1.0)
    r["status_resumed"] = brief(status())
    r["toggle"] = [ctl("toggle")]
    r["closed_after_toggle_s"] = until(is_closed)
    r["toggle"].append(ctl("toggle"))
    r["opened_after_toggle_s"] = until(is_open)
    socket_pause_resume(r)
    return r


def wheel_paused():
    """The wheel with scroll.start_paused: nothing consumes until resumed."""
    r = {"closed_after_start_s": until(is_closed)}
    r["closed_while_paused"] = stays(is_closed, CLOSE_S + 1.0)
    r["status_paused"] = brief(status())
    r["toggle"] = [ctl("toggle")]
    r["opened_after_toggle_s"] = until(is_open)
    r["open_after_toggle"] = stays(is_open, CLOSE_S + 1.0)
    r["status_resumed"] = brief(status())
    r["toggle"].append(ctl("toggle"))
    r["closed_after_toggle_s"] = until(is_closed)
    return r


print(json.dumps({"subscriber": subscriber, "wheel": wheel, "wheel-paused": wheel_paused}[MODE]()))
