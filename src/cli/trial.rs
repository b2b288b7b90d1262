//! `camscroll trial`: the usability test, interactive ([`crate::trial::ui`]) or simulated
//! ([`crate::trial::simulate`]); the results as a table or JSON, and `--output` files.

use super::{CliError, TrialArgs};
use crate::synth::GrayImage;
use crate::trial::sessions::{self, SessionSpec};
use crate::trial::{self, PanelOptions, PanelRun, TrialError, TrialResult};
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

/// The photograph a simulated camera looks at by default, built into the binary (so that an
/// installed camscroll needs no source tree): fixtures/photos/coffee.pgm.
const DEFAULT_PHOTO: &[u8] = include_bytes!("../../fixtures/photos/coffee.pgm");

/// The photograph of `--photo`, or the built-in one.
fn photo(args: &TrialArgs) -> Result<GrayImage, TrialError> {
    match &args.photo {
        Some(path) => GrayImage::load_pgm(path).map_err(|source| TrialError::Photo {
            path: path.clone(),
            source,
        }),
        None => GrayImage::parse_pgm(DEFAULT_PHOTO, "the built-in photograph").map_err(|source| {
            TrialError::Photo {
                path: "fixtures/photos/coffee.pgm".into(),
                source,
            }
        }),
    }
}

pub fn trial(args: TrialArgs) -> Result<ExitCode, CliError> {
    let (text, files) = if args.simulate {
        let run = simulated(&args)?;
        let text = if args.json { run.json() } else { run.table() };
        let files = match &args.output {
            Some(path) => Some(run.write(path)?),
            None => None,
        };
        (text, files)
    } else {
        if args.jobs.is_some() {
            return Err(CliError::Usage("--jobs is for --simulate".into()));
        }
        let result = interactive(&args)?;
        let text = if args.json {
            result.json()
        } else {
            result.table()
        };
        let files = match &args.output {
            Some(path) => Some(result.write(path)?),
            None => None,
        };
        (text, files)
    };
    finish(&text, files)
}

/// The simulated sessions `args` ask for, in order: the built-in ones named by --sessions
/// (default and paper), each --session, and a session of --config / --set.
fn sim_sessions(args: &TrialArgs) -> Result<Vec<SessionSpec>, CliError> {
    let names: Vec<String> = if args.sessions.is_empty() {
        vec!["default".into(), "paper".into()]
    } else {
        args.sessions.clone()
    };
    let mut out = Vec::new();
    for n in names {
        out.push(sessions::built_in(n.trim()).map_err(CliError::Usage)?);
    }
    for d in &args.define {
        out.push(sessions::defined(d)?);
    }
    let set = &args.settings.set;
    if let Some(path) = &args.settings.config {
        let text = crate::config::read_config(path)?;
        let origin = format!("config file {}", path.display());
        let name = path
            .file_stem()
            .map_or("config".into(), |s| s.to_string_lossy().to_string());
        let settings = sessions::settings(&text, &origin, set)?;
        out.push(SessionSpec {
            name,
            set: set.clone(),
            settings,
        });
    } else if !set.is_empty() {
        let settings = sessions::settings("", "built-in defaults", set)?;
        out.push(SessionSpec {
            name: "custom".into(),
            set: set.clone(),
            settings,
        });
    }
    Ok(out)
}

fn simulated(args: &TrialArgs) -> Result<PanelRun, CliError> {
    let specs = sim_sessions(args)?;
    let photo = photo(args)?;
    let mut opts = PanelOptions::new(args.seed.unwrap_or(1));
    opts.subjects = args.subjects as usize;
    opts.targets = args.targets as usize;
    if let Some(l) = args.time_limit {
        opts.time_limit = l;
    }
    opts.jobs = match args.jobs {
        Some(j) => j as usize,
        None => std::thread::available_parallelism().map_or(1, |n| n.get().min(4)),
    };
    let mut run = trial::run_panel(&specs, &photo, &opts)?;
    let first = run.sessions[0].settings.clone();
    run.compare(args.baseline.as_deref().unwrap_or(&first));
    Ok(run)
}

fn interactive(args: &TrialArgs) -> Result<TrialResult, CliError> {
    if !args.define.is_empty() || !args.settings.set.is_empty() || args.settings.config.is_some() {
        return Err(CliError::Usage(
            "--session, --set and --config are for --simulate; an interactive camera session uses the running daemon's settings (change them with camscroll ctl set)".into(),
        ));
    }
    let names: Vec<String> = if args.sessions.is_empty() {
        ["camera", "keyboard", "mouse", "camera"]
            .map(String::from)
            .to_vec()
    } else {
        args.sessions.clone()
    };
    let inputs = names
        .iter()
        .map(|n| trial::ui::Input::parse(n.trim()))
        .collect::<Result<Vec<_>, _>>()
        .map_err(CliError::Usage)?;
    let seed = args.seed.unwrap_or_else(|| {
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(1, |d| d.as_secs())
    });
    let socket = if inputs.contains(&trial::ui::Input::Camera) {
        Some(super::client::client_socket(args.socket.clone())?)
    } else {
        None
    };
    let opts = trial::ui::Options {
        seed,
        targets: args.targets as usize,
        inputs,
        socket,
        time_limit: args.time_limit.unwrap_or(60.0),
        cell: (args.col_px, args.row_px),
    };
    let mut result = trial::ui::run(&opts)?;
    result.compare(args.baseline.as_deref().unwrap_or("keyboard"));
    Ok(result)
}

fn finish(text: &str, files: Option<(PathBuf, PathBuf)>) -> Result<ExitCode, CliError> {
    std::io::stdout()
        .lock()
        .write_all(text.as_bytes())
        .map_err(CliError::Output)?;
    if let Some((json, csv)) = files {
        eprintln!(
            "results written to {} and {}",
            json.display(),
            csv.display()
        );
    }
    Ok(ExitCode::SUCCESS)
}
