//! `cargo run --release -p xtask -- man DIR` writes the man pages into DIR/man{1,5,7};
//! `cargo run --release -p xtask -- completions DIR` writes the bash, zsh and fish completions
//! into DIR/{bash,zsh,fish}. The pages' date comes from SOURCE_DATE_EPOCH (none without it).

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(about = "camscroll's packaging generator")]
struct Cli {
    #[command(subcommand)]
    task: Task,
}

#[derive(Subcommand)]
enum Task {
    /// Man pages: camscroll(1), camscroll-SUB(1), camscroll.toml(5), camscroll-protocol(7).
    Man { dir: PathBuf },
    /// Shell completions: DIR/bash/camscroll, DIR/zsh/_camscroll, DIR/fish/camscroll.fish.
    Completions { dir: PathBuf },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let cmd = xtask::camscroll_command();
    let (dir, written) = match cli.task {
        Task::Man { dir } => {
            let date = xtask::roff::date_from_env();
            let w = xtask::man::write_all(cmd, xtask::CONFIG, xtask::PROTOCOL, &date, &dir);
            (dir, w)
        }
        Task::Completions { dir } => {
            let w = xtask::completions::write_all(&cmd, "camscroll", &dir);
            (dir, w)
        }
    };
    match written {
        Ok(files) => {
            for f in files {
                println!("{}", f.display());
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("xtask: cannot write into {}: {e}", dir.display());
            ExitCode::FAILURE
        }
    }
}
