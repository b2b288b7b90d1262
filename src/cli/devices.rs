//! `camscroll devices`: the V4L2 capture devices, and what camscroll would pick on each.

use super::{CliError, SettingsArgs};
use crate::config::{self, Overrides};
use crate::source::{DeviceSpec, SourceSpec, v4l2};
use std::io::Write;
use std::process::ExitCode;

/// `camscroll devices`: every capture device with its formats, sizes and rates, and what `run`
/// would ask of it with this config (source.formats, size, rate). Exit 1 if a device could not
/// be queried.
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
fn print_format(out: &mut impl Write, f: &v4l2::FormatReport) -> std::io::Result<()> {
    let tag = if f.usable {
        ""
    } else {
        " (not usable: camscroll cannot read it)"
    };
    writeln!(out, "  {} {}{}", f.fourcc, f.description, tag)?;
    for s in &f.sizes {
        let rates: Vec<String> = s
            .fps
            .iter()
            .map(|r| {
                format!("{r:.4}")
                    .trim_end_matches('0')
                    .trim_end_matches('.')
                    .to_string()
            })
            .collect();
        match &s.range {
            Some(range) => writeln!(out, "    {range}")?,
            None if rates.is_empty() => writeln!(out, "    {}x{}", s.width, s.height)?,
            None => writeln!(
                out,
                "    {}x{} @ {} fps",
                s.width,
                s.height,
                rates.join(", ")
            )?,
        }
    }
    Ok(())
}

/// The first of source.formats the device offers, and its offered size nearest the request.
fn print_pick(
    out: &mut impl Write,
    r: &v4l2::DeviceReport,
    want: &DeviceSpec,
) -> std::io::Result<()> {
    let pick = want.formats.iter().find_map(|pf| {
        let code = v4l2::fourcc_of(*pf)?;
        let code = String::from_utf8_lossy(&code).into_owned();
        r.formats.iter().find(|f| f.fourcc == code)
    });
    let Some(f) = pick else {
        return writeln!(
            out,
            "  camscroll cannot use this device: it offers none of source.formats"
        );
    };
    let area = |w: u32, h: u32| i64::from(w) * i64::from(h);
    let nearest = f
        .sizes
        .iter()
        .filter(|s| s.range.is_none())
        .min_by_key(|s| (area(s.width, s.height) - area(want.width, want.height)).abs());
    let size = nearest.map_or_else(
        || format!("{}x{}", want.width, want.height),
        |s| format!("{}x{}", s.width, s.height),
    );
    writeln!(
        out,
        "  camscroll picks {} (the first of source.formats offered) and asks for {}x{} at {} fps: the driver grants the nearest, {}",
        f.fourcc, want.width, want.height, want.fps, size
    )
}
