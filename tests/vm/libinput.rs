//! The virtual wheel as the desktop reads it: libinput itself (`libinput debug-events`, what
//! Wayland compositors and X's libinput driver see) on the wheel's node, in the VM with udev
//! (tests/vm/libinput-job.sh).
//!
//! libinput 1.22 holds back high-resolution wheel movement after a rest and at every change of
//! axis or direction until an axis reaches 60 units (src/output/wheel.rs explains it and how the
//! wheel settles it). Here a recording with slow diagonal motion, rests and direction changes
//! plays through the daemon into the wheel: what libinput reports adds up to what the socket's
//! scroll stream said, within one high-resolution unit per axis. Then a zoom wheel (driven by
//! [`zoom_driver`], run inside the VM from this test binary) sends Ctrl + wheel notches: libinput
//! sees Ctrl pressed around each zoom notch and around nothing else, and released at the end,
//! also when the driver is stopped by SIGTERM in the middle of zooming. Last, the daemon itself
//! replays a zoom recording ([`zoom_clip`]) with `zoom.enabled` and `output.uinput.zoom`:
//! libinput sees Ctrl + wheel notches that add up to the socket's zoom stream, Ctrl around
//! them only, and Ctrl released after the daemon is stopped by SIGTERM while zooming in.

use super::{Boot, VM, f, lines, logs, of, read, root, run_in_vm_with};
use camscroll::frame::PixelFormat;
use camscroll::output::uinput::{Uinput, UinputParams};
use camscroll::synth::{ClipSpec, GrayImage, write_clip, write_scaled_clip};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// Units per page pixel at the default 60 px a notch.
const UNITS_PER_PX: f64 = 2.0;

/// One high-resolution unit (the fraction the wheel carries), and rounding.
const ONE_UNIT: f64 = 1.0 + 1e-6;

/// The clip, at 5 frames a second (the emulated VM tracks no faster): 3 s of rest, then slow
/// diagonal motion with rests longer than libinput's 500 ms, reversals of each axis and changes
/// of axis, then 2 s of rest; about 32 px right and 26 px down in all. Velocities in output pixels per frame (3 px a frame = 30 units a
/// second: half a notch takes libinput two seconds to let through).
fn clip(path: &Path) {
    let photo = GrayImage::load_pgm(&root().join("fixtures/photos/coffee.pgm")).unwrap();
    let legs: [(f64, f64, usize); 10] = [
        (0.0, 0.0, 15),
        (3.0, 1.8, 8),
        (0.0, 0.0, 5),
        (-2.4, 2.7, 8),
        (0.0, 0.0, 4),
        (0.0, -3.6, 6),
        (2.1, 0.0, 6),
        (0.0, 0.0, 5),
        (1.5, 1.2, 10),
        (0.0, 0.0, 10),
    ];
    let zoom = 2.0;
    let mut p = (60.0, 40.0);
    let mut positions = vec![p];
    for (vx, vy, n) in legs {
        for _ in 0..n {
            p = (p.0 + vx * zoom, p.1 + vy * zoom);
            positions.push(p);
        }
    }
    let spec = ClipSpec {
        width: 160,
        height: 120,
        zoom,
        path: positions,
        blur_samples: 2,
        exposure: 0.5,
        noise_sigma: 2.0,
        seed: 16,
        fps: 5.0,
    };
    write_clip(&photo, &spec, PixelFormat::Gray, path).unwrap();
}

/// The zoom clip, 160x120 at 5 frames a second: 1 s of rest, the content grows 40 % over
/// 14 frames, 1 s of rest, shrinks back over 14 frames, 1 s of rest (ln 1.4 / ln 1.1 = 3.5
/// notches each way), the centre still.
fn zoom_clip(path: &Path) {
    let photo = GrayImage::load_pgm(&root().join("fixtures/photos/coffee.pgm")).unwrap();
    let n = 14;
    let up = (1..=n).map(|i| 1.4f64.powf(f64::from(i) / f64::from(n)));
    let down = (1..=n).map(|i| 1.4f64.powf(1.0 - f64::from(i) / f64::from(n)));
    let scales: Vec<f64> = std::iter::repeat_n(1.0, 5)
        .chain(up)
        .chain(std::iter::repeat_n(1.4, 5))
        .chain(down)
        .chain(std::iter::repeat_n(1.0, 5))
        .collect();
    let centre = (f64::from(photo.width) / 2.0, f64::from(photo.height) / 2.0);
    let views: Vec<_> = scales.into_iter().map(|s| (centre, s)).collect();
    write_scaled_clip(&photo, (160, 120), 5.0, &views, path).unwrap();
}

/// One `libinput debug-events` scroll line: (vertical, horizontal) v120, positive down and
/// right. The line reads `... POINTER_SCROLL_WHEEL ... vert 6.75/54.0* horiz 0.00/0.0 ...`.
fn v120(line: &str) -> Option<(f64, f64)> {
    if !line.contains("POINTER_SCROLL_WHEEL") {
        return None;
    }
    let axis = |name: &str| -> f64 {
        line.split_once(name)
            .and_then(|(_, rest)| rest.split_whitespace().next())
            .and_then(|v| v.split_once('/'))
            .and_then(|(_, v)| v.trim_end_matches('*').parse().ok())
            .unwrap_or_else(|| panic!("cannot read {name} in {line:?}"))
    };
    Some((axis("vert "), axis("horiz ")))
}

/// What the zoom part of the job saw in libinput's events.
#[derive(Debug, Default)]
struct ZoomEvents {
    /// Scroll (v120, vertical and horizontal) without Ctrl, and with it.
    scroll: (f64, f64),
    zoom: (f64, f64),
    /// Zoom events that were not whole notches, vertical.
    odd: usize,
    pressed: usize,
    released: usize,
    /// Ctrl is down after the last event.
    held: bool,
}

fn zoom_events(text: &str) -> ZoomEvents {
    let mut z = ZoomEvents::default();
    for line in text.lines() {
        if line.contains("KEY_LEFTCTRL") {
            if line.contains("released") {
                z.released += 1;
                z.held = false;
            } else if line.contains("pressed") {
                z.pressed += 1;
                z.held = true;
            }
        } else if let Some((v, h)) = v120(line) {
            if z.held {
                z.zoom = (z.zoom.0 + v, z.zoom.1 + h);
                z.odd += usize::from(v.abs() % 120.0 != 0.0 || v == 0.0);
            } else {
                z.scroll = (z.scroll.0 + v, z.scroll.1 + h);
            }
        }
    }
    z
}

#[test]
fn libinput_reads_the_wheel_as_sent() {
    let _one = VM.lock().unwrap_or_else(|e| e.into_inner());
    let tmp = PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
    std::fs::create_dir_all(&tmp).unwrap();
    let clip_path = tmp.join("libinput-clip.y4m");
    clip(&clip_path);
    let zoom_path = tmp.join("libinput-zoom.y4m");
    zoom_clip(&zoom_path);
    let test_bin = std::env::current_exe().unwrap();
    let extra = format!(
        "T={}\nC={}\nZ={}\n",
        test_bin.display(),
        clip_path.display(),
        zoom_path.display()
    );
    let out = run_in_vm_with(
        "vm-libinput-out",
        "tests/vm/libinput-job.sh",
        Boot::Job { vars: extra },
        900,
    );
    let logs = || {
        let mut s = logs(&out);
        for name in [
            "li-daemon.log",
            "li-events.err",
            "li-udev.txt",
            "zoom-driver.log",
            "zoom-events.err",
            "dz-daemon.log",
            "dz-events.err",
            "dz-watch.err",
        ] {
            if let Ok(t) = std::fs::read_to_string(out.join(name)) {
                s.push_str(&format!("--- {name}\n{t}\n"));
            }
        }
        s
    };
    let check = |ok: bool, what: String| assert!(ok, "{what}\n{}", logs());
    check(
        read(&out, "steps").contains("done"),
        "the job stopped early".into(),
    );
    eprintln!("{}", read(&out, "libinput-version.txt").trim());

    // Scroll: the socket's sums, the raw node's, libinput's.
    let msgs = lines(&out, "li-scroll.jsonl");
    let (dx, dy, n) = of(&msgs, "scroll")
        .iter()
        .fold((0.0, 0.0, 0), |(x, y, n), m| {
            (x + f(m, "dx"), y + f(m, "dy"), n + 1)
        });
    let raw = read(&out, "li-raw.json");
    let events = read(&out, "li-events.txt");
    let (v, h, wheel_lines) = events
        .lines()
        .filter_map(v120)
        .fold((0.0, 0.0, 0), |(v, h, n), (a, b)| (v + a, h + b, n + 1));
    let what = format!(
        "socket: {n} scrolls, sum dx {dx:.2} dy {dy:.2} px = h {:.1} v {:.1} units; raw node {}; libinput: {wheel_lines} events, horiz {h} vert {v}",
        dx * UNITS_PER_PX,
        dy * UNITS_PER_PX,
        raw.trim()
    );
    eprintln!("{what}");
    check(n > 20 && dx.abs() + dy.abs() > 30.0, what.clone());
    check(
        (v - dy * UNITS_PER_PX).abs() <= ONE_UNIT,
        format!("vertical: {what}"),
    );
    check(
        (h - dx * UNITS_PER_PX).abs() <= ONE_UNIT,
        format!("horizontal: {what}"),
    );

    // The raw node carried the same (the settling pairs add up to nothing).
    let raw: serde_json::Value = serde_json::from_str(raw.trim()).unwrap();
    let units = |k: &str| raw[k].as_f64().unwrap();
    check(
        (units("wheel_hi_res") + dy * UNITS_PER_PX).abs() <= ONE_UNIT
            && (units("hwheel_hi_res") - dx * UNITS_PER_PX).abs() <= ONE_UNIT,
        format!("raw node: {what}"),
    );

    // Zoom: Ctrl around the zoom notches, nothing else with it, released at the end.
    let sent: serde_json::Value =
        serde_json::from_str(read(&out, "zoom-sent.json").trim()).unwrap();
    let z = zoom_events(&read(&out, "zoom-events.txt"));
    let what = format!("sent {sent}; libinput {z:?}");
    eprintln!("{what}");
    let notches = -z.zoom.0 / 120.0; // up (zoom in) is negative v120
    let expect = f(&sent, "zoom_ln") / 1.1f64.ln();
    check(
        z.pressed >= 5 && z.pressed == z.released && !z.held,
        what.clone(),
    );
    check(z.odd == 0 && z.zoom.1 == 0.0, what.clone());
    check((notches - expect).abs() < 1.0, what.clone());
    check(
        (z.scroll.0 - f(&sent, "dy") * UNITS_PER_PX).abs() <= ONE_UNIT
            && (z.scroll.1 - f(&sent, "dx") * UNITS_PER_PX).abs() <= ONE_UNIT,
        what.clone(),
    );
    let log = read(&out, "zoom-driver.log");
    check(log.contains("driver exit 0"), log.clone());
    daemon_zoom(&out, &check);
}

/// The daemon's zoom: libinput's Ctrl + wheel notches add up to the socket's zoom stream (the
/// wheel keeps less than a notch back), with notches both ways; Ctrl around them only, released after the
/// SIGTERM that stopped the daemon while zooming in; the daemon exits 0.
fn daemon_zoom(out: &Path, check: &dyn Fn(bool, String)) {
    let msgs = lines(out, "dz-stream.jsonl");
    let steps: Vec<f64> = of(&msgs, "zoom").iter().map(|m| f(m, "factor")).collect();
    let ln_in: f64 = steps.iter().filter(|&&z| z > 1.0).map(|z| z.ln()).sum();
    let ln_out: f64 = steps.iter().filter(|&&z| z < 1.0).map(|z| z.ln()).sum();
    let (dx, dy) = of(&msgs, "scroll")
        .iter()
        .fold((0.0, 0.0), |(x, y), m| (x + f(m, "dx"), y + f(m, "dy")));
    let text = read(out, "dz-events.txt");
    let z = zoom_events(&text);
    // Zoom in is up (negative v120), each notch its own event.
    let (mut zin, mut zout) = (0.0, 0.0);
    let mut held = false;
    for line in text.lines() {
        if line.contains("KEY_LEFTCTRL") {
            held = line.contains("pressed");
        } else if let Some((v, _)) = v120(line).filter(|_| held) {
            if v < 0.0 {
                zin -= v / 120.0
            } else {
                zout += v / 120.0
            }
        }
    }
    let notch = 1.1f64.ln();
    let what = format!(
        "socket: {} zoom steps, ln in {ln_in:.3} out {ln_out:.3} = {:.2} / {:.2} notches, scroll dx {dx:.2} dy {dy:.2}; libinput: {zin} notches in, {zout} out, {z:?}",
        steps.len(),
        ln_in / notch,
        -ln_out / notch
    );
    eprintln!("daemon zoom: {what}");
    // 3.5 notches each way a loop, less a frame or two the emulated VM drops or loses; the
    // wheel sends whole notches and carries the rest.
    check(zout >= 2.0 && zin >= 2.0, what.clone());
    // The net: the wheel keeps less than a notch back (and a step may be in flight at SIGTERM).
    check(
        ((zin - zout) - (ln_in + ln_out) / notch).abs() < 1.25,
        what.clone(),
    );
    check(
        z.pressed >= 3 && z.pressed == z.released && !z.held,
        format!("Ctrl around each notch, released at the end: {what}"),
    );
    check(z.odd == 0 && z.zoom.1 == 0.0, what.clone());
    check(
        (z.scroll.0 - dy * UNITS_PER_PX).abs() <= ONE_UNIT
            && (z.scroll.1 - dx * UNITS_PER_PX).abs() <= ONE_UNIT,
        format!("scroll without Ctrl: {what}"),
    );
    let log = read(out, "dz-daemon.log");
    check(log.contains("daemon exit 0"), log.clone());
}

static TERM: AtomicBool = AtomicBool::new(false);

extern "C" fn on_term(_: libc::c_int) {
    TERM.store(true, Ordering::SeqCst);
}

/// Inside the VM only (tests/vm/libinput-job.sh sets CAMSCROLL_VM_ZOOM to the output
/// directory): a zoom wheel driven through the output module's API at 30 frames a second.
/// Scrolls, rests, zooms in and out, scrolls, then zooms one notch a frame until SIGTERM,
/// when it stops, waits a second and closes the wheel as the daemon does; writes what it sent
/// to zoom-sent.json.
#[test]
#[ignore = "run inside the VM by tests/vm/libinput-job.sh"]
fn zoom_driver() {
    let Some(out) = std::env::var_os("CAMSCROLL_VM_ZOOM") else {
        return;
    };
    // SAFETY: the handler only stores to an atomic.
    unsafe { libc::signal(libc::SIGTERM, on_term as *const () as libc::sighandler_t) };
    let wheel = Uinput::open(&UinputParams {
        pixels_per_notch: 60.0,
        name: "camscroll zoom".into(),
        zoom: true,
    })
    .unwrap();
    println!("node ready");
    while !Path::new("/tmp/zoom-go").exists() {
        std::thread::sleep(Duration::from_millis(50));
    }
    let frame = || std::thread::sleep(Duration::from_millis(33));
    let (mut dx, mut dy, mut zoom_ln) = (0.0, 0.0, 0.0);
    let mut scroll = |x: f64, y: f64, n: usize| {
        for _ in 0..n {
            wheel.push(x, y);
            (dx, dy) = (dx + x, dy + y);
            frame();
        }
    };
    scroll(0.4, 1.3, 20);
    std::thread::sleep(Duration::from_millis(800));
    let mut zoom = |factor: f64, n: usize| {
        for _ in 0..n {
            wheel.push_zoom(factor);
            zoom_ln += factor.ln();
            frame();
        }
    };
    zoom(1.02, 30);
    zoom(1.0 / 1.03, 20);
    scroll(-0.9, 0.0, 20);
    std::thread::sleep(Duration::from_millis(800));
    println!("zooming until SIGTERM");
    while !TERM.load(Ordering::SeqCst) {
        wheel.push_zoom(1.1);
        zoom_ln += 1.1f64.ln();
        frame();
    }
    // A reader that lags (libinput in the emulated VM) loses what is still buffered when the
    // device goes away: give it a second first.
    std::thread::sleep(Duration::from_secs(1));
    wheel.close();
    let sent = serde_json::json!({"dx": dx, "dy": dy, "zoom_ln": zoom_ln});
    std::fs::write(Path::new(&out).join("zoom-sent.json"), sent.to_string()).unwrap();
    println!("closed");
}
