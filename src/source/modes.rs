//! Which capture mode to ask a camera for: a pure choice over the modes it offers (pixel formats
//! × frame sizes × frame rates, as V4L2 enumerates them), by cost.
//!
//! The tracker looks at `tracker.max_width` pixels across at most (wider frames are halved
//! first), so a larger frame only costs: more bytes over USB, more to decode (MJPEG: about 4 ns a
//! pixel) and more to halve. The choice is the smallest mode at least the tracking width wide
//! that reaches the wanted rate; at equal size a raw format (its luma plane read as it is)
//! before MJPEG (decoded), and among raw formats the order of `source.formats`. What the user
//! configured wins: a size (`source.width`, `source.height`) is asked for as it is, a format
//! list (`source.formats`) is taken in its order (its first format the device offers, at the
//! size this choice makes). Every pick comes with the reason, and with why the best mode of
//! each other format lost, for `camscroll devices` and the daemon's log.

use crate::frame::PixelFormat;

/// The tracking width wanted when `tracker.max_width` is 0 (track at full size).
pub const FULL_SIZE_WIDTH: u32 = 640;

/// The frame sizes a device offers for one format (`VIDIOC_ENUM_FRAMESIZES`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameSizes {
    Discrete {
        width: u32,
        height: u32,
    },
    /// A stepwise range; a continuous one has steps of 1.
    Range {
        min: (u32, u32),
        max: (u32, u32),
        step: (u32, u32),
    },
}

/// The frame rates a device offers at one size (`VIDIOC_ENUM_FRAMEINTERVALS`), frames per second.
#[derive(Debug, Clone, PartialEq)]
pub enum Rates {
    Listed(Vec<f64>),
    /// A stepwise or continuous range.
    Range {
        min: f64,
        max: f64,
    },
    /// The driver enumerates none.
    Unknown,
}

/// One size (or range of sizes) a device offers for a format, with its rates.
#[derive(Debug, Clone, PartialEq)]
pub struct SizeReport {
    pub size: FrameSizes,
    pub rates: Rates,
}

/// One pixel format a device offers.
#[derive(Debug, Clone, PartialEq)]
pub struct FormatReport {
    pub fourcc: String,
    pub description: String,
    /// The format camscroll reads it as; `None` when it cannot read it.
    pub format: Option<PixelFormat>,
    pub sizes: Vec<SizeReport>,
}

/// What the choice aims at.
#[derive(Debug, Clone, PartialEq)]
pub struct Want {
    /// `tracker.max_width`: the narrowest frame that loses nothing (0: track at full size).
    pub track_width: u32,
    /// The wanted rate, `source.fps`.
    pub fps: u32,
    /// A configured size (`source.width` x `source.height`): asked for as it is.
    pub size: Option<(u32, u32)>,
    /// The formats that may be used (`source.formats`).
    pub formats: Vec<PixelFormat>,
    /// `source.formats` was configured: its order wins over cost.
    pub formats_configured: bool,
}

/// The mode to ask for, and why.
#[derive(Debug, Clone, PartialEq)]
pub struct Pick {
    pub format: PixelFormat,
    /// Its four-character code as the device listed it.
    pub fourcc: String,
    pub width: u32,
    pub height: u32,
    /// The rate it reaches: the wanted one, or its fastest when slower; `None` when unknown.
    pub fps: Option<f64>,
    pub reason: String,
    /// Why the best mode of each other usable format lost ("MJPEG 1920x1080: larger than
    /// needed").
    pub skipped: Vec<String>,
}

impl Pick {
    /// A size the device does not list for `format`, asked for as it is: the driver grants the
    /// nearest, at a rate not known beforehand.
    fn asked(report: &FormatReport, format: PixelFormat, size: (u32, u32), reason: String) -> Pick {
        Pick {
            format,
            fourcc: report.fourcc.clone(),
            width: size.0,
            height: size.1,
            fps: None,
            reason,
            skipped: Vec::new(),
        }
    }

    /// "YUYV 320x240 @ 30 fps".
    pub fn summary(&self) -> String {
        mode_text(&self.fourcc, self.width, self.height, self.fps)
    }
}

/// "YUYV 320x240 @ 30 fps", or without the rate when it is unknown.
pub fn mode_text(fourcc: &str, width: u32, height: u32, fps: Option<f64>) -> String {
    match fps {
        Some(r) => format!("{fourcc} {width}x{height} @ {} fps", rate_text(r)),
        None => format!("{fourcc} {width}x{height}"),
    }
}

/// A rate as short as it is exact: "30", "29.97", "7.5".
pub fn rate_text(r: f64) -> String {
    format!("{r:.3}")
        .trim_end_matches('0')
        .trim_end_matches('.')
        .to_string()
}

/// Whether a mode reaches the wanted rate.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Rate {
    Reaches,
    Unknown,
    /// Its fastest rate, below the wanted one.
    Below(f64),
}

/// A rate within 1 % of the wanted one reaches it (29.97 fps for 30).
fn rate_of(rates: &Rates, wanted: u32) -> Rate {
    let max = match rates {
        Rates::Listed(v) if !v.is_empty() => v.iter().copied().fold(0.0, f64::max),
        Rates::Range { max, .. } => *max,
        Rates::Listed(_) | Rates::Unknown => return Rate::Unknown,
    };
    if max >= f64::from(wanted) * 0.99 {
        Rate::Reaches
    } else {
        Rate::Below(max)
    }
}

/// One concrete mode that could be asked for.
#[derive(Debug, Clone)]
struct Candidate<'a> {
    report: &'a FormatReport,
    format: PixelFormat,
    /// Its place in `source.formats`.
    pos: usize,
    width: u32,
    height: u32,
    rate: Rate,
}

impl Candidate<'_> {
    fn area(&self) -> i64 {
        i64::from(self.width) * i64::from(self.height)
    }

    fn fps(&self, wanted: u32) -> Option<f64> {
        match self.rate {
            Rate::Reaches => Some(f64::from(wanted)),
            Rate::Unknown => None,
            Rate::Below(m) => Some(m),
        }
    }

    fn text(&self, wanted: u32) -> String {
        mode_text(
            &self.report.fourcc,
            self.width,
            self.height,
            self.fps(wanted),
        )
    }

    /// 0 best: wide enough and fast enough; then wide enough with unknown rate, wide enough but
    /// slow, then the narrow ones in the same order.
    fn tier(&self, track_width: u32) -> u8 {
        let narrow = if self.width >= track_width { 0 } else { 3 };
        narrow
            + match self.rate {
                Rate::Reaches => 0,
                Rate::Unknown => 1,
                Rate::Below(_) => 2,
            }
    }

    /// The sort key: smaller is better.
    fn key(&self, want: &Want, track_width: u32) -> (usize, u8, i64, i64, bool, usize) {
        let primary = if want.formats_configured { self.pos } else { 0 };
        let tier = self.tier(track_width);
        let milli = |r: f64| (r * 1000.0).round() as i64;
        let (a, b) = match (tier, self.rate) {
            // Wide enough: the smallest. Too slow: the fastest, then the smallest.
            (0 | 1, _) => (self.area(), 0),
            (2, Rate::Below(m)) => (-milli(m), self.area()),
            // Too narrow: the largest; too slow as well: the fastest, then the largest.
            (5, Rate::Below(m)) => (-milli(m), -self.area()),
            _ => (-self.area(), 0),
        };
        let mjpeg = self.format == PixelFormat::Mjpeg;
        (primary, tier, a, b, mjpeg, self.pos)
    }
}

/// The smallest value `min + k * step` at least `target`, within `min..=max`.
fn step_up(min: u32, max: u32, step: u32, target: u32) -> u32 {
    if target <= min {
        return min;
    }
    let step = step.max(1);
    let k = (target - min).div_ceil(step);
    min.saturating_add(k.saturating_mul(step)).min(max)
}

/// The one size asked for within a range: the configured size, or the tracking width (at the
/// range's largest aspect ratio), each rounded up to a step and kept in range.
fn in_range(
    (min, max, step): ((u32, u32), (u32, u32), (u32, u32)),
    target: Option<(u32, u32)>,
    track_width: u32,
) -> (u32, u32) {
    let (tw, th) = target.unwrap_or_else(|| {
        let h = u64::from(track_width) * u64::from(max.1) / u64::from(max.0.max(1));
        (track_width, h.min(u64::from(u32::MAX)) as u32)
    });
    (
        step_up(min.0, max.0, step.0, tw),
        step_up(min.1, max.1, step.1, th),
    )
}

/// Every concrete mode of the usable formats.
fn candidates<'a>(
    formats: &'a [FormatReport],
    want: &Want,
    track_width: u32,
) -> Vec<Candidate<'a>> {
    let mut out = Vec::new();
    for report in formats {
        let Some((pos, format)) = usable(report, want) else {
            continue;
        };
        for s in &report.sizes {
            let (width, height) = match s.size {
                FrameSizes::Discrete { width, height } => (width, height),
                FrameSizes::Range { min, max, step } => {
                    in_range((min, max, step), want.size, track_width)
                }
            };
            out.push(Candidate {
                report,
                format,
                pos,
                width,
                height,
                rate: rate_of(&s.rates, want.fps),
            });
        }
    }
    out
}

/// The format's place in `source.formats` and the format, when camscroll may use it.
fn usable(report: &FormatReport, want: &Want) -> Option<(usize, PixelFormat)> {
    let f = report.format?;
    want.formats.iter().position(|w| *w == f).map(|p| (p, f))
}

/// Chooses the mode to ask for among `formats` (what the device offers); `None` when it offers
/// none of `want.formats`.
pub fn choose(formats: &[FormatReport], want: &Want) -> Option<Pick> {
    let track_width = if want.track_width == 0 {
        FULL_SIZE_WIDTH
    } else {
        want.track_width
    };
    let mut all = candidates(formats, want, track_width);
    all.sort_by_key(|c| c.key(want, track_width));
    if let Some((w, h)) = want.size {
        return configured_size(formats, &all, want, (w, h));
    }
    let Some(best) = all.first() else {
        return no_sizes(formats, want, track_width);
    };
    let mut reason = pick_reason(best, want, track_width);
    if want.formats_configured {
        reason = format!(
            "{} is the first of source.formats offered; {reason}",
            best.report.fourcc
        );
    }
    let skipped = skipped(&all, best, want, track_width);
    Some(Pick {
        format: best.format,
        fourcc: best.report.fourcc.clone(),
        width: best.width,
        height: best.height,
        fps: best.fps(want.fps),
        reason,
        skipped,
    })
}

/// Why `best` (the first by [`Candidate::key`]) is the pick.
fn pick_reason(best: &Candidate<'_>, want: &Want, track_width: u32) -> String {
    let fps = want.fps;
    let raw = if best.format.is_raw() { "raw " } else { "" };
    match best.tier(track_width) {
        0 if best.format.is_raw() => {
            format!("smallest raw mode ≥ {track_width} px wide reaching {fps} fps")
        }
        0 => format!(
            "smallest mode ≥ {track_width} px wide reaching {fps} fps (no raw mode as small reaches it)"
        ),
        1 => format!(
            "smallest {raw}mode ≥ {track_width} px wide (the driver reports no frame rates for it)"
        ),
        2 => format!("no mode ≥ {track_width} px wide reaches {fps} fps: the fastest of them"),
        3 => format!("no mode is {track_width} px wide: the largest reaching {fps} fps"),
        4 => format!(
            "no mode is {track_width} px wide: the largest (the driver reports no frame rates)"
        ),
        _ => format!("no mode is {track_width} px wide or reaches {fps} fps: the fastest"),
    }
}

/// For each usable format other than the pick's, its best mode and why it lost.
fn skipped(
    all: &[Candidate<'_>],
    best: &Candidate<'_>,
    want: &Want,
    track_width: u32,
) -> Vec<String> {
    let mut out = Vec::new();
    let mut seen = vec![best.report.fourcc.as_str()];
    for c in all {
        if seen.contains(&c.report.fourcc.as_str()) {
            continue;
        }
        seen.push(&c.report.fourcc);
        let why = lost_because(c, best, want, track_width);
        out.push(format!("{} skipped: {why}", c.text(want.fps)));
    }
    out
}

/// Why `c` ranks after `best`.
fn lost_because(c: &Candidate<'_>, best: &Candidate<'_>, want: &Want, track_width: u32) -> String {
    if want.formats_configured && c.pos > best.pos {
        return "later in source.formats".into();
    }
    let (tc, tb) = (c.tier(track_width), best.tier(track_width));
    if tc != tb {
        return if c.width < track_width && best.width >= track_width {
            format!("narrower than {track_width} px")
        } else {
            match c.rate {
                Rate::Below(m) => format!("{} fps at most, below {}", rate_text(m), want.fps),
                Rate::Unknown => "the driver reports no frame rates for it".into(),
                Rate::Reaches => format!("narrower than {track_width} px"),
            }
        };
    }
    let (ka, kb) = (c.key(want, track_width), best.key(want, track_width));
    if ka.2 != kb.2 {
        return match tc {
            0 | 1 => "larger than needed".into(),
            2 | 5 => "slower".into(),
            _ => "smaller".into(),
        };
    }
    if ka.3 != kb.3 {
        return if tc == 2 {
            "larger than needed"
        } else {
            "smaller"
        }
        .into();
    }
    if c.format == PixelFormat::Mjpeg && best.format != PixelFormat::Mjpeg {
        "MJPEG (decoded) after a raw format at equal size".into()
    } else {
        format!("after {} in source.formats", best.report.fourcc)
    }
}

/// A configured size: among the modes of exactly that size the best format (and rate);
/// otherwise the best format offered, asked for that size (the driver grants the nearest);
/// `None` when no format is usable.
fn configured_size(
    formats: &[FormatReport],
    sorted: &[Candidate<'_>],
    want: &Want,
    (w, h): (u32, u32),
) -> Option<Pick> {
    let exact = sorted
        .iter()
        .filter(|c| (c.width, c.height) == (w, h))
        .min_by_key(|c| {
            (
                c.key(want, 0).0,
                c.rate_rank(),
                c.format == PixelFormat::Mjpeg,
                c.pos,
            )
        });
    if let Some(c) = exact {
        return Some(Pick {
            format: c.format,
            fourcc: c.report.fourcc.clone(),
            width: w,
            height: h,
            fps: c.fps(want.fps),
            reason: format!("source.width x source.height set to {w}x{h}, offered as it is"),
            skipped: Vec::new(),
        });
    }
    let (report, format) = first_format(formats, want)?;
    let reason = format!(
        "source.width x source.height set to {w}x{h}, which {} does not list: the driver grants the nearest",
        report.fourcc
    );
    Some(Pick::asked(report, format, (w, h), reason))
}

impl Candidate<'_> {
    /// Reaching the rate first, then an unknown rate, then the fastest.
    fn rate_rank(&self) -> (u8, i64) {
        match self.rate {
            Rate::Reaches => (0, 0),
            Rate::Unknown => (1, 0),
            Rate::Below(m) => (2, -((m * 1000.0).round() as i64)),
        }
    }
}

/// The usable format ranked first: in `source.formats` order when configured, else raw ones
/// (in that order) before MJPEG.
fn first_format<'a>(
    formats: &'a [FormatReport],
    want: &Want,
) -> Option<(&'a FormatReport, PixelFormat)> {
    formats
        .iter()
        .filter_map(|r| usable(r, want).map(|(pos, f)| (r, f, pos)))
        .min_by_key(|(_, f, pos)| {
            let mjpeg = *f == PixelFormat::Mjpeg && !want.formats_configured;
            (mjpeg, *pos)
        })
        .map(|(r, f, _)| (r, f))
}

/// The device lists no sizes for its usable formats: the first format, at the tracking width
/// (4:3); the driver grants the nearest.
fn no_sizes(formats: &[FormatReport], want: &Want, track_width: u32) -> Option<Pick> {
    let (report, format) = first_format(formats, want)?;
    let (w, h) = (track_width, (track_width * 3 / 4) & !1);
    let reason = format!(
        "the driver lists no frame sizes for {}: asking for {w}x{h} (the tracking width, 4:3), it grants the nearest",
        report.fourcc
    );
    Some(Pick::asked(report, format, (w, h), reason))
}

#[cfg(test)]
mod tests;
