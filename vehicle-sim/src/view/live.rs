//! The live feed: every [`SAMPLE_PERIOD`] of wall time the board's frames become one
//! server-sent event (`event: frame`), and a vehicle's changed lists one `event: plan`, each
//! serialised once for every browser. The events go through a bounded broadcast ring: a
//! browser that reads slowly skips to the newest (told by [`Subscription::next`], which then
//! hands it every vehicle's lists again), and nothing waits for it.

use super::plan::PlanView;
use super::track::VehicleFrame;
use super::Board;
use serde::Serialize;
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::broadcast;

/// How often the page is sent the board (25 Hz).
pub const SAMPLE_PERIOD: Duration = Duration::from_millis(40);
/// Events a browser may fall behind before it skips to the newest (1.3 s of frames).
pub const RING: usize = 32;

/// One `frame` event's data.
#[derive(Serialize)]
struct FrameEvent<'a> {
    vehicles: &'a [VehicleFrame],
}

/// An SSE event of `name` carrying `data` as JSON on one line.
pub fn event(name: &str, data: &impl Serialize) -> Arc<str> {
    let json = serde_json::to_string(data).unwrap_or_else(|_| "null".into());
    format!("event: {name}\ndata: {json}\n\n").into()
}

/// The live feed of one board.
#[derive(Debug)]
pub struct Feed {
    board: Arc<Board>,
    tx: broadcast::Sender<Arc<str>>,
}

/// What a browser's connection reads.
pub struct Subscription {
    feed: Arc<Feed>,
    rx: broadcast::Receiver<Arc<str>>,
    /// Events skipped because this browser fell behind.
    pub skipped: u64,
}

impl Feed {
    /// The feed of `board` (sampled by [`Feed::run`]).
    pub fn new(board: Arc<Board>) -> Arc<Self> {
        let (tx, _) = broadcast::channel(RING);
        Arc::new(Self { board, tx })
    }

    /// Every vehicle's lists, as `plan` events (what a browser is sent first).
    pub fn all_plans(&self) -> Vec<Arc<str>> {
        let mut seen = vec![u64::MAX; self.board.len()];
        self.board
            .plans_since(&mut seen)
            .iter()
            .map(|p| event("plan", p))
            .collect()
    }

    /// A new browser's subscription.
    pub fn subscribe(self: &Arc<Self>) -> Subscription {
        self.board.watched(true);
        Subscription {
            feed: Arc::clone(self),
            rx: self.tx.subscribe(),
            skipped: 0,
        }
    }

    /// Vehicles on the board.
    pub fn vehicles(&self) -> usize {
        self.board.len()
    }

    /// Browsers subscribed now.
    pub fn subscribers(&self) -> usize {
        self.tx.receiver_count()
    }

    /// One sample: the changed lists and the frames, sent if anyone is subscribed. `seen` and
    /// `frames` are the sampler's (reused).
    pub fn sample(&self, seen: &mut Vec<u64>, frames: &mut Vec<VehicleFrame>) {
        if self.tx.receiver_count() == 0 {
            return;
        }
        let plans: Vec<PlanView> = self.board.plans_since(seen);
        for p in &plans {
            let _ = self.tx.send(event("plan", p));
        }
        self.board.frames(frames);
        let _ = self
            .tx
            .send(event("frame", &FrameEvent { vehicles: frames }));
    }

    /// Samples every [`SAMPLE_PERIOD`] until `shutdown`.
    pub async fn run(self: Arc<Self>, shutdown: impl std::future::Future) {
        tokio::pin!(shutdown);
        let mut tick = tokio::time::interval(SAMPLE_PERIOD);
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
        let (mut seen, mut frames) = (Vec::new(), Vec::new());
        // A browser is handed every vehicle's lists when it connects: only changes after now.
        let _ = self.board.plans_since(&mut seen);
        loop {
            tokio::select! {
                _ = &mut shutdown => return,
                _ = tick.tick() => self.sample(&mut seen, &mut frames),
            }
        }
    }
}

impl Drop for Subscription {
    fn drop(&mut self) {
        self.feed.board.watched(false);
    }
}

impl Subscription {
    /// Takes every event waiting without waiting (benchmarks: a browser keeping up); how many.
    pub fn drain(&mut self) -> usize {
        let mut n = 0;
        while self.rx.try_recv().is_ok() {
            n += 1;
        }
        n
    }

    /// The next events to write: one event, or (after falling behind) every vehicle's lists and
    /// then the newest. `None`: the feed has ended.
    pub async fn next(&mut self) -> Option<Vec<Arc<str>>> {
        match self.rx.recv().await {
            Ok(e) => Some(vec![e]),
            Err(broadcast::error::RecvError::Lagged(n)) => {
                self.skipped += n;
                Some(self.feed.all_plans())
            }
            Err(broadcast::error::RecvError::Closed) => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::home::Home;
    use mavlink::dialects::common::*;

    #[tokio::test]
    async fn a_browser_that_falls_behind_skips_to_the_newest_and_gets_the_lists_again() {
        let board = Board::new(&[(1, Home::default())]);
        let mut p = board.publisher(0, 1, Home::default());
        let feed = Feed::new(Arc::clone(&board));
        let (mut seen, mut frames) = (Vec::new(), Vec::new());
        feed.sample(&mut seen, &mut frames);
        let mut slow = feed.subscribe();
        let mut fast = feed.subscribe();
        for k in 1..=RING + 10 {
            let m = MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
                time_boot_ms: k as u32,
                ..Default::default()
            });
            p.publish(k as f64, std::time::Instant::now(), [&m], None);
            feed.sample(&mut seen, &mut frames);
            let got = fast.next().await.unwrap();
            assert!(
                got[0].contains(&format!("\"t\":{}", k as f64 * 1e-3)),
                "{}",
                got[0]
            );
        }
        // The slow one lost the oldest: told, handed the lists, then the newest in order.
        let got = slow.next().await.unwrap();
        assert!(slow.skipped >= 10, "{}", slow.skipped);
        assert!(got.iter().all(|e| e.starts_with("event: plan")), "{got:?}");
        let mut last = String::new();
        while let Ok(e) = slow.rx.try_recv() {
            last = e.to_string();
        }
        assert!(
            last.contains(&format!("\"t\":{}", (RING + 10) as f64 * 1e-3)),
            "{last}"
        );
    }

    #[test]
    fn nothing_is_serialised_without_a_browser() {
        let board = Board::new(&[(1, Home::default())]);
        let feed = Feed::new(board);
        let (mut seen, mut frames) = (Vec::new(), Vec::new());
        feed.sample(&mut seen, &mut frames);
        assert!(seen.is_empty(), "the board was not even read");
    }
}
