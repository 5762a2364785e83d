//! The training pipeline end to end on the tiny config: it learns, it is
//! deterministic, and a run stopped and resumed equals an uninterrupted one.

#![allow(clippy::unwrap_used)]

use std::path::Path;

use bn_train::{TrainConfig, TrainEvent, TrainOptions, TrainOutcome, train};

fn tiny() -> TrainConfig {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/tiny.toml");
    TrainConfig::from_file(&path).unwrap()
}

fn run(config: &TrainConfig, options: &TrainOptions) -> (TrainOutcome, Vec<TrainEvent>) {
    let mut events = Vec::new();
    let outcome = train(config, options, &mut |e| {
        if !matches!(e, TrainEvent::Batch { .. }) {
            events.push(e.clone());
        }
    })
    .unwrap();
    (outcome, events)
}

#[test]
fn tiny_run_learns_and_reports_every_stage() {
    let config = tiny();
    let dir = tempfile::tempdir().unwrap();
    let options = TrainOptions {
        checkpoints: Some(dir.path().join("ckpt")),
        ..TrainOptions::default()
    };
    let (outcome, events) = run(&config, &options);
    assert!(outcome.finished);
    let h = &outcome.history;
    let iterations = config.schedule.iterations;
    assert_eq!(h.iterations.len(), iterations);
    assert_eq!(h.epochs.len(), iterations * config.schedule.epochs);
    // s = 1 − 2i/I, clamped; the union grows up to keep_datasets.
    let s: Vec<f64> = h.iterations.iter().map(|r| r.truth_probability).collect();
    assert_eq!(s.len(), 3);
    for (got, want) in s.iter().zip([1.0, 1.0 / 3.0, 0.0]) {
        assert!((got - want).abs() < 1e-12, "s = {s:?}");
    }
    let kept: Vec<usize> = h.iterations.iter().map(|r| r.kept_windows).collect();
    let new: Vec<usize> = h.iterations.iter().map(|r| r.collected_windows).collect();
    assert_eq!(kept[0], new[0]);
    assert_eq!(kept[1], new[0] + new[1]);
    assert_eq!(
        kept[2],
        new[1] + new[2],
        "keep_datasets = 2 drops the oldest"
    );
    // The learning-rate decay applies from ceil(0.6 · 3) = 2.
    assert_eq!(
        h.iterations[2].learning_rate,
        0.3 * h.iterations[0].learning_rate
    );
    // Training lowers the loss.
    let first = h.epochs.first().unwrap().loss;
    let last = h.epochs.last().unwrap().loss;
    assert!(last < 0.8 * first, "loss {first} -> {last}");
    // Every iteration is validated, and the selection is the best one among
    // the on-policy iterations and the last.
    let scores: Vec<f64> = h
        .iterations
        .iter()
        .map(|r| r.validation.as_ref().unwrap().score())
        .collect();
    assert!(scores.iter().all(|s| s.is_finite()));
    assert_eq!(
        outcome.selected_iteration, 2,
        "only iteration 2 is on-policy"
    );
    assert!(matches!(events.first(), Some(TrainEvent::Started { .. })));
    assert_eq!(
        events
            .iter()
            .filter(|e| matches!(e, TrainEvent::Iteration(_)))
            .count(),
        iterations
    );
    // The output carries the config and equals the last checkpoint's tensors.
    assert!(outcome.model.training_config.contains("hidden_size = 8"));
    let checkpoint = bn_train::checkpoint::CheckpointDir::new(dir.path().join("ckpt"))
        .load_model(2)
        .unwrap();
    assert_eq!(checkpoint.model, outcome.model.model);
    assert_eq!(checkpoint.config, outcome.model.config);
}

#[test]
fn same_seed_same_model_and_stop_resume_equals_one_run() {
    let config = tiny();
    let dir = tempfile::tempdir().unwrap();
    let (whole, _) = run(
        &config,
        &TrainOptions {
            checkpoints: Some(dir.path().join("a")),
            ..TrainOptions::default()
        },
    );
    let (again, _) = run(&config, &TrainOptions::default());
    assert_eq!(again.model.model, whole.model.model, "deterministic");

    let b = dir.path().join("b");
    let (part, _) = run(
        &config,
        &TrainOptions {
            checkpoints: Some(b.clone()),
            resume: false,
            stop_after: Some(2),
        },
    );
    assert!(!part.finished);
    assert_eq!(part.history.iterations.len(), 2);
    let (resumed, events) = run(
        &config,
        &TrainOptions {
            checkpoints: Some(b),
            resume: true,
            stop_after: None,
        },
    );
    assert!(resumed.finished);
    assert!(matches!(
        events.first(),
        Some(TrainEvent::Started {
            first_iteration: 2,
            ..
        })
    ));
    assert_eq!(
        resumed.model.model, whole.model.model,
        "stop + resume = one run"
    );
    assert_eq!(resumed.history.iterations.len(), 3);
    let losses = |o: &TrainOutcome| o.history.epochs.iter().map(|e| e.loss).collect::<Vec<_>>();
    assert_eq!(losses(&resumed), losses(&whole));

    let mut other = config.clone();
    other.seed += 1;
    let (different, _) = run(&other, &TrainOptions::default());
    assert_ne!(different.model.model, whole.model.model, "the seed matters");
}

#[test]
fn resume_refuses_another_config_or_a_missing_checkpoint() {
    let config = tiny();
    let dir = tempfile::tempdir().unwrap();
    let ckpt = dir.path().join("c");
    run(
        &config,
        &TrainOptions {
            checkpoints: Some(ckpt.clone()),
            resume: false,
            stop_after: Some(1),
        },
    );
    let mut other = config.clone();
    other.schedule.epochs += 1;
    let err = train(
        &other,
        &TrainOptions {
            checkpoints: Some(ckpt),
            resume: true,
            stop_after: None,
        },
        &mut |_| {},
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("config differs"), "{err}");
    let err = train(
        &config,
        &TrainOptions {
            checkpoints: Some(dir.path().join("missing")),
            resume: true,
            stop_after: None,
        },
        &mut |_| {},
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("cannot resume"), "{err}");
}

/// Every committed config parses and plans; `paper.toml` is Table III.
#[test]
fn committed_configs_are_valid_and_paper_is_table_iii() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs");
    let mut seen = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let config = TrainConfig::from_file(&path).unwrap();
            config
                .plan()
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            seen += 1;
        }
    }
    assert!(seen >= 3, "configs/ holds {seen} configs");
    let paper = TrainConfig::from_file(&dir.join("paper.toml")).unwrap();
    let plan = paper.plan().unwrap();
    assert_eq!(paper.model.hidden_size, 512);
    assert_eq!(paper.model.horizon, 60);
    assert_eq!(paper.schedule.iterations, 50);
    assert_eq!(paper.schedule.epochs, 30);
    assert_eq!(paper.schedule.batch_size, 64);
    assert_eq!(paper.schedule.learning_rate, 1e-3);
    let steps: usize = paper
        .collection
        .families
        .iter()
        .map(|f| f.trials * paper.collection.steps)
        .sum();
    assert_eq!(steps, 100_000, "steps per iteration");
    assert_eq!(plan.families.len(), 3);
    assert_eq!((plan.encoding.k_t, plan.encoding.k_r), (60.0, 10.0));
}
