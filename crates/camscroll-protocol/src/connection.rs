//! A blocking client: [`Connection`] over a [`UnixStream`], and the errors of a client
//! ([`ClientError`]), shared with the async variant.

use crate::command::ClientCommand;
use crate::message::ServerMessage;
use std::fmt;
use std::io::{self, BufRead, BufReader, Write};
use std::os::unix::net::UnixStream;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// What went wrong talking to a daemon. Every variant names the socket.
#[derive(Debug)]
pub enum ClientError {
    /// Nobody serves the socket (or it cannot be reached).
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
    /// No answer within the connection's timeout ([`Connection::set_timeout`]).
    Timeout { path: PathBuf, after: Duration },
}

impl ClientError {
    /// The socket the error is about.
    pub fn path(&self) -> &Path {
        match self {
            ClientError::Connect { path, .. }
            | ClientError::Io { path, .. }
            | ClientError::NotProtocol { path, .. }
            | ClientError::NoReply { path }
            | ClientError::Timeout { path, .. } => path,
        }
    }
}

impl fmt::Display for ClientError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let path = self.path().display();
        match self {
            ClientError::Connect { source, .. } => write!(f, "cannot connect to {path}: {source}"),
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
        }
    }
}

impl std::error::Error for ClientError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            ClientError::Connect { source, .. } | ClientError::Io { source, .. } => Some(source),
            ClientError::NotProtocol { source, .. } => Some(source),
            ClientError::NoReply { .. } | ClientError::Timeout { .. } => None,
        }
    }
}

/// One command as a line, with its newline.
pub(crate) fn command_line(command: &ClientCommand) -> String {
    let mut line = serde_json::to_string(command).expect("commands always serialize");
    line.push('\n');
    line
}

/// Strips the line ending a reader left (`\n` or `\r\n`).
pub(crate) fn trim_newline(line: &mut String) {
    if line.ends_with('\n') {
        line.pop();
        if line.ends_with('\r') {
            line.pop();
        }
    }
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
}

impl Connection {
    /// Connects to the daemon's socket. The daemon sends `hello` first (or, refusing the
    /// connection, an `error`).
    pub fn connect(path: impl AsRef<Path>) -> Result<Connection, ClientError> {
        let path = path.as_ref().to_path_buf();
        match UnixStream::connect(&path) {
            Ok(stream) => Ok(Connection {
                path,
                reader: BufReader::new(stream),
                deadline: None,
            }),
            Err(source) => Err(ClientError::Connect { path, source }),
        }
    }

    /// The socket's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// From now on, reads and writes give up with [`ClientError::Timeout`] once `timeout`
    /// has passed (a deadline for all of them, not a time per read); `None` waits forever.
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

    /// Sends one command.
    pub fn send(&mut self, command: &ClientCommand) -> Result<(), ClientError> {
        self.arm()?;
        self.reader
            .get_ref()
            .write_all(command_line(command).as_bytes())
            .map_err(|e| self.io_error(e))
    }

    /// The next line as received (without its newline), or `None` when the daemon closed
    /// the connection.
    pub fn read_line(&mut self) -> Result<Option<String>, ClientError> {
        self.arm()?;
        let mut line = String::new();
        match self.reader.read_line(&mut line) {
            Ok(0) => Ok(None),
            Ok(_) => {
                trim_newline(&mut line);
                Ok(Some(line))
            }
            Err(e) => Err(self.io_error(e)),
        }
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
    /// (an `error` if the daemon refused the command, or the connection). Meant for a
    /// connection without a subscription, whose only other lines are replies.
    pub fn request(&mut self, command: &ClientCommand) -> Result<ServerMessage, ClientError> {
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
