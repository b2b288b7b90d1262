//! A private tmux server for one test (the terminal UIs, `view` and `trial`, are driven in it).

use super::WAIT;
use std::process::Command;
use std::time::{Duration, Instant};

/// A private tmux server (`-L socket`) whose pane `target` a test reads; killed on drop.
pub struct Tmux {
    socket: String,
    target: &'static str,
}

impl Tmux {
    pub fn new(socket: String, target: &'static str) -> Tmux {
        Tmux { socket, target }
    }

    pub fn cmd(&self, args: &[&str]) -> std::process::Output {
        Command::new("tmux")
            .args(["-L", &self.socket])
            .args(args)
            .output()
            .expect("tmux (apt-get install tmux)")
    }

    pub fn pane(&self) -> String {
        String::from_utf8(self.cmd(&["capture-pane", "-p", "-t", self.target]).stdout).unwrap()
    }

    /// The pane once it shows `what` (within [`WAIT`], else the test fails with the pane).
    pub fn wait_for(&self, what: &str) -> String {
        let deadline = Instant::now() + WAIT;
        loop {
            let pane = self.pane();
            if pane.contains(what) {
                return pane;
            }
            assert!(
                Instant::now() < deadline,
                "no {what:?} in the pane:\n{pane}"
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }
}

impl Drop for Tmux {
    fn drop(&mut self) {
        let _ = self.cmd(&["kill-server"]);
    }
}
