//! Integration tests: one binary, shared helpers in `common`.

mod accuracy;
mod common;
mod errors;
mod fixtures;
mod replay;
mod socket;
