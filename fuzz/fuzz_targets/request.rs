//! The socket's request parser on arbitrary bytes (checks in crates/camscroll-testkit/src/fuzz.rs).
#![no_main]

use camscroll_testkit::fuzz as checks;

libfuzzer_sys::fuzz_target!(|data: &[u8]| checks::request(data));
