//! A blocking client: [`Connection`] over a [`UnixStream`], and the errors of a client
//! ([`ClientError`]), shared with the async variant.

use crate::command::ClientCommand;
use crate::message::ServerMessage;
use crate::peer::{Limits, connect_hint, connect_within, untrusted_peer};
use std::fmt;
use std::io::{self, BufRead, BufReader, Write};
use std::os::fd::AsFd;
use std::os::unix::net::UnixStream;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// What went wrong talking to a daemon. Every variant names the socket.
#[derive(Debug)]
pub enum ClientError {
    /// Nobody serves the socket (or it cannot be reached, or not within the connect timeout).
    Connect { path: PathBuf, source: io::Error },
    /// Reading or writing the connection failed.
    Io { path: PathBuf, source: io::Error },
    /// The daemon sent a line that is not a protocol v1 message.
    NotProtocol {
        path: PathBuf,
        source: serde_json::Error,
    },
    /// The daemon closed the connection before it answered a request.
    NoReply { path: PathBuf },
    /// No answer within the connection's timeout ([`Connection::set_timeout`], or the reply
    /// timeout of its [`Limits`]).
    Timeout { path: PathBuf, after: Duration },
    /// The daemon sent a line longer than the connection's cap ([`Limits::max_line`]); the
    /// connection is closed.
    LineTooLong { path: PathBuf, cap: usize },
    /// The process listening on the socket runs as a uid this client does not trust (neither
    /// its own nor root's): someone else's socket, not the daemon.
    Untrusted { path: PathBuf, uid: u32, own: u32 },
}

impl ClientError {
    /// The socket the error is about.
    pub fn path(&self) -> &Path {
        match self {
            ClientError::Connect { path, .. }
            | ClientError::Io { path, .. }
            | ClientError::NotProtocol { path, .. }
            | ClientError::NoReply { path }
            | ClientError::Timeout { path, .. }
            | ClientError::LineTooLong { path, .. }
            | ClientError::Untrusted { path, .. } => path,
        }
    }
}

impl fmt::Display for ClientError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let path = self.path().display();
        match self {
            ClientError::Connect { source, .. } => {
                write!(f, "cannot connect to {path}: {source}")?;
                match connect_hint(self.path(), source) {
                    Some(hint) => write!(f, "; {hint}"),
                    None => Ok(()),
                }
            }
            ClientError::Io { source, .. } => write!(f, "socket {path}: {source}"),
            ClientError::NotProtocol { source, .. } => write!(
                f,
                "socket {path}: the daemon sent a line that is not protocol v1: {source}"
            ),
            ClientError::NoReply { .. } => write!(
                f,
                "{path}: the daemon closed the connection before it answered"
            ),
            ClientError::Timeout { after, .. } => write!(
                f,
                "{path}: no answer within {after:?} (is the daemon starting, or stuck? a socket systemd holds answers only once the service runs)"
            ),
            ClientError::LineTooLong { cap, .. } => write!(
                f,
                "{path}: the daemon sent a line longer than {cap} bytes (the cap of a reply line); connection closed"
            ),
            ClientError::Untrusted { uid, own, .. } => write!(
                f,
                "{path}: refusing to talk to it: the process listening there runs as uid {uid}, neither yours ({own}) nor root's; it is not your daemon (remove the socket, or pass --socket)"
            ),
        }
    }
}

impl std::error::Error for ClientError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            ClientError::Connect { source, .. } | ClientError::Io { source, .. } => Some(source),
            ClientError::NotProtocol { source, .. } => Some(source),
            ClientError::NoReply { .. }
            | ClientError::Timeout { .. }
            | ClientError::LineTooLong { .. }
            | ClientError::Untrusted { .. } => None,
        }
    }
}

/// One step of reading a capped line: how much of the buffered bytes to consume, and whether
/// the line is complete.
pub(crate) enum Scan {
    /// Consume this many bytes; `true` when they end the line (its newline included).
    Take(usize, bool),
    /// The line is longer than the cap.
    TooLong,
}

/// Appends to `line` what of `available` belongs to it, without letting it grow past `cap`
/// bytes (newline excluded).
pub(crate) fn scan_line(line: &mut Vec<u8>, available: &[u8], cap: usize) -> Scan {
    let (take, done) = match available.iter().position(|&b| b == b'\n') {
        Some(pos) => (pos + 1, true),
        None => (available.len(), false),
    };
    let body = take - usize::from(done);
    if line.len() + body > cap {
        return Scan::TooLong;
    }
    line.extend_from_slice(&available[..take]);
    Scan::Take(take, done)
}

/// The text of a line read whole (or cut by the end of the stream), without its newline.
pub(crate) fn line_text(mut line: Vec<u8>) -> io::Result<String> {
    if line.last() == Some(&b'\n') {
        line.pop();
        if line.last() == Some(&b'\r') {
            line.pop();
        }
    }
    String::from_utf8(line).map_err(|_| {
        io::Error::new(
            io::ErrorKind::InvalidData,
            "the daemon sent a line that is not UTF-8",
        )
    })
}

/// One command as a line, with its newline.
pub(crate) fn command_line(command: &ClientCommand) -> String {
    let mut line = serde_json::to_string(command).expect("commands always serialize");
    line.push('\n');
    line
}

/// What a line is while a request waits for its reply: the reply, or `None` to read on. The
/// reply is the first message after `hello`; when the request could not be written (`sent`
/// false: a daemon that refuses a connection writes why and closes), only an `error` is.
pub(crate) fn reply_of(
    path: &Path,
    line: &str,
    sent: bool,
) -> Result<Option<ServerMessage>, ClientError> {
    match message_of(path, line)? {
        ServerMessage::Hello(_) => Ok(None),
        msg @ ServerMessage::Error(_) => Ok(Some(msg)),
        _ if !sent => Ok(None),
        msg => Ok(Some(msg)),
    }
}

/// The message on `line` (from `path`), or [`ClientError::NotProtocol`].
pub(crate) fn message_of(path: &Path, line: &str) -> Result<ServerMessage, ClientError> {
    serde_json::from_str(line).map_err(|source| ClientError::NotProtocol {
        path: path.to_path_buf(),
        source,
    })
}

/// A connection to a daemon, blocking: send commands, read its lines.
///
/// ```no_run
/// use camscroll_protocol::{ClientCommand, Connection, ScrollMode, ServerMessage, StreamKind};
///
/// let mut conn = Connection::connect("/run/user/1000/camscroll.sock")?;
/// conn.send(&ClientCommand::Subscribe {
///     streams: vec![StreamKind::Scroll],
///     mode: ScrollMode::Stream,
/// })?;
/// for msg in conn.messages() {
///     if let ServerMessage::Scroll(s) = msg? {
///         println!("{} {}", s.dx, s.dy);
///     }
/// }
/// # Ok::<(), camscroll_protocol::ClientError>(())
/// ```
#[derive(Debug)]
pub struct Connection {
    path: PathBuf,
    reader: BufReader<UnixStream>,
    /// When reads and writes give up, and the timeout that set it.
    deadline: Option<(Instant, Duration)>,
    limits: Limits,
}

impl Connection {
    /// Connects to the daemon's socket with the default [`Limits`]: 5 s to connect, 5 s for
    /// `hello` and each reply, lines of at most 1 MiB, and a listener that runs as this
    /// process's uid or root. The daemon sends `hello` first (or, refusing the connection, an
    /// `error`).
    pub fn connect(path: impl AsRef<Path>) -> Result<Connection, ClientError> {
        Connection::connect_with(path, Limits::default())
    }

    /// Connects as [`Connection::connect`] does, within `limits`.
    pub fn connect_with(path: impl AsRef<Path>, limits: Limits) -> Result<Connection, ClientError> {
        let path = path.as_ref().to_path_buf();
        let connect_error = |source| ClientError::Connect {
            path: path.clone(),
            source,
        };
        let stream = connect_within(&path, limits.connect_timeout).map_err(connect_error)?;
        match untrusted_peer(stream.as_fd(), &limits).map_err(connect_error)? {
            Some((uid, own)) => Err(ClientError::Untrusted { path, uid, own }),
            None => Ok(Connection {
                path,
                reader: BufReader::new(stream),
                deadline: None,
                limits,
            }),
        }
    }

    /// The socket's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The limits the connection lives by.
    pub fn limits(&self) -> &Limits {
        &self.limits
    }

    /// From now on, reads and writes give up with [`ClientError::Timeout`] once `timeout`
    /// has passed (a deadline for all of them, not a time per read); `None` waits forever
    /// (but `hello` and `request` still wait at most the reply timeout of the [`Limits`]).
    pub fn set_timeout(&mut self, timeout: Option<Duration>) {
        self.deadline = timeout.map(|t| (Instant::now() + t, t));
    }

    fn io_error(&self, source: io::Error) -> ClientError {
        match self.deadline {
            Some((_, after))
                if matches!(
                    source.kind(),
                    io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut
                ) =>
            {
                self.timeout(after)
            }
            _ => ClientError::Io {
                path: self.path.clone(),
                source,
            },
        }
    }

    fn timeout(&self, after: Duration) -> ClientError {
        ClientError::Timeout {
            path: self.path.clone(),
            after,
        }
    }

    /// Arms the socket's timeouts with what is left until the deadline.
    fn arm(&self) -> Result<(), ClientError> {
        let left = match self.deadline {
            None => None,
            Some((at, after)) => match at.checked_duration_since(Instant::now()) {
                Some(left) if !left.is_zero() => Some(left),
                _ => return Err(self.timeout(after)),
            },
        };
        let stream = self.reader.get_ref();
        stream
            .set_read_timeout(left)
            .and_then(|()| stream.set_write_timeout(left))
            .map_err(|e| self.io_error(e))
    }

    /// Runs `f` within the reply timeout, unless a deadline of [`Connection::set_timeout`]
    /// is already set.
    fn within_reply_timeout<T>(
        &mut self,
        f: impl FnOnce(&mut Connection) -> Result<T, ClientError>,
    ) -> Result<T, ClientError> {
        if self.deadline.is_some() {
            return f(self);
        }
        self.set_timeout(self.limits.reply_timeout);
        let result = f(self);
        self.deadline = None;
        result
    }

    /// Sends one command.
    pub fn send(&mut self, command: &ClientCommand) -> Result<(), ClientError> {
        self.arm()?;
        self.reader
            .get_ref()
            .write_all(command_line(command).as_bytes())
            .map_err(|e| self.io_error(e))
    }

    /// The next line as received (without its newline), or `None` when the daemon closed
    /// the connection. A line longer than [`Limits::max_line`] is
    /// [`ClientError::LineTooLong`] and closes the connection.
    pub fn read_line(&mut self) -> Result<Option<String>, ClientError> {
        let mut line = Vec::new();
        loop {
            self.arm()?;
            let available = match self.reader.fill_buf() {
                Ok(b) => b,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
                Err(e) => return Err(self.io_error(e)),
            };
            if available.is_empty() {
                if line.is_empty() {
                    return Ok(None);
                }
                break;
            }
            match scan_line(&mut line, available, self.limits.max_line) {
                Scan::Take(n, done) => {
                    self.reader.consume(n);
                    if done {
                        break;
                    }
                }
                Scan::TooLong => {
                    let _ = self.reader.get_ref().shutdown(std::net::Shutdown::Both);
                    return Err(ClientError::LineTooLong {
                        path: self.path.clone(),
                        cap: self.limits.max_line,
                    });
                }
            }
        }
        line_text(line).map(Some).map_err(|e| self.io_error(e))
    }

    /// The first message, `hello` (or the `error` of a daemon that refuses the connection),
    /// within the reply timeout.
    pub fn hello(&mut self) -> Result<ServerMessage, ClientError> {
        self.within_reply_timeout(|c| match c.read_message()? {
            Some(msg) => Ok(msg),
            None => Err(ClientError::NoReply {
                path: c.path.clone(),
            }),
        })
    }

    /// The next message, or `None` when the daemon closed the connection. A line that is not
    /// a message this version knows is [`ClientError::NotProtocol`] (the connection stays
    /// usable).
    pub fn read_message(&mut self) -> Result<Option<ServerMessage>, ClientError> {
        match self.read_line()? {
            Some(line) => message_of(&self.path, &line).map(Some),
            None => Ok(None),
        }
    }

    /// The lines as received (without their newlines), until the daemon closes the
    /// connection or reading fails (the failure is the last item).
    pub fn lines(&mut self) -> Lines<'_> {
        Lines {
            conn: self,
            done: false,
        }
    }

    /// The messages, until the daemon closes the connection or reading fails (the failure is
    /// the last item). Lines that are not messages this version knows (a newer daemon's
    /// message types) are skipped, as the protocol asks of clients.
    pub fn messages(&mut self) -> Messages<'_> {
        Messages {
            lines: self.lines(),
        }
    }

    /// Sends one command and returns the daemon's reply: the first message after `hello`
    /// (an `error` if the daemon refused the command, or the connection), within the reply
    /// timeout. Meant for a connection without a subscription, whose only other lines are
    /// replies.
    pub fn request(&mut self, command: &ClientCommand) -> Result<ServerMessage, ClientError> {
        self.within_reply_timeout(|c| c.request_now(command))
    }

    fn request_now(&mut self, command: &ClientCommand) -> Result<ServerMessage, ClientError> {
        let sent = self.send(command);
        if let Err(e @ ClientError::Timeout { .. }) = sent {
            return Err(e);
        }
        while let Some(line) = self.read_line()? {
            if let Some(msg) = reply_of(&self.path, &line, sent.is_ok())? {
                return Ok(msg);
            }
        }
        sent?;
        Err(ClientError::NoReply {
            path: self.path.clone(),
        })
    }

    /// A handle that sends commands on this connection, and closes it, from another thread
    /// (while this one reads).
    pub fn sender(&self) -> Result<Sender, ClientError> {
        let stream = self
            .reader
            .get_ref()
            .try_clone()
            .map_err(|e| self.io_error(e))?;
        Ok(Sender {
            path: self.path.clone(),
            stream,
        })
    }
}

/// Sends commands on a [`Connection`] from another thread ([`Connection::sender`]).
#[derive(Debug)]
pub struct Sender {
    path: PathBuf,
    stream: UnixStream,
}

impl Sender {
    /// Sends one command.
    pub fn send(&self, command: &ClientCommand) -> Result<(), ClientError> {
        (&self.stream)
            .write_all(command_line(command).as_bytes())
            .map_err(|source| ClientError::Io {
                path: self.path.clone(),
                source,
            })
    }

    /// Closes the connection both ways: the reading side sees its end (a blocked read
    /// returns), the daemon drops the client.
    pub fn close(&self) {
        let _ = self.stream.shutdown(std::net::Shutdown::Both);
    }
}

/// The lines of a [`Connection`] ([`Connection::lines`]).
#[derive(Debug)]
pub struct Lines<'a> {
    conn: &'a mut Connection,
    done: bool,
}

impl Iterator for Lines<'_> {
    type Item = Result<String, ClientError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        let next = self.conn.read_line().transpose();
        self.done = !matches!(next, Some(Ok(_)));
        next
    }
}

/// The messages of a [`Connection`] ([`Connection::messages`]).
#[derive(Debug)]
pub struct Messages<'a> {
    lines: Lines<'a>,
}

impl Iterator for Messages<'_> {
    type Item = Result<ServerMessage, ClientError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            match self.lines.next()? {
                Ok(line) => match serde_json::from_str(&line) {
                    Ok(msg) => return Some(Ok(msg)),
                    Err(_) => continue,
                },
                Err(e) => return Some(Err(e)),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::message::ErrorCode;
    use std::io::Read;
    use std::os::unix::net::UnixListener;
    use std::thread::JoinHandle;

    const HELLO: &str = r#"{"type":"hello","protocol":1,"version":"0.1.0","source":{"kind":"y4m","path":"a.y4m","width":160,"height":120,"fps":30.0,"pixel_format":"gray"}}"#;

    /// A socket served by `daemon` (the daemon's side: it gets the accepted stream) on a
    /// thread; removed when dropped.
    struct Served {
        path: PathBuf,
        daemon: Option<JoinHandle<()>>,
    }

    impl Served {
        fn new(name: &str, daemon: impl FnOnce(UnixStream) + Send + 'static) -> Served {
            let path = std::env::temp_dir().join(format!(
                "camscroll-protocol-{}-{name}.sock",
                std::process::id()
            ));
            let _ = std::fs::remove_file(&path);
            let listener = UnixListener::bind(&path).unwrap();
            let daemon = std::thread::spawn(move || daemon(listener.accept().unwrap().0));
            Served {
                path,
                daemon: Some(daemon),
            }
        }
    }

    impl Drop for Served {
        fn drop(&mut self) {
            let _ = std::fs::remove_file(&self.path);
            if let Some(d) = self.daemon.take()
                && !std::thread::panicking()
            {
                d.join().expect("the daemon side panicked");
            }
        }
    }

    fn write_lines(mut stream: &UnixStream, lines: &[&str]) {
        for l in lines {
            stream.write_all(format!("{l}\n").as_bytes()).unwrap();
        }
    }

    fn read_request(stream: &UnixStream) -> String {
        let mut line = String::new();
        BufReader::new(stream).read_line(&mut line).unwrap();
        line
    }

    #[test]
    fn a_request_gets_the_first_reply_after_hello() {
        let served = Served::new("request", |s| {
            write_lines(&s, &[HELLO]);
            assert_eq!(read_request(&s), "{\"cmd\":\"pause\"}\n");
            write_lines(&s, &[r#"{"type":"ack","cmd":"pause"}"#]);
        });
        let mut conn = Connection::connect(&served.path).unwrap();
        conn.set_timeout(Some(Duration::from_secs(10)));
        let reply = conn.request(&ClientCommand::Pause).unwrap();
        assert_eq!(reply.to_line(), "{\"type\":\"ack\",\"cmd\":\"pause\"}\n");
    }

    #[test]
    fn a_refused_connection_answers_with_its_error() {
        let served = Served::new("refused", |s| {
            write_lines(
                &s,
                &[r#"{"type":"error","code":"too_many_clients","message":"full"}"#],
            );
        });
        let mut conn = Connection::connect(&served.path).unwrap();
        match conn.request(&ClientCommand::Status).unwrap() {
            ServerMessage::Error(e) => assert_eq!(e.code, ErrorCode::TooManyClients),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn closing_before_the_reply_and_staying_silent_are_errors() {
        let served = Served::new("closed", |s| {
            write_lines(&s, &[HELLO]);
            read_request(&s);
        });
        let mut conn = Connection::connect(&served.path).unwrap();
        let e = conn.request(&ClientCommand::Status).unwrap_err();
        assert!(matches!(e, ClientError::NoReply { .. }), "{e}");
        drop(served);

        let (tx, rx) = std::sync::mpsc::channel::<()>();
        let served = Served::new("silent", move |s| {
            // Holds the connection open, answering nothing, until the client gave up.
            let _ = rx.recv();
            drop(s);
        });
        let mut conn = Connection::connect(&served.path).unwrap();
        conn.set_timeout(Some(Duration::from_millis(100)));
        let e = conn.request(&ClientCommand::Status).unwrap_err();
        tx.send(()).unwrap();
        assert!(matches!(e, ClientError::Timeout { .. }), "{e}");
        assert!(e.to_string().contains("no answer within 100ms"), "{e}");
        assert!(e.to_string().contains(served.path.to_str().unwrap()), "{e}");
    }

    #[test]
    fn messages_skip_what_this_version_does_not_know() {
        let served = Served::new("lines", |s| {
            write_lines(
                &s,
                &[
                    HELLO,
                    r#"{"type":"future","x":1}"#,
                    r#"{"type":"scroll","seq":12,"t":0.4,"dx":2.5,"dy":0.0}"#,
                ],
            );
        });
        let mut conn = Connection::connect(&served.path).unwrap();
        let kinds: Vec<String> = conn
            .messages()
            .map(|m| m.unwrap().to_line()[..14].to_string())
            .collect();
        assert_eq!(kinds, ["{\"type\":\"hello", "{\"type\":\"scrol"]);
        // A read after the end is the end again.
        assert!(conn.read_line().unwrap().is_none());
    }

    #[test]
    fn a_sender_writes_from_another_thread_and_closes() {
        let served = Served::new("sender", |mut s| {
            // The client may have closed already.
            let _ = s.write_all(format!("{HELLO}\n").as_bytes());
            assert_eq!(read_request(&s), "{\"cmd\":\"recenter\"}\n");
            // The client closes: the daemon's side reads its end.
            let mut rest = Vec::new();
            (&s).read_to_end(&mut rest).unwrap();
            assert!(rest.is_empty());
        });
        let mut conn = Connection::connect(&served.path).unwrap();
        let sender = conn.sender().unwrap();
        let reader = std::thread::spawn(move || conn.lines().count());
        sender.send(&ClientCommand::Recenter).unwrap();
        sender.close();
        // The blocked reader returns once the connection is closed.
        let lines = reader.join().unwrap();
        assert!(lines <= 1, "{lines}");
    }

    #[test]
    fn a_reply_longer_than_the_cap_is_an_error_in_bounded_memory() {
        let served = Served::new("long", |mut s| {
            // One line without a newline, far longer than the cap, until the client closes.
            let chunk = vec![b'x'; 4096];
            for _ in 0..10_000 {
                if s.write_all(&chunk).is_err() {
                    return;
                }
            }
            panic!("the client read 40 MB of one line");
        });
        let limits = Limits {
            max_line: 64 * 1024,
            ..Limits::default()
        };
        let mut conn = Connection::connect_with(&served.path, limits).unwrap();
        let e = conn.request(&ClientCommand::Status).unwrap_err();
        assert!(
            matches!(e, ClientError::LineTooLong { cap: 65536, .. }),
            "{e}"
        );
        assert!(e.to_string().contains("longer than 65536 bytes"), "{e}");
        drop(conn);
    }

    #[test]
    fn hello_and_requests_wait_at_most_the_reply_timeout() {
        let (tx, rx) = std::sync::mpsc::channel::<()>();
        let served = Served::new("mute", move |s| {
            let _ = rx.recv();
            drop(s);
        });
        let limits = Limits {
            reply_timeout: Some(Duration::from_millis(100)),
            ..Limits::default()
        };
        let mut conn = Connection::connect_with(&served.path, limits).unwrap();
        let e = conn.hello().unwrap_err();
        assert!(matches!(e, ClientError::Timeout { .. }), "{e}");
        let e = conn.request(&ClientCommand::Status).unwrap_err();
        assert!(matches!(e, ClientError::Timeout { .. }), "{e}");
        // Streaming reads have no timeout of their own: the deadline was only the request's.
        assert!(conn.deadline.is_none());
        tx.send(()).unwrap();
    }

    #[test]
    fn connecting_to_nothing_names_the_socket() {
        let path = std::env::temp_dir().join("camscroll-protocol-nobody-here.sock");
        let e = Connection::connect(&path).unwrap_err();
        assert!(matches!(e, ClientError::Connect { .. }));
        assert!(
            e.to_string()
                .starts_with(&format!("cannot connect to {}: ", path.display()))
        );
    }
}
