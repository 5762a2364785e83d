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

/// Copies the directory `from` to `to`, recursively.
fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap() {
        let entry = entry.unwrap();
        let target = to.join(entry.file_name());
        if entry.file_type().unwrap().is_dir() {
            copy_dir(&entry.path(), &target);
        } else {
            std::fs::copy(entry.path(), &target).unwrap();
        }
    }
}

fn resume(config: &TrainConfig, dir: &Path) -> (TrainOutcome, Vec<TrainEvent>) {
    run(
        config,
        &TrainOptions {
            checkpoints: Some(dir.to_path_buf()),
            resume: true,
            stop_after: None,
        },
    )
}

fn first_iteration(events: &[TrainEvent]) -> usize {
    match events.first() {
        Some(TrainEvent::Started {
            first_iteration, ..
        }) => *first_iteration,
        other => panic!("{other:?}"),
    }
}

/// A run killed while it saves the checkpoint of iteration 1 resumes from
/// the checkpoint before (iteration 0's) and ends bit-identical to an
/// uninterrupted run, wherever the kill fell. The half-written states are
/// built by hand from the files of a run that got further:
///
/// - kill after iteration 1's model and its new optimizer state were
///   written, before its `state.json`: `ckpt-2.tmp/` holds the new
///   `optimizer.bpk` and half a `state.json` (before checkpoints were
///   atomic, this was a new `optimizer.bpk` beside the old `state.json`,
///   and `--resume` trained on from iteration 1 with the optimiser of
///   iteration 2);
/// - kill after `ckpt-2/` was complete, before `LATEST` moved to it:
///   `ckpt-2/` is there but must not be read (its optimiser state is
///   garbled here to prove it).
#[test]
fn resume_after_a_kill_mid_checkpoint_equals_one_run() {
    let config = tiny();
    let dir = tempfile::tempdir().unwrap();
    let (whole, _) = run(&config, &TrainOptions::default());

    // What a save of iteration 1 writes, from a run that finished it.
    let ahead = dir.path().join("ahead");
    run(
        &config,
        &TrainOptions {
            checkpoints: Some(ahead.clone()),
            resume: false,
            stop_after: Some(2),
        },
    );
    assert_eq!(
        std::fs::read_to_string(ahead.join("LATEST")).unwrap(),
        "ckpt-2\n"
    );
    assert!(
        !ahead.join("ckpt-1").exists(),
        "older checkpoints are removed"
    );
    // A run with iteration 0 checkpointed.
    let base = dir.path().join("base");
    run(
        &config,
        &TrainOptions {
            checkpoints: Some(base.clone()),
            resume: false,
            stop_after: Some(1),
        },
    );
    assert_eq!(
        std::fs::read_to_string(base.join("LATEST")).unwrap(),
        "ckpt-1\n"
    );
    let new_model = ahead.join("iter-001.safetensors");
    let new_optimizer = ahead.join("ckpt-2/optimizer.bpk");
    let new_state = std::fs::read(ahead.join("ckpt-2/state.json")).unwrap();
    assert_ne!(
        std::fs::read(&new_optimizer).unwrap(),
        std::fs::read(base.join("ckpt-1/optimizer.bpk")).unwrap(),
        "the optimiser state moves on"
    );

    // Kill between optimizer.bpk and state.json.
    let a = dir.path().join("a");
    copy_dir(&base, &a);
    std::fs::copy(&new_model, a.join("iter-001.safetensors")).unwrap();
    std::fs::create_dir(a.join("ckpt-2.tmp")).unwrap();
    std::fs::copy(&new_optimizer, a.join("ckpt-2.tmp/optimizer.bpk")).unwrap();
    std::fs::write(
        a.join("ckpt-2.tmp/state.json"),
        &new_state[..new_state.len() / 2],
    )
    .unwrap();
    let (resumed, events) = resume(&config, &a);
    assert_eq!(
        first_iteration(&events),
        1,
        "resumed from the complete checkpoint"
    );
    assert!(resumed.finished);
    assert_eq!(
        resumed.model.model, whole.model.model,
        "kill mid-checkpoint + resume = one run"
    );
    assert_eq!(resumed.model, whole.model);
    assert_eq!(resumed.history.iterations.len(), 3);
    let losses = |o: &TrainOutcome| o.history.epochs.iter().map(|e| e.loss).collect::<Vec<_>>();
    assert_eq!(losses(&resumed), losses(&whole));
    // The leftovers are gone; only the newest checkpoint is kept.
    assert_eq!(
        std::fs::read_to_string(a.join("LATEST")).unwrap(),
        "ckpt-3\n"
    );
    for gone in ["ckpt-1", "ckpt-2", "ckpt-2.tmp"] {
        assert!(!a.join(gone).exists(), "{gone}");
    }
    for kept in [
        "iter-000.safetensors",
        "iter-001.safetensors",
        "iter-002.safetensors",
        "ckpt-3/state.json",
        "ckpt-3/optimizer.bpk",
    ] {
        assert!(a.join(kept).exists(), "{kept}");
    }

    // Kill between the rename of ckpt-2 and the update of LATEST.
    let b = dir.path().join("b");
    copy_dir(&base, &b);
    std::fs::copy(&new_model, b.join("iter-001.safetensors")).unwrap();
    copy_dir(&ahead.join("ckpt-2"), &b.join("ckpt-2"));
    std::fs::write(b.join("ckpt-2/optimizer.bpk"), b"not an optimiser state").unwrap();
    let (resumed, events) = resume(&config, &b);
    assert_eq!(first_iteration(&events), 1);
    assert_eq!(
        resumed.model.model, whole.model.model,
        "a checkpoint LATEST does not name is not read"
    );
    assert_eq!(losses(&resumed), losses(&whole));
}

/// A checkpoint directory of the layout before atomic checkpoints
/// (`state.json` and `optimizer.bpk` at its top, possibly from different
/// iterations) is refused, not resumed into a different model.
#[test]
fn resume_refuses_the_old_checkpoint_layout() {
    let config = tiny();
    let dir = tempfile::tempdir().unwrap();
    let old = dir.path().join("old");
    run(
        &config,
        &TrainOptions {
            checkpoints: Some(old.clone()),
            resume: false,
            stop_after: Some(1),
        },
    );
    // Rewrite it in the old layout.
    std::fs::rename(old.join("ckpt-1/state.json"), old.join("state.json")).unwrap();
    std::fs::rename(old.join("ckpt-1/optimizer.bpk"), old.join("optimizer.bpk")).unwrap();
    std::fs::remove_dir(old.join("ckpt-1")).unwrap();
    std::fs::remove_file(old.join("LATEST")).unwrap();
    assert!(bn_train::checkpoint::CheckpointDir::new(&old).holds_run());
    let err = train(
        &config,
        &TrainOptions {
            checkpoints: Some(old),
            resume: true,
            stop_after: None,
        },
        &mut |_| {},
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("cannot resume") && err.contains("older bn-train"),
        "{err}"
    );
}

/// `LATEST` that names no complete checkpoint is an error naming it.
#[test]
fn resume_refuses_a_bad_latest_pointer() {
    let config = tiny();
    let dir = tempfile::tempdir().unwrap();
    let resume_err = |dir: &Path| {
        train(
            &config,
            &TrainOptions {
                checkpoints: Some(dir.to_path_buf()),
                resume: true,
                stop_after: None,
            },
            &mut |_| {},
        )
        .unwrap_err()
        .to_string()
    };
    std::fs::write(dir.path().join("LATEST"), "ckpt-x\n").unwrap();
    let err = resume_err(dir.path());
    assert!(err.contains("not `ckpt-<n>`"), "{err}");
    // Names a checkpoint that is not there (only its temporary).
    std::fs::write(dir.path().join("LATEST"), "ckpt-2\n").unwrap();
    std::fs::create_dir(dir.path().join("ckpt-2.tmp")).unwrap();
    let err = resume_err(dir.path());
    assert!(
        err.contains("cannot resume") && err.contains("state.json"),
        "{err}"
    );
    // A directory that is not a checkpoint directory at all.
    let err = resume_err(&dir.path().join("nothing"));
    assert!(err.contains("no complete checkpoint"), "{err}");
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
