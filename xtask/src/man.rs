//! The man pages: camscroll(1) and camscroll-SUB(1) from the clap definitions (clap_mangen),
//! camscroll.toml(5) and camscroll-protocol(7).

use crate::{config_page, markdown, roff};
use clap_mangen::Man;
use std::path::{Path, PathBuf};

const MANUAL: &str = "camscroll manual";

/// What the root page adds to clap's sections.
const ROOT_EXTRA: &str = r#".SH ENVIRONMENT
.TP
.B RUST_LOG
Log filter when \fB\-\-log\fR is not given (default \fBinfo\fR); the log goes to standard error.
.TP
.B XDG_RUNTIME_DIR
The directory of the default socket, \fI$XDG_RUNTIME_DIR/camscroll.sock\fR
(\fI/run/camscroll.sock\fR when run as root). A client without it, or without a daemon's
socket there, connects to the system daemon's, \fI/run/camscroll.sock\fR.
.TP
.BR XDG_CONFIG_HOME ", " HOME
Where a user's configuration is looked for (see \fBFILES\fR).
.TP
.BR LISTEN_FDS ", " LISTEN_PID
A listening socket passed by systemd (socket activation): \fBcamscroll run\fR serves it instead
of creating its own.
.TP
.B NOTIFY_SOCKET
Set by systemd for a \fBType=notify\fR service: camscroll reports readiness, its state and
watchdog keep-alives there.
.SH FILES
.TP
.I $XDG_CONFIG_HOME/camscroll/camscroll.toml\fR (\fI~/.config/camscroll/camscroll.toml\fR)
A user's configuration, read when \fB\-\-config\fR is not given and it exists (not for
root; see \fBcamscroll.toml\fR(5)).
.TP
.I /etc/camscroll/camscroll.toml
The system's configuration, read when neither \fB\-\-config\fR nor a user's file is
there; the system service's.
.TP
.I $XDG_RUNTIME_DIR/camscroll.sock\fR, \fI/run/camscroll.sock
The daemon's socket (a user's, the system service's).
.TP
.I /usr/lib/systemd/user/camscroll.socket\fR, \fIcamscroll.service
The user's daemon, started by the first client:
\fBsystemctl \-\-user enable \-\-now camscroll.socket\fR.
.TP
.I /usr/lib/systemd/user/camscroll\-wheel.service
The daemon with the virtual wheel for the whole graphical session:
\fBsystemctl \-\-user enable \-\-now camscroll\-wheel.service\fR (needs write access to
\fI/dev/uinput\fR).
.TP
.I /usr/lib/systemd/system/camscroll.socket\fR, \fIcamscroll.service
The system service, for kiosks and headless devices; clients in group \fBcamscroll\fR may
connect: \fBsystemctl enable \-\-now camscroll.socket\fR.
.TP
.I /usr/lib/sysusers.d/camscroll.conf
Creates the group \fBcamscroll\fR of the system socket.
.TP
.I /usr/share/doc/camscroll/examples/
The example clients, the udev rule that lets group \fBcamscroll\fR write \fI/dev/uinput\fR and
the system service's drop-in for the virtual wheel (both to be installed by hand: see the
README).
.SH EXIT STATUS
0 on success, 1 on a runtime failure (no daemon to connect to, a daemon that refused, an output
that cannot be written), 2 on a usage, configuration or input error (a camera or recording that
cannot be opened).
"#;

/// Writes every man page into `dir/man1`, `dir/man5` and `dir/man7`; returns the files written.
/// `cmd` is camscroll's clap command, `config` the text of config/camscroll.toml, `protocol`
/// that of docs/protocol.md, `date` the pages' date (YYYY-MM-DD; not empty: clap_mangen leaves
/// an empty one out of `.TH`, which shifts the fields after it).
pub fn write_all(
    cmd: clap::Command,
    config: &str,
    protocol: &str,
    date: &str,
    dir: &Path,
) -> std::io::Result<Vec<PathBuf>> {
    let mut cmd = cmd.disable_help_subcommand(true);
    cmd.build();
    let version = cmd.get_version().unwrap_or_default().to_string();
    let mut pages = Vec::new();
    command_pages(&cmd, None, &version, date, &mut pages);
    pages.push((
        "man5/camscroll.toml.5".into(),
        config_page::page(&installed_paths(config), &version, date),
    ));
    pages.push((
        "man7/camscroll-protocol.7".into(),
        protocol_page(&installed_paths(protocol), &version, date),
    ));
    let mut written = Vec::new();
    for (name, text) in pages {
        let path = dir.join(name);
        std::fs::create_dir_all(path.parent().expect("a page is in a directory"))?;
        std::fs::write(&path, text)?;
        written.push(path);
    }
    Ok(written)
}

/// The page of `cmd` and of each visible subcommand, as (file name under the man directory,
/// text). `parent` is the page name of the command `cmd` belongs to.
fn command_pages(
    cmd: &clap::Command,
    parent: Option<&str>,
    version: &str,
    date: &str,
    pages: &mut Vec<(String, String)>,
) {
    let man = Man::new(cmd.clone())
        .date(date)
        .source(format!("camscroll {version}"))
        .manual(MANUAL);
    let name = cmd.get_display_name().unwrap_or(cmd.get_name()).to_string();
    let mut text = Vec::new();
    man.render(&mut text).expect("rendering to memory");
    let mut text = String::from_utf8(text).expect("clap_mangen writes UTF-8");
    let subs: Vec<&clap::Command> = cmd.get_subcommands().filter(|s| !s.is_hide_set()).collect();
    if parent.is_none() {
        text.push_str(ROOT_EXTRA);
    }
    let mut see = Vec::new();
    if parent.is_some_and(|p| p != "camscroll") {
        see.push("camscroll".to_string());
    }
    see.extend(parent.map(str::to_string));
    see.extend(
        subs.iter()
            .map(|s| s.get_display_name().unwrap_or(s.get_name()).to_string()),
    );
    let mut refs: Vec<String> = see
        .iter()
        .map(|s| format!("\\fB{}\\fR(1)", roff::code(s)))
        .collect();
    if parent.is_none() {
        refs.push("\\fBcamscroll.toml\\fR(5)".into());
        refs.push("\\fBcamscroll\\-protocol\\fR(7)".into());
        refs.push("\\fBsystemd.socket\\fR(5)".into());
    } else if cmd.get_arguments().any(|a| a.get_id() == "config") {
        refs.push("\\fBcamscroll.toml\\fR(5)".into());
    }
    text.push_str(&format!(".SH SEE ALSO\n{}\n", refs.join(", ")));
    pages.push((format!("man1/{name}.1"), text));
    for sub in subs {
        command_pages(sub, Some(&name), version, date, pages);
    }
}

/// The repository's paths in the documents, as installed (or as the page that replaces them).
pub fn installed_paths(text: &str) -> String {
    [
        (
            "systemd/70-camscroll-uinput.rules",
            "/usr/share/doc/camscroll/examples/70-camscroll-uinput.rules",
        ),
        (
            "systemd/70-camscroll-uinput-uaccess.rules",
            "/usr/share/doc/camscroll/examples/70-camscroll-uinput-uaccess.rules",
        ),
        (
            "systemd/camscroll-uinput.conf",
            "/usr/share/doc/camscroll/examples/camscroll-uinput.conf",
        ),
        ("`examples/", "`/usr/share/doc/camscroll/examples/"),
        (
            "systemd/camscroll.socket",
            "/usr/lib/systemd/system/camscroll.socket",
        ),
        ("docs/protocol.md", "camscroll-protocol(7)"),
        ("config/camscroll.toml", "camscroll.toml(5)"),
    ]
    .iter()
    .fold(text.to_string(), |t, (from, to)| t.replace(from, to))
}

/// camscroll-protocol(7) from docs/protocol.md.
pub fn protocol_page(md: &str, version: &str, date: &str) -> String {
    let mut out = roff::title("CAMSCROLL-PROTOCOL", "7", date, version, MANUAL);
    out.push_str(
        ".SH NAME\ncamscroll\\-protocol \\- the JSON\\-lines protocol of camscroll's socket\n",
    );
    out.push_str(&markdown::to_roff(md));
    out.push_str(
        ".SH FILES\n.TP\n.I /usr/share/doc/camscroll/examples/\nThe example clients: \
         \\fIclient.py\\fR, \\fIsocat.sh\\fR, \\fIclient.rs\\fR.\n",
    );
    out.push_str(
        ".SH SEE ALSO\n\\fBcamscroll\\fR(1), \\fBcamscroll\\-watch\\fR(1), \
         \\fBcamscroll\\-ctl\\fR(1), \\fBcamscroll.toml\\fR(5)\n",
    );
    out
}
