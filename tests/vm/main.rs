//! camscroll against a real kernel driver: vivid, the kernel's virtual video test driver,
//! inside a VM (qemu in software emulation, Debian's kernel, the host's root read-only over
//! 9p). scripts/vm/prepare.sh makes the VM, scripts/vm/run.sh boots it and runs
//! tests/vm/vivid.sh inside; this test checks what that job left in its output directory.
//! A failing step fails the test with the VM's logs.

mod libinput;

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn read(out: &Path, name: &str) -> String {
    std::fs::read_to_string(out.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"))
}

fn lines(out: &Path, name: &str) -> Vec<Value> {
    read(out, name)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{name}: {l:?}: {e}")))
        .collect()
}

fn of<'a>(msgs: &'a [Value], t: &str) -> Vec<&'a Value> {
    msgs.iter().filter(|m| m["type"] == t).collect()
}

fn f(v: &Value, k: &str) -> f64 {
    v[k].as_f64().unwrap_or_else(|| panic!("{k} in {v}"))
}

/// The VM's logs, for a failure message.
fn logs(out: &Path) -> String {
    let mut s = String::new();
    for name in ["steps", "job.log", "console.log"] {
        if let Ok(text) = std::fs::read_to_string(out.join(name)) {
            let tail: Vec<&str> = text.lines().rev().take(60).collect();
            s.push_str(&format!("--- {name} (end)\n"));
            for l in tail.into_iter().rev() {
                s.push_str(l);
                s.push('\n');
            }
        }
    }
    s
}

/// One VM at a time: each takes both cores.
static VM: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// The prepared VM's cache directory and kernel version.
fn prepare() -> (PathBuf, String) {
    let cache = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("vm");
    let status = Command::new("bash")
        .arg(root().join("scripts/vm/prepare.sh"))
        .arg(&cache)
        .status()
        .unwrap();
    assert!(status.success(), "scripts/vm/prepare.sh failed");
    let version = std::fs::read_to_string(cache.join("kernel-version")).unwrap();
    (cache, version.trim().to_string())
}

#[test]
fn camscroll_on_the_kernels_vivid_driver() {
    let _one = VM.lock().unwrap_or_else(|e| e.into_inner());
    let (cache, version) = prepare();
    let out = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("vm-out");
    let _ = std::fs::remove_dir_all(&out);
    std::fs::create_dir_all(&out).unwrap();
    let job = out.with_extension("job.sh");
    std::fs::write(
        &job,
        format!(
            "B={}\nK={}\nV={}\nR={}\n{}",
            env!("CARGO_BIN_EXE_camscroll"),
            cache.join("kroot").display(),
            version,
            root().display(),
            std::fs::read_to_string(root().join("tests/vm/vivid.sh")).unwrap()
        ),
    )
    .unwrap();
    let run = Command::new("bash")
        .arg(root().join("scripts/vm/run.sh"))
        .arg(&cache)
        .arg(&job)
        .arg(&out)
        .arg("900")
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "the VM did not finish its job: {}\n{}",
        String::from_utf8_lossy(&run.stderr),
        logs(&out)
    );
    let steps = read(&out, "steps");
    assert!(
        steps.contains("done"),
        "the job stopped early\n{}",
        logs(&out)
    );
    let check = |ok: bool, what: String| assert!(ok, "{what}\n{}", logs(&out));

    // `devices` lists vivid's capture node only (its output and VBI nodes are skipped).
    let devices = read(&out, "devices.txt");
    check(
        devices.contains("devices exit 0"),
        format!("devices: {devices}"),
    );
    let listed: Vec<&str> = devices.lines().filter(|l| l.starts_with("/dev/")).collect();
    check(
        listed.len() == 1 && listed[0].starts_with("/dev/video0: vivid"),
        format!("listed: {listed:?}"),
    );
    check(
        devices.contains("GREY") && devices.contains("YUYV"),
        devices.clone(),
    );
    // vivid's webcam sizes, with fewer (slower) rates the larger they are: the pick is the
    // smallest raw mode at least tracker.max_width (320) wide reaching 30 fps, and says why.
    check(
        devices.contains("320x180 @ ") && devices.contains("1920x1080 @ "),
        devices.clone(),
    );
    check(
        devices.contains(
            "picked GREY 320x180 @ 30 fps: smallest raw mode ≥ 320 px wide reaching 30 fps",
        ),
        devices.clone(),
    );
    check(
        devices.contains("YUYV 320x180 @ 30 fps skipped: after GREY in source.formats"),
        devices.clone(),
    );
    let nv12 = read(&out, "devices-nv12.txt");
    check(
        nv12.contains("picked NV12 320x180 @ 30 fps: NV12 is the first of source.formats offered"),
        nv12.clone(),
    );
    check(
        nv12.contains("GREY 320x180 @ 30 fps skipped: later in source.formats"),
        nv12.clone(),
    );
    let wide = read(&out, "devices-640.txt");
    check(
        wide.contains("picked GREY 640x360 @ 30 fps: smallest raw mode ≥ 640 px wide"),
        wide.clone(),
    );
    let hd = read(&out, "devices-720p.txt");
    check(
        hd.contains("picked GREY 1280x720") && hd.contains("set to 1280x720, offered as it is"),
        hd.clone(),
    );
    // A size vivid does not list: asked for, and what vivid granted is used (and told).
    let odd = read(&out, "record-odd.err");
    check(
        odd.contains("exit 0")
            && odd.contains("picked GREY 333x250")
            && odd.contains("asked for GREY 333x250, the driver granted GREY 320x180"),
        format!("record-odd.err: {odd}"),
    );
    let header = read(&out, "record-odd.header");
    check(
        header.contains(" W320 H180 "),
        format!("record-odd.header: {header}"),
    );

    // Each movement of the test pattern, in three pixel formats. The pattern moving left is
    // what a camera moving right sees: scroll right (dx > 0); moving up: scroll down (dy > 0).
    for (fmt, expect) in [("default", "gray"), ("yuyv", "yuyv"), ("nv12", "nv12")] {
        for (phase, sx, sy) in [
            ("none", 0.0, 0.0),
            ("left", 1.0, 0.0),
            ("right", -1.0, 0.0),
            ("up", 0.0, 1.0),
            ("down", 0.0, -1.0),
        ] {
            let name = format!("{fmt}-{phase}.jsonl");
            let msgs = lines(&out, &name);
            let hello = of(&msgs, "hello");
            check(
                hello
                    .first()
                    .is_some_and(|h| h["source"]["pixel_format"] == expect),
                format!("{name}: {hello:?}"),
            );
            let motion = of(&msgs, "motion");
            check(
                motion.len() >= 20,
                format!("{name}: {} motion lines", motion.len()),
            );
            let tracking = motion.iter().filter(|m| m["state"] == "tracking").count();
            check(
                tracking * 10 >= motion.len() * 9,
                format!("{name}: {tracking} of {} tracking", motion.len()),
            );
            let scrolls = of(&msgs, "scroll");
            let (dx, dy) = scrolls
                .iter()
                .fold((0.0, 0.0), |(x, y), s| (x + f(s, "dx"), y + f(s, "dy")));
            if phase == "none" {
                check(
                    scrolls.is_empty(),
                    format!("{name}: scrolled at rest: {scrolls:?}"),
                );
                continue;
            }
            // Most frames scroll, along the right axis, the right way; the other axis stays.
            check(
                scrolls.len() * 10 >= motion.len() * 8,
                format!(
                    "{name}: {} scrolls for {} frames",
                    scrolls.len(),
                    motion.len()
                ),
            );
            let (along, across) = if sx != 0.0 {
                (dx * sx, dy)
            } else {
                (dy * sy, dx)
            };
            check(
                along > 2.0 * scrolls.len() as f64 && across.abs() < 0.05 * along,
                format!(
                    "{name}: scroll sum ({dx:.1}, {dy:.1}) for {} scrolls",
                    scrolls.len()
                ),
            );
        }
        let log = read(&out, &format!("daemon-{fmt}.log"));
        check(
            log.contains("daemon exit 0"),
            format!("daemon-{fmt}.log: {log}"),
        );
        // The daemon captures in the mode chosen by cost, and logs the choice and the grant.
        let code = if fmt == "default" {
            "GREY".to_string()
        } else {
            fmt.to_uppercase()
        };
        check(
            log.contains(&format!("picked {code} 320x180 @ 30 fps: "))
                && log.contains(&format!("the driver granted {code} 320x180 @ 30 fps")),
            format!("daemon-{fmt}.log: {log}"),
        );
        let status: Value = serde_json::from_str(&read(&out, &format!("status-{fmt}.json")))
            .unwrap_or_else(|e| panic!("status-{fmt}.json: {e}"));
        check(
            status["source"]["width"] == 320
                && status["source"]["height"] == 180
                && status["source"]["pixel_format"] == expect,
            format!("status-{fmt}.json: {status}"),
        );
        // `get` reports the size the camera runs at (none was configured), not the fallback.
        let got: Value = serde_json::from_str(&read(&out, &format!("get-source-{fmt}.json")))
            .unwrap_or_else(|e| panic!("get-source-{fmt}.json: {e}"));
        check(
            got["width"] == 320 && got["height"] == 180,
            format!("get-source-{fmt}.json: {got}"),
        );
    }

    // Unbinding the driver mid-stream: source_lost, then the camera is back and tracked again,
    // and scrolling resumes; same daemon, same client.
    let hot = lines(&out, "hotplug.jsonl");
    let states: Vec<&str> = of(&hot, "status")
        .iter()
        .map(|s| s["state"].as_str().unwrap())
        .collect();
    let lost = states.iter().position(|s| *s == "source_lost");
    check(lost.is_some(), format!("hotplug states: {states:?}"));
    let back = states[lost.unwrap()..]
        .iter()
        .position(|s| *s == "tracking");
    check(back.is_some(), format!("hotplug states: {states:?}"));
    let lost_seq = of(&hot, "status")
        .iter()
        .find(|s| s["state"] == "source_lost")
        .map(|s| s["t"].as_f64().unwrap())
        .unwrap();
    let after = of(&hot, "scroll")
        .iter()
        .filter(|s| f(s, "t") > lost_seq && f(s, "dx") > 0.0)
        .count();
    check(
        after >= 20,
        format!("{after} scrolls after the camera came back"),
    );
    let status: Value = serde_json::from_str(&read(&out, "status-hotplug.json")).unwrap();
    check(status["state"] == "tracking", format!("{status}"));
    check(
        status["source"]["path"] == "/dev/v4l/by-id/vivid-test-video-index0",
        format!("the stable name was not used: {status}"),
    );
    let log = read(&out, "daemon-hotplug.log");
    check(
        log.contains("the camera is back") && log.contains("daemon exit 0"),
        log.clone(),
    );

    // A device another program streams from: a clear error naming it, exit 1.
    let busy = read(&out, "busy.err");
    check(
        busy.contains("is busy") && busy.contains("v4l2-ctl") && busy.contains("exit 1"),
        format!("busy: {busy}"),
    );

    // A recording replays to the same motion, frame for frame.
    let rec_err = read(&out, "record.err");
    check(rec_err.contains("exit 0"), format!("record: {rec_err}"));
    let live = lines(&out, "record.jsonl");
    let again = lines(&out, "replay.jsonl");
    let key = |m: &&Value| {
        (
            m["vx"].to_string(),
            m["vy"].to_string(),
            m["state"].to_string(),
        )
    };
    let live: Vec<_> = of(&live, "motion").iter().map(key).collect();
    let again: Vec<_> = of(&again, "motion").iter().map(key).collect();
    check(live.len() == 60, format!("{} frames recorded", live.len()));
    check(live == again, format!("live {live:?}\nreplayed {again:?}"));

    // The virtual wheel. A user who cannot write /dev/uinput is told how to fix it.
    let denied = read(&out, "uinput-denied.err");
    check(
        denied.contains("not writable")
            && denied.contains("70-camscroll-uinput.rules")
            && denied.contains("exit 1"),
        format!("denied: {denied}"),
    );
    // What came out of /dev/input/eventN adds up to the scroll deltas the daemon emitted:
    // 60 px a notch, so 2 high-resolution units a pixel, the fraction carried (under one unit
    // left over per axis); the legacy notches are the whole multiples of 120; a frame's two
    // axes in one report (tests/vm/libinput.rs: why); the kernel's signs (dy > 0, the page scrolling down, is a negative wheel).
    let scrolls = lines(&out, "uinput-scroll.jsonl");
    let (dx, dy, n) = of(&scrolls, "scroll")
        .iter()
        .fold((0.0, 0.0, 0), |(x, y, n), m| {
            (x + f(m, "dx"), y + f(m, "dy"), n + 1)
        });
    let wheel: Value = serde_json::from_str(read(&out, "wheel.json").trim())
        .unwrap_or_else(|e| panic!("wheel.json: {e}\n{}", logs(&out)));
    let w = |k: &str| wheel[k].as_i64().unwrap();
    let what = format!("{n} scrolls, sum ({dx:.2}, {dy:.2}) px; wheel {wheel}");
    check(n > 50 && dx.abs() > 100.0 && dy.abs() > 100.0, what.clone());
    check(
        (w("wheel_hi_res") as f64 + 2.0 * dy).abs() < 1.0,
        format!("vertical: {what}"),
    );
    check(
        (w("hwheel_hi_res") as f64 - 2.0 * dx).abs() < 1.0,
        format!("horizontal: {what}"),
    );
    check(
        w("wheel") == w("wheel_hi_res") / 120 && w("hwheel") == w("hwheel_hi_res") / 120,
        format!("notches: {what}"),
    );
    check(
        w("empty_reports") == 0 && w("other_events") == 0,
        format!("reports: {what}"),
    );
    check(w("reports") > 50, format!("reports: {what}"));
}

/// The shipped system units under real systemd, booted in the VM from the host root with a
/// writable overlay (tests/vm/systemd-setup.sh installs them as a package would).
#[test]
fn the_shipped_units_under_real_systemd() {
    let _one = VM.lock().unwrap_or_else(|e| e.into_inner());
    let out = run_in_vm("vm-systemd-out", "tests/vm/systemd-job.sh", true);
    let logs = || all_logs(&out);
    let check = |ok: bool, what: String| assert!(ok, "{what}\n{}", logs());
    check(
        read(&out, "sd-steps").contains("done"),
        "the job stopped early".into(),
    );
    // The socket unit: mode 0660, group camscroll; the service not running before a client.
    check(
        read(&out, "sd-socket.txt").trim() == "660 camscroll socket",
        read(&out, "sd-socket.txt"),
    );
    check(
        read(&out, "sd-before.txt").contains("ActiveState=inactive"),
        read(&out, "sd-before.txt"),
    );
    // The first client started it; READY=1 made it active; STATUS= carries the state.
    let show = read(&out, "sd-show.txt");
    check(
        show.contains("ActiveState=active")
            && show.contains("SubState=running")
            && show.contains("NRestarts=0")
            && show.contains("StatusText=tracking"),
        show.clone(),
    );
    // Motion arrives (its direction is the vivid test's to check: vivid's 16x16 checkers alias
    // when a starved VM drops frames, and at the 320x180 the mode choice now picks a dropped
    // frame moves them far enough to read backwards).
    let watch = lines(&out, "sd-watch.jsonl");
    let dx: f64 = of(&watch, "scroll").iter().map(|s| f(s, "dx")).sum();
    check(
        of(&watch, "hello").len() == 1 && of(&watch, "scroll").len() >= 20 && dx.abs() > 40.0,
        format!("{} scrolls, dx sum {dx}", of(&watch, "scroll").len()),
    );
    let status: Value = serde_json::from_str(&read(&out, "sd-ctl-status.json")).unwrap();
    check(status["state"] == "tracking", format!("{status}"));
    let journal = read(&out, "sd-journal.txt");
    // Logged to the journal with fields (tracing-journald, prefix F_), not as text.
    check(journal.contains("F_ACTIVATED=true"), journal.clone());
    check(
        journal.contains("SYSLOG_IDENTIFIER=camscroll"),
        journal.clone(),
    );
    check(
        read(&out, "sd-reload.txt").contains("ActiveState=active"),
        read(&out, "sd-reload.txt"),
    );
    check(
        journal.contains("SIGHUP: configuration reloaded"),
        journal.clone(),
    );
    // Stopped cleanly, and no socket file left behind.
    let stopped = read(&out, "sd-stopped.txt");
    check(
        stopped.contains("ActiveState=inactive") && stopped.contains("Result=success"),
        stopped.clone(),
    );
    check(
        read(&out, "sd-after.txt").trim() == "gone",
        read(&out, "sd-after.txt"),
    );
    // `systemctl start` of the service itself.
    check(
        read(&out, "sd-started.txt").contains("ActiveState=active"),
        read(&out, "sd-started.txt"),
    );
    check(
        read(&out, "sd-started-status.json").contains("\"type\":\"status\""),
        read(&out, "sd-started-status.json"),
    );
    check(
        read(&out, "sd-after2.txt").trim() == "gone",
        read(&out, "sd-after2.txt"),
    );
    // The hardened service with the uinput drop-in makes the virtual wheel.
    check(
        read(&out, "sd-uinput.txt").contains("ActiveState=active"),
        read(&out, "sd-uinput.txt"),
    );
    check(
        read(&out, "sd-uinput-devices.txt").contains("camscroll wheel"),
        read(&out, "sd-uinput-devices.txt"),
    );
    check(
        journal.contains("virtual scroll wheel created"),
        journal.clone(),
    );
}

/// Boots the VM on `script` (a job under tests/vm/, with B, K, V and R prepended) and returns
/// its output directory, `target/tmp/NAME`. With `systemd`, `script` is the job run under
/// real systemd after tests/vm/systemd-setup.sh installed the shipped units.
fn run_in_vm(name: &str, script: &str, systemd: bool) -> PathBuf {
    let boot = if systemd {
        Boot::Systemd {
            setup: "tests/vm/systemd-setup.sh",
            vars: String::new(),
        }
    } else {
        Boot::Job {
            vars: String::new(),
        }
    };
    run_in_vm_with(name, script, boot, 900)
}

/// How a VM run boots.
pub(crate) enum Boot {
    /// The job (with `vars` and B, K, V, R prepended) is the VM's init script.
    Job { vars: String },
    /// `setup` (with `vars` and B, K, V, R prepended, tests/vm/systemd-boot.sh appended) runs
    /// before real systemd boots, which then runs the job as its only unit.
    Systemd { setup: &'static str, vars: String },
}

/// Boots the VM on `script` as `boot` says, allowing it `timeout_s`, and returns its output
/// directory, `target/tmp/NAME`.
pub(crate) fn run_in_vm_with(name: &str, script: &str, boot: Boot, timeout_s: u32) -> PathBuf {
    let (cache, version) = prepare();
    let out = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&out);
    std::fs::create_dir_all(&out).unwrap();
    let mut header = format!(
        "B={}\nK={}\nV={}\nR={}\n",
        env!("CARGO_BIN_EXE_camscroll"),
        cache.join("kroot").display(),
        version,
        root().display(),
    );
    let text = |path: &str| std::fs::read_to_string(root().join(path)).unwrap();
    let (body, mode) = match boot {
        Boot::Job { vars } => {
            header.push_str(&vars);
            (text(script), "job")
        }
        Boot::Systemd { setup, vars } => {
            std::fs::copy(root().join(script), out.join("systemd-job.sh")).unwrap();
            header.push_str(&vars);
            let boot = text("tests/vm/systemd-boot.sh");
            (format!("{}\n{boot}", text(setup)), "systemd")
        }
    };
    let job = out.with_extension("job.sh");
    std::fs::write(&job, format!("{header}{body}")).unwrap();
    let run = Command::new("bash")
        .arg(root().join("scripts/vm/run.sh"))
        .arg(&cache)
        .arg(&job)
        .arg(&out)
        .arg(timeout_s.to_string())
        .env("VM_MODE", mode)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "the VM did not finish its job: {}\n{}",
        String::from_utf8_lossy(&run.stderr),
        all_logs(&out)
    );
    out
}

/// [`logs`], and every finding of a systemd run (setup.log, sd-*, deb-*), for a failure
/// message.
fn all_logs(out: &Path) -> String {
    let mut s = logs(out);
    let mut names: Vec<String> = std::fs::read_dir(out)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n == "setup.log" || n.starts_with("sd-") || n.starts_with("deb-"))
        .collect();
    names.sort();
    for name in names {
        if let Ok(t) = std::fs::read_to_string(out.join(&name)) {
            let cut: String = t.chars().take(20_000).collect();
            s.push_str(&format!("--- {name}\n{cut}\n"));
        }
    }
    s
}

fn json(out: &Path, name: &str) -> Value {
    serde_json::from_str(read(out, name).trim())
        .unwrap_or_else(|e| panic!("{name}: {e}\n{}", all_logs(out)))
}

/// Seconds a measurement took (`null`: what it waited for never came).
fn secs(v: &Value, k: &str) -> Option<f64> {
    v[k].as_f64()
}

/// The median and the largest of some seconds.
fn spread(mut xs: Vec<f64>) -> (f64, f64) {
    xs.sort_by(f64::total_cmp);
    (xs[xs.len() / 2], xs[xs.len() - 1])
}

/// Whether the descriptors ondemand.py found are some, all of /dev/video0.
fn on_video0(fds: &Value) -> bool {
    fds.as_array()
        .is_some_and(|a| !a.is_empty() && a.iter().all(|f| f == "/dev/video0"))
}

/// The idle close the on-demand job sets (tests/vm/ondemand.sh, CLOSE).
const IDLE_CLOSE_S: f64 = 1.0;

/// The camera on demand on vivid: the daemon holds no descriptor of /dev/video0 while nobody
/// consumes motion, a subscriber opens it (first `tracking` motion within 2 s), it closes
/// again within idle_close_s + 1 s after the last one leaves, and while paused; the virtual
/// wheel is a consumer unless paused. tests/vm/ondemand.py measured it from /proc/PID/fd and
/// from its clients; the figures are printed (`-- --nocapture`).
#[test]
fn on_demand_camera_on_vivid() {
    let _one = VM.lock().unwrap_or_else(|e| e.into_inner());
    let out = run_in_vm("vm-ondemand-out", "tests/vm/ondemand.sh", false);
    let check = |ok: bool, what: String| assert!(ok, "{what}\n{}", all_logs(&out));
    check(
        read(&out, "steps").contains("done"),
        "the job stopped early".into(),
    );
    for name in ["subscriber", "wheel", "wheel-paused"] {
        let err = read(&out, &format!("ondemand-{name}.err"));
        check(err.contains("ondemand.py exit 0"), format!("{name}: {err}"));
        let log = read(&out, &format!("daemon-{name}.log"));
        check(
            log.contains("daemon exit 0"),
            format!("daemon-{name}.log: {log}"),
        );
    }
    let opened = |v: &Value, what: &str| {
        check(
            v["source_open"] == true && v["consumers"] == 1,
            format!("{what}: {v}"),
        )
    };
    let closed = |v: &Value, state: &str, consumers: u64, what: &str| {
        check(
            v["source_open"] == false && v["state"] == state && v["consumers"] == consumers,
            format!("{what}: {v}"),
        )
    };
    let ok = |v: &Value, what: &str| check(v["rc"] == 0, format!("{what}: {v}"));

    // Nobody consumes: no descriptor of /dev/video0, `idle`; a status-only client opens nothing.
    let sub = json(&out, "ondemand-subscriber.json");
    let all = format!("subscriber: {sub:#}");
    check(secs(&sub, "closed_after_start_s").is_some(), all.clone());
    check(sub["fds_idle"] == serde_json::json!([]), all.clone());
    closed(&sub["status_idle"], "idle", 0, "idle");
    check(sub["closed_with_status_client"] == true, all.clone());
    // Each subscriber opens it and gets `starting` (the reason), then tracking within 2 s;
    // after it leaves, closed within idle_close_s + 1 s.
    let cycles = sub["cycles"].as_array().unwrap();
    let mut first_motion = Vec::new();
    let mut first_tracking = Vec::new();
    let mut leave = Vec::new();
    for c in cycles {
        let tracking = secs(c, "first_tracking_s");
        let closed_after = secs(c, "closed_after_leave_s");
        check(
            secs(c, "opened_after_s").is_some()
                && tracking.is_some_and(|t| t < 2.0)
                && closed_after.is_some_and(|t| t < IDLE_CLOSE_S + 1.0),
            format!("cycle: {c}"),
        );
        check(
            c["starting_reason"]
                .as_str()
                .is_some_and(|r| r.contains("source is open")),
            format!("cycle: {c}"),
        );
        // The previous cycle's `idle` may reach a client that subscribed between the device
        // closing and the worker announcing it (the daemon promises no first status): skip it.
        let states: Vec<&str> = c["states"]
            .as_array()
            .map(|a| a.iter().filter_map(Value::as_str).collect())
            .unwrap_or_default();
        let fresh: Vec<&str> = states
            .iter()
            .copied()
            .skip_while(|s| *s == "idle")
            .collect();
        check(
            fresh.first() == Some(&"starting") && fresh.get(1) == Some(&"tracking"),
            format!("cycle: {c}"),
        );
        first_motion.push(secs(c, "first_motion_s").unwrap());
        first_tracking.push(tracking.unwrap());
        leave.push(closed_after.unwrap());
    }
    check(cycles.len() == 5, all.clone());
    opened(&cycles[0]["status_subscribed"], "subscribed");
    check(on_video0(&cycles[0]["fds_subscribed"]), all.clone());
    // Paused with a subscriber: closed, and it stays closed; resumed: open, tracking again.
    ok(&sub["pause"], "pause");
    check(secs(&sub, "closed_after_pause_s").is_some(), all.clone());
    check(sub["closed_while_paused"] == true, all.clone());
    closed(&sub["status_paused"], "paused", 1, "paused");
    ok(&sub["resume"], "resume");
    check(
        secs(&sub, "opened_after_resume_s").is_some()
            && secs(&sub, "tracking_after_resume_s").is_some(),
        all.clone(),
    );
    let states: Vec<&str> = sub["subscriber_states"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_str().unwrap())
        .collect();
    let after = |from: Option<usize>, state: &str| {
        from.and_then(|p| states[p..].iter().position(|s| *s == state).map(|q| p + q))
    };
    let paused = states.iter().position(|s| *s == "paused");
    check(
        after(after(paused, "starting"), "tracking").is_some(),
        format!("subscriber states: {states:?}"),
    );
    for k in [
        "socket_pause_closed_s",
        "socket_resume_open_s",
        "socket_resume_tracking_s",
    ] {
        check(secs(&sub, k).is_some(), format!("{k}: {all}"));
    }
    check(
        secs(&sub, "closed_after_last_leave_s").is_some_and(|t| t < IDLE_CLOSE_S + 1.0),
        all.clone(),
    );
    let watcher = sub["watcher_states"].to_string();
    check(
        watcher.contains("\"idle\"") && watcher.contains("\"starting\""),
        format!("the status-only client heard: {watcher}"),
    );

    // The virtual wheel consumes: open with no client, and it scrolls; `ctl pause` closes it,
    // `ctl resume` opens it, `ctl toggle` does one then the other.
    let wheel = json(&out, "ondemand-wheel.json");
    let all = format!("wheel: {wheel:#}");
    check(on_video0(&wheel["fds_no_client"]), all.clone());
    opened(&wheel["status_no_client"], "wheel, no client");
    check(
        wheel["status_no_client"]["state"] == "tracking"
            && wheel["status_no_client_later"]["scrolls"].as_u64()
                > wheel["status_no_client"]["scrolls"].as_u64(),
        all.clone(),
    );
    ok(&wheel["pause"], "wheel pause");
    check(
        secs(&wheel, "closed_after_pause_s").is_some() && wheel["closed_while_paused"] == true,
        all.clone(),
    );
    closed(&wheel["status_paused"], "paused", 0, "wheel paused");
    ok(&wheel["resume"], "wheel resume");
    check(
        secs(&wheel, "opened_after_resume_s").is_some()
            && secs(&wheel, "tracking_after_resume_s").is_some()
            && wheel["open_after_resume"] == true,
        all.clone(),
    );
    opened(&wheel["status_resumed"], "wheel resumed");
    check(
        wheel["toggle"][0]["out"] == "ok: pause"
            && secs(&wheel, "closed_after_toggle_s").is_some()
            && wheel["toggle"][1]["out"] == "ok: resume"
            && secs(&wheel, "opened_after_toggle_s").is_some(),
        all.clone(),
    );
    for k in ["socket_pause_closed_s", "socket_resume_open_s"] {
        check(secs(&wheel, k).is_some(), format!("{k}: {all}"));
    }
    // The wheel with scroll.start_paused: closed from the start until resumed.
    let held = json(&out, "ondemand-wheel-paused.json");
    let all = format!("wheel, start paused: {held:#}");
    check(
        secs(&held, "closed_after_start_s").is_some() && held["closed_while_paused"] == true,
        all.clone(),
    );
    closed(&held["status_paused"], "paused", 0, "start paused");
    check(
        held["toggle"][0]["out"] == "ok: resume"
            && secs(&held, "opened_after_toggle_s").is_some()
            && held["open_after_toggle"] == true,
        all.clone(),
    );
    opened(&held["status_resumed"], "start paused, toggled");
    check(
        held["toggle"][1]["out"] == "ok: pause" && secs(&held, "closed_after_toggle_s").is_some(),
        all.clone(),
    );

    // The figures (qemu without KVM: a real machine is faster).
    let (m50, mmax) = spread(first_motion);
    let (t50, tmax) = spread(first_tracking);
    let (l50, lmax) = spread(leave);
    println!(
        "vivid on demand, {} subscriptions (qemu TCG):",
        cycles.len()
    );
    println!("  subscription to the first motion line: median {m50:.3} s, max {mmax:.3} s");
    println!("  subscription to the first tracking motion: median {t50:.3} s, max {tmax:.3} s");
    println!(
        "  last subscriber gone to /dev/video0 closed: median {l50:.3} s, max {lmax:.3} s (idle_close_s {IDLE_CLOSE_S})"
    );
    for (what, v, k) in [
        (
            "`ctl pause` (its start included) to closed",
            &sub,
            "closed_after_pause_s",
        ),
        ("`ctl resume` to open", &sub, "opened_after_resume_s"),
        (
            "`ctl resume` to tracking motion",
            &sub,
            "tracking_after_resume_s",
        ),
        (
            "pause sent on the socket to closed",
            &sub,
            "socket_pause_closed_s",
        ),
        (
            "resume sent on the socket to open",
            &sub,
            "socket_resume_open_s",
        ),
        (
            "resume sent on the socket to tracking motion",
            &sub,
            "socket_resume_tracking_s",
        ),
        (
            "wheel: `ctl pause` to closed",
            &wheel,
            "closed_after_pause_s",
        ),
        (
            "wheel: `ctl resume` to open",
            &wheel,
            "opened_after_resume_s",
        ),
        (
            "wheel: pause on the socket to closed",
            &wheel,
            "socket_pause_closed_s",
        ),
        (
            "wheel: resume on the socket to open",
            &wheel,
            "socket_resume_open_s",
        ),
    ] {
        println!("  {what}: {:.3} s", secs(v, k).unwrap());
    }
}

/// One round of the systemd job, in seconds after its client left: when the daemon's
/// descriptors of /dev/video* went while it ran, when it exited, when the unit was inactive.
fn after_client(out: &Path, round: u32) -> [Option<f64>; 3] {
    let text = read(out, &format!("sd-idle-after{round}.txt"));
    ["closed", "exited", "inactive"].map(|key| {
        text.lines()
            .find_map(|l| l.strip_prefix(key)?.trim().parse().ok())
    })
}

/// The shipped socket-activated units under real systemd, with server.idle_exit_s at 3 s (a
/// drop-in over the shipped ExecStart=): each connection starts the daemon, its client gets
/// events from vivid, the daemon closes the camera after idle_close_s and exits 0 after
/// idle_exit_s without a client, the socket still listening; the next connection starts it
/// again.
#[test]
fn on_demand_under_real_systemd() {
    let _one = VM.lock().unwrap_or_else(|e| e.into_inner());
    let out = run_in_vm(
        "vm-ondemand-systemd-out",
        "tests/vm/systemd-idle-job.sh",
        true,
    );
    let check = |ok: bool, what: String| assert!(ok, "{what}\n{}", all_logs(&out));
    check(
        read(&out, "sd-steps").contains("done"),
        "the job stopped early".into(),
    );
    let shipped = read(&out, "sd-idle-shipped.txt");
    check(shipped.contains("--set server.idle_exit_s=60"), shipped);
    let exec = read(&out, "sd-idle-execstart.txt");
    check(
        exec.contains("server.idle_exit_s=3") && !exec.contains("idle_exit_s=60"),
        exec,
    );
    check(
        read(&out, "sd-idle-before.txt").contains("ActiveState=inactive"),
        read(&out, "sd-idle-before.txt"),
    );
    let mut pids = Vec::new();
    let mut figures = Vec::new();
    for round in 1..=3u32 {
        let during = read(&out, &format!("sd-idle-during{round}.txt"));
        check(during.contains("ActiveState=active"), during.clone());
        let pid = during
            .split_whitespace()
            .find_map(|w| w.strip_prefix("MainPID="))
            .unwrap()
            .to_string();
        check(pid != "0", during.clone());
        pids.push(pid);
        if round < 3 {
            // A client each time, receiving events from vivid; the camera open for it.
            let fds = during
                .split_whitespace()
                .find_map(|w| w.strip_prefix("video_fds="))
                .and_then(|n| n.parse::<u32>().ok());
            check(fds.is_some_and(|n| n >= 1), during.clone());
            let watch = lines(&out, &format!("sd-idle-watch{round}.jsonl"));
            let motion = of(&watch, "motion");
            let tracking = motion.iter().filter(|m| m["state"] == "tracking").count();
            check(
                of(&watch, "hello").len() == 1
                    && tracking >= 10
                    && of(&watch, "scroll").len() >= 10,
                format!(
                    "round {round}: {tracking} tracking motion lines, {} scrolls",
                    of(&watch, "scroll").len()
                ),
            );
        } else {
            let st = read(&out, "sd-idle-status3.json");
            check(st.contains("\"type\":\"status\""), st);
        }
        // After the client left: the camera closed while the unit still ran, then the unit
        // inactive, not before idle_exit_s (3 s); exit status 0; the socket listening on.
        let [closed, exited, inactive] = after_client(&out, round);
        let all = format!(
            "round {round}: {}",
            read(&out, &format!("sd-idle-after{round}.txt"))
        );
        check(
            exited.is_some_and(|t| t >= 2.0) && inactive.is_some(),
            all.clone(),
        );
        if round < 3 {
            check(closed.is_some_and(|c| c < exited.unwrap()), all.clone());
        }
        figures.push((round, closed, exited.unwrap(), inactive.unwrap()));
        let exited = read(&out, &format!("sd-idle-exited{round}.txt"));
        check(
            exited.contains("ActiveState=inactive")
                && exited.contains("Result=success")
                && exited.contains("ExecMainStatus=0")
                && exited.contains("NRestarts=0"),
            exited,
        );
        let socket = read(&out, &format!("sd-idle-socket{round}.txt"));
        check(
            socket.contains("ActiveState=active")
                && socket.contains("SubState=listening")
                && socket.contains("present"),
            socket,
        );
    }
    // A new process each time, and none in between.
    check(
        pids[0] != pids[1] && pids[1] != pids[2] && pids[0] != pids[2],
        format!("{pids:?}"),
    );
    let later = read(&out, "sd-idle-later1.txt");
    check(later.contains("ActiveState=inactive"), later);
    let journal = read(&out, "sd-journal.txt");
    check(
        journal
            .matches("no client for server.idle_exit_s: exiting")
            .count()
            == 3
            && journal.matches("F_ACTIVATED=true").count() == 3,
        journal.clone(),
    );
    println!("systemd, idle_close_s 1, idle_exit_s 3 (qemu TCG), seconds after the client left:");
    for (round, closed, exited, inactive) in figures {
        let closed = closed.map_or("-".to_string(), |c| format!("{c:.2}"));
        println!(
            "  round {round}: camera closed {closed} s, daemon exited {exited:.2} s, unit inactive {inactive:.2} s"
        );
    }
}

/// The .deb scripts/package.sh made (scripts/test.sh runs it before the tests).
fn deb_package() -> PathBuf {
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(|t| root().join(t))
        .unwrap_or_else(|| root().join("target"));
    let prefix = format!("camscroll_{}-1_", env!("CARGO_PKG_VERSION"));
    std::fs::read_dir(target.join("debian"))
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.path())
        .find(|p| {
            let name = p.file_name().unwrap().to_string_lossy();
            name.starts_with(&prefix) && name.ends_with(".deb")
        })
        .unwrap_or_else(|| {
            panic!(
                "no {prefix}*.deb in {}: run `bash scripts/package.sh` first",
                target.join("debian").display()
            )
        })
}

/// The package as an admin installs it, under real systemd in the VM (tests/vm/deb-setup.sh,
/// tests/vm/deb-job.sh): dpkg -i enables and starts nothing; the system socket and the user
/// socket each start the daemon for a client, which gets vivid's motion; the wheel's user unit
/// makes the virtual wheel; man and bash completion find their files; dpkg --purge leaves
/// nothing of the package but the group camscroll (kept, as Debian does with system groups).
#[test]
fn the_deb_package_under_real_systemd() {
    let _one = VM.lock().unwrap_or_else(|e| e.into_inner());
    let boot = Boot::Systemd {
        setup: "tests/vm/deb-setup.sh",
        vars: format!("D={}\n", deb_package().display()),
    };
    let out = run_in_vm_with("vm-deb-out", "tests/vm/deb-job.sh", boot, 1200);
    let logs = || all_logs(&out);
    let check = |ok: bool, what: String| assert!(ok, "{what}\n{}", logs());
    let file = |name: &str| read(&out, name);
    check(
        file("deb-steps").contains("done"),
        "the job stopped early".into(),
    );

    // Installed; the group made; nothing enabled, nothing running (no camera turned on).
    check(
        file("deb-install.log").contains("dpkg -i exit 0"),
        file("deb-install.log"),
    );
    check(
        file("deb-group.txt").starts_with("camscroll:"),
        file("deb-group.txt"),
    );
    check(
        file("deb-state.txt")
            == "camscroll.socket disabled inactive\ncamscroll.service disabled inactive\n",
        file("deb-state.txt"),
    );
    let files = file("deb-files.txt");
    for path in [
        "/usr/bin/camscroll",
        "/usr/lib/systemd/system/camscroll.socket",
        "/usr/lib/systemd/user/camscroll-wheel.service",
        "/usr/lib/sysusers.d/camscroll.conf",
        "/etc/camscroll/camscroll.toml",
        "/usr/share/man/man1/camscroll-run.1.gz",
        "/usr/share/man/man5/camscroll.toml.5.gz",
        "/usr/share/man/man7/camscroll-protocol.7.gz",
        "/usr/share/bash-completion/completions/camscroll",
        "/usr/share/zsh/vendor-completions/_camscroll",
        "/usr/share/fish/vendor_completions.d/camscroll.fish",
        "/usr/share/doc/camscroll/protocol.md",
        "/usr/share/doc/camscroll/examples/70-camscroll-uinput.rules",
    ] {
        check(
            files.lines().any(|l| l == path),
            format!("{path} not in the package"),
        );
    }

    // The system socket: a member of group camscroll connects; the service starts for it.
    check(
        file("deb-socket.txt").trim() == "660 camscroll socket",
        file("deb-socket.txt"),
    );
    let show = file("deb-show.txt");
    check(
        show.contains("ActiveState=active") && show.contains("StatusText=tracking"),
        show.clone(),
    );
    // Motion arrives (its direction is the vivid test's to check: vivid's 16x16 checkers alias
    // when a starved VM drops frames, as a loaded machine does).
    for name in ["deb-watch.jsonl", "deb-user-watch.jsonl"] {
        let watch = lines(&out, name);
        let dx: f64 = of(&watch, "scroll").iter().map(|s| f(s, "dx")).sum();
        check(
            of(&watch, "hello").len() == 1 && of(&watch, "scroll").len() >= 20 && dx.abs() > 40.0,
            format!(
                "{name}: {} scrolls, dx sum {dx}",
                of(&watch, "scroll").len()
            ),
        );
    }
    check(
        file("deb-journal.txt").contains("F_ACTIVATED=true"),
        file("deb-journal.txt"),
    );

    // The user socket, in the user's runtime directory, and its service.
    check(
        file("deb-user-socket.txt").trim() == "600 tester socket",
        file("deb-user-socket.txt"),
    );
    let show = file("deb-user-show.txt");
    check(
        show.contains("ActiveState=active") && show.contains("StatusText=tracking"),
        show.clone(),
    );

    // The wheel's unit (systemd-analyze verify: scripts/package.sh --check): running, the
    // wheel made, the socket unit stopped for it.
    let wheel = file("deb-wheel.txt");
    check(
        wheel.contains("ActiveState=active") && wheel.contains("camscroll.socket inactive"),
        wheel.clone(),
    );
    check(
        file("deb-wheel-devices.txt").contains("camscroll wheel"),
        file("deb-wheel-devices.txt"),
    );

    // man renders the pages; bash completes camscroll's subcommands.
    check(file("deb-man.err").is_empty(), file("deb-man.err"));
    let man = file("deb-man.txt");
    check(
        man.contains("camscroll-run(1)") && man.contains("EXIT STATUS"),
        man.clone(),
    );
    check(
        file("deb-man-run.txt").contains("--uinput"),
        file("deb-man-run.txt"),
    );
    check(
        file("deb-man5.txt").contains("[scroll.inertia]"),
        file("deb-man5.txt"),
    );
    check(
        file("deb-man7.txt").contains("CLIENT COMMANDS"),
        file("deb-man7.txt"),
    );
    let completion = file("deb-completion.txt");
    check(
        // `complete -p` prints the options first: `complete -o ... -F _camscroll camscroll`.
        completion
            .lines()
            .any(|l| l.starts_with("complete ") && l.contains(" -F _camscroll "))
            && ["run", "watch", "ctl", "calibrate"]
                .iter()
                .all(|s| completion.lines().any(|l| l == *s)),
        completion.clone(),
    );

    // Removed: stopped, the config kept; purged: nothing left but the group.
    check(
        file("deb-remove.log").contains("dpkg --remove exit 0"),
        file("deb-remove.log"),
    );
    check(
        file("deb-removed.txt") == "inactive\ninactive\nconfig kept\n",
        file("deb-removed.txt"),
    );
    check(
        file("deb-purge.log").contains("dpkg --purge exit 0"),
        file("deb-purge.log"),
    );
    check(
        file("deb-leftover.txt").is_empty(),
        format!("left after the purge:\n{}", file("deb-leftover.txt")),
    );
    check(
        file("deb-group-after.txt").starts_with("camscroll:"),
        file("deb-group-after.txt"),
    );
}
