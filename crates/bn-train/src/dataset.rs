//! Training data: one dataset per iteration, collected in closed loop over
//! every family, and the union of the last few datasets that an iteration
//! trains on.

use alloc::collections::VecDeque;
use alloc::sync::Arc;
use alloc::vec::Vec;

use bn_estimators::lstm::{INPUT_SIZE, LoadedModel, OUTPUT_SIZE};
use bn_sim::Models;
use bn_sim::collect::{Collection, Windows, collect_windows};
use bn_sim::rng::{CounterRng, Stream};

use crate::config::Plan;
use crate::error::TrainError;

/// Collects the dataset of `iteration`: `trials` new trials of every family
/// (trial indices `iteration · trials ..`), with the controller on the
/// ground truth with probability `s` and on `model`'s estimate otherwise.
///
/// `model` may be `None` only when `s ≥ 1`.
pub fn collect_iteration(
    plan: &Plan,
    iteration: usize,
    model: Option<&LoadedModel>,
) -> Result<Vec<Windows>, TrainError> {
    let s = plan.config.truth_probability(iteration);
    let models = Models {
        lstm: model.map(|m| Arc::new(m.clone())),
        ..Models::default()
    };
    let collection = Collection {
        truth_probability: s,
        first_step: plan.config.collection.first_step,
        stride: plan.config.collection.stride,
        method: plan.method,
        range_jitter: plan.config.collection.range_jitter,
    };
    plan.config
        .collection
        .families
        .iter()
        .zip(&plan.families)
        .map(|(family, scenario)| {
            let start = iteration * family.trials;
            let indices: Vec<usize> = (start..start + family.trials).collect();
            collect_windows(scenario, &models, &plan.encoding, &collection, &indices)
                .map_err(TrainError::from)
        })
        .collect()
}

/// The datasets an iteration trains on: the newest and up to
/// `keep − 1` before it.
#[derive(Debug, Clone)]
pub struct KeptData {
    keep: usize,
    horizon: usize,
    iterations: VecDeque<Vec<Windows>>,
}

impl KeptData {
    /// Keeps the last `keep` datasets of windows of length `horizon`.
    pub fn new(keep: usize, horizon: usize) -> Self {
        Self {
            keep: keep.max(1),
            horizon,
            iterations: VecDeque::new(),
        }
    }

    /// Adds the newest dataset, dropping the oldest beyond `keep`.
    pub fn push(&mut self, dataset: Vec<Windows>) {
        self.iterations.push_back(dataset);
        while self.iterations.len() > self.keep {
            self.iterations.pop_front();
        }
    }

    /// Windows in the newest dataset.
    pub fn newest_len(&self) -> usize {
        self.iterations
            .back()
            .map_or(0, |d| d.iter().map(Windows::len).sum())
    }

    /// Windows in all kept datasets.
    pub fn len(&self) -> usize {
        self.iterations
            .iter()
            .flatten()
            .map(Windows::len)
            .sum::<usize>()
    }

    /// True when nothing is kept.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    fn sets(&self) -> impl Iterator<Item = &Windows> {
        self.iterations.iter().flatten()
    }

    /// A shuffled visiting order for one epoch: `count` distinct windows
    /// (all of them if `count` is larger), as `(set, window)` pairs, drawn
    /// with a Fisher–Yates shuffle keyed by `(seed, key)`.
    pub fn epoch_order(&self, count: usize, seed: u64, key: u64) -> Vec<(u32, u32)> {
        let mut order: Vec<(u32, u32)> = self
            .sets()
            .enumerate()
            .flat_map(|(s, w)| (0..w.len() as u32).map(move |i| (s as u32, i)))
            .collect();
        let mut rng = CounterRng::new(seed, key, Stream::Shuffle);
        for i in (1..order.len()).rev() {
            let j = (rng.uniform01() * (i + 1) as f64) as usize;
            order.swap(i, j.min(i));
        }
        order.truncate(count);
        order
    }

    /// Gathers the windows `picks` into flat row-major buffers: inputs
    /// `[B, l, 4]` and targets `[B, 4]`.
    pub fn gather(&self, picks: &[(u32, u32)], inputs: &mut Vec<f32>, targets: &mut Vec<f32>) {
        let sets: Vec<&Windows> = self.sets().collect();
        let l = self.horizon;
        inputs.clear();
        targets.clear();
        inputs.reserve(picks.len() * l * INPUT_SIZE);
        targets.reserve(picks.len() * OUTPUT_SIZE);
        for &(s, i) in picks {
            let w = sets[s as usize];
            let i = i as usize;
            for step in &w.inputs[i * l..(i + 1) * l] {
                inputs.extend_from_slice(step);
            }
            targets.extend_from_slice(&w.targets[i]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn windows(n: usize, l: usize, tag: f32) -> Windows {
        Windows {
            horizon: l,
            inputs: vec![[tag; 4]; n * l],
            targets: (0..n).map(|i| [tag, i as f32, 0.0, 0.0]).collect(),
            trial: vec![0; n],
            step: (0..n as u32).collect(),
        }
    }

    #[test]
    fn keeps_the_last_datasets_and_shuffles_deterministically() {
        let mut kept = KeptData::new(2, 3);
        kept.push(vec![windows(4, 3, 1.0)]);
        kept.push(vec![windows(5, 3, 2.0), windows(1, 3, 2.5)]);
        kept.push(vec![windows(6, 3, 3.0)]);
        assert_eq!(kept.newest_len(), 6);
        assert_eq!(kept.len(), 12);
        let a = kept.epoch_order(12, 7, 1);
        assert_eq!(a, kept.epoch_order(12, 7, 1));
        assert_ne!(a, kept.epoch_order(12, 7, 2));
        let mut sorted = a.clone();
        sorted.sort_unstable();
        sorted.dedup();
        assert_eq!(sorted.len(), 12, "a permutation");
        assert_eq!(kept.epoch_order(5, 7, 1), a[..5]);

        let (mut x, mut y) = (Vec::new(), Vec::new());
        kept.gather(&[(2, 0), (0, 3)], &mut x, &mut y);
        assert_eq!(x.len(), 2 * 3 * 4);
        assert_eq!(&x[..4], &[3.0; 4]);
        assert_eq!(&x[12..16], &[2.0; 4]);
        assert_eq!(y, vec![3.0, 0.0, 0.0, 0.0, 2.0, 3.0, 0.0, 0.0]);
    }
}
