//! The daemon under test: in process (built on `camscroll::daemon::Daemon::start`, so that the
//! socket is bound when `start` returns), or the binary as a child process.

use super::{WAIT, bin};
use camscroll::config::Settings;
use camscroll::daemon::{Daemon, DaemonError, RunSummary};
use camscroll::pipeline::PipelineStats;
use camscroll::server::Hub;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::Arc;
use std::time::{Duration, Instant};
use tokio::task::JoinHandle;
use tokio_util::sync::CancellationToken;

/// A daemon serving in process, on the caller's runtime.
pub struct TestDaemon {
    shutdown: CancellationToken,
    socket: PathBuf,
    hub: Arc<Hub>,
    stats: Arc<PipelineStats>,
    serving: JoinHandle<Result<RunSummary, DaemonError>>,
}

impl TestDaemon {
    /// Starts the daemon: when this returns, its socket accepts connections.
    pub async fn start(settings: Settings) -> TestDaemon {
        let shutdown = CancellationToken::new();
        let daemon = Daemon::start(settings, shutdown.clone())
            .await
            .expect("the daemon starts");
        TestDaemon {
            shutdown,
            socket: daemon.socket_path().to_path_buf(),
            hub: daemon.hub().clone(),
            stats: daemon.stats().clone(),
            serving: tokio::spawn(daemon.serve()),
        }
    }

    /// The fixture `file` served on `socket`, endless at its rate, with `sets`.
    pub async fn live(socket: &Path, file: &str, sets: &[&str]) -> TestDaemon {
        TestDaemon::start(super::TestSettings::live_on(socket, file, sets)).await
    }

    /// The socket it serves.
    pub fn socket(&self) -> &Path {
        &self.socket
    }

    /// The clients' side: connected clients, queued lines.
    pub fn hub(&self) -> &Arc<Hub> {
        &self.hub
    }

    /// The pipeline's live figures.
    pub fn stats(&self) -> &Arc<PipelineStats> {
        &self.stats
    }

    /// Whether it has ended by itself.
    pub fn finished(&self) -> bool {
        self.serving.is_finished()
    }

    /// Waits for it to end by itself (at most `limit`, a hang bound); its clean end.
    pub async fn wait(self, limit: Duration) -> RunSummary {
        tokio::time::timeout(limit, self.serving)
            .await
            .expect("the daemon ends by itself")
            .expect("the daemon did not panic")
            .expect("the daemon ends cleanly")
    }

    /// Shuts it down (as SIGTERM would) and waits for a clean end.
    pub async fn stop(self) -> RunSummary {
        self.shutdown.cancel();
        self.serving
            .await
            .expect("the daemon did not panic")
            .expect("the daemon ends cleanly")
    }
}

/// Waits until `path` accepts connections.
pub fn wait_for(path: &Path) {
    let deadline = Instant::now() + WAIT;
    while std::os::unix::net::UnixStream::connect(path).is_err() {
        assert!(Instant::now() < deadline, "{} never served", path.display());
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// A child process (the binary, or a tool around it), killed on drop unless taken out.
pub struct Process(Option<Child>);

impl Process {
    /// Spawns `cmd`.
    pub fn spawn(cmd: &mut Command) -> Process {
        Process(Some(cmd.spawn().unwrap_or_else(|e| panic!("{cmd:?}: {e}"))))
    }

    /// `camscroll run ARGS --socket SOCKET` with `envs`, its stderr kept.
    pub fn daemon(args: &[&str], socket: &Path, envs: &[(&str, &str)]) -> Process {
        let mut cmd = Command::new(bin());
        cmd.env_remove("RUST_LOG")
            .arg("run")
            .args(args)
            .arg("--socket")
            .arg(socket)
            .stderr(Stdio::piped());
        for (k, v) in envs {
            cmd.env(k, v);
        }
        Process::spawn(&mut cmd)
    }

    pub fn child(&mut self) -> &mut Child {
        self.0.as_mut().expect("not taken")
    }

    /// The child, no longer killed on drop.
    pub fn take(&mut self) -> Child {
        self.0.take().expect("not taken")
    }

    pub fn signal(&mut self, sig: i32) {
        // SAFETY: kill has no memory preconditions; the pid is our live child.
        unsafe { libc::kill(self.child().id() as i32, sig) };
    }

    /// Its exit status, waiting at most `within` (a hang bound).
    pub fn wait_exit(&mut self, within: Duration) -> ExitStatus {
        let deadline = Instant::now() + within;
        loop {
            if let Some(s) = self.child().try_wait().unwrap() {
                return s;
            }
            assert!(Instant::now() < deadline, "the process did not exit");
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// What it wrote to its piped stderr (read to the end).
    pub fn stderr(&mut self) -> String {
        let mut s = String::new();
        if let Some(mut e) = self.child().stderr.take() {
            let _ = e.read_to_string(&mut s);
        }
        s
    }
}

impl Drop for Process {
    fn drop(&mut self) {
        if let Some(c) = self.0.as_mut() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}
