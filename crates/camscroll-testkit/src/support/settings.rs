//! One builder for the settings tests and benchmarks run with: the built-in defaults (no
//! config file) and what the command line would override.

use camscroll::config::{self, Overrides, Settings};
use std::path::Path;

#[derive(Debug, Clone, Default)]
pub struct TestSettings(Overrides);

impl TestSettings {
    /// Replaying `file` as fast as possible, every frame processed.
    pub fn replay(file: impl AsRef<Path>) -> TestSettings {
        TestSettings(Overrides {
            replay: Some(file.as_ref().to_path_buf()),
            ..Overrides::default()
        })
    }

    /// Replaying the bundled fixture `name`.
    pub fn fixture(name: &str) -> TestSettings {
        TestSettings::replay(super::fixture(name))
    }

    /// The fixture `file` served on `socket`, endless at its rate, with `sets`.
    pub fn live_on(socket: &Path, file: &str, sets: &[&str]) -> Settings {
        TestSettings::fixture(file)
            .socket(socket)
            .live()
            .set(sets)
            .build()
    }

    /// Serving `socket`.
    pub fn socket(mut self, socket: &Path) -> TestSettings {
        self.0.socket = Some(socket.to_path_buf());
        self
    }

    /// Paced at the file's rate.
    pub fn realtime(mut self) -> TestSettings {
        self.0.realtime = true;
        self
    }

    /// Paced at the file's rate and started over at its end: endless, as a camera.
    pub fn live(mut self) -> TestSettings {
        self.0.looped = true;
        self.realtime()
    }

    /// Paused until a client resumes it.
    pub fn paused(self) -> TestSettings {
        self.set(&["scroll.start_paused=true"])
    }

    /// `--set KEY=VALUE` overrides, applied in order.
    pub fn set<S: AsRef<str>>(mut self, sets: &[S]) -> TestSettings {
        self.0
            .set
            .extend(sets.iter().map(|s| s.as_ref().to_string()));
        self
    }

    /// Any other override (a raw file's size and format, ...).
    pub fn with(mut self, change: impl FnOnce(&mut Overrides)) -> TestSettings {
        change(&mut self.0);
        self
    }

    /// The settings; `CAMSCROLL_IT_IO_URING=off` in the environment runs every in-process
    /// daemon with `server.io_uring=off` (a test's own `set` wins), to run the tests on both
    /// send paths.
    pub fn build(&self) -> Settings {
        let mut o = self.0.clone();
        if let Ok(mode) = std::env::var("CAMSCROLL_IT_IO_URING") {
            o.set.insert(0, format!("server.io_uring={mode}"));
        }
        config::from_str("", "test", &o).unwrap()
    }
}
