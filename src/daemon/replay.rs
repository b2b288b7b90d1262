//! Running the pipeline without a socket: `camscroll replay` (messages to a writer) and
//! `camscroll record` (the frames tracked to a `.y4m` as well).

use super::{DaemonError, RunSummary, hello};
use crate::config::Settings;
use crate::pipeline::{Pipeline, PipelineStats};
use crate::protocol::ServerMessage;
use crate::source;
use std::io::Write;
use std::sync::Arc;
use std::time::Instant;
use tokio_util::sync::CancellationToken;

/// Replays the configured file through the pipeline, writing every message as a JSON line to
/// `out` (hello first). Blocking; stops early when `cancel` fires or `out` is closed.
pub fn replay(
    settings: &Settings,
    out: &mut dyn Write,
    cancel: CancellationToken,
) -> Result<RunSummary, DaemonError> {
    let source = source::open_cancellable(&settings.source, &cancel)?;
    to_writer(source, settings, out, cancel, None)
}

/// How much `record` records.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RecordLimit {
    Frames(u64),
    /// Until `cancel` fires (the caller times it).
    Unlimited,
}

/// Runs the pipeline on the configured source (a camera, or a file) and records every frame
/// it processes into `output` (mono `.y4m`), writing the messages to `out` as `replay` does.
/// Replaying `output` gives the same motion, frame for frame.
pub fn record(
    settings: &Settings,
    output: &std::path::Path,
    (replace, mode): (bool, Option<u32>),
    limit: RecordLimit,
    out: &mut dyn Write,
    cancel: CancellationToken,
) -> Result<(RunSummary, u64), DaemonError> {
    let source = source::open_cancellable(&settings.source, &cancel)?;
    let info = source.info();
    let frames = match limit {
        RecordLimit::Frames(n) => Some(n),
        RecordLimit::Unlimited => None,
    };
    let recorder = crate::record::Recorder::create(
        output,
        (info.width, info.height, info.fps),
        frames,
        crate::record::options(replace, mode),
    )
    .map_err(|e| DaemonError::Pipeline(e.into()))?;
    let summary = to_writer(source, settings, out, cancel, Some(recorder))?;
    Ok((summary.clone(), summary.frames))
}

fn to_writer(
    source: Box<dyn crate::source::FrameSource>,
    settings: &Settings,
    out: &mut dyn Write,
    cancel: CancellationToken,
    recorder: Option<crate::record::Recorder>,
) -> Result<RunSummary, DaemonError> {
    let started = Instant::now();
    let line = hello(source.info()).to_line();
    let (pipeline, mut rx) = Pipeline::start_recording(source, settings, cancel, recorder)?;
    let mut write = |line: &str| -> Result<bool, DaemonError> {
        match out.write_all(line.as_bytes()) {
            Ok(()) => Ok(true),
            Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(false),
            Err(e) => Err(DaemonError::Output(e)),
        }
    };
    let mut open = write(&line)?;
    while open {
        match rx.blocking_recv() {
            // The pipeline's own error is returned by join() below.
            Some(ServerMessage::Error(_)) => {}
            Some(msg) => open = write(&msg.to_line())?,
            None => break,
        }
    }
    drop(rx);
    if let Err(e) = out.flush()
        && e.kind() != std::io::ErrorKind::BrokenPipe
    {
        return Err(DaemonError::Output(e));
    }
    let stats: Arc<PipelineStats> = pipeline.stats().clone();
    if !open {
        pipeline.stop();
    }
    pipeline.join()?;
    Ok(RunSummary::from_stats(&stats, started))
}
