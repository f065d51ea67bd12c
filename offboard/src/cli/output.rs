//! Finished flights reported: a line each for people on stderr, CSV, Fig. 3 and JSON under a
//! folder, the table or one JSON object on stdout, and the exit code.

use anyhow::{Context, Result};
use offboard::fly::{FlightReport, FlightSummary, Flights, FlyConfig};
use offboard::{plot, report, EXIT_DIVERGED};
use std::path::Path;
use std::process::ExitCode;

/// Resolves when Ctrl-C is pressed (a flight then lands).
pub async fn ctrl_c() {
    let _ = tokio::signal::ctrl_c().await;
    tracing::warn!("Ctrl-C: landing");
}

/// Reports finished flights (stderr lines, files under `dir`, the table or JSON on stdout) and
/// picks the exit code: [`EXIT_DIVERGED`] if any diverged.
pub fn finish(
    flights: &[(FlyConfig, FlightReport)],
    json: bool,
    dir: Option<&Path>,
) -> Result<ExitCode> {
    let mut summaries = Vec::new();
    let mut diverged = false;
    for (config, r) in flights {
        let summary = FlightSummary::new(config, r);
        if let Some((t, why)) = r.divergence {
            diverged = true;
            eprintln!("offboard: {} diverged at t = {t:.2} s ({why}): stopped streaming, vehicle handed to LOITER", r.figures.name);
        }
        if let Some(dir) = dir {
            write_flight(dir, config, r, &summary)?;
        }
        if !json {
            eprintln!("{}", flight_line(r));
        }
        summaries.push(summary);
    }
    if json {
        match summaries.as_slice() {
            [one] => println!("{}", report::to_json(one)?),
            all => println!("{}", report::to_json(&Flights { flights: all })?),
        }
    } else if flights.len() == 1 {
        print!("{}", report::table(&[flights[0].1.figures.clone()]));
    }
    Ok(if diverged {
        ExitCode::from(EXIT_DIVERGED)
    } else {
        ExitCode::SUCCESS
    })
}

/// `lockstep` or `realtime`, as file names say it.
pub fn clock_name(config: &FlyConfig) -> &'static str {
    if config.lockstep {
        "lockstep"
    } else {
        "realtime"
    }
}

/// One flight's CSV, Fig. 3 (PNG, SVG) and JSON under `dir`.
fn write_flight(
    dir: &Path,
    config: &FlyConfig,
    r: &FlightReport,
    summary: &FlightSummary,
) -> Result<()> {
    let stem = format!("{}-{}", r.figures.name, clock_name(config));
    std::fs::create_dir_all(dir).with_context(|| dir.display().to_string())?;
    report::write_csv(&dir.join(format!("{stem}.csv")), &r.samples)?;
    let title = format!(
        "{stem}: {}, {:?} setpoints over MAVLink",
        config.controller.law.title(),
        config.setpoint
    );
    plot::fig3(dir, &stem, &title, &r.samples)?;
    let pretty = serde_json::to_string_pretty(&serde_json::to_value(summary)?)?;
    std::fs::write(dir.join(format!("{stem}.json")), pretty)?;
    eprintln!("wrote {}/{stem}.{{csv,png,svg,json}}", dir.display());
    Ok(())
}

/// A flight's figures in one line for people.
fn flight_line(r: &FlightReport) -> String {
    format!(
        "{}: pos RMS {:.4} m, max {:.4} m, overshoot {}, wall {:.1} s{}",
        r.figures.name,
        r.figures.pos_rms_m,
        r.figures.pos_max_m,
        r.figures
            .overshoot_m
            .map_or_else(|| "-".to_string(), |o| format!("{o:.4} m")),
        r.wall_s,
        r.jitter_ms
            .map(|(a, b)| format!(", control period jitter p50 {a:.3} ms p99 {b:.3} ms"))
            .unwrap_or_default()
    )
}
