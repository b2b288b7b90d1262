//! Shell completions: camscroll's from `camscroll::cli::completion_script` (the same script
//! `camscroll completions SHELL` prints), another command's from clap_complete.

use clap_complete::Shell;
use std::io::Write;
use std::path::{Path, PathBuf};

/// The shells a package ships completions for.
pub const SHELLS: [Shell; 3] = [Shell::Bash, Shell::Zsh, Shell::Fish];

/// Writes the completion script of `cmd` for `shell` to `out`; `bin` is the name it completes.
pub fn generate(shell: Shell, cmd: &mut clap::Command, bin: &str, out: &mut dyn Write) {
    clap_complete::generate(shell, cmd, bin, out);
}

/// The file name each shell loads on demand: `bin` for bash-completion, `_bin` for zsh's
/// fpath, `bin.fish` for fish.
pub fn file_name(shell: Shell, bin: &str) -> String {
    match shell {
        Shell::Bash => bin.to_string(),
        Shell::Zsh => format!("_{bin}"),
        Shell::Fish => format!("{bin}.fish"),
        Shell::Elvish => format!("{bin}.elv"),
        Shell::PowerShell => format!("_{bin}.ps1"),
        _ => format!("{bin}.{shell}"),
    }
}

/// Writes the completion scripts for [`SHELLS`] into `dir/bash`, `dir/zsh` and `dir/fish`
/// (the names as [`file_name`]); returns the files written.
pub fn write_all(cmd: &clap::Command, bin: &str, dir: &Path) -> std::io::Result<Vec<PathBuf>> {
    let mut written = Vec::new();
    for shell in SHELLS {
        let sub = dir.join(shell.to_string());
        std::fs::create_dir_all(&sub)?;
        let path = sub.join(file_name(shell, bin));
        // camscroll's own script (option values, --device from /dev/video*), as `camscroll
        // completions SHELL` prints it; clap_complete's plain one for another command.
        let text = if bin == "camscroll" {
            camscroll::cli::completion_script(shell)
        } else {
            let mut text = Vec::new();
            generate(shell, &mut cmd.clone(), bin, &mut text);
            text
        };
        std::fs::write(&path, text)?;
        written.push(path);
    }
    Ok(written)
}
