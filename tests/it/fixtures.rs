//! The bundled fixtures are what the generator in the repository makes.

use crate::common::*;

#[test]
fn fixtures_are_reproducible() {
    let dir = tempfile::tempdir().unwrap();
    camscroll::synth::write_fixtures(&root().join("fixtures/photos"), dir.path()).unwrap();
    for (name, ..) in camscroll::synth::fixture_specs() {
        for ext in ["y4m", "truth.json"] {
            let file = format!("{name}.{ext}");
            let made = std::fs::read(dir.path().join(&file)).unwrap();
            let committed = std::fs::read(fixture(&file)).unwrap();
            assert!(
                made == committed,
                "fixtures/{file} differs from what the generator makes; rerun `cargo run --example gen_fixtures`"
            );
        }
    }
}

#[test]
fn fixtures_stay_small() {
    let total: u64 = std::fs::read_dir(root().join("fixtures"))
        .unwrap()
        .chain(std::fs::read_dir(root().join("fixtures/photos")).unwrap())
        .map(|e| e.unwrap().metadata().unwrap())
        .filter(|m| m.is_file())
        .map(|m| m.len())
        .sum();
    assert!(total < 4 << 20, "fixtures hold {total} bytes");
}
