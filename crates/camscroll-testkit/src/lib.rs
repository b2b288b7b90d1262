//! What camscroll's integration tests (tests/it), benchmarks (benches/) and fuzz targets
//! (fuzz/) share, in one dev-only crate (rust-analyzer's `crates/test-utils` is the model):
//!
//! - [`support`]: paths and the built binary, one settings builder, the daemon in process and
//!   as a child process, JSON-lines clients, the replays' messages.
//! - [`cases`]: the accuracy benchmark's cases and indexes (the rendered scene, planar clips
//!   with exact truth), shared by `benches/accuracy.rs` and `tests/it/accuracy.rs`.
//! - [`stress`]: the stress table's generator with exact truth (hand-held conditions, darkness,
//!   torn frames), its metrics, and the Python reference beside it (`data/lk_track.py`).
//! - [`fuzz`]: the properties the fuzz targets check, replayed on their findings by
//!   `tests/it/fuzz_regressions.rs`.
//!
//! It depends on the camscroll library like any client would, and only on its public API.

pub mod cases;
pub mod fuzz;
pub mod stress;
pub mod support;
