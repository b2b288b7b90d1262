//! Camera-side features that run without a camera: MJPEG decoding (as webcams send it, with
//! and without Huffman tables) and `camscroll record`. The real driver is tests/vm.

use crate::support::*;
use camscroll::source::mjpeg::MjpegDecoder;
use camscroll::synth::{ClipSpec, GrayImage, Rng, render_frame};
use std::path::Path;

/// A 320x240 frame of a photograph, as luma.
fn frame() -> Vec<u8> {
    let photo = GrayImage::load_pgm(&root().join("fixtures/photos/coffee.pgm")).unwrap();
    let spec = ClipSpec {
        width: 320,
        height: 240,
        zoom: 1.0,
        path: vec![(20.0, 20.0)],
        blur_samples: 1,
        exposure: 0.0,
        noise_sigma: 0.0,
        seed: 1,
        fps: 30.0,
    };
    let mut luma = vec![0; 320 * 240];
    render_frame(&photo, &spec, 0, &mut Rng::new(1), &mut luma);
    luma
}

/// `luma` as a 4:2:2 YCbCr JPEG (what UVC cameras send), from an RGB image of that luma with
/// some colour so that the chroma planes are not flat.
fn jpeg(luma: &[u8], w: u16, h: u16) -> Vec<u8> {
    let mut rgb = Vec::with_capacity(luma.len() * 3);
    for (i, &y) in luma.iter().enumerate() {
        let tint = (i % 7) as u8;
        rgb.extend_from_slice(&[y.saturating_add(tint), y, y.saturating_sub(tint)]);
    }
    let mut out = Vec::new();
    let mut enc = jpeg_encoder::Encoder::new(&mut out, 92);
    enc.set_sampling_factor(jpeg_encoder::SamplingFactor::R_4_2_2);
    enc.encode(&rgb, w, h, jpeg_encoder::ColorType::Rgb)
        .unwrap();
    out
}

/// The frame without its DHT segments, as many webcams send it.
fn without_huffman_tables(j: &[u8]) -> Vec<u8> {
    let mut out = j[..2].to_vec();
    let mut i = 2;
    loop {
        assert_eq!(j[i], 0xff);
        if j[i + 1] == 0xda {
            out.extend_from_slice(&j[i..]);
            return out;
        }
        let len = usize::from(u16::from_be_bytes([j[i + 2], j[i + 3]]));
        if j[i + 1] != 0xc4 {
            out.extend_from_slice(&j[i..i + 2 + len]);
        }
        i += 2 + len;
    }
}

#[test]
fn mjpeg_frames_decode_to_their_luma_with_or_without_huffman_tables() {
    let luma = frame();
    let full = jpeg(&luma, 320, 240);
    let bare = without_huffman_tables(&full);
    assert!(bare.len() < full.len() && !bare.windows(2).any(|m| m == [0xff, 0xc4]));
    let mut d = MjpegDecoder::default();
    let mut a = vec![0; luma.len()];
    let mut b = vec![0; luma.len()];
    d.decode_luma(&full, 320, 240, &mut a).unwrap();
    d.decode_luma(&bare, 320, 240, &mut b).unwrap();
    // The encoder used the standard tables: the same frame either way.
    assert_eq!(a, b);
    let err: f64 = a
        .iter()
        .zip(&luma)
        .map(|(x, y)| (f64::from(*x) - f64::from(*y)).abs())
        .sum::<f64>()
        / luma.len() as f64;
    assert!(err < 3.0, "mean luma error {err:.2} grey levels");
    // A frame of another size, or a broken one, is an error (the camera's frame is skipped).
    assert!(
        d.decode_luma(&full, 640, 480, &mut vec![0; 640 * 480])
            .is_err()
    );
    assert!(
        d.decode_luma(&full[..full.len() / 3], 320, 240, &mut a)
            .is_err()
    );
}

/// Motion as `record` and `replay` print it: (vx, vy, state) per frame.
type Motion = Vec<(String, String, serde_json::Value)>;

fn motion_of(stdout: &[u8]) -> Motion {
    of_type(&parse_lines(stdout), "motion")
        .iter()
        .map(|m| (m["vx"].to_string(), m["vy"].to_string(), m["state"].clone()))
        .collect()
}

/// `camscroll record` of rectangle.y4m into `out` with `args`: the motion it printed, and the
/// motion a replay of `out` prints.
fn record_then_replay(args: &[&str], out: &Path) -> (Motion, Motion) {
    let clip = fixture("rectangle.y4m");
    let mut all = vec!["record", "--replay", clip.to_str().unwrap()];
    all.extend_from_slice(args);
    all.extend(["--output", out.to_str().unwrap()]);
    let rec = run_bin(&all);
    assert!(
        rec.status.success(),
        "{}",
        String::from_utf8_lossy(&rec.stderr)
    );
    let again = run_bin(&["replay", out.to_str().unwrap()]);
    (motion_of(&rec.stdout), motion_of(&again.stdout))
}

/// A y4m file's frames (FRAME headers included), without the file header.
fn body(f: &[u8]) -> &[u8] {
    &f[f.iter().position(|&b| b == b'\n').unwrap() + 1..]
}

#[test]
fn record_from_a_recording_replays_to_the_same_motion() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("rec.y4m");
    let (a, b) = record_then_replay(&["--frames", "50"], &out);
    assert_eq!(a.len(), 50);
    assert_eq!(a, b);
    // The file holds the frames themselves: the first 50 of the fixture.
    let original = std::fs::read(fixture("rectangle.y4m")).unwrap();
    let recorded = std::fs::read(&out).unwrap();
    let frame = 160 * 120 + "FRAME\n".len();
    assert_eq!(body(&recorded), &body(&original)[..50 * frame]);

    // --seconds stops a real-time recording of an endless source (a looped file); every
    // frame it tracked is in the file, which replays to the same motion. (How many depends
    // on the machine's load: at 30 fps, 0.5 s is at most 16 frames, pacing included.)
    let timed = dir.path().join("timed.y4m");
    let (a, b) = record_then_replay(&["--realtime", "--loop", "--seconds", "0.5"], &timed);
    let n = a.len();
    assert!((1..=25).contains(&n), "{n} frames in 0.5 s at 30 fps");
    assert_eq!(body(&std::fs::read(&timed).unwrap()).len(), n * frame);
    assert_eq!(a, b);

    // Bad requests are usage errors.
    for extra in [&[][..], &["--frames", "0"], &["--seconds", "-1"]] {
        let mut args = vec!["record", "--replay", "x.y4m", "--output", "o.y4m"];
        args.extend_from_slice(extra);
        let out = run_bin(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
    }
    let unwritable = run_bin(&[
        "record",
        "--replay",
        fixture("rectangle.y4m").to_str().unwrap(),
        "--output",
        "/nonexistent-dir/rec.y4m",
        "--frames",
        "5",
    ]);
    assert_ne!(unwritable.status.code(), Some(0));
    assert!(String::from_utf8_lossy(&unwritable.stderr).contains("/nonexistent-dir/rec.y4m"));
}

/// A preloaded library in the way of PipeWire's `pw-v4l2` and libcamera's `libcamerify`: it
/// wraps libc's `ioctl` and answers VIDIOC_QUERYCAP itself, for a node that is no camera (a
/// video output, "preloaded"). A raw system call would bypass it (the kernel says ENOTTY for
/// /dev/null); through libc, camscroll sees the preload's answer and says the node is not a
/// capture device. It also counts the V4L2 ioctls it saw.
const IOCTL_SHIM: &str = r#"
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <linux/videodev2.h>

int ioctl(int fd, unsigned long request, ...) {
    va_list ap;
    va_start(ap, request);
    void *arg = va_arg(ap, void *);
    va_end(ap);
    if (_IOC_TYPE(request) == 'V') {
        const char *log = getenv("SHIM_LOG");
        FILE *f = log ? fopen(log, "a") : NULL;
        if (f) { fprintf(f, "ioctl 0x%08lx\n", request); fclose(f); }
        if (request == VIDIOC_QUERYCAP) {
            struct v4l2_capability *cap = arg;
            memset(cap, 0, sizeof *cap);
            strcpy((char *)cap->driver, "shim");
            strcpy((char *)cap->card, "preloaded");
            cap->capabilities = V4L2_CAP_VIDEO_OUTPUT | V4L2_CAP_DEVICE_CAPS;
            cap->device_caps = V4L2_CAP_VIDEO_OUTPUT;
            return 0;
        }
    }
    int (*real)(int, unsigned long, void *) = (int (*)(int, unsigned long, void *))dlsym(RTLD_NEXT, "ioctl");
    return real(fd, request, arg);
}
"#;

#[test]
fn v4l2_ioctls_go_through_libc_where_a_preload_can_bridge_them() {
    let dir = tempfile::tempdir().unwrap();
    let (c, so, log) = (
        dir.path().join("shim.c"),
        dir.path().join("shim.so"),
        dir.path().join("ioctls.log"),
    );
    std::fs::write(&c, IOCTL_SHIM).unwrap();
    let cc = std::process::Command::new("cc")
        .args(["-shared", "-fPIC", "-o"])
        .arg(&so)
        .arg(&c)
        .arg("-ldl")
        .output()
        .expect("cc runs (build-essential)");
    assert!(
        cc.status.success(),
        "{}",
        String::from_utf8_lossy(&cc.stderr)
    );
    let run = |preload: bool| {
        let mut cmd = camscroll();
        cmd.args([
            "record",
            "--device",
            "/dev/null",
            "--frames",
            "1",
            "--output",
        ])
        .arg(dir.path().join("out.y4m"))
        .env("SHIM_LOG", &log);
        if preload {
            cmd.env("LD_PRELOAD", &so);
        }
        let out = cmd.output().unwrap();
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    // Without the preload the kernel answers: /dev/null is no V4L2 node.
    let (code, bare) = run(false);
    assert_ne!(code, Some(0), "{bare}");
    assert!(bare.contains("VIDIOC_QUERYCAP"), "{bare}");
    // With it, the preload's answer is what camscroll acts on.
    let (code, bridged) = run(true);
    assert_eq!(code, Some(2), "{bridged}");
    assert!(
        bridged.contains("/dev/null is not a video capture device"),
        "{bridged}"
    );
    let seen = std::fs::read_to_string(&log).unwrap_or_default();
    assert!(
        seen.contains("ioctl 0x80685600"),
        "the preload saw: {seen:?}"
    );
}
