//! `camscroll trial`: the paper's usability test (section 4.2) as a tool. Targets appear one
//! at a time at random positions on a page larger than the window; the window is moved (by
//! the camera, the arrow keys, the mouse, or a simulated hand driving a virtual camera
//! through the real pipeline) until the target lies inside the window's centre zone. Per
//! session: t_hit (the time to hit every target), t_prox/t_hit (the share of it spent inside
//! the targets' proximity zones before hitting them: the inaccuracy index), misses, the
//! variation against a baseline session (the keyboard, as in the paper's Tables 1 and 2),
//! and a Fitts' law fit with its throughput.
//!
//! - `task`: the page, the zones, the target sequence of a seed (pure);
//! - `score`: cursor samples to per-target times, the indexes, the Fitts fit (pure);
//! - `hand`: the simulated user, a motor-control model (pure);
//! - `simulate`: the hand, a virtual camera over a photograph, frames through the real
//!   flow worker (tracker, gesture stages, scroll), the window moved by its scroll;
//! - `sessions`: the named settings a simulated run compares (`default`, `paper`...);
//! - `report`: results as JSON, CSV and a table;
//! - `ui`: the interactive terminal trial (the only crossterm user besides `view`).

pub mod hand;
pub mod report;
pub mod score;
pub mod sessions;
pub mod simulate;
pub mod task;
pub(crate) mod ui;

pub use hand::HandParams;
pub use report::{SessionResult, TrialResult};
pub use score::{Event, Fitts, Scorer, Summary, TargetRecord, Variation};
pub use simulate::{SimOptions, simulate};
pub use task::{Geometry, Point, fitts_sequence, sequence};

use crate::config::ConfigError;
use crate::protocol::ClientError;
use crate::tracker::TrackerError;
use std::path::PathBuf;

/// Why a trial cannot run.
#[derive(Debug, thiserror::Error)]
pub enum TrialError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error("{0}")]
    Usage(String),
    #[error("cannot read the photograph {path}: {source} (choose one with --photo)")]
    Photo {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("motion tracking failed: {0}")]
    Tracker(#[from] TrackerError),
    #[error(transparent)]
    Write(#[from] crate::safe_write::WriteError),
    #[error("cannot connect to the daemon at {path}: {source} (is camscroll run going?)")]
    Connect {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error(transparent)]
    Daemon(ClientError),
    #[error("the terminal: {0}")]
    Terminal(#[source] std::io::Error),
}

impl TrialError {
    /// 2 for bad input (settings, options, the photograph), 1 otherwise.
    pub fn exit_code(&self) -> u8 {
        match self {
            TrialError::Config(_) | TrialError::Usage(_) | TrialError::Photo { .. } => 2,
            TrialError::Write(e) => e.exit_code(),
            _ => 1,
        }
    }
}
