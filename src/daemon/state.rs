//! The daemon's state: the live settings, the pipeline, the clients' hub and the virtual
//! wheel. It publishes the pipeline's messages, answers the commands clients pass on, applies
//! new settings (`set`, SIGHUP) and takes status snapshots. It does no I/O of its own and
//! waits for nothing.

use super::demand::{Demand, Timers};
use crate::config::{self, Settings};
use crate::frame::SourceInfo;
use crate::output::uinput::Uinput;
use crate::pipeline::{Control, Pipeline, PipelineStats};
use crate::protocol::{self, ClientCommand, CommandName, ServerMessage, StreamKind};
use crate::server::Hub;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::Instant;

/// What answers commands and publishes messages while the daemon runs.
pub(super) struct State {
    pub(super) settings: Settings,
    /// `None` once the pipeline has ended (and been joined).
    pub(super) pipeline: Option<Pipeline>,
    pub(super) hub: Arc<Hub>,
    pub(super) stats: Arc<PipelineStats>,
    pub(super) info: SourceInfo,
    pub(super) started: Instant,
    /// The virtual wheel (`--uinput`), fed every scroll delta the clients get.
    pub(super) uinput: Option<Uinput>,
    /// When the source is wanted (the on-demand camera) and when the daemon may exit.
    pub(super) demand: Demand,
    /// What the daemon last asked of the worker: the source open (Wake) or closed (Idle).
    pub(super) source_wanted: bool,
}

impl State {
    /// Routes a pipeline message to the clients (and a scroll delta to the virtual wheel);
    /// an error is logged and goes to status subscribers. Never waits.
    pub(super) fn publish(&self, m: &ServerMessage) {
        match m {
            ServerMessage::Error(e) => {
                tracing::error!(code = %e.code, "{}", e.message);
                self.hub.publish_as(StreamKind::Status, m);
            }
            _ => {
                match (m, &self.uinput) {
                    (ServerMessage::Scroll(d), Some(u)) => u.push(d.dx, d.dy),
                    // Dropped by the wheel unless `output.uinput.zoom` made it with Ctrl.
                    (ServerMessage::Zoom(z), Some(u)) => u.push_zoom(z.factor),
                    _ => {}
                }
                if let ServerMessage::Motion(motion) = m {
                    self.stats.note_publish(motion.seq);
                }
                self.hub.publish(m);
            }
        }
    }

    /// The reply to a command a client passed on.
    pub(super) fn answer(&mut self, command: ClientCommand) -> ServerMessage {
        match command {
            ClientCommand::Status => self.snapshot(),
            ClientCommand::Pause => self.pause(true),
            ClientCommand::Resume => self.pause(false),
            ClientCommand::Toggle => self.pause(!self.demand.paused()),
            ClientCommand::Recenter => self.control(Control::Recenter, CommandName::Recenter),
            ClientCommand::Get => self.settings_message(None, None),
            ClientCommand::Set { settings: changes } => {
                let changes: Vec<(String, serde_json::Value)> = changes.into_iter().collect();
                self.set(&changes)
            }
            // Answered by the server itself.
            ClientCommand::Subscribe { .. } | ClientCommand::Unsubscribe | ClientCommand::Poll => {
                ServerMessage::error(
                    protocol::ErrorCode::Internal,
                    "the server answers this command itself",
                )
            }
        }
    }

    /// `pause` (true) or `resume`: the worker stops or starts tracking, and the source closes
    /// or opens as the on-demand rule says.
    fn pause(&mut self, paused: bool) -> ServerMessage {
        let (control, cmd) = if paused {
            (Control::Pause, CommandName::Pause)
        } else {
            (Control::Resume, CommandName::Resume)
        };
        if self.pipeline.is_none() {
            return self.control(control, cmd);
        }
        // The worker hears of the source (Wake, Idle) while it is paused, so that a resume
        // starts its track at once and a pause announces `paused`, not `idle`.
        if paused {
            let reply = self.control(control, cmd);
            self.demand.set_paused(true, Instant::now());
            self.follow_demand(Instant::now());
            reply
        } else {
            self.demand.set_paused(false, Instant::now());
            self.follow_demand(Instant::now());
            self.control(control, cmd)
        }
    }

    /// Opens or closes the source as the on-demand rule wants it at `now`, telling the worker
    /// (which announces `idle`, or starts a new track).
    pub(super) fn follow_demand(&mut self, now: Instant) {
        let want = self.demand.wants_source(now);
        if want == self.source_wanted {
            return;
        }
        if let Some(p) = &self.pipeline {
            tracing::info!(
                consumers = self.demand.consumers(),
                paused = self.demand.paused(),
                "{} the source",
                if want { "opening" } else { "closing" }
            );
            // The worker opens or closes the source itself, in the order of its controls: it
            // announces `idle` before the device closes, so no motion follows it.
            p.control(if want { Control::Wake } else { Control::Idle });
            self.source_wanted = want;
        }
    }

    /// Passes `c` to the worker, if the pipeline still runs.
    fn control(&self, c: Control, cmd: CommandName) -> ServerMessage {
        match &self.pipeline {
            Some(p) => {
                p.control(c);
                protocol::Ack::of(cmd)
            }
            None => ServerMessage::error(
                protocol::ErrorCode::InvalidRequest,
                format!("'{cmd}': the source has ended; nothing to control"),
            ),
        }
    }

    /// The `settings` message, with `source.width` and `source.height` the size the camera
    /// runs at when none was configured (the mode was chosen by cost: the keys' values are then
    /// only a fallback, never asked for, and `get source.width` would mislead).
    fn settings_message(
        &self,
        changed: Option<Vec<String>>,
        reason: Option<&str>,
    ) -> ServerMessage {
        let mut msg = self.settings.message(changed, reason);
        let chosen = matches!(&self.settings.source, crate::source::SourceSpec::Device(d) if !d.size_configured);
        if let (true, ServerMessage::Settings(m)) = (chosen, &mut msg)
            && let Some(source) = m.settings.get_mut("source").and_then(|v| v.as_object_mut())
        {
            source.insert("width".into(), self.info.width.into());
            source.insert("height".into(), self.info.height.into());
        }
        msg
    }

    /// `set`: the changes pass the file's validation, take effect, and status subscribers
    /// hear of them.
    fn set(&mut self, changes: &[(String, serde_json::Value)]) -> ServerMessage {
        match config::with_changes(&self.settings, changes) {
            Ok(new) => {
                let changed = self.settings.changed_keys(&new);
                tracing::info!(keys = ?changed, "settings changed by a client");
                self.apply(new);
                let msg = self.settings_message(Some(changed), Some("set"));
                self.hub.publish_as(StreamKind::Status, &msg);
                msg
            }
            Err(e) => ServerMessage::error(protocol::ErrorCode::InvalidSetting, e.to_string()),
        }
    }

    /// SIGHUP: the config file read again (`config::reload`, run off the daemon's loop) into
    /// effect. An invalid or refused file is rejected (the reason logged and sent to status
    /// subscribers) and the running settings stay.
    pub(super) fn reload(&mut self, read: Result<config::Reloaded, config::ConfigError>) {
        match read {
            Ok(config::Reloaded {
                settings: new,
                ignored,
            }) => {
                // What only a restart can change keeps its running value.
                if !ignored.is_empty() {
                    tracing::warn!(keys = ?ignored, "SIGHUP: these settings take effect on restart only");
                }
                let changed = self.settings.changed_keys(&new);
                tracing::info!(keys = ?changed, "SIGHUP: configuration reloaded");
                self.apply(new);
                self.hub.publish_as(
                    StreamKind::Status,
                    &self.settings_message(Some(changed), Some("reload")),
                );
            }
            Err(e) => {
                tracing::error!("SIGHUP: configuration rejected, the running one stays: {e}");
                self.hub.publish_as(
                    StreamKind::Status,
                    &ServerMessage::error(
                        protocol::ErrorCode::ConfigError,
                        format!("reload rejected, the running configuration stays: {e}"),
                    ),
                );
            }
        }
    }

    /// Puts `new` into effect: the worker's tracker and scroll settings, the server's limits.
    fn apply(&mut self, new: Settings) {
        if let Some(p) = &self.pipeline
            && (new.tracker != self.settings.tracker
                || new.scroll != self.settings.scroll
                || new.zoom != self.settings.zoom)
        {
            p.control(Control::Settings {
                tracker: Box::new(new.tracker.clone()),
                scroll: Box::new(new.scroll),
                zoom: Box::new(new.zoom.clone()),
            });
        }
        self.hub.set_rules(new.limits, new.access.clone());
        self.demand.set_timers(timers(&new));
        self.settings = new;
        self.follow_demand(Instant::now());
    }

    /// The `status` reply: the live state and figures.
    pub(super) fn snapshot(&self) -> ServerMessage {
        let stats = &self.stats;
        let (state, seq, t, fps) = stats.live();
        let gate = stats.gate.state();
        ServerMessage::Status(protocol::Status {
            state,
            seq,
            t,
            reason: None,
            snapshot: Some(Box::new(protocol::Snapshot {
                source: self.info.clone(),
                fps,
                frames: stats.frames.load(Ordering::Relaxed),
                dropped: stats.dropped(),
                driver_dropped: stats.driver_dropped(),
                clients: self.hub.clients(),
                lost_frames: stats.lost_frames.load(Ordering::Relaxed),
                scrolls: stats.scrolls.load(Ordering::Relaxed),
                uptime: self.started.elapsed().as_secs_f64(),
                source_open: gate.open,
                source_since: gate.since.elapsed().as_secs_f64(),
                consumers: self.demand.consumers(),
                config: (self.settings.origin.file.as_ref()).map(|p| p.display().to_string()),
                settings: self.settings.status_view(),
                readout: stats.readout(),
            })),
        })
    }
}

/// The on-demand timers of `settings`.
pub(super) fn timers(settings: &Settings) -> Timers {
    Timers {
        idle_close: settings.idle.close,
        idle_exit: settings.idle.exit,
    }
}
