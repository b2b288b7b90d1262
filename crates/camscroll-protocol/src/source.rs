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
    /// Y plane then interleaved CrCb at half resolution (V4L2 NV21).
    Nv21,
    /// Planar 4:2:0, Y then Cb then Cr (V4L2 YU12, y4m C420*).
    Yuv420p,
    /// Planar 4:2:0, Y then Cr then Cb (V4L2 YV12).
    Yvu420p,
    /// Planar 4:2:2 (y4m C422).
    Yuv422p,
    /// Planar 4:4:4 (y4m C444).
    Yuv444p,
    /// Packed RGB, bytes R G B (V4L2 RGB3, PipeWire RGB).
    Rgb24,
    /// Packed BGR, bytes B G R (V4L2 BGR3, PipeWire BGR).
    Bgr24,
    /// 32 bits a pixel, bytes R G B and one unused or alpha (V4L2 XB24/AB24, PipeWire
    /// RGBx/RGBA).
    Rgbx,
    /// Bytes B G R X (V4L2 XR24/AR24/BGR4, PipeWire BGRx/BGRA).
    Bgrx,
    /// Bytes X R G B (V4L2 BX24/BA24/RGB4, PipeWire xRGB/ARGB).
    Xrgb,
    /// Bytes X B G R (V4L2 RX24/RA24, PipeWire xBGR/ABGR).
    Xbgr,
    /// Motion JPEG (V4L2 MJPG): every frame a JPEG, decoded to its luma by `source::mjpeg`.
    Mjpeg,
}

impl PixelFormat {
    /// Every pixel format camscroll reads.
    pub const ALL: [PixelFormat; 16] = [
        PixelFormat::Gray,
        PixelFormat::Yuyv,
        PixelFormat::Uyvy,
        PixelFormat::Nv12,
        PixelFormat::Nv21,
        PixelFormat::Yuv420p,
        PixelFormat::Yvu420p,
        PixelFormat::Yuv422p,
        PixelFormat::Yuv444p,
        PixelFormat::Rgb24,
        PixelFormat::Bgr24,
        PixelFormat::Rgbx,
        PixelFormat::Bgrx,
        PixelFormat::Xrgb,
        PixelFormat::Xbgr,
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
            PixelFormat::Nv21 => "nv21",
            PixelFormat::Yuv420p => "yuv420p",
            PixelFormat::Yvu420p => "yvu420p",
            PixelFormat::Yuv422p => "yuv422p",
            PixelFormat::Yuv444p => "yuv444p",
            PixelFormat::Rgb24 => "rgb24",
            PixelFormat::Bgr24 => "bgr24",
            PixelFormat::Rgbx => "rgbx",
            PixelFormat::Bgrx => "bgrx",
            PixelFormat::Xrgb => "xrgb",
            PixelFormat::Xbgr => "xbgr",
            PixelFormat::Mjpeg => "mjpeg",
        }
    }

    /// For packed RGB formats: bytes a pixel and where R, G and B are in it.
    fn rgb_layout(self) -> Option<(usize, [usize; 3])> {
        Some(match self {
            PixelFormat::Rgb24 => (3, [0, 1, 2]),
            PixelFormat::Bgr24 => (3, [2, 1, 0]),
            PixelFormat::Rgbx => (4, [0, 1, 2]),
            PixelFormat::Bgrx => (4, [2, 1, 0]),
            PixelFormat::Xrgb => (4, [1, 2, 3]),
            PixelFormat::Xbgr => (4, [3, 2, 1]),
            _ => return None,
        })
    }

    /// Whether the luma is computed from RGB (about a nanosecond a pixel more than a format
    /// whose luma plane is copied as it is).
    pub fn is_rgb(self) -> bool {
        self.rgb_layout().is_some()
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
            PixelFormat::Nv12 | PixelFormat::Nv21 | PixelFormat::Yuv420p | PixelFormat::Yvu420p => {
                luma.checked_add(cw.checked_mul(ch)?.checked_mul(2)?)
            }
            PixelFormat::Rgb24 | PixelFormat::Bgr24 => luma.checked_mul(3),
            PixelFormat::Rgbx | PixelFormat::Bgrx | PixelFormat::Xrgb | PixelFormat::Xbgr => {
                luma.checked_mul(4)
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
    /// 4:2:2 formats every other byte of each row; for RGB formats BT.601's luma
    /// (0.299 R + 0.587 G + 0.114 B, full range). MJPEG frames are decoded elsewhere
    /// (`source::mjpeg`); for them this does nothing.
    pub fn extract_luma(self, src: &[u8], stride: usize, width: u32, height: u32, dst: &mut [u8]) {
        let w = width as usize;
        let h = height as usize;
        debug_assert_eq!(dst.len(), w * h);
        if let Some((bytes, [r, g, b])) = self.rgb_layout() {
            for (row, out) in dst.chunks_exact_mut(w).enumerate().take(h) {
                let line = &src[row * stride..row * stride + bytes * w];
                for (o, px) in out.iter_mut().zip(line.chunks_exact(bytes)) {
                    // BT.601 in 16-bit fixed point; the weights add up to 65536, so that
                    // white stays 255.
                    let y = 19595 * u32::from(px[r])
                        + 38470 * u32::from(px[g])
                        + 7471 * u32::from(px[b]);
                    *o = ((y + 32768) >> 16) as u8;
                }
            }
            return;
        }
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
        match self.rgb_layout() {
            Some((bytes, _)) => bytes * width as usize,
            None if matches!(self, PixelFormat::Yuyv | PixelFormat::Uyvy) => 2 * width as usize,
            None => width as usize,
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
            "nv21" => PixelFormat::Nv21,
            "yuv420p" | "yu12" | "i420" => PixelFormat::Yuv420p,
            "yvu420p" | "yv12" => PixelFormat::Yvu420p,
            "yuv422p" => PixelFormat::Yuv422p,
            "yuv444p" => PixelFormat::Yuv444p,
            "rgb24" | "rgb" | "rgb3" => PixelFormat::Rgb24,
            "bgr24" | "bgr" | "bgr3" => PixelFormat::Bgr24,
            "rgbx" | "rgba" => PixelFormat::Rgbx,
            "bgrx" | "bgra" => PixelFormat::Bgrx,
            "xrgb" | "argb" => PixelFormat::Xrgb,
            "xbgr" | "abgr" => PixelFormat::Xbgr,
            "mjpeg" | "mjpg" => PixelFormat::Mjpeg,
            other => {
                let names: Vec<&str> = PixelFormat::ALL.iter().map(|f| f.name()).collect();
                return Err(format!(
                    "unknown pixel format '{other}' (expected one of {})",
                    names.join(", ")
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
        let e = "rggb".parse::<PixelFormat>().unwrap_err();
        assert!(e.contains("'rggb'") && e.contains("xbgr"), "{e}");
    }

    /// Two rows of two pixels: black, white / red, a grey (80) with green and blue.
    const PIXELS: [[u8; 3]; 4] = [[0, 0, 0], [255, 255, 255], [255, 0, 0], [80, 200, 40]];
    /// BT.601, full range: 0.299 R + 0.587 G + 0.114 B, rounded.
    const LUMA: [u8; 4] = [0, 255, 76, 146];

    #[test]
    fn rgb_layouts_give_bt601_luma_on_known_pixels() {
        // (format, bytes a pixel, where R, G, B go; the fourth byte is filler 0xAA)
        let layouts = [
            (PixelFormat::Rgb24, 3, [0, 1, 2]),
            (PixelFormat::Bgr24, 3, [2, 1, 0]),
            (PixelFormat::Rgbx, 4, [0, 1, 2]),
            (PixelFormat::Bgrx, 4, [2, 1, 0]),
            (PixelFormat::Xrgb, 4, [1, 2, 3]),
            (PixelFormat::Xbgr, 4, [3, 2, 1]),
        ];
        for (format, bytes, at) in layouts {
            // Rows padded by 5 bytes, as a driver's stride may be.
            let stride = 2 * bytes + 5;
            let mut src = vec![0xEEu8; 2 * stride];
            for (i, rgb) in PIXELS.iter().enumerate() {
                let px = &mut src[(i / 2) * stride + (i % 2) * bytes..][..bytes];
                px.fill(0xAA);
                for c in 0..3 {
                    px[at[c]] = rgb[c];
                }
            }
            let mut out = [0u8; 4];
            format.extract_luma(&src, stride, 2, 2, &mut out);
            // 0.299 * 255 = 76.2; 0.299 * 80 + 0.587 * 200 + 0.114 * 40 = 146.0
            assert_eq!(out, LUMA, "{format}");
            assert_eq!(format.packed_stride(2), 2 * bytes, "{format}");
            assert_eq!(format.frame_size(2, 2), Some(4 * bytes), "{format}");
            assert!(format.is_rgb());
        }
    }

    #[test]
    fn planar_and_semi_planar_luma_is_the_first_plane() {
        // 4x2 luma, then chroma (values above 200) that must not leak in.
        let y = [10, 20, 30, 40, 50, 60, 70, 80];
        for format in [
            PixelFormat::Nv12,
            PixelFormat::Nv21,
            PixelFormat::Yuv420p,
            PixelFormat::Yvu420p,
            PixelFormat::Gray,
        ] {
            let size = format.frame_size(4, 2).unwrap();
            let mut src = vec![222u8; size];
            src[..8].copy_from_slice(&y);
            let mut out = [0u8; 8];
            format.extract_luma(&src, 4, 4, 2, &mut out);
            assert_eq!(out, y, "{format}");
            assert!(!format.is_rgb());
        }
        assert_eq!(PixelFormat::Nv21.frame_size(4, 2), Some(8 + 4));
        assert_eq!(PixelFormat::Yvu420p.frame_size(4, 2), Some(8 + 4));
        assert_eq!(PixelFormat::Gray.frame_size(4, 2), Some(8));
    }

    #[test]
    fn the_names_pipewire_and_v4l2_use_are_understood() {
        for (name, f) in [
            ("YUY2", PixelFormat::Yuyv),
            ("I420", PixelFormat::Yuv420p),
            ("YV12", PixelFormat::Yvu420p),
            ("NV21", PixelFormat::Nv21),
            ("GREY", PixelFormat::Gray),
            ("RGB", PixelFormat::Rgb24),
            ("BGRx", PixelFormat::Bgrx),
            ("BGRA", PixelFormat::Bgrx),
            ("xRGB", PixelFormat::Xrgb),
            ("ABGR", PixelFormat::Xbgr),
        ] {
            assert_eq!(name.parse::<PixelFormat>(), Ok(f), "{name}");
        }
    }
}
