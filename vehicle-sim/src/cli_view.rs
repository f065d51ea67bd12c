//! `vehicle-sim view FILE.tlog`: a replay in the browser; and the view server both it and
//! `--view` start.

use anyhow::{Context, Result};
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use vehicle_sim::view::http::{Source, ViewServer};

#[derive(clap::Args, Debug)]
pub struct ViewArgs {
    /// The .tlog to replay.
    file: PathBuf,
    /// Where to serve the page (port 0: the system chooses; the URL is printed on stdout).
    #[arg(long, value_name = "ADDR", default_value = "127.0.0.1:0")]
    view: SocketAddr,
}

/// Binds the view at `addr`, prints its URL on stdout, and serves it in the background for
/// as long as the process runs.
pub async fn serve(addr: SocketAddr, source: Source) -> Result<()> {
    let server = ViewServer::bind(addr, source).await.context("--view")?;
    let url = server.url();
    if !addr.ip().is_loopback() {
        tracing::warn!("view: serving {url} beyond this machine (read-only)");
    }
    tracing::info!("view: {url}");
    println!("view: {url}");
    tokio::spawn(server.run(std::future::pending::<()>()));
    Ok(())
}

/// The replay: read and fold the whole log, then serve it until Ctrl-C.
pub async fn run(args: ViewArgs) -> Result<()> {
    let bytes = std::fs::read(&args.file).with_context(|| format!("{}", args.file.display()))?;
    let replay = vehicle_sim::view::replay::from_tlog(&bytes)
        .with_context(|| format!("{}", args.file.display()))?;
    let vehicles = replay.frames.last().map_or(0, |f| f.vehicles.len());
    tracing::info!(
        "{}: {} records, {} vehicle(s), {:.1} s",
        args.file.display(),
        replay.records,
        vehicles,
        replay.duration
    );
    let file = args
        .file
        .file_name()
        .map_or_else(|| "replay".into(), |n| n.to_string_lossy().into_owned());
    let json: Arc<str> = serde_json::to_string(&replay)?.into();
    serve(args.view, Source::Replay { file, json }).await?;
    let _ = tokio::signal::ctrl_c().await;
    Ok(())
}
