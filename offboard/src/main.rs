//! `offboard`: the paper's controller. The binary parses arguments, starts logging and runs one
//! subcommand (one file each under `cli/`); the library knows nothing of the command line.

mod cli;

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    let args = cli::Cli::parse();
    protocol::cli::init_tracing(match args.verbose {
        0 => "warn",
        1 => "info",
        _ => "debug",
    });
    match cli::run(args.job) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("offboard: {e:#}");
            ExitCode::from(cli::exit_code(&e))
        }
    }
}
