//! The plants of a `VecPlant` stepped over the cores: chunks of [`CHUNK`] plants, one
//! contiguous segment of them a thread (the calling thread's first, then one helper thread a
//! further core). A thread steps its own segment front to back, then takes what is left of the
//! others from their back ends, so a thread that finishes early (or starts late) takes more,
//! and a chunk mostly stays with the thread (and the core's cache) it had the round before.
//! Each chunk is behind its own lock and claimed by one thread a round; no plant is shared
//! while it steps.
//!
//! Why not a pool: a pool's idle workers and its waiting caller sleep, and waking a thread on
//! this kind of virtual machine costs tens of microseconds, as long as stepping a thousand
//! plants. A helper here instead polls for its next round for [`SPIN`] after each one (a
//! stepping loop calls again well within that), and only then blocks.

use crate::args::{state_row, STATE_LEN};
use crate::plant::advance;
use nalgebra::Vector4;
use plant::Body;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{channel, Receiver, Sender, TryRecvError};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How long a helper polls for its next round before it blocks.
pub const SPIN: Duration = Duration::from_millis(2);

/// Plants a chunk: what one thread steps at a time.
pub const CHUNK: usize = 32;

/// Below this many plants everything is stepped on the calling thread.
pub const PARALLEL_FROM: usize = 2 * CHUNK;

/// A chunk of plants and their states after the last round (13 floats a plant).
struct Chunk {
    bodies: Vec<Body>,
    states: Vec<f64>,
}

/// One call's work: every plant's command (4 floats, rad/s), `dt` (s), the steps, which chunks
/// are claimed, and how many threads share them.
struct Round {
    commands: Vec<f64>,
    dt: f64,
    steps: usize,
    taken: Vec<AtomicBool>,
    threads: usize,
}

impl Round {
    /// Thread `t`'s own chunks.
    fn segment(&self, t: usize) -> std::ops::Range<usize> {
        let n = self.taken.len();
        t * n / self.threads..(t + 1) * n / self.threads
    }
}

type Chunks = Arc<Vec<Mutex<Chunk>>>;

fn lock(c: &Mutex<Chunk>) -> MutexGuard<'_, Chunk> {
    // A chunk's lock is only poisoned if stepping panicked; its plants are still whole.
    c.lock().unwrap_or_else(|e| e.into_inner())
}

/// Thread `t`'s share of `round`: its own segment front to back, then the others' from their
/// back ends, each chunk stepped by whoever claims it first, until a claimed one is met.
fn work(t: usize, chunks: &[Mutex<Chunk>], round: &Round) {
    for i in round.segment(t) {
        if !claim_and_step(i, chunks, round) {
            break;
        }
    }
    for d in 1..round.threads {
        for i in round.segment((t + d) % round.threads).rev() {
            if !claim_and_step(i, chunks, round) {
                break;
            }
        }
    }
}

/// Steps chunk `i` if nobody has claimed it this round; whether it did.
fn claim_and_step(i: usize, chunks: &[Mutex<Chunk>], round: &Round) -> bool {
    if round.taken[i].swap(true, Ordering::AcqRel) {
        return false;
    }
    let mut c = lock(&chunks[i]);
    let c = &mut *c;
    let first = i * CHUNK;
    c.states.clear();
    for (k, b) in c.bodies.iter_mut().enumerate() {
        let w = &round.commands[4 * (first + k)..4 * (first + k) + 4];
        advance(
            b,
            &Vector4::new(w[0], w[1], w[2], w[3]),
            round.dt,
            round.steps,
        );
        c.states.extend_from_slice(&state_row(&b.plant.state));
    }
    true
}

/// Waits for the next message: polls for `spin`, then blocks. `None` once the other side is
/// gone.
fn next<T>(rx: &Receiver<T>, spin: Duration) -> Option<T> {
    let start = Instant::now();
    let mut polls = 0u32;
    loop {
        match rx.try_recv() {
            Ok(x) => return Some(x),
            Err(TryRecvError::Disconnected) => return None,
            Err(TryRecvError::Empty) => {}
        }
        polls = polls.wrapping_add(1);
        if polls.is_multiple_of(256) && start.elapsed() > spin {
            return rx.recv().ok();
        }
        std::hint::spin_loop();
    }
}

/// A helper thread and its two channels.
struct Helper {
    rounds: Option<Sender<Arc<Round>>>,
    /// In a mutex only to be `Sync`, as a Python object must be (one caller steps at a time).
    done: Mutex<Receiver<()>>,
    thread: Option<JoinHandle<()>>,
}

impl Helper {
    fn start(t: usize, chunks: Chunks) -> std::io::Result<Self> {
        let (rounds, round_rx) = channel::<Arc<Round>>();
        let (done_tx, done) = channel::<()>();
        let thread = std::thread::Builder::new()
            .name("zuo_quad-vecplant".into())
            .spawn(move || {
                while let Some(round) = next(&round_rx, SPIN) {
                    work(t, &chunks, &round);
                    if done_tx.send(()).is_err() {
                        return;
                    }
                }
            })?;
        Ok(Self {
            rounds: Some(rounds),
            done: Mutex::new(done),
            thread: Some(thread),
        })
    }
}

impl Drop for Helper {
    fn drop(&mut self) {
        self.rounds = None; // the helper sees its channel closed and returns
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// The plants in chunks, and a helper a further core.
pub struct Lanes {
    chunks: Chunks,
    helpers: Vec<Helper>,
    n: usize,
}

impl Lanes {
    /// `bodies` in chunks, with a helper for every core but the caller's
    /// (`ZUO_QUAD_THREADS` in the environment says how many threads to use instead); no
    /// helper below [`PARALLEL_FROM`] plants, or where no thread can be started.
    pub fn new(bodies: Vec<Body>) -> Self {
        let n = bodies.len();
        let mut chunks = Vec::with_capacity(n.div_ceil(CHUNK));
        let mut rest = bodies.into_iter().peekable();
        while rest.peek().is_some() {
            let bodies: Vec<Body> = rest.by_ref().take(CHUNK).collect();
            let states = Vec::with_capacity(bodies.len() * STATE_LEN);
            chunks.push(Mutex::new(Chunk { bodies, states }));
        }
        let chunks = Arc::new(chunks);
        let threads = std::env::var("ZUO_QUAD_THREADS")
            .ok()
            .and_then(|v| v.parse::<usize>().ok())
            .filter(|t| *t >= 1)
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |c| c.get()));
        let wanted = if n < PARALLEL_FROM {
            0
        } else {
            (threads - 1).min(chunks.len() - 1)
        };
        let helpers = (1..=wanted)
            .map_while(|t| Helper::start(t, chunks.clone()).ok())
            .collect();
        Self { chunks, helpers, n }
    }

    /// How many plants.
    pub fn len(&self) -> usize {
        self.n
    }

    /// `f(i, plant)` for every plant in order.
    pub fn visit(&self, mut f: impl FnMut(usize, &Body)) {
        for (k, c) in self.chunks.iter().enumerate() {
            for (j, b) in lock(c).bodies.iter().enumerate() {
                f(k * CHUNK + j, b);
            }
        }
    }

    /// `f(plant i)`.
    pub fn with_mut<R>(&mut self, i: usize, f: impl FnOnce(&mut Body) -> R) -> R {
        f(&mut lock(&self.chunks[i / CHUNK]).bodies[i % CHUNK])
    }

    /// Every plant stepped `steps` times by `dt` under its row of `commands` ((n, 4),
    /// row-major), the chunks shared out over the threads. Returns the states, (n, 13)
    /// row-major.
    pub fn step(&mut self, commands: Vec<f64>, dt: f64, steps: usize) -> Vec<f64> {
        let round = Arc::new(Round {
            commands,
            dt,
            steps,
            taken: (0..self.chunks.len())
                .map(|_| AtomicBool::new(false))
                .collect(),
            threads: self.helpers.len() + 1,
        });
        let mut sent = Vec::with_capacity(self.helpers.len());
        for h in &self.helpers {
            let ok = h
                .rounds
                .as_ref()
                .is_some_and(|tx| tx.send(round.clone()).is_ok());
            sent.push(ok);
        }
        // A helper that did not get the round leaves its segment to be taken from its back.
        work(0, &self.chunks, &round);
        for (h, ok) in self.helpers.iter().zip(sent) {
            if ok {
                let rx = h.done.lock().unwrap_or_else(|e| e.into_inner());
                // A helper that is gone (only if it panicked) has given its chunks back.
                let _ = next(&rx, Duration::from_secs(3600));
            }
        }
        let mut out = Vec::with_capacity(self.n * STATE_LEN);
        for c in self.chunks.iter() {
            out.extend_from_slice(&lock(c).states);
        }
        out
    }
}
