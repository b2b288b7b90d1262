//! Inputs the fuzz targets found (fuzz/regressions/TARGET/), replayed through the same checks
//! (camscroll_testkit::fuzz), plus the seeds: none may panic.

use crate::fuzz_checks;
use crate::support::root;

fn inputs(target: &str) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    for dir in ["regressions", "seeds"] {
        let dir = root().join("fuzz").join(dir).join(target);
        // A target without findings has no regressions directory.
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for entry in entries {
            let path = entry.unwrap().path();
            out.push((path.display().to_string(), std::fs::read(&path).unwrap()));
        }
    }
    out
}

#[test]
fn y4m_findings_are_refused_cleanly() {
    let found = inputs("y4m");
    assert!(found.iter().any(|(p, _)| p.contains("regressions")));
    for (path, data) in found {
        let result = std::panic::catch_unwind(|| fuzz_checks::y4m(&data));
        assert!(result.is_ok(), "{path} panics the y4m reader");
    }
}

#[test]
fn request_findings_are_refused_cleanly() {
    for (path, data) in inputs("request") {
        let result = std::panic::catch_unwind(|| fuzz_checks::request(&data));
        assert!(result.is_ok(), "{path} panics the request parser");
    }
}

#[test]
fn mjpeg_findings_are_refused_cleanly() {
    let found = inputs("mjpeg");
    assert!(!found.is_empty());
    for (path, data) in found {
        let result = std::panic::catch_unwind(|| fuzz_checks::mjpeg(&data));
        assert!(result.is_ok(), "{path} panics the MJPEG decoder");
    }
}
