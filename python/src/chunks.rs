//! The worker pool and the chunked runs: trials in parallel with the GIL
//! released, and signals (Ctrl-C) checked between chunks.

use core::ops::Range;
use core::time::Duration;
use std::time::Instant;

use bn_sim::limits::check_threads;
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;

use crate::errors::{guarded, sim_error};

/// Wall time a chunk of trials aims at: Ctrl-C is noticed between chunks.
const CHUNK_SECONDS: f64 = 0.25;

/// A pool of `threads` workers (0 = one per core), at most
/// [`MAX_THREADS`](bn_sim::limits::MAX_THREADS).
pub(crate) fn pool(threads: usize) -> PyResult<rayon::ThreadPool> {
    check_threads(threads).map_err(sim_error)?;
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| PyRuntimeError::new_err(format!("cannot start worker threads: {e}")))
}

/// Consecutive chunks of `0..n` sized to take about [`CHUNK_SECONDS`]
/// each, in units of `batch` items per worker (the runner's batch: the lane
/// runner's 8 trials, the lock-step LSTM's 24; 1 trial by trial), so that
/// every worker gets whole batches: the first chunk is one unit, each next
/// one at most four times the last. How a run is chunked never changes its
/// results: each trial depends only on `(seed, index)`, and the batched
/// runners give the bits of the per-trial one.
pub(crate) struct Chunks {
    n: usize,
    done: usize,
    size: usize,
    unit: usize,
    started: Instant,
}

impl Chunks {
    /// The chunks of `0..n` for `workers` workers of `batch` items each.
    pub(crate) fn new(n: usize, workers: usize, batch: usize) -> Self {
        let unit = workers.max(1).saturating_mul(batch.max(1));
        Self {
            n,
            done: 0,
            size: unit,
            unit,
            started: Instant::now(),
        }
    }

    /// The next chunk, timed from now; `None` when all are done.
    pub(crate) fn next_chunk(&mut self) -> Option<Range<usize>> {
        if self.done >= self.n {
            return None;
        }
        let end = self.done.saturating_add(self.size).min(self.n);
        self.started = Instant::now();
        Some(self.done..end)
    }

    /// Marks `chunk` (from [`Self::next_chunk`]) done and sizes the next one.
    pub(crate) fn finished(&mut self, chunk: &Range<usize>) {
        let elapsed = self.started.elapsed().max(Duration::from_micros(1));
        let len = chunk.len().max(1);
        let fits = (CHUNK_SECONDS * len as f64 / elapsed.as_secs_f64()) as usize;
        let size = fits.min(self.size.saturating_mul(4)).max(self.unit);
        self.size = size / self.unit * self.unit;
        self.done = chunk.end;
    }
}

/// Runs `step` over chunks of `0..n` (see [`Chunks`]; `batch` items per
/// worker and unit) on `pool`, with the GIL released during each chunk and
/// signals checked between chunks: a Ctrl-C raises `KeyboardInterrupt` at
/// the end of the chunk in flight.
pub(crate) fn run_chunked<F>(
    py: Python<'_>,
    pool: &rayon::ThreadPool,
    n: usize,
    batch: usize,
    mut step: F,
) -> PyResult<()>
where
    F: FnMut(Range<usize>) -> PyResult<()> + Send,
{
    py.check_signals()?;
    let mut chunks = Chunks::new(n, pool.current_num_threads(), batch);
    while let Some(chunk) = chunks.next_chunk() {
        let range = chunk.clone();
        py.detach(|| guarded(|| pool.install(|| step(range))))?;
        chunks.finished(&chunk);
        py.check_signals()?;
    }
    Ok(())
}
