//! The properties the fuzz targets check, shared with the regression test that replays their
//! findings (tests/it/fuzz_regressions.rs): any input may be refused, none may panic.

use camscroll::frame::Frame;
use camscroll::source::y4m::Y4mSource;
use camscroll::source::{FrameSource, Read};
use std::path::Path;

/// The request parser answers Ok or a RequestError; what parses serializes back to the same
/// command, and an error serializes as one protocol line.
pub fn request(data: &[u8]) {
    match camscroll::protocol::parse_command(data) {
        Ok(cmd) => {
            let line = serde_json::to_string(&cmd).expect("commands serialize");
            assert_eq!(
                camscroll::protocol::parse_command(line.as_bytes()).as_ref(),
                Ok(&cmd)
            );
        }
        Err(e) => {
            let line = e.to_message().to_line();
            assert!(line.ends_with('\n') && !line[..line.len() - 1].contains('\n'));
        }
    }
}

/// The YUV4MPEG2 reader: every frame it delivers has the header's size; it ends with End or
/// an error, never a panic or an unbounded allocation.
pub fn y4m(data: &[u8]) {
    let cursor = std::io::Cursor::new(data.to_vec());
    let Ok(mut source) = Y4mSource::from_reader(Path::new("fuzz.y4m"), Box::new(cursor)) else {
        return;
    };
    let (w, h) = (source.info().width, source.info().height);
    let mut frame = Frame::default();
    for _ in 0..64 {
        match source.read_frame(&mut frame) {
            Ok(Read::Frame) => {
                assert_eq!((frame.width, frame.height), (w, h));
                assert_eq!(frame.luma.len(), w as usize * h as usize);
            }
            Ok(_) | Err(_) => break,
        }
    }
}

/// The MJPEG decoder on arbitrary bytes (a camera's frame): decodes or refuses, never panics.
pub fn mjpeg(data: &[u8]) {
    let mut decoder = camscroll::source::mjpeg::MjpegDecoder::default();
    for (w, h) in [(16, 16), (64, 48), (320, 240)] {
        let mut out = vec![0; w as usize * h as usize];
        let _ = decoder.decode_luma(data, w, h, &mut out);
    }
}
