//! What a person sees of a flight on stderr: one line per phase, and, in a real-time flight,
//! its progress (phase and time flown) — rewritten in place on a terminal, a line every
//! [`LOG_EVERY`] otherwise. Quiet by default (tests, library use); the binary turns it on.

use std::io::{IsTerminal, Write};
use std::time::{Duration, Instant};

/// How often a real-time flight's progress is shown on a terminal.
const LIVE_EVERY: Duration = Duration::from_millis(250);
/// ... and written as a line when stderr is not a terminal.
const LOG_EVERY: Duration = Duration::from_secs(10);

/// Whether a flight speaks to a person.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Console {
    /// Says nothing.
    #[default]
    Quiet,
    /// Phase lines on stderr, and progress in real time.
    Phases,
}

/// The console of one flight.
#[derive(Debug)]
pub(super) struct Speaker {
    console: Console,
    terminal: bool,
    shown: Option<Instant>,
    live: bool,
}

impl Speaker {
    pub fn new(console: Console) -> Self {
        Self {
            console,
            terminal: std::io::stderr().is_terminal(),
            shown: None,
            live: false,
        }
    }

    /// One phase line.
    pub fn phase(&mut self, text: &str) {
        if self.console == Console::Quiet {
            return;
        }
        self.end_live();
        eprintln!("  {text}");
    }

    /// Progress of a real-time segment: `name`, `t` of `duration` s flown.
    pub fn progress(&mut self, name: &str, t: f64, duration: f64) {
        if self.console == Console::Quiet {
            return;
        }
        let every = if self.terminal { LIVE_EVERY } else { LOG_EVERY };
        if self.shown.is_some_and(|s| s.elapsed() < every) {
            return;
        }
        self.shown = Some(Instant::now());
        if self.terminal {
            eprint!("\r  {name:<10} {t:6.1} / {duration:.1} s");
            let _ = std::io::stderr().flush();
            self.live = true;
        } else {
            eprintln!("  {name}: {t:.0} / {duration:.0} s");
        }
    }

    /// Ends a live progress line before other output.
    fn end_live(&mut self) {
        if self.live {
            eprintln!();
            self.live = false;
        }
    }
}

impl Drop for Speaker {
    fn drop(&mut self) {
        self.end_live();
    }
}
