//! `offboard sweep`: one scenario over a grid of key values across the cores (or one shard of
//! it), and `sweep merge`: the shards' JSON joined into the result of one run. Tables, JSON, CSV,
//! and a curve (one key) or a heat map (two keys).

use super::args::{Gains, ScenarioArgs};
use anyhow::{bail, Context, Result};
use clap::{Args, Subcommand};
use offboard::scenario::{Override, Source};
use offboard::sweep::{self, Axis, CaseResult, Shard, Sweep, SweepResult};
use offboard::{plot, report};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// `offboard sweep`'s arguments.
#[derive(Args, Debug)]
#[command(args_conflicts_with_subcommands = true)]
pub struct SweepArgs {
    #[command(subcommand)]
    merge: Option<SweepCommand>,
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// A varied key: KEY=v1,v2,... or KEY=start:stop:step (repeat for a grid).
    #[arg(long, value_name = "KEY=VALUES")]
    vary: Vec<Axis>,
    #[command(flatten)]
    gains: Gains,
    /// Simulated time of each case, s.
    #[arg(long)]
    duration: Option<f64>,
    /// Worker threads (default: one per core).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Run only part K of N (K from 0): the cases i with i mod N = K.
    #[arg(long, value_name = "K/N")]
    shard: Option<Shard>,
    #[command(flatten)]
    output: SweepOutput,
}

/// Where a sweep's result goes.
#[derive(Args, Debug)]
struct SweepOutput {
    /// Print exactly one JSON object {"cases":[...]} instead of the table.
    #[arg(long)]
    json: bool,
    /// Directory for sweep.csv, sweep.json and the plots (default target/sweep/<scenario>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Do not write CSV, JSON or plots.
    #[arg(long)]
    no_plots: bool,
}

#[derive(Subcommand, Debug)]
enum SweepCommand {
    /// Join the --json output of a sweep's shards into the result of one run.
    Merge {
        /// The shards' JSON files.
        #[arg(required = true)]
        files: Vec<PathBuf>,
        #[command(flatten)]
        output: SweepOutput,
    },
}

/// Runs the grid (or its shard), or merges shards.
pub fn run(args: SweepArgs) -> Result<ExitCode> {
    if let Some(SweepCommand::Merge { files, output }) = args.merge {
        merge(&files, &output)?;
        return Ok(ExitCode::SUCCESS);
    }
    if args.vary.is_empty() {
        bail!("give at least one --vary KEY=VALUES");
    }
    let source = args.scenario.source(Source::paper())?;
    let mut fixed = args.gains.overrides()?;
    if let Some(d) = args.duration {
        fixed.push(Override::new("duration", d));
    }
    fixed.extend(args.scenario.set.iter().cloned());
    let name = source.scenario(&fixed)?.name;
    let sweep = Sweep {
        source,
        fixed,
        axes: args.vary.clone(),
    };
    sweep.check()?;
    let indices = sweep.indices(args.shard);
    let bar = progress_bar(indices.len());
    let wall = std::time::Instant::now();
    let result = sweep.run(&indices, args.threads, &|| bar.inc(1))?;
    bar.finish_and_clear();
    eprintln!(
        "sweep: {} cases in {:.2} s on {} threads",
        result.cases.len(),
        wall.elapsed().as_secs_f64(),
        if args.threads == 0 {
            rayon::current_num_threads()
        } else {
            args.threads
        }
    );
    let keys: Vec<String> = sweep.axes.iter().map(|a| a.key.clone()).collect();
    output(&result, &keys, &args.output, &name)?;
    Ok(ExitCode::SUCCESS)
}

/// `sweep merge FILES...`: the shards joined, plotted by their grid order.
fn merge(files: &[PathBuf], output_to: &SweepOutput) -> Result<()> {
    let parts = files
        .iter()
        .map(|f| {
            let text = std::fs::read_to_string(f).with_context(|| f.display().to_string())?;
            serde_json::from_str::<SweepResult>(&text)
                .with_context(|| format!("{}: not the JSON of `sweep --json`", f.display()))
        })
        .collect::<Result<Vec<_>>>()?;
    let merged = sweep::merge(&parts)?;
    output(&merged, &sweep::grid_order(&merged), output_to, "merged")
}

/// A bar on a terminal, nothing otherwise.
fn progress_bar(len: usize) -> indicatif::ProgressBar {
    use std::io::IsTerminal;
    let bar = if std::io::stderr().is_terminal() {
        indicatif::ProgressBar::new(len as u64)
    } else {
        indicatif::ProgressBar::hidden()
    };
    if let Ok(style) =
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} cases, {elapsed} (eta {eta})")
    {
        bar.set_style(style);
    }
    bar
}

/// Prints the sweep (table or JSON) and writes CSV, JSON and the plot of the varied `keys`
/// (slowest first) under the output folder.
fn output(result: &SweepResult, keys: &[String], output: &SweepOutput, name: &str) -> Result<()> {
    if output.json {
        println!("{}", report::to_json(result)?);
    } else {
        print!("{}", sweep::table(result));
    }
    if output.no_plots {
        return Ok(());
    }
    let dir = output
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("target/sweep").join(name));
    std::fs::create_dir_all(&dir).with_context(|| dir.display().to_string())?;
    std::fs::write(dir.join("sweep.csv"), sweep::to_csv(result))?;
    std::fs::write(dir.join("sweep.json"), report::to_json(result)?)?;
    plots(&dir, result, keys, name)?;
    eprintln!("sweep: wrote {}/sweep.{{csv,json,png,svg}}", dir.display());
    Ok(())
}

/// A curve for one numeric key, a heat map for a full two-key grid.
fn plots(dir: &Path, result: &SweepResult, keys: &[String], name: &str) -> Result<()> {
    let title = format!("sweep of {name} over {}", keys.join(" x "));
    let value = |c: &CaseResult, k: &str| c.params.get(k).cloned().unwrap_or_default();
    match keys {
        [k] => {
            let points: Vec<_> = result
                .cases
                .iter()
                .filter_map(|c| value(c, k).as_f64().map(|x| (x, &c.figures)))
                .collect();
            if points.len() == result.cases.len() {
                plot::sweep_curves(dir, "sweep", &title, k, &points)?;
            } else {
                eprintln!("sweep: {k} is not numeric: no plot");
            }
        }
        // The first key varies slowest; the heat map puts it on y.
        [kx, ky] => match sweep::heatmap_axes(result, kx, ky) {
            Some((xs, ys)) => {
                let figures: Vec<_> = result.cases.iter().map(|c| &c.figures).collect();
                plot::sweep_heatmap(dir, "sweep", &title, (ky, &xs), (kx, &ys), &figures)?;
            }
            None => eprintln!("sweep: not a full grid (a shard?): no heat map"),
        },
        _ => eprintln!("sweep: {} keys: CSV and JSON only", keys.len()),
    }
    Ok(())
}
