//! What a source is ([`SourceInfo`], in `hello` and `status`) and the pixel formats camscroll
//! reads ([`PixelFormat`]): their names on the command line, in config and in the protocol,
//! and their layout (frame sizes, where the luma is), which the daemon's sources use.

use serde::{Deserialize, Serialize};
use std::fmt;

/// The pixel layout of frames as a source delivers them (before the luma is extracted).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PixelFormat {
    /// 8-bit luma only (V4L2 GREY, y4m Cmono).
    Gray,
    /// Packed 4:2:2, Y0 U Y1 V (V4L2 YUYV).
    Yuyv,
    /// Packed 4:2:2, U Y0 V Y1 (V4L2 UYVY).
    Uyvy,
    /// Y plane then interleaved CbCr at half resolution (V4L2 NV12).
    Nv12,
    /// Planar 4:2:0, Y then Cb then Cr (V4L2 YU12, y4m C420*).
    Yuv420p,
    /// Planar 4:2:0, Y then Cr then Cb (V4L2 YV12).
    Yvu420p,
    /// Planar 4:2:2 (y4m C422).
    Yuv422p,
    /// Planar 4:4:4 (y4m C444).
    Yuv444p,
    /// Motion JPEG (V4L2 MJPG): every frame a JPEG, decoded to its luma by `source::mjpeg`.
    Mjpeg,
}

impl PixelFormat {
    /// Every pixel format camscroll reads.
    pub const ALL: [PixelFormat; 9] = [
        PixelFormat::Gray,
        PixelFormat::Yuyv,
        PixelFormat::Uyvy,
        PixelFormat::Nv12,
        PixelFormat::Yuv420p,
        PixelFormat::Yvu420p,
        PixelFormat::Yuv422p,
        PixelFormat::Yuv444p,
        PixelFormat::Mjpeg,
    ];

    /// Whether frames have a fixed layout (everything but MJPEG): raw `.yuv` files and
    /// [`PixelFormat::extract_luma`] need one.
    pub fn is_raw(self) -> bool {
        self != PixelFormat::Mjpeg
    }

    /// The name used on the command line, in config and in the protocol.
    pub fn name(self) -> &'static str {
        match self {
            PixelFormat::Gray => "gray",
            PixelFormat::Yuyv => "yuyv",
            PixelFormat::Uyvy => "uyvy",
            PixelFormat::Nv12 => "nv12",
            PixelFormat::Yuv420p => "yuv420p",
            PixelFormat::Yvu420p => "yvu420p",
            PixelFormat::Yuv422p => "yuv422p",
            PixelFormat::Yuv444p => "yuv444p",
            PixelFormat::Mjpeg => "mjpeg",
        }
    }

    /// Bytes of one tightly packed frame of this format, or `None` if that overflows.
    pub fn frame_size(self, width: u32, height: u32) -> Option<usize> {
        let w = width as usize;
        let h = height as usize;
        let cw = w.div_ceil(2);
        let ch = h.div_ceil(2);
        let luma = w.checked_mul(h)?;
        match self {
            PixelFormat::Gray => Some(luma),
            // Packed 4:2:2 needs an even width: two pixels share one U and one V.
            PixelFormat::Yuyv | PixelFormat::Uyvy => cw.checked_mul(4)?.checked_mul(h),
            PixelFormat::Nv12 | PixelFormat::Yuv420p | PixelFormat::Yvu420p => {
                luma.checked_add(cw.checked_mul(ch)?.checked_mul(2)?)
            }
            PixelFormat::Yuv422p => luma.checked_add(cw.checked_mul(h)?.checked_mul(2)?),
            PixelFormat::Yuv444p => luma.checked_mul(3),
            // Compressed: as large as the frame needs.
            PixelFormat::Mjpeg => None,
        }
    }

    /// Copies the luma plane of one packed frame `src` (rows `stride` bytes apart for the
    /// first plane) into `dst`, which must hold `width * height` bytes.
    ///
    /// For planar and semi-planar formats the luma plane is the first plane; for packed
    /// 4:2:2 formats every other byte of each row. MJPEG frames are decoded elsewhere
    /// (`source::mjpeg`); for them this does nothing.
    pub fn extract_luma(self, src: &[u8], stride: usize, width: u32, height: u32, dst: &mut [u8]) {
        let w = width as usize;
        let h = height as usize;
        debug_assert_eq!(dst.len(), w * h);
        match self {
            PixelFormat::Mjpeg => {}
            PixelFormat::Yuyv | PixelFormat::Uyvy => {
                let offset = usize::from(self == PixelFormat::Uyvy);
                for (row, out) in dst.chunks_exact_mut(w).enumerate().take(h) {
                    let line = &src[row * stride..row * stride + 2 * w];
                    for (o, px) in out.iter_mut().zip(line.chunks_exact(2)) {
                        *o = px[offset];
                    }
                }
            }
            _ => {
                if stride == w {
                    dst.copy_from_slice(&src[..w * h]);
                } else {
                    for (row, out) in dst.chunks_exact_mut(w).enumerate().take(h) {
                        out.copy_from_slice(&src[row * stride..row * stride + w]);
                    }
                }
            }
        }
    }

    /// Bytes per row of the first plane for a tightly packed frame.
    pub fn packed_stride(self, width: u32) -> usize {
        match self {
            PixelFormat::Yuyv | PixelFormat::Uyvy => 2 * width as usize,
            _ => width as usize,
        }
    }
}

impl fmt::Display for PixelFormat {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for PixelFormat {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Ok(match s.to_ascii_lowercase().as_str() {
            "gray" | "grey" | "mono" | "y8" => PixelFormat::Gray,
            "yuyv" | "yuy2" | "yuyv422" => PixelFormat::Yuyv,
            "uyvy" | "uyvy422" => PixelFormat::Uyvy,
            "nv12" => PixelFormat::Nv12,
            "yuv420p" | "yu12" | "i420" => PixelFormat::Yuv420p,
            "yvu420p" | "yv12" => PixelFormat::Yvu420p,
            "yuv422p" => PixelFormat::Yuv422p,
            "yuv444p" => PixelFormat::Yuv444p,
            "mjpeg" | "mjpg" => PixelFormat::Mjpeg,
            other => {
                return Err(format!(
                    "unknown pixel format '{other}' (expected one of gray, yuyv, uyvy, nv12, yuv420p, yvu420p, yuv422p, yuv444p, mjpeg)"
                ));
            }
        })
    }
}

/// What a source is, as reported in `hello` and `status`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SourceInfo {
    /// `v4l2`, `y4m` or `yuv`.
    pub kind: String,
    /// Device node or file path.
    pub path: String,
    pub width: u32,
    pub height: u32,
    /// Nominal frames per second (the file header's, or the rate the driver granted).
    pub fps: f64,
    /// Pixel format delivered by the source, before luma extraction.
    pub pixel_format: PixelFormat,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_sizes_follow_the_chroma_layout() {
        assert_eq!(PixelFormat::Gray.frame_size(5, 3), Some(15));
        // 4:2:0 with odd sizes rounds chroma up: 5x3 -> 3x2 chroma planes.
        assert_eq!(PixelFormat::Yuv420p.frame_size(5, 3), Some(15 + 2 * 6));
        assert_eq!(PixelFormat::Nv12.frame_size(4, 4), Some(16 + 8));
        assert_eq!(PixelFormat::Yuv422p.frame_size(5, 3), Some(15 + 2 * 9));
        assert_eq!(PixelFormat::Yuv444p.frame_size(5, 3), Some(45));
        assert_eq!(PixelFormat::Yuyv.frame_size(4, 2), Some(16));
        assert_eq!(PixelFormat::Yuv444p.frame_size(u32::MAX, u32::MAX), None);
    }

    #[test]
    fn packed_luma_is_every_other_byte() {
        // Y0 U Y1 V for two rows of two pixels.
        let yuyv = [10, 1, 20, 2, 30, 3, 40, 4];
        let mut out = [0u8; 4];
        PixelFormat::Yuyv.extract_luma(&yuyv, 4, 2, 2, &mut out);
        assert_eq!(out, [10, 20, 30, 40]);
        let uyvy = [1, 10, 2, 20, 3, 30, 4, 40];
        PixelFormat::Uyvy.extract_luma(&uyvy, 4, 2, 2, &mut out);
        assert_eq!(out, [10, 20, 30, 40]);
    }

    #[test]
    fn padded_rows_are_skipped() {
        let src = [1, 2, 99, 3, 4, 99];
        let mut out = [0u8; 4];
        PixelFormat::Gray.extract_luma(&src, 3, 2, 2, &mut out);
        assert_eq!(out, [1, 2, 3, 4]);
    }

    #[test]
    fn names_round_trip() {
        for f in PixelFormat::ALL {
            assert_eq!(f.name().parse::<PixelFormat>(), Ok(f));
        }
        assert!(
            "rgb24"
                .parse::<PixelFormat>()
                .unwrap_err()
                .contains("rgb24")
        );
    }
}
