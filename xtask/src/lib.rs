//! camscroll's packaging generator: man pages and shell completions from the clap definitions
//! (`camscroll::cli::Cli`), camscroll.toml(5) from the documented config/camscroll.toml and
//! camscroll-protocol(7) from docs/protocol.md (a small markdown-to-roff conversion, no pandoc).

pub mod completions;
pub mod config_page;
pub mod man;
pub mod markdown;
pub mod roff;

/// The documented config file, as shipped.
pub const CONFIG: &str = include_str!("../../config/camscroll.toml");
/// The protocol's reference.
pub const PROTOCOL: &str = include_str!("../../docs/protocol.md");

/// camscroll's command line, as clap sees it.
pub fn camscroll_command() -> clap::Command {
    <camscroll::cli::Cli as clap::CommandFactory>::command()
}
