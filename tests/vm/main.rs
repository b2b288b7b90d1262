//! camscroll against a real kernel driver: vivid, the kernel's virtual video test driver,
//! inside a VM (qemu in software emulation, Debian's kernel, the host's root read-only over
//! 9p). scripts/vm/prepare.sh makes the VM, scripts/vm/run.sh boots it and runs
//! tests/vm/vivid.sh inside; this test checks what that job left in its output directory.
//! A failing step fails the test with the VM's logs.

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
    check(devices.contains("camscroll picks GREY"), devices.clone());
    let nv12 = read(&out, "devices-nv12.txt");
    check(nv12.contains("camscroll picks NV12"), nv12.clone());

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
    // left over per axis); the legacy notches are the whole multiples of 120; one axis per
    // report; the kernel's signs (dy > 0, the page scrolling down, is a negative wheel).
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
        w("mixed_reports") == 0 && w("empty_reports") == 0 && w("other_events") == 0,
        format!("reports: {what}"),
    );
    check(w("reports") > 50, format!("reports: {what}"));
}

/// The shipped system units under real systemd, booted in the VM from the host root with a
/// writable overlay (tests/vm/systemd-setup.sh installs them as a package would).
#[test]
fn the_shipped_units_under_real_systemd() {
    let _one = VM.lock().unwrap_or_else(|e| e.into_inner());
    let (cache, version) = prepare();
    let out = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("vm-systemd-out");
    let _ = std::fs::remove_dir_all(&out);
    std::fs::create_dir_all(&out).unwrap();
    std::fs::copy(
        root().join("tests/vm/systemd-job.sh"),
        out.join("systemd-job.sh"),
    )
    .unwrap();
    let setup = out.with_extension("setup.sh");
    std::fs::write(
        &setup,
        format!(
            "B={}\nR={}\nK={}\nV={}\n{}",
            env!("CARGO_BIN_EXE_camscroll"),
            root().display(),
            cache.join("kroot").display(),
            version,
            std::fs::read_to_string(root().join("tests/vm/systemd-setup.sh")).unwrap()
        ),
    )
    .unwrap();
    let run = Command::new("bash")
        .arg(root().join("scripts/vm/run.sh"))
        .arg(&cache)
        .arg(&setup)
        .arg(&out)
        .arg("900")
        .env("VM_MODE", "systemd")
        .output()
        .unwrap();
    let logs = || {
        let mut s = logs(&out);
        for name in [
            "setup.log",
            "sd-steps",
            "sd-journal.txt",
            "sd-journal-early.txt",
        ] {
            if let Ok(t) = std::fs::read_to_string(out.join(name)) {
                s.push_str(&format!("--- {name}\n{t}\n"));
            }
        }
        s
    };
    assert!(
        run.status.success(),
        "the VM did not finish: {}\n{}",
        String::from_utf8_lossy(&run.stderr),
        logs()
    );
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
    let watch = lines(&out, "sd-watch.jsonl");
    let dx: f64 = of(&watch, "scroll").iter().map(|s| f(s, "dx")).sum();
    check(
        of(&watch, "hello").len() == 1 && of(&watch, "scroll").len() >= 20 && dx > 40.0,
        format!("{} scrolls, dx sum {dx}", of(&watch, "scroll").len()),
    );
    let status: Value = serde_json::from_str(&read(&out, "sd-ctl-status.json")).unwrap();
    check(status["state"] == "tracking", format!("{status}"));
    let journal = read(&out, "sd-journal.txt");
    check(journal.contains("activated=true"), journal.clone());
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
    let deb = deb_package();
    let (cache, version) = prepare();
    let out = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("vm-deb-out");
    let _ = std::fs::remove_dir_all(&out);
    std::fs::create_dir_all(&out).unwrap();
    std::fs::copy(root().join("tests/vm/deb-job.sh"), out.join("deb-job.sh")).unwrap();
    let setup = out.with_extension("setup.sh");
    std::fs::write(
        &setup,
        format!(
            "D={}\nK={}\nV={}\n{}",
            deb.display(),
            cache.join("kroot").display(),
            version,
            std::fs::read_to_string(root().join("tests/vm/deb-setup.sh")).unwrap()
        ),
    )
    .unwrap();
    let run = Command::new("bash")
        .arg(root().join("scripts/vm/run.sh"))
        .arg(&cache)
        .arg(&setup)
        .arg(&out)
        .arg("1200")
        .env("VM_MODE", "systemd")
        .output()
        .unwrap();
    let logs = || {
        let mut s = logs(&out);
        for name in [
            "setup.log",
            "deb-steps",
            "deb-install.log",
            "deb-journal.txt",
            "deb-user-manager.txt",
            "deb-user-enable.txt",
            "deb-user-journal.txt",
            "deb-wheel-start.txt",
            "deb-purge.log",
        ] {
            if let Ok(t) = std::fs::read_to_string(out.join(name)) {
                s.push_str(&format!("--- {name}\n{t}\n"));
            }
        }
        s
    };
    assert!(
        run.status.success(),
        "the VM did not finish: {}\n{}",
        String::from_utf8_lossy(&run.stderr),
        logs()
    );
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
    for name in ["deb-watch.jsonl", "deb-user-watch.jsonl"] {
        let watch = lines(&out, name);
        let dx: f64 = of(&watch, "scroll").iter().map(|s| f(s, "dx")).sum();
        check(
            of(&watch, "hello").len() == 1 && of(&watch, "scroll").len() >= 20 && dx > 40.0,
            format!(
                "{name}: {} scrolls, dx sum {dx}",
                of(&watch, "scroll").len()
            ),
        );
    }
    check(
        file("deb-journal.txt").contains("activated=true"),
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
        completion.contains("complete -F _camscroll")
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
