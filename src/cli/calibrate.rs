//! `camscroll calibrate`: measure, print the proposal, and with --write put it in the config.

use super::signals::blocking_until_signal;
use super::{CalibrateArgs, CliError};
use crate::calibrate::{self, Calibration, Options};
use crate::config;
use crate::safe_write;
use std::io::Write;
use std::path::Path;
use std::process::ExitCode;

/// `camscroll calibrate`: the still phase, then the sweep; progress on stderr, the proposal
/// on stdout (a `[scroll]` section), and into the `--config` file with `--write`.
pub fn calibrate(args: CalibrateArgs) -> Result<ExitCode, CliError> {
    let o = args.settings.source_overrides(&args.source, &args.file);
    let config_path = args.settings.config.clone();
    let settings = config::load_found(config_path.as_deref(), &o)?;
    let opts = Options {
        still: args.still,
        distance: args.distance,
        timeout: args.timeout,
    };
    let c = blocking_until_signal(move |cancel| {
        Ok(calibrate::measure(&settings, &opts, cancel, &mut |s| {
            eprintln!("calibrate: {s}")
        })?)
    })?;
    print_proposal(&c, args.distance).map_err(CliError::Output)?;
    if args.write
        && let Some(path) = config_path
    {
        write_proposal(&path, &c)?;
        eprintln!(
            "calibrate: wrote scroll.threshold_x, threshold_y, scale_x and scale_y to {} (a running daemon takes them on SIGHUP)",
            path.display()
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// What was measured (as comments) and the proposed `[scroll]` settings, on stdout.
fn print_proposal(c: &Calibration, distance: f64) -> std::io::Result<()> {
    let (nx, ny) = c.noise;
    let axis = if c.sweep.vertical { "y" } else { "x" };
    let mut out = std::io::stdout().lock();
    writeln!(
        out,
        "# noise at rest over {} frames, px/frame: x mean {:.4} p99 {:.4} max {:.4}; y mean {:.4} p99 {:.4} max {:.4}",
        c.still_frames, nx.mean, nx.p99, nx.max, ny.mean, ny.p99, ny.max
    )?;
    writeln!(
        out,
        "# sweep: {} frames ({:.2} s), camera moved ({:.1}, {:.1}) px, mostly along {axis}: {:.1} px at scale 1 -> scale {} for {} px",
        c.sweep.frames,
        c.sweep.seconds,
        c.sweep.camera.x,
        c.sweep.camera.y,
        c.sweep.scrolled,
        c.scale,
        distance
    )?;
    writeln!(
        out,
        "[scroll]\nthreshold_x = {}\nthreshold_y = {}\nscale_x = {}\nscale_y = {}",
        c.threshold.0, c.threshold.1, c.scale, c.scale
    )
}

/// Writes the proposal into the config file at `path`, keeping its comments, through the safe
/// writer: a temporary file beside it renamed over it (a failure leaves the old file whole),
/// its owner and mode kept, a link or a directory another user can write refused.
fn write_proposal(path: &Path, c: &Calibration) -> Result<(), CliError> {
    let values = [
        ("scroll.threshold_x", c.threshold.0),
        ("scroll.threshold_y", c.threshold.1),
        ("scroll.scale_x", c.scale),
        ("scroll.scale_y", c.scale),
    ];
    let text = config::read_config(path)?;
    let origin = format!("config file {}", path.display());
    let new = config::edit_text(&text, &origin, &values)?;
    Ok(safe_write::write(
        path,
        new.as_bytes(),
        safe_write::Options::rewrite(0o644),
    )?)
}
