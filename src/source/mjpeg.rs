//! MJPEG frames to luma: each frame is a baseline JPEG (UVC cameras send them), decoded with
//! zune-jpeg straight to its Y channel (no colour conversion).
//!
//! Many webcams leave the Huffman tables out of every frame (the UVC MJPEG payload format
//! allows it: the standard tables of ISO/IEC 10918-1 Annex K.3.3 apply). Such a frame gets
//! those tables spliced in before its scan, as a decoder for a full JPEG needs them.

use zune_core::colorspace::ColorSpace;
use zune_core::options::DecoderOptions;
use zune_jpeg::JpegDecoder;

/// Why a frame did not decode.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MjpegError {
    #[error("not a JPEG frame (no start-of-image marker)")]
    NotJpeg,
    #[error("truncated JPEG frame (no end-of-image marker after the scan)")]
    Truncated,
    #[error("malformed JPEG frame: {0}")]
    Malformed(String),
    #[error("the frame is {found}, the stream {expected}")]
    Size { found: String, expected: String },
}

/// A DHT segment with the four standard tables: DC and AC for luminance (0) and chrominance (1).
const STANDARD_DHT: [u8; 420] = [
    0xff, 0xc4, 0x01, 0xa2, 0x00, 0x00, 0x01, 0x05, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x00, 0x00,
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x01, 0x02, 0x03, 0x04, 0x05, 0x06, 0x07, 0x08, 0x09, 0x0a,
    0x0b, 0x10, 0x00, 0x02, 0x01, 0x03, 0x03, 0x02, 0x04, 0x03, 0x05, 0x05, 0x04, 0x04, 0x00, 0x00,
    0x01, 0x7d, 0x01, 0x02, 0x03, 0x00, 0x04, 0x11, 0x05, 0x12, 0x21, 0x31, 0x41, 0x06, 0x13, 0x51,
    0x61, 0x07, 0x22, 0x71, 0x14, 0x32, 0x81, 0x91, 0xa1, 0x08, 0x23, 0x42, 0xb1, 0xc1, 0x15, 0x52,
    0xd1, 0xf0, 0x24, 0x33, 0x62, 0x72, 0x82, 0x09, 0x0a, 0x16, 0x17, 0x18, 0x19, 0x1a, 0x25, 0x26,
    0x27, 0x28, 0x29, 0x2a, 0x34, 0x35, 0x36, 0x37, 0x38, 0x39, 0x3a, 0x43, 0x44, 0x45, 0x46, 0x47,
    0x48, 0x49, 0x4a, 0x53, 0x54, 0x55, 0x56, 0x57, 0x58, 0x59, 0x5a, 0x63, 0x64, 0x65, 0x66, 0x67,
    0x68, 0x69, 0x6a, 0x73, 0x74, 0x75, 0x76, 0x77, 0x78, 0x79, 0x7a, 0x83, 0x84, 0x85, 0x86, 0x87,
    0x88, 0x89, 0x8a, 0x92, 0x93, 0x94, 0x95, 0x96, 0x97, 0x98, 0x99, 0x9a, 0xa2, 0xa3, 0xa4, 0xa5,
    0xa6, 0xa7, 0xa8, 0xa9, 0xaa, 0xb2, 0xb3, 0xb4, 0xb5, 0xb6, 0xb7, 0xb8, 0xb9, 0xba, 0xc2, 0xc3,
    0xc4, 0xc5, 0xc6, 0xc7, 0xc8, 0xc9, 0xca, 0xd2, 0xd3, 0xd4, 0xd5, 0xd6, 0xd7, 0xd8, 0xd9, 0xda,
    0xe1, 0xe2, 0xe3, 0xe4, 0xe5, 0xe6, 0xe7, 0xe8, 0xe9, 0xea, 0xf1, 0xf2, 0xf3, 0xf4, 0xf5, 0xf6,
    0xf7, 0xf8, 0xf9, 0xfa, 0x01, 0x00, 0x03, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01,
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x01, 0x02, 0x03, 0x04, 0x05, 0x06, 0x07, 0x08, 0x09, 0x0a,
    0x0b, 0x11, 0x00, 0x02, 0x01, 0x02, 0x04, 0x04, 0x03, 0x04, 0x07, 0x05, 0x04, 0x04, 0x00, 0x01,
    0x02, 0x77, 0x00, 0x01, 0x02, 0x03, 0x11, 0x04, 0x05, 0x21, 0x31, 0x06, 0x12, 0x41, 0x51, 0x07,
    0x61, 0x71, 0x13, 0x22, 0x32, 0x81, 0x08, 0x14, 0x42, 0x91, 0xa1, 0xb1, 0xc1, 0x09, 0x23, 0x33,
    0x52, 0xf0, 0x15, 0x62, 0x72, 0xd1, 0x0a, 0x16, 0x24, 0x34, 0xe1, 0x25, 0xf1, 0x17, 0x18, 0x19,
    0x1a, 0x26, 0x27, 0x28, 0x29, 0x2a, 0x35, 0x36, 0x37, 0x38, 0x39, 0x3a, 0x43, 0x44, 0x45, 0x46,
    0x47, 0x48, 0x49, 0x4a, 0x53, 0x54, 0x55, 0x56, 0x57, 0x58, 0x59, 0x5a, 0x63, 0x64, 0x65, 0x66,
    0x67, 0x68, 0x69, 0x6a, 0x73, 0x74, 0x75, 0x76, 0x77, 0x78, 0x79, 0x7a, 0x82, 0x83, 0x84, 0x85,
    0x86, 0x87, 0x88, 0x89, 0x8a, 0x92, 0x93, 0x94, 0x95, 0x96, 0x97, 0x98, 0x99, 0x9a, 0xa2, 0xa3,
    0xa4, 0xa5, 0xa6, 0xa7, 0xa8, 0xa9, 0xaa, 0xb2, 0xb3, 0xb4, 0xb5, 0xb6, 0xb7, 0xb8, 0xb9, 0xba,
    0xc2, 0xc3, 0xc4, 0xc5, 0xc6, 0xc7, 0xc8, 0xc9, 0xca, 0xd2, 0xd3, 0xd4, 0xd5, 0xd6, 0xd7, 0xd8,
    0xd9, 0xda, 0xe2, 0xe3, 0xe4, 0xe5, 0xe6, 0xe7, 0xe8, 0xe9, 0xea, 0xf2, 0xf3, 0xf4, 0xf5, 0xf6,
    0xf7, 0xf8, 0xf9, 0xfa,
];

/// How far from the end of a frame its end-of-image marker may be (padding after it).
const EOI_SEARCH: usize = 4096;

/// The offset of the start-of-scan marker.
fn scan_offset(data: &[u8]) -> Result<usize, MjpegError> {
    let mut at = None;
    walk(data, |offset, marker| {
        if marker == 0xda {
            at = Some(offset);
        }
    })?;
    at.ok_or_else(|| MjpegError::Malformed("no start of scan".into()))
}

/// Reusable state for decoding a stream of frames.
#[derive(Debug, Default)]
pub struct MjpegDecoder {
    /// A frame with the standard tables spliced in.
    patched: Vec<u8>,
}

impl MjpegDecoder {
    /// Decodes `data` (one JPEG) into `out`, `width` x `height` luma bytes.
    pub fn decode_luma(
        &mut self,
        data: &[u8],
        width: u32,
        height: u32,
        out: &mut [u8],
    ) -> Result<(), MjpegError> {
        // A frame cut short (lost USB packets) would decode to a half grey picture: refuse it.
        // Some cameras pad after the end marker, so look for it near the end only.
        let sos = scan_offset(data)?;
        let tail = data.len().saturating_sub(EOI_SEARCH).max(sos);
        if !data[tail..].windows(2).any(|m| m == [0xff, 0xd9]) {
            return Err(MjpegError::Truncated);
        }
        let data = match scan_offset_without_dht(data)? {
            Some(sos) => {
                self.patched.clear();
                self.patched.extend_from_slice(&data[..sos]);
                self.patched.extend_from_slice(&STANDARD_DHT);
                self.patched.extend_from_slice(&data[sos..]);
                &self.patched[..]
            }
            None => data,
        };
        let options = DecoderOptions::default()
            .jpeg_set_out_colorspace(ColorSpace::Luma)
            .set_max_width(16384)
            .set_max_height(16384);
        let mut decoder = JpegDecoder::new_with_options(data, options);
        decoder
            .decode_headers()
            .map_err(|e| MjpegError::Malformed(format!("{e:?}")))?;
        let (w, h) = decoder
            .dimensions()
            .ok_or_else(|| MjpegError::Malformed("no frame header".into()))?;
        if (w as u32, h as u32) != (width, height) {
            return Err(MjpegError::Size {
                found: format!("{w}x{h}"),
                expected: format!("{width}x{height}"),
            });
        }
        if out.len() != width as usize * height as usize {
            return Err(MjpegError::Size {
                found: format!("{} bytes", out.len()),
                expected: format!("{} bytes", width as usize * height as usize),
            });
        }
        // A camera's corrupt frame must never end the daemon: should the decoder panic on one
        // (fuzzed input reaches a debug assertion and a slice index in zune-jpeg 0.4.21:
        // fuzz/regressions/mjpeg/), it is refused.
        let decoded =
            std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| decoder.decode_into(out)));
        match decoded {
            Ok(r) => r.map_err(|e| MjpegError::Malformed(format!("{e:?}"))),
            Err(_) => Err(MjpegError::Malformed(
                "the decoder gave up on this frame".into(),
            )),
        }
    }
}

/// Walks the markers up to the start of scan: its offset when no DHT came before it (the
/// tables must be spliced in), `None` when the frame carries its own tables.
fn scan_offset_without_dht(data: &[u8]) -> Result<Option<usize>, MjpegError> {
    let (mut dht, mut sos) = (false, None);
    walk(data, |offset, marker| match marker {
        0xc4 => dht = true,
        0xda => sos = Some(offset),
        _ => {}
    })?;
    Ok(if dht { None } else { sos })
}

/// Calls `f(offset, marker)` for every marker from the start of the image to the start of scan
/// (included).
fn walk(data: &[u8], mut f: impl FnMut(usize, u8)) -> Result<(), MjpegError> {
    if data.len() < 4 || data[0] != 0xff || data[1] != 0xd8 {
        return Err(MjpegError::NotJpeg);
    }
    let mut i = 2;
    loop {
        // Fill bytes (0xff) may precede a marker.
        while i + 1 < data.len() && data[i] == 0xff && data[i + 1] == 0xff {
            i += 1;
        }
        if i + 4 > data.len() || data[i] != 0xff {
            return Err(MjpegError::Malformed(format!(
                "expected a marker at byte {i} before the scan"
            )));
        }
        let marker = data[i + 1];
        f(i, marker);
        match marker {
            0xda => return Ok(()),
            0xd8 | 0xd9 | 0x01 | 0xd0..=0xd7 => i += 2,
            _ => {
                let len = usize::from(u16::from_be_bytes([data[i + 2], data[i + 3]]));
                if len < 2 {
                    return Err(MjpegError::Malformed(format!("a segment of length {len}")));
                }
                i += 2 + len;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_standard_tables_are_one_well_formed_segment() {
        assert_eq!(&STANDARD_DHT[..2], &[0xff, 0xc4]);
        let len = usize::from(u16::from_be_bytes([STANDARD_DHT[2], STANDARD_DHT[3]]));
        assert_eq!(len + 2, STANDARD_DHT.len());
        // Four tables: class/id byte, 16 counts, then as many values as the counts add up to.
        let mut i = 4;
        let mut ids = Vec::new();
        while i < STANDARD_DHT.len() {
            ids.push(STANDARD_DHT[i]);
            let n: usize = STANDARD_DHT[i + 1..i + 17]
                .iter()
                .map(|&c| usize::from(c))
                .sum();
            i += 17 + n;
        }
        assert_eq!(i, STANDARD_DHT.len());
        assert_eq!(ids, [0x00, 0x10, 0x01, 0x11]);
    }

    #[test]
    fn garbage_is_refused_not_panicked_on() {
        let mut d = MjpegDecoder::default();
        let mut out = vec![0; 16];
        assert_eq!(d.decode_luma(b"", 4, 4, &mut out), Err(MjpegError::NotJpeg));
        assert!(d.decode_luma(b"\xff\xd8\xff", 4, 4, &mut out).is_err());
        assert!(
            d.decode_luma(b"\xff\xd8\xff\xe0\x00\x01", 4, 4, &mut out)
                .is_err()
        );
        assert!(
            d.decode_luma(b"\xff\xd8\xff\xdb\xff\xff", 4, 4, &mut out)
                .is_err()
        );
    }
}
