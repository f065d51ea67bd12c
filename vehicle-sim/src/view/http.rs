//! The view's HTTP server: read-only, a handful of fixed routes, bounded in every way.
//!
//! | route | what |
//! |---|---|
//! | `GET /` | the page (built into the binary) |
//! | `GET /app.js` | its script |
//! | `GET /info` | `{"mode": "live", "vehicles": N}` or `{"mode": "replay", "file": ...}` |
//! | `GET /events` | live: server-sent events (`plan`, then `frame` at 25 Hz) |
//! | `GET /replay.json` | replay: the whole timeline |
//!
//! Anything else is 404, a method other than GET or HEAD 405, a request over 8 KiB or slower
//! than 5 s is dropped, a `Host` that is not an address or `localhost` is 403 (so a web page
//! elsewhere cannot read the view through DNS rebinding), and at most [`MAX_CONNECTIONS`] are
//! served at once. Nothing here reaches a vehicle but the board it reads.

use super::live::Feed;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpListener, TcpStream};

/// The page.
const INDEX_HTML: &str = include_str!("page/index.html");
/// Its script.
const APP_JS: &str = include_str!("page/app.js");
/// Connections served at once, at most (more are closed at once).
pub const MAX_CONNECTIONS: usize = 32;
/// A request's head, at most, bytes.
const MAX_REQUEST: usize = 8 * 1024;
/// A request must have arrived whole within this.
const REQUEST_TIMEOUT: Duration = Duration::from_secs(5);
/// A write that does not finish within this ends the connection (a browser that stopped
/// reading: a tab in the background still reads its events).
pub const WRITE_TIMEOUT: Duration = Duration::from_secs(5);
/// The kernel's send buffer of a live stream, bytes (Linux doubles it): what a browser that
/// stopped reading holds of ours before its writes wait, instead of megabytes.
const STREAM_SEND_BUFFER: usize = 64 * 1024;

/// What the server shows.
#[derive(Debug, Clone)]
pub enum Source {
    /// The process's vehicles, live.
    Live(Arc<Feed>),
    /// A replay: its file's name and the timeline as JSON.
    Replay {
        /// The `.tlog`'s file name.
        file: String,
        /// [`super::replay::Replay`] serialised.
        json: Arc<str>,
    },
}

/// Counters of the view server.
#[derive(Debug, Default)]
pub struct ViewStats {
    /// Requests answered (any status).
    pub requests: AtomicU64,
    /// Live events a slow browser skipped (it got the newest instead).
    pub events_skipped: AtomicU64,
    /// Connections closed because the server was full, a request was bad or too slow, or a
    /// browser stopped reading.
    pub dropped: AtomicU64,
}

/// A bound view server.
pub struct ViewServer {
    listener: TcpListener,
    source: Source,
    stats: Arc<ViewStats>,
}

impl ViewServer {
    /// Binds `addr` (port 0: the system chooses; see [`Self::url`]).
    pub async fn bind(addr: SocketAddr, source: Source) -> Result<Self, crate::Error> {
        let listener = TcpListener::bind(addr).await.map_err(|e| {
            crate::Error::Protocol(protocol::Error::io(format!("view: bind {addr}"), e))
        })?;
        Ok(Self {
            listener,
            source,
            stats: Arc::default(),
        })
    }

    /// The page's address.
    pub fn url(&self) -> String {
        match self.listener.local_addr() {
            Ok(a) => format!("http://{a}/"),
            Err(_) => "http://?/".into(),
        }
    }

    /// The server's counters.
    pub fn stats(&self) -> Arc<ViewStats> {
        Arc::clone(&self.stats)
    }

    /// Serves until `shutdown` completes (and runs the live sampler meanwhile).
    pub async fn run(self, shutdown: impl std::future::Future) {
        tokio::pin!(shutdown);
        let (stop, stopped) = tokio::sync::watch::channel(false);
        if let Source::Live(feed) = &self.source {
            let mut stopped = stopped.clone();
            tokio::spawn(Arc::clone(feed).run(async move {
                let _ = stopped.wait_for(|s| *s).await;
            }));
        }
        let permits = Arc::new(tokio::sync::Semaphore::new(MAX_CONNECTIONS));
        loop {
            let accepted = tokio::select! {
                _ = &mut shutdown => break,
                a = self.listener.accept() => a,
            };
            let Ok((stream, _)) = accepted else { continue };
            let Ok(permit) = Arc::clone(&permits).try_acquire_owned() else {
                self.stats.dropped.fetch_add(1, Ordering::Relaxed);
                continue;
            };
            let (source, stats) = (self.source.clone(), Arc::clone(&self.stats));
            let mut stopped = stopped.clone();
            tokio::spawn(async move {
                tokio::select! {
                    _ = serve(stream, &source, &stats) => {}
                    _ = stopped.wait_for(|s| *s) => {}
                }
                drop(permit);
            });
        }
        let _ = stop.send(true);
    }
}

/// A request as far as the routes care.
#[derive(Debug, PartialEq, Eq)]
struct Request {
    head: bool,
    path: String,
}

/// Why a request is refused: its status line.
#[derive(Debug, PartialEq, Eq)]
enum Refusal {
    BadRequest,
    Forbidden,
    NotFound,
    MethodNotAllowed,
}

impl Refusal {
    fn status(&self) -> &'static str {
        match self {
            Refusal::BadRequest => "400 Bad Request",
            Refusal::Forbidden => "403 Forbidden",
            Refusal::NotFound => "404 Not Found",
            Refusal::MethodNotAllowed => "405 Method Not Allowed",
        }
    }
}

/// Whether a `Host` header names this machine by address or as `localhost`.
fn host_allowed(host: &str) -> bool {
    let name = match host.strip_prefix('[') {
        Some(v6) => v6.split(']').next().unwrap_or(""),
        None => host.rsplit_once(':').map_or(host, |(h, _)| h),
    };
    name.eq_ignore_ascii_case("localhost") || name.parse::<std::net::IpAddr>().is_ok()
}

/// Parses a whole request head (no side effects).
fn parse(buf: &[u8]) -> Result<Option<Request>, Refusal> {
    let mut headers = [httparse::EMPTY_HEADER; 32];
    let mut r = httparse::Request::new(&mut headers);
    match r.parse(buf) {
        Ok(httparse::Status::Partial) => return Ok(None),
        Ok(httparse::Status::Complete(_)) => {}
        Err(_) => return Err(Refusal::BadRequest),
    }
    let head = match r.method {
        Some("GET") => false,
        Some("HEAD") => true,
        _ => return Err(Refusal::MethodNotAllowed),
    };
    for h in r.headers.iter() {
        if h.name.eq_ignore_ascii_case("host") {
            let host = std::str::from_utf8(h.value).map_err(|_| Refusal::BadRequest)?;
            if !host_allowed(host.trim()) {
                return Err(Refusal::Forbidden);
            }
        }
    }
    let path = r.path.unwrap_or("/");
    let path = path.split('?').next().unwrap_or("/").to_string();
    Ok(Some(Request { head, path }))
}

/// Reads one request head within the limits.
async fn read_request(stream: &mut TcpStream) -> Result<Request, Refusal> {
    let mut buf = Vec::with_capacity(1024);
    let mut chunk = [0u8; 1024];
    let read = async {
        loop {
            let n = stream
                .read(&mut chunk)
                .await
                .map_err(|_| Refusal::BadRequest)?;
            if n == 0 {
                return Err(Refusal::BadRequest);
            }
            buf.extend_from_slice(&chunk[..n]);
            if let Some(r) = parse(&buf)? {
                return Ok(r);
            }
            if buf.len() > MAX_REQUEST {
                return Err(Refusal::BadRequest);
            }
        }
    };
    tokio::time::timeout(REQUEST_TIMEOUT, read)
        .await
        .unwrap_or(Err(Refusal::BadRequest))
}

/// The response head for a body of `len` bytes (`None`: a stream).
fn response_head(status: &str, content_type: &str, len: Option<usize>) -> String {
    let length = len.map_or(String::new(), |n| format!("Content-Length: {n}\r\n"));
    format!(
        "HTTP/1.1 {status}\r\nContent-Type: {content_type}\r\n{length}Cache-Control: no-store\r\n\
         X-Content-Type-Options: nosniff\r\n\
         Content-Security-Policy: default-src 'self'; style-src 'self' 'unsafe-inline'; img-src 'self' data:\r\n\
         Connection: close\r\n\r\n"
    )
}

async fn write(stream: &mut TcpStream, bytes: &[u8]) -> bool {
    matches!(
        tokio::time::timeout(WRITE_TIMEOUT, stream.write_all(bytes)).await,
        Ok(Ok(()))
    )
}

/// One connection: one request, one response (or the live stream).
async fn serve(mut stream: TcpStream, source: &Source, stats: &ViewStats) {
    let _ = stream.set_nodelay(true);
    let request = read_request(&mut stream).await;
    stats.requests.fetch_add(1, Ordering::Relaxed);
    let (status, kind, body): (&str, &str, std::borrow::Cow<str>) = match (&request, source) {
        (Err(refusal), _) => {
            stats.dropped.fetch_add(1, Ordering::Relaxed);
            (refusal.status(), "text/plain", refusal.status().into())
        }
        (Ok(r), _) if r.path == "/" || r.path == "/index.html" => {
            ("200 OK", "text/html; charset=utf-8", INDEX_HTML.into())
        }
        (Ok(r), _) if r.path == "/app.js" => {
            ("200 OK", "text/javascript; charset=utf-8", APP_JS.into())
        }
        (Ok(r), Source::Live(feed)) if r.path == "/info" => {
            let info = serde_json::json!({"mode": "live", "vehicles": feed.vehicles()});
            ("200 OK", "application/json", info.to_string().into())
        }
        (Ok(r), Source::Replay { file, .. }) if r.path == "/info" => {
            let info = serde_json::json!({"mode": "replay", "file": file});
            ("200 OK", "application/json", info.to_string().into())
        }
        (Ok(r), Source::Replay { json, .. }) if r.path == "/replay.json" => {
            ("200 OK", "application/json", json.as_ref().into())
        }
        (Ok(r), Source::Live(feed)) if r.path == "/events" => {
            let head = r.head;
            return stream_events(stream, feed, head, stats).await;
        }
        (Ok(_), _) => (
            Refusal::NotFound.status(),
            "text/plain",
            Refusal::NotFound.status().into(),
        ),
    };
    let head = response_head(status, kind, Some(body.len()));
    if write(&mut stream, head.as_bytes()).await
        && !matches!(&request, Ok(r) if r.head)
        && write(&mut stream, body.as_bytes()).await
    {
        let _ = stream.shutdown().await;
    }
}

/// The live stream: every vehicle's lists, then events as they come, until the browser goes.
async fn stream_events(mut stream: TcpStream, feed: &Arc<Feed>, head: bool, stats: &ViewStats) {
    let mut sub = feed.subscribe();
    let _ = socket2::SockRef::from(&stream).set_send_buffer_size(STREAM_SEND_BUFFER);
    let first = response_head("200 OK", "text/event-stream", None);
    if !write(&mut stream, first.as_bytes()).await || head {
        return;
    }
    let mut batch = feed.all_plans();
    loop {
        for e in &batch {
            if !write(&mut stream, e.as_bytes()).await {
                tracing::info!("view: a browser stopped reading; its stream is closed");
                stats.dropped.fetch_add(1, Ordering::Relaxed);
                return;
            }
        }
        let before = sub.skipped;
        match sub.next().await {
            Some(next) => batch = next,
            None => return,
        }
        stats
            .events_skipped
            .fetch_add(sub.skipped - before, Ordering::Relaxed);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn requests_are_parsed_and_refused_as_they_should_be() {
        let get = parse(b"GET /app.js?x=1 HTTP/1.1\r\nHost: 127.0.0.1:8080\r\n\r\n");
        assert_eq!(
            get,
            Ok(Some(Request {
                head: false,
                path: "/app.js".into()
            }))
        );
        assert_eq!(parse(b"GET / HTTP/1.1\r\nHost: 127.0"), Ok(None), "partial");
        assert_eq!(
            parse(b"POST /events HTTP/1.1\r\n\r\n"),
            Err(Refusal::MethodNotAllowed)
        );
        assert_eq!(
            parse(b"GET / HTTP/1.1\r\nHost: evil.example:80\r\n\r\n"),
            Err(Refusal::Forbidden)
        );
        assert_eq!(parse(b"\x00\x01garbage\r\n\r\n"), Err(Refusal::BadRequest));
        assert!(parse(b"GET / HTTP/1.1\r\nHost: [::1]:9\r\n\r\n")
            .unwrap()
            .is_some());
        assert!(parse(b"GET / HTTP/1.1\r\nHost: localhost\r\n\r\n")
            .unwrap()
            .is_some());
    }

    #[test]
    fn hosts() {
        assert!(host_allowed("127.0.0.1"));
        assert!(host_allowed("127.0.0.1:80"));
        assert!(host_allowed("LOCALHOST:1"));
        assert!(host_allowed("[::1]:80"));
        assert!(!host_allowed("localhost.evil.example"));
        assert!(!host_allowed("example.com:80"));
    }
}
