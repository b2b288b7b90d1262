//! From a parsed [`ConfigFile`] and the command line's [`Overrides`] to [`Settings`]: each
//! section checks its own keys (with a [`Section`](crate::settings::Section)), then the source is chosen and the
//! settings are assembled.

use super::{
    Access, ConfigError, ConfigFile, Idle, Limits, Origin, Overrides, ReplayMode, Settings,
};
use crate::descriptors;
use crate::frame::PixelFormat;
use crate::output::uinput::UinputParams;
use crate::settings::{KeyError, Section};
use crate::source::{DeviceSpec, RawParams, SourceSpec};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// A key's error, as the configuration error of the text `origin` names.
impl KeyError {
    /// The configuration error, with `origin` naming where the value came from.
    pub fn at(self, origin: &str) -> ConfigError {
        ConfigError::Key {
            origin: origin.to_string(),
            key: self.key,
            message: self.message,
        }
    }
}

/// Checks every section, chooses the source and assembles the settings; `origin` names the
/// text in errors.
pub(super) fn validate(
    file: ConfigFile,
    origin: &str,
    o: &Overrides,
) -> Result<Settings, ConfigError> {
    let at = |e: KeyError| e.at(origin);
    file.tracker.validate().map_err(at)?;
    file.scroll.validate().map_err(at)?;
    file.source.validate().map_err(at)?;
    let source = source_spec(&file, o).map_err(|e| match e {
        SourceError::Key(e) => e.at(origin),
        SourceError::Usage(message) => ConfigError::Usage(message),
    })?;
    file.server.validate().map_err(at)?;
    file.output.validate().map_err(at)?;
    file.zoom.validate().map_err(at)?;
    Ok(assemble(file, source, o))
}

/// Why no source could be chosen.
enum SourceError {
    Key(KeyError),
    Usage(String),
}

impl From<KeyError> for SourceError {
    fn from(e: KeyError) -> Self {
        SourceError::Key(e)
    }
}

/// The camera, or the file to replay (`--replay`, `replay.file`).
fn source_spec(file: &ConfigFile, o: &Overrides) -> Result<SourceSpec, SourceError> {
    let (src, r) = (&file.source, &file.replay);
    let Some(path) = o.replay.clone().or_else(|| r.file.clone()) else {
        return Ok(SourceSpec::Device(DeviceSpec {
            path: o
                .device
                .clone()
                .or_else(|| src.device.clone())
                .unwrap_or_else(|| PathBuf::from("/dev/video0")),
            width: src.width,
            height: src.height,
            // Set from the table by `from_table`, which sees which keys were given.
            size_configured: false,
            fps: src.fps,
            formats: src.formats.clone(),
            formats_configured: false,
            track_width: file.tracker.max_width,
            buffers: src.buffers,
            timeout: Duration::from_millis(src.timeout_ms),
        }));
    };
    if o.device.is_some() && o.replay.is_some() {
        return Err(SourceError::Usage(
            "--device and --replay exclude each other".into(),
        ));
    }
    let size = o.size.clone().or_else(|| r.size.clone());
    let pixel_format = o.pixel_format.or(r.pixel_format);
    let fps = o.fps.or(r.fps);
    let is_raw = size.is_some()
        || pixel_format.is_some()
        || path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("yuv"));
    let raw = if is_raw {
        Some(raw_params(&path, size, pixel_format, fps)?)
    } else if fps.is_some() {
        return Err(SourceError::Usage(format!(
            "{}: --fps is for raw .yuv files; a .y4m file carries its own rate",
            path.display()
        )));
    } else {
        None
    };
    Ok(SourceSpec::File { path, raw })
}

/// The frame size, format and rate of a raw .yuv file, which it does not carry itself.
fn raw_params(
    path: &Path,
    size: Option<String>,
    pixel_format: Option<PixelFormat>,
    fps: Option<f64>,
) -> Result<RawParams, SourceError> {
    let s = Section("replay");
    let size = size.ok_or_else(|| {
        SourceError::Usage(format!(
            "{}: a raw .yuv file needs --size WxH (and --pixel-format, --fps)",
            path.display()
        ))
    })?;
    let (width, height) =
        super::parse_size(&size).ok_or_else(|| s.error("size", format!("'{size}' is not WxH")))?;
    let fps = fps.unwrap_or(30.0);
    s.range("fps", fps, 0.1, 1000.0)?;
    let pixel_format = pixel_format.unwrap_or(PixelFormat::Gray);
    if !pixel_format.is_raw() {
        return Err(s
            .error(
                "pixel_format",
                format!(
                    "{pixel_format} frames have no fixed size; a raw .yuv file cannot hold them"
                ),
            )
            .into());
    }
    Ok(RawParams {
        width,
        height,
        pixel_format,
        fps,
    })
}

/// The settings from checked sections: the command line's overrides win over the file.
fn assemble(file: ConfigFile, source: SourceSpec, o: &Overrides) -> Settings {
    let (sv, u, r) = (&file.server, &file.output.uinput, &file.replay);
    let uinput = (o.uinput || u.enabled).then(|| UinputParams {
        pixels_per_notch: u.pixels_per_notch,
        name: u.name.clone(),
        zoom: u.zoom,
    });
    let mut settings = Settings {
        source,
        replay: ReplayMode {
            realtime: o.realtime || r.realtime,
            looped: o.looped || r.looped,
        },
        tracker: file.tracker.clone(),
        scroll: file.scroll,
        zoom: file.zoom.clone(),
        socket: o
            .socket
            .clone()
            .or_else(|| sv.socket.clone())
            .or_else(default_socket),
        limits: Limits {
            max_line: sv.max_line,
            client_queue: sv.client_queue,
            max_clients: sv.clients(),
            max_clients_per_uid: sv.max_clients_per_uid,
            reserved_slots: descriptors::reserved_slots(sv.clients()),
            idle_timeout: Duration::from_secs_f64(sv.idle_timeout_s),
            io_uring: sv.io_uring,
        },
        idle: Idle {
            close: Duration::from_secs_f64(file.source.idle_close_s),
            exit: Duration::from_secs_f64(sv.idle_exit_s),
        },
        access: Access {
            socket_group: sv.socket_group.clone(),
            allow_uids: sv.allow_uids.clone(),
            allow_gids: sv.allow_gids.clone(),
            control_uids: sv.control_uids.clone(),
            control_gids: sv.control_gids.clone(),
        },
        start_paused: file.scroll.start_paused,
        uinput,
        origin: Origin::default(),
        listen_fd: None,
        effective: file,
    };
    settings.effective.output.uinput.enabled = settings.uinput.is_some();
    settings
}

fn default_socket() -> Option<PathBuf> {
    match std::env::var_os("XDG_RUNTIME_DIR") {
        Some(dir) if !dir.is_empty() => Some(PathBuf::from(dir).join("camscroll.sock")),
        // SAFETY: geteuid has no preconditions and cannot fail.
        _ if unsafe { libc::geteuid() } == 0 => Some(PathBuf::from("/run/camscroll.sock")),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn range_names_the_full_key_and_the_bounds() {
        let s = Section("scroll.smoothing");
        assert_eq!(s.range("beta", 0.5, 0.0, 1000.0), Ok(()));
        assert_eq!(s.range("beta", 0.0, 0.0, 1000.0), Ok(()));
        assert_eq!(s.range("beta", 1000.0, 0.0, 1000.0), Ok(()));
        let e = s.range("beta", -1.0, 0.0, 1000.0).unwrap_err();
        assert_eq!(e.key, "scroll.smoothing.beta");
        assert_eq!(e.message, "-1 is out of range (expected 0 to 1000)");
        assert_eq!(
            e.at("test.toml").to_string(),
            "test.toml: scroll.smoothing.beta: -1 is out of range (expected 0 to 1000)"
        );
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert!(s.range("beta", bad, f64::MIN, f64::MAX).is_err(), "{bad}");
        }
        let e = Section("tracker").range("epsilon", 0.0, 1e-9, 10.0);
        assert_eq!(
            e.unwrap_err().message,
            "0 is out of range (expected 0.000000001 to 10)"
        );
    }

    #[test]
    fn an_f32_is_checked_and_told_as_written() {
        let s = Section("tracker");
        // 0.001f32 widens to 0.0010000000474974513, -0.1f32 to -0.10000000149011612.
        assert_eq!(s.range_f32("fb_threshold", 1e-3, 1e-3, 100.0), Ok(()));
        let e = s.range_f32("fb_threshold", -0.1, 1e-3, 100.0).unwrap_err();
        assert_eq!(
            e.to_string(),
            "tracker.fb_threshold: -0.1 is out of range (expected 0.001 to 100)"
        );
        assert_eq!(s.key("features"), "tracker.features");
    }
}
