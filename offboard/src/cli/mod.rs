//! The command line: one file per subcommand, each with its arguments and its `run`.
//!
//! | file | subcommand |
//! |---|---|
//! | `fly.rs` | `offboard fly`: one vehicle or several over MAVLink |
//! | `demo.rs` | `offboard demo`: vehicle-sim and the offboard side by side (feature `sim`) |
//! | `reproduce.rs` | `offboard reproduce`: Section 5 or a scenario in one process (feature `sim`) |
//! | `sweep.rs` | `offboard sweep`, `sweep merge`: grids of scenario keys (feature `sim`) |
//! | `args.rs` | what several share: the scenario and the gains flags |
//! | `output.rs` | finished flights: lines for people, files, the table or JSON, the exit code |
//! | `mod.rs` | `offboard completions SHELL`, `offboard man`: generated from these definitions |

mod args;
#[cfg(feature = "sim")]
mod demo;
mod fly;
mod output;
mod reproduce;
mod sweep;

use anyhow::Result;
use clap::{Parser, Subcommand};
use offboard::FlyError;
use std::process::ExitCode;

/// `offboard`'s arguments.
#[derive(Parser, Debug)]
#[command(
    name = "offboard",
    version = protocol::cli::VERSION,
    about = "Zuo's PD + TD quadrotor controller over MAVLink, and the paper's Section 5"
)]
pub struct Cli {
    /// More log lines on stderr: -v info, -vv debug (RUST_LOG overrides; default: warnings).
    #[arg(short, long, global = true, action = clap::ArgAction::Count)]
    pub verbose: u8,
    #[command(subcommand)]
    pub job: Job,
}

/// The subcommands.
#[derive(Subcommand, Debug)]
pub enum Job {
    /// The main job: vehicle-sim and the offboard side by side over loopback UDP, flying the
    /// paper's rectangle with rotor-speed and attitude setpoints; prints the figures.
    #[cfg(feature = "sim")]
    Demo(demo::DemoArgs),
    /// Fly a vehicle over MAVLink (vehicle-sim, or a real autopilot link).
    Fly(fly::FlyArgs),
    /// Reproduce Section 5 in one process (proposed, algorithm-a, algorithm-a-proposed-gains),
    /// or run one scenario file.
    Reproduce(reproduce::ReproduceArgs),
    /// Run a scenario over a grid of key values (--vary) across all cores; tables, JSON, CSV,
    /// plots. `sweep merge FILES...` joins the JSON of --shard parts.
    Sweep(sweep::SweepArgs),
    /// Print a shell's completion script (e.g. `offboard completions bash >
    /// /etc/bash_completion.d/offboard`).
    Completions {
        /// bash, zsh, fish, elvish or powershell.
        shell: clap_complete::Shell,
    },
    /// Print the manual page (roff; `offboard man | man -l -`).
    Man,
}

/// Runs one subcommand to its exit code.
pub fn run(job: Job) -> Result<ExitCode> {
    match job {
        #[cfg(feature = "sim")]
        Job::Demo(args) => demo::run(args),
        Job::Fly(args) => fly::run(args),
        Job::Reproduce(args) => reproduce::run(args),
        Job::Sweep(args) => sweep::run(args),
        Job::Completions { shell } => {
            // Into a buffer first: the generator panics on a write error (a closed pipe).
            let (mut command, mut script) = (<Cli as clap::CommandFactory>::command(), vec![]);
            clap_complete::generate(shell, &mut command, "offboard", &mut script);
            std::io::Write::write_all(&mut std::io::stdout(), &script)?;
            Ok(ExitCode::SUCCESS)
        }
        Job::Man => {
            let man = clap_mangen::Man::new(<Cli as clap::CommandFactory>::command());
            man.render(&mut std::io::stdout())?;
            Ok(ExitCode::SUCCESS)
        }
    }
}

/// Exit codes: a flight error's own ([`FlyError::exit_code`]: 2 no heartbeat, 3 refused,
/// 4 telemetry lost or non-finite, 130 interrupted), 5 for a diverged flight (from
/// [`output::finish`]), 1 anything else.
pub fn exit_code(e: &anyhow::Error) -> u8 {
    e.downcast_ref::<FlyError>().map_or(1, FlyError::exit_code)
}
