//! The worst per-frame cost of the tracker with given settings (the bounded-cost ranges of
//! `[tracker]` were chosen with it). Two inputs per size: a textured photo moving 3 px a frame
//! (every feature converges), and fresh noise every frame (nothing converges: every feature
//! runs out its iterations and features are selected anew each frame).
//!
//! `cargo run --release --example frame_cost -- 1920x1080 tracker.features=500 tracker.window=31`
//! prints the median and the worst frame, ms, for each input.

use camscroll::config::{Overrides, from_str};
use camscroll::frame::Frame;
use camscroll::synth::{GrayImage, Rng};
use camscroll::tracker::Tracker;
use std::time::Instant;

/// Frames per input (`FRAMES=N` in the environment; 30 by default).
fn frames() -> usize {
    std::env::var("FRAMES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(30)
}

fn frames_of(photo: &GrayImage, (w, h): (u32, u32), noise: bool) -> Vec<Frame> {
    let big = photo.mirror_tiled(w + 3 * frames() as u32 + 8, h + 8);
    let mut rng = Rng::new(7);
    (0..frames())
        .map(|i| {
            let mut luma = vec![0u8; (w * h) as usize];
            for y in 0..h as usize {
                for x in 0..w as usize {
                    luma[y * w as usize + x] = if noise {
                        (rng.next_u64() >> 56) as u8
                    } else {
                        big.data[y * big.width as usize + x + 3 * i]
                    };
                }
            }
            Frame {
                seq: i as u64,
                timestamp: std::time::Duration::from_millis(33 * i as u64),
                width: w,
                height: h,
                luma,
            }
        })
        .collect()
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let size = args.first().map(String::as_str).unwrap_or("640x480");
    let (w, h) = camscroll::config::parse_size(size).expect("WxH first");
    let overrides = Overrides {
        set: args[1..].to_vec(),
        ..Overrides::default()
    };
    let settings = from_str("", "frame_cost", &overrides).unwrap_or_else(|e| {
        eprintln!("{e}");
        std::process::exit(2)
    });
    let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let photo = GrayImage::load_pgm(&root.join("fixtures/photos/gravel.pgm")).unwrap();
    for (name, noise) in [("texture", false), ("noise", true)] {
        let frames = frames_of(&photo, (w, h), noise);
        let t = Instant::now();
        let mut tracker = Tracker::new(settings.tracker.clone()).unwrap();
        let build = t.elapsed().as_secs_f64() * 1e3;
        let mut times: Vec<f64> = frames
            .iter()
            .map(|f| {
                let t = Instant::now();
                std::hint::black_box(tracker.process(f).unwrap());
                t.elapsed().as_secs_f64() * 1e3
            })
            .collect();
        times.sort_by(f64::total_cmp);
        println!(
            "{size} {name:7} median {:7.2} ms  worst {:7.2} ms  (tracker built in {build:.2} ms) {}",
            times[times.len() / 2],
            times[times.len() - 1],
            args[1..].join(" ")
        );
    }
}
