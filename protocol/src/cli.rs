//! What both binaries share on the command line (the `cli` feature; the libraries never call
//! it): logging to stderr, the runtime for a job, lists of numbers in one argument.

/// What both binaries' `--version` prints: the version and the commit they were built from.
pub const VERSION: &str = concat!(
    env!("CARGO_PKG_VERSION"),
    " (commit ",
    env!("ZUO_COMMIT"),
    ")"
);

/// Whether to colour what goes to a stream that `is_terminal`: only on a terminal, and never
/// with `NO_COLOR` set to anything but empty (no-color.org's rule).
pub fn colour(is_terminal: bool, no_color: Option<std::ffi::OsString>) -> bool {
    is_terminal && no_color.is_none_or(|v| v.is_empty())
}

/// Logs to stderr at `default` (`warn`, `info`, ...) unless `RUST_LOG` says otherwise; colours
/// only on a terminal, and not with `NO_COLOR`.
pub fn init_tracing(default: &str) {
    use std::io::IsTerminal;
    let ansi = colour(
        std::io::stderr().is_terminal(),
        std::env::var_os("NO_COLOR"),
    );
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| default.into()),
        )
        .with_ansi(ansi)
        .with_writer(std::io::stderr)
        .init();
}

/// The runtime for a job with `tasks` concurrent tasks: one vehicle or one flight runs on the
/// current thread, so a datagram wakes the task that reads it directly (no hand-over between an
/// I/O thread and a worker, which doubles a lockstep round trip); several get a multi-thread
/// runtime with `workers` threads (0: one per core).
pub fn runtime(tasks: usize, workers: usize) -> std::io::Result<tokio::runtime::Runtime> {
    let mut b = if tasks <= 1 {
        tokio::runtime::Builder::new_current_thread()
    } else {
        let mut b = tokio::runtime::Builder::new_multi_thread();
        if workers > 0 {
            b.worker_threads(workers);
        }
        b
    };
    b.enable_all().build()
}

/// Comma-separated numbers (`2`, `1,2,3`, ` 0.5 , 1e-3`), as many as one of `counts` allows.
pub fn parse_numbers(s: &str, counts: &[usize]) -> Result<Vec<f64>, String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>().map_err(|e| format!("{x:?}: {e}")))
        .collect::<Result<_, _>>()?;
    if counts.contains(&v.len()) {
        Ok(v)
    } else {
        let counts: Vec<String> = counts.iter().map(|c| c.to_string()).collect();
        Err(format!(
            "expected {} comma-separated numbers, got {}",
            counts.join(" or "),
            v.len()
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_color_turns_colours_off_and_an_empty_one_does_not() {
        assert!(colour(true, None));
        assert!(!colour(false, None), "not a terminal");
        assert!(!colour(true, Some("1".into())));
        assert!(colour(true, Some("".into())), "NO_COLOR= (empty) is unset");
        assert!(VERSION.contains("(commit "), "{VERSION}");
    }

    #[test]
    fn numbers_are_counted_and_named_when_bad() {
        assert_eq!(parse_numbers("2", &[1, 3]), Ok(vec![2.0]));
        assert_eq!(
            parse_numbers(" 1, 2 ,3e0", &[1, 3]),
            Ok(vec![1.0, 2.0, 3.0])
        );
        let e = parse_numbers("1,2", &[1, 3]).unwrap_err();
        assert!(e.contains("1 or 3") && e.contains("got 2"), "{e}");
        let e = parse_numbers("1,x,3", &[3]).unwrap_err();
        assert!(e.starts_with("\"x\""), "{e}");
    }

    #[test]
    fn one_task_runs_on_the_current_thread() {
        let rt = runtime(1, 0).unwrap();
        assert_eq!(
            rt.handle().runtime_flavor(),
            tokio::runtime::RuntimeFlavor::CurrentThread
        );
        let rt = runtime(3, 2).unwrap();
        assert_eq!(
            rt.handle().runtime_flavor(),
            tokio::runtime::RuntimeFlavor::MultiThread
        );
    }
}
