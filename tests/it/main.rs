//! Integration tests: one binary, shared helpers in `common`.

mod accuracy;
#[path = "../../bench/accuracy_cases.rs"]
mod cases;
mod common;
mod errors;
mod fixtures;
mod replay;
mod socket;
