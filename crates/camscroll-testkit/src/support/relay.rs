//! A relay between the daemon and clients a test does not control (the example clients, the
//! viewer): every byte passes through unchanged, and the relay counts the subscriptions the
//! daemon acknowledged. A test can then resume a paused daemon once they are all subscribed,
//! instead of guessing how long subscribing takes.

use super::WAIT;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use tokio::io::{AsyncBufReadExt, AsyncWriteExt, BufReader};
use tokio::net::{UnixListener, UnixStream};
use tokio::sync::watch;
use tokio::task::JoinHandle;

pub struct Relay {
    path: PathBuf,
    subscriptions: watch::Receiver<usize>,
    accepting: JoinHandle<()>,
}

impl Relay {
    /// Listens on `path`; each connection gets its own connection to the daemon at `daemon`.
    pub fn start(daemon: &Path, path: &Path) -> Relay {
        let listener = UnixListener::bind(path).unwrap();
        let (tx, rx) = watch::channel(0);
        let tx = Arc::new(tx);
        let daemon = daemon.to_path_buf();
        let accepting = tokio::spawn(async move {
            while let Ok((client, _)) = listener.accept().await {
                let upstream = UnixStream::connect(&daemon).await.unwrap();
                tokio::spawn(pass(client, upstream, tx.clone()));
            }
        });
        Relay {
            path: path.to_path_buf(),
            subscriptions: rx,
            accepting,
        }
    }

    /// Where clients connect.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Waits until the daemon has acknowledged `n` subscriptions through the relay.
    pub async fn wait_for_subscriptions(&self, n: usize) {
        let mut rx = self.subscriptions.clone();
        let done = tokio::time::timeout(WAIT, rx.wait_for(|&k| k >= n)).await;
        let seen = *self.subscriptions.borrow();
        assert!(
            matches!(done, Ok(Ok(_))),
            "{seen} of {n} clients subscribed"
        );
    }
}

impl Drop for Relay {
    fn drop(&mut self) {
        self.accepting.abort();
    }
}

/// Copies both ways until each side ends, counting the daemon's subscribe acks.
async fn pass(client: UnixStream, daemon: UnixStream, subscriptions: Arc<watch::Sender<usize>>) {
    let (mut from_client, mut to_client) = client.into_split();
    let (from_daemon, mut to_daemon) = daemon.into_split();
    let up = async move {
        let _ = tokio::io::copy(&mut from_client, &mut to_daemon).await;
        let _ = to_daemon.shutdown().await;
    };
    let down = async move {
        let mut lines = BufReader::new(from_daemon);
        let mut line = Vec::new();
        while let Ok(n @ 1..) = lines.read_until(b'\n', &mut line).await {
            let v: Value = serde_json::from_slice(&line[..n]).unwrap_or_default();
            if v["type"] == "ack" && v["cmd"] == "subscribe" {
                subscriptions.send_modify(|k| *k += 1);
            }
            if to_client.write_all(&line).await.is_err() {
                break;
            }
            line.clear();
        }
        let _ = to_client.shutdown().await;
    };
    tokio::join!(up, down);
}
