//! The MJPEG decoder (zune-jpeg with the standard Huffman tables spliced in) on arbitrary bytes
//! (checks in fuzz/checks.rs).
#![no_main]

#[path = "../checks.rs"]
#[allow(dead_code)] // each target uses one of the checks
mod checks;

libfuzzer_sys::fuzz_target!(|data: &[u8]| checks::mjpeg(data));
