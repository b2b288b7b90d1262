//! Regenerates the bundled clips in fixtures/ from the photographs in fixtures/photos/.
//!
//! `cargo run --release --example gen_fixtures` (deterministic: the same bytes every time; the
//! test `fixtures_are_reproducible` checks that the committed files match).

use std::path::Path;

fn main() -> std::io::Result<()> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures");
    camscroll::synth::write_fixtures(&root.join("photos"), &root)?;
    for (name, ..) in camscroll::synth::fixture_specs() {
        println!("wrote fixtures/{name}.y4m and fixtures/{name}.truth.json");
    }
    Ok(())
}
