//! `camscroll devices`: the V4L2 capture devices, and what camscroll would pick on each.

use super::{CliError, SettingsArgs};
use crate::config::{self, Overrides};
use crate::source::modes::{self, FrameSizes, Rates};
use crate::source::{DeviceSpec, SourceSpec, v4l2};
use std::io::Write;
use std::process::ExitCode;

/// `camscroll devices`: every capture device with its formats, sizes and rates, and the mode
/// `run` would pick with this config (tracker.max_width, source.fps, and source.formats or
/// source.width/height where set), with the reason. Exit 1 if a device could not be queried.
pub fn devices(args: SettingsArgs) -> Result<ExitCode, CliError> {
    let o = Overrides {
        set: args.set.clone(),
        ..Overrides::default()
    };
    let settings = config::load_found(args.config.as_deref(), &o)?;
    let want = match settings.source {
        SourceSpec::Device(d) => d,
        SourceSpec::File { .. } => {
            return Err(CliError::Usage(
                "devices: the config names a recording (replay.file), not a camera".into(),
            ));
        }
    };
    let reports = v4l2::list_devices();
    if reports.is_empty() {
        return Err(CliError::NoDevices);
    }
    let mut out = std::io::stdout().lock();
    let mut errors = Vec::new();
    for report in reports {
        match report {
            Ok(r) => print_device(&mut out, &r, &want).map_err(CliError::Runtime)?,
            Err(e) => errors.push(e),
        }
    }
    for e in &errors {
        let _ = writeln!(std::io::stderr(), "camscroll: {e}");
    }
    Ok(if errors.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

fn print_device(
    out: &mut impl Write,
    r: &v4l2::DeviceReport,
    want: &DeviceSpec,
) -> std::io::Result<()> {
    writeln!(
        out,
        "{}: {} (driver {}, bus {})",
        r.path.display(),
        r.card,
        r.driver,
        r.bus
    )?;
    for f in &r.formats {
        print_format(out, f)?;
    }
    print_pick(out, r, want)
}

/// One format with its sizes and their frame rates.
fn print_format(out: &mut impl Write, f: &modes::FormatReport) -> std::io::Result<()> {
    let tag = if f.format.is_some() {
        ""
    } else {
        " (not usable: camscroll cannot read it)"
    };
    writeln!(out, "  {} {}{}", f.fourcc, f.description, tag)?;
    for s in &f.sizes {
        let size = match s.size {
            FrameSizes::Discrete { width, height } => format!("{width}x{height}"),
            FrameSizes::Range { min, max, step } => format!(
                "{}x{}..{}x{} step {}x{}",
                min.0, min.1, max.0, max.1, step.0, step.1
            ),
        };
        match &s.rates {
            Rates::Unknown => writeln!(out, "    {size}")?,
            Rates::Listed(rates) => {
                let rates: Vec<String> = rates.iter().map(|r| modes::rate_text(*r)).collect();
                writeln!(out, "    {size} @ {} fps", rates.join(", "))?
            }
            Rates::Range { min, max } => writeln!(
                out,
                "    {size} @ {} to {} fps",
                modes::rate_text(*min),
                modes::rate_text(*max)
            )?,
        }
    }
    Ok(())
}

/// The mode `run` would ask for with this config, why, and why the other formats lost.
fn print_pick(
    out: &mut impl Write,
    r: &v4l2::DeviceReport,
    want: &DeviceSpec,
) -> std::io::Result<()> {
    if modes::bayer_only(&r.formats) {
        return writeln!(
            out,
            "  camscroll cannot use this device directly: it offers only raw Bayer formats (a sensor behind an image signal processor); use it through libcamera (libcamerify camscroll run) or PipeWire (pw-v4l2 camscroll run)"
        );
    }
    let Some(pick) = modes::choose(&r.formats, &want.want()) else {
        return writeln!(
            out,
            "  camscroll cannot use this device: it offers none of source.formats"
        );
    };
    writeln!(out, "  picked {}: {}", pick.summary(), pick.reason)?;
    for s in &pick.skipped {
        writeln!(out, "    {s}")?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::PixelFormat;
    use crate::source::modes::{FormatReport, SizeReport};

    fn format(code: &str, f: Option<PixelFormat>, sizes: &[(u32, u32, Rates)]) -> FormatReport {
        FormatReport {
            fourcc: code.into(),
            description: format!("{code} frames"),
            format: f,
            sizes: sizes
                .iter()
                .map(|(width, height, rates)| SizeReport {
                    size: FrameSizes::Discrete {
                        width: *width,
                        height: *height,
                    },
                    rates: rates.clone(),
                })
                .collect(),
        }
    }

    #[test]
    fn each_device_is_printed_with_its_modes_the_pick_and_why() {
        let listed = |r: &[f64]| Rates::Listed(r.to_vec());
        let report = v4l2::DeviceReport {
            path: "/dev/video0".into(),
            card: "Webcam".into(),
            driver: "uvcvideo".into(),
            bus: "usb-1".into(),
            formats: vec![
                format(
                    "YUYV",
                    Some(PixelFormat::Yuyv),
                    &[
                        (640, 480, listed(&[30.0, 15.0])),
                        (320, 240, listed(&[30.0])),
                    ],
                ),
                format(
                    "MJPG",
                    Some(PixelFormat::Mjpeg),
                    &[(1920, 1080, listed(&[30.0]))],
                ),
                format("H264", None, &[(1920, 1080, Rates::Unknown)]),
            ],
        };
        let text = printed(&report);
        assert_eq!(
            text,
            "/dev/video0: Webcam (driver uvcvideo, bus usb-1)
  YUYV YUYV frames
    640x480 @ 30, 15 fps
    320x240 @ 30 fps
  MJPG MJPG frames
    1920x1080 @ 30 fps
  H264 H264 frames (not usable: camscroll cannot read it)
    1920x1080
  picked YUYV 320x240 @ 30 fps: smallest raw mode ≥ 320 px wide reaching 30 fps
    MJPG 1920x1080 @ 30 fps skipped: larger than needed
"
        );
    }

    /// What `camscroll devices` prints for `report` with the default settings.
    fn printed(report: &v4l2::DeviceReport) -> String {
        let want = match crate::config::from_str("", "test", &Overrides::default())
            .unwrap()
            .source
        {
            SourceSpec::Device(d) => d,
            other => panic!("{other:?}"),
        };
        let mut out = Vec::new();
        print_device(&mut out, report, &want).unwrap();
        String::from_utf8(out).unwrap()
    }

    #[test]
    fn a_bayer_only_node_is_pointed_to_libcamera() {
        let report = v4l2::DeviceReport {
            path: "/dev/video2".into(),
            card: "ipu3-cio2".into(),
            driver: "ipu3-cio2".into(),
            bus: "PCI:0000:00:14.3".into(),
            formats: vec![format("ip3b", None, &[])],
        };
        let text = printed(&report);
        // The test's description says "ip3b frames": the Bayer code is known by its fourcc.
        assert!(
            text.contains("only raw Bayer formats") && text.contains("libcamerify camscroll run"),
            "{text}"
        );
    }
}
