//! A reduced run of the accuracy benchmark (benches/accuracy.rs): the rendered scene at
//! 160x120 with 40 frames, a short planar case with exact truth and a near-uniform surface, asserted
//! against the benchmark's targets and against the paper's mean on the same frames.

use crate::cases::*;
use crate::support::root;
use std::path::PathBuf;

fn cache() -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("accuracy");
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn sets(agg: &str) -> Vec<String> {
    let mut v = vec![format!("tracker.aggregate={agg}")];
    if agg == "mean" {
        v.push("tracker.min_inlier_ratio=0".into());
    }
    v
}

#[test]
fn rendered_scene_meets_the_targets_and_beats_the_papers_mean() {
    let frames = render_scene(&cache(), 160, 120, 40, 0);
    for s in [1, 2] {
        let clip = cache().join(format!("reduced-s{s}.y4m"));
        let refs: Vec<&[u8]> = frames.iter().step_by(s).map(Vec::as_slice).collect();
        write_y4m(&clip, 160, 120, &refs);
        let truth = scene_truth(40, s, 160);
        let ours = indexes(&measure(&clip, &sets("similarity")), &truth);
        let paper = indexes(&measure(&clip, &sets("mean")), &truth);
        // 160x120 is r = 2 in the paper's sweep: module <= 2 %, direction <= 0.01 rad.
        assert!(ours.steps_used >= 10, "s={s}: {ours:?}");
        assert!(ours.module <= 0.02, "s={s}: module {:.4}", ours.module);
        assert!(
            ours.direction <= 0.01,
            "s={s}: direction {:.4}",
            ours.direction
        );
        assert_eq!(ours.lost, 0, "s={s}");
        assert!(
            ours.module * 3.0 < paper.module,
            "s={s}: ours {ours:?}, paper's mean {paper:?}"
        );
    }
}

#[test]
fn planar_case_meets_the_targets() {
    let photo =
        camscroll::synth::GrayImage::load_pgm(&root().join("fixtures/photos/astronaut.pgm"))
            .unwrap();
    let clip = cache().join("planar.y4m");
    // As the benchmark's planar cases (320x240, 3 px/frame), with shorter sides.
    let case = Planar {
        width: 320,
        height: 240,
        leg: 10,
        speed: 3.0,
        jpeg_quality: 80,
        seed: 7,
    };
    let truth = planar_clip(&photo, &clip, &case);
    let ours = indexes(&measure(&clip, &sets("similarity")), &truth);
    let paper = indexes(&measure(&clip, &sets("mean")), &truth);
    assert!(ours.module <= 0.004, "module {:.5}", ours.module);
    assert!(ours.direction <= 0.003, "direction {:.5}", ours.direction);
    assert!(ours.drift <= 0.0005, "drift {:.5}", ours.drift);
    // The benchmark's target; this case measures 0.0043 px/frame.
    assert!(
        ours.jitter_at_rest.unwrap() <= 0.005,
        "jitter {:?}",
        ours.jitter_at_rest
    );
    assert_eq!(ours.scrolls_at_rest, 0);
    // The default smoothing's tail: scrolling ends within 5 frames of a stop.
    let lag = ours.scroll_after_stop.unwrap();
    assert!(lag <= 5.0, "scrolled {lag} frames after a stop");
    assert!(
        ours.module < paper.module && ours.direction < paper.direction,
        "{ours:?} {paper:?}"
    );
}

#[test]
fn near_uniform_surface_is_lost_without_false_motion() {
    let clip = cache().join("uniform.y4m");
    uniform_clip(&clip, 160, 120, 30, 2.0);
    let m = measure(&clip, &sets("similarity"));
    assert!(m.scrolls.is_empty(), "scrolled on a blank wall");
    assert!(m.lost.len() >= 29, "{} of 30 frames lost", m.lost.len());
    let false_motion = m.motion.iter().map(|v| v.0.hypot(v.1)).sum::<f64>() / m.motion.len() as f64;
    assert!(false_motion <= 0.01, "{false_motion}");
}
