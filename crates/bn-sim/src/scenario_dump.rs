//! A scenario written out as a TOML file with every knob shown: what
//! `bn-cli scenario NAME` prints.
//!
//! [`spelled_out`] writes every field of the [`Scenario`] (the `[sensor]`
//! table too, which the scenario's JSON leaves out while the sensor is
//! perfect), then, as commented blocks, what the scenario leaves unset: the
//! optional random agent start and the parameter table of every estimator
//! and controller of a [`Registry`] with its defaults. Comments change
//! nothing, so the file read back is the same scenario; uncommenting a
//! block sets those parameters to their defaults, which again runs the same
//! trials.
//!
//! ```
//! use bn_sim::{Scenario, method::Registry, scenario_dump::spelled_out};
//! let scenario = Scenario::preset("nonholonomic")?;
//! let text = spelled_out("nonholonomic", &scenario, &Registry::builtin())?;
//! assert!(text.contains("\n[sensor]\nbearing_std = 0.0\n"));
//! assert!(text.contains("\n# [estimators.deghat]\n# gain = 12.0\n"));
//! let read_back: serde_json::Value = toml::from_str(&text).unwrap();
//! let mut read_back = Scenario::from_value(read_back)?;
//! read_back.name = scenario.name.clone();
//! assert_eq!(read_back, scenario);
//! # Ok::<(), bn_sim::SimError>(())
//! ```

use alloc::format;
use alloc::string::{String, ToString};
use alloc::vec::Vec;

use serde::Serialize;

use crate::error::{SimError, invalid};
use crate::method::{ParamTable, Registry};
use crate::param::Param;
use crate::scenario::{
    ControlParams, InitialState, MetricSpec, NoiseParams, ParamTables, PolarStart, Scenario,
    SensorSpec, TrackLossSpec,
};
use crate::target::TargetSpec;

/// Every field of a [`Scenario`], in its declaration order, with the
/// sensor always written (the scenario's own serialisation skips a perfect
/// one, so that reports' JSON stays as it was).
#[derive(Serialize)]
struct EveryField<'a> {
    name: &'a str,
    seed: u64,
    trials: usize,
    steps: usize,
    dt: f64,
    target: &'a TargetSpec,
    initial: &'a InitialState,
    control: &'a ControlParams,
    warmup_steps: u32,
    estimators: &'a ParamTables,
    controllers: &'a ParamTables,
    noise: &'a NoiseParams,
    sensor: &'a SensorSpec,
    team: &'a crate::team::TeamSpec,
    network: &'a crate::network::NetworkSpec,
    targets: &'a crate::targets::TargetsSpec,
    #[serde(skip_serializing_if = "Option::is_none")]
    standoff: &'a Option<crate::standoff::StandoffSpec>,
    metric: &'a MetricSpec,
    track_loss: &'a TrackLossSpec,
}

impl<'a> EveryField<'a> {
    fn of(scenario: &'a Scenario) -> Self {
        // No `..`: a new field of `Scenario` does not compile until it is
        // written here too.
        let Scenario {
            name,
            seed,
            trials,
            steps,
            dt,
            target,
            initial,
            control,
            warmup_steps,
            estimators,
            controllers,
            noise,
            sensor,
            team,
            network,
            targets,
            standoff,
            metric,
            track_loss,
        } = scenario;
        Self {
            name,
            seed: *seed,
            trials: *trials,
            steps: *steps,
            dt: *dt,
            target,
            initial,
            control,
            warmup_steps: *warmup_steps,
            estimators,
            controllers,
            noise,
            sensor,
            team,
            network,
            targets,
            standoff,
            metric,
            track_loss,
        }
    }
}

/// `scenario` as a TOML file over preset `base`: a header saying what it
/// is, `base = "BASE"`, every field of the scenario, then commented blocks
/// for what it leaves unset (see the [module docs](self)). Fails only for a
/// scenario TOML cannot hold (a seed above `i64::MAX`).
pub fn spelled_out(
    base: &str,
    scenario: &Scenario,
    registry: &Registry,
) -> Result<String, SimError> {
    let body = to_toml(&EveryField::of(scenario), "scenario")?;
    let mut out = format!(
        "# The `{base}` preset with every field spelled out.\n\
         # Load it with `bn-cli eval FILE.toml`; delete what you keep as is.\n\
         # Commented blocks (`# [...]`) are optional tables at their defaults:\n\
         # uncomment one to change it.\n\
         base = \"{base}\"\n{body}"
    );
    if scenario.initial.agent_polar.is_none() {
        out += "\n# A random agent start around the target, drawn per trial; it replaces\n\
                # `initial.agent_position` (training data uses a range of 8-25 m at any angle).\n";
        let example = PolarStart {
            range: Param::Uniform {
                uniform: [8.0, 25.0],
            },
            angle: Param::Uniform {
                uniform: [-core::f64::consts::PI, core::f64::consts::PI],
            },
        };
        out += "# [initial.agent_polar]\n";
        out += &commented(&key_lines(
            [("range", &example.range), ("angle", &example.angle)],
            "initial.agent_polar",
        )?);
    }
    if scenario.standoff.is_none() {
        out += "\n# Stand-off tracking: the geometry the standoff-* controllers hold (they use\n\
                # these defaults without the table) and, when set, the stand-off metrics.\n";
        let d = crate::standoff::StandoffSpec::default();
        out += "# [standoff]\n";
        out += &commented(&key_lines(
            [
                ("angle_deg", &d.angle_deg),
                ("sector_deg", &d.sector_deg),
                ("band", &d.band),
                ("settle_s", &d.settle_s),
            ],
            "standoff",
        )?);
    }
    let tables = registry.param_tables(scenario);
    for (kind, heading) in [
        (
            "estimators",
            "Each estimator's parameters, `[estimators.NAME]`, at their defaults; a method\n\
             # runs with these unless the scenario sets its table.",
        ),
        (
            "controllers",
            "Each controller's parameters, `[controllers.NAME]`, at their defaults.",
        ),
    ] {
        out += &format!("\n# {heading}\n");
        for table in tables.iter().filter(|t| t.kind == kind) {
            out += &param_block(table, scenario)?;
        }
    }
    Ok(out)
}

/// One entry's commented block: its description, then its table at the
/// defaults (or a line saying it has none, or that they are not known).
fn param_block(table: &ParamTable, scenario: &Scenario) -> Result<String, SimError> {
    let path = table.path();
    let mut out = format!("#\n# {}: {}\n", table.name, table.about);
    let set_above = match table.kind {
        "estimators" => scenario.estimators.contains_key(table.name),
        _ => scenario.controllers.contains_key(table.name),
    };
    let Some(fields) = table.fields else {
        out += &format!("# [{path}]: reads no parameter table\n");
        return Ok(out);
    };
    if fields.is_empty() {
        out += &format!("# [{path}]: no parameters\n");
        return Ok(out);
    }
    let Some(serde_json::Value::Object(defaults)) = &table.defaults else {
        out += &format!(
            "# [{path}]: {} (their defaults are not listed: its parameter type does not serialise)\n",
            fields.join(", ")
        );
        return Ok(out);
    };
    let mut shown = Vec::new();
    let mut unset = Vec::new();
    for field in fields {
        match defaults.get(*field) {
            None | Some(serde_json::Value::Null) => unset.push(*field),
            Some(v) => shown.push((*field, at_f32_precision(v.clone()))),
        }
    }
    let mut text = key_lines(shown.iter().map(|(k, v)| (*k, v)), &path)?;
    if set_above {
        // A second `[KIND.NAME]` header would be a TOML error; the table
        // is above, these are its defaults.
        out += &format!("# [{path}] is set above; its defaults:\n");
    } else {
        text = format!("[{path}]\n{text}");
    }
    out += &commented(&text);
    for field in unset {
        out += &format!("# {field}: optional, unset by default\n");
    }
    Ok(out)
}

/// `value` with every number that is an `f32` widened to `f64` written as
/// that `f32`'s shortest decimal (`0.05`, not `0.05000000074505806`): the
/// estimators compute in `f32`, so both read back to the same parameter.
fn at_f32_precision(value: serde_json::Value) -> serde_json::Value {
    use serde_json::Value;
    match value {
        Value::Number(n) if n.is_f64() => {
            let v = n.as_f64().unwrap_or_default();
            let narrow = v as f32;
            if f64::from(narrow) == v {
                let shortest: f64 = narrow.to_string().parse().unwrap_or(v);
                serde_json::Number::from_f64(shortest).map_or(Value::Number(n), Value::Number)
            } else {
                Value::Number(n)
            }
        }
        Value::Array(items) => Value::Array(items.into_iter().map(at_f32_precision).collect()),
        Value::Object(map) => Value::Object(
            map.into_iter()
                .map(|(k, v)| (k, at_f32_precision(v)))
                .collect(),
        ),
        other => other,
    }
}

fn to_toml<T: Serialize + ?Sized>(value: &T, what: &str) -> Result<String, SimError> {
    toml::to_string_pretty(value)
        .map_err(|e| invalid(what, format!("cannot be written as TOML: {e}")))
}

/// `key = value` lines, one per pair, each value inline (`[8.0, 25.0]`,
/// `{ uniform = [8.0, 25.0] }`), so that a commented block stays one
/// line per key.
fn key_lines<'v, T: Serialize + 'v>(
    pairs: impl IntoIterator<Item = (&'v str, &'v T)>,
    what: &str,
) -> Result<String, SimError> {
    let mut out = String::new();
    for (key, value) in pairs {
        let value = toml::Value::try_from(value).map_err(|e| {
            invalid(
                format!("{what}.{key}"),
                format!("cannot be written as TOML: {e}"),
            )
        })?;
        out += &format!("{key} = {value}\n");
    }
    Ok(out)
}

/// Every line of `text` commented out (`# ` before it).
fn commented(text: &str) -> String {
    text.lines().map(|l| format!("# {l}\n")).collect()
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)] // tests may unwrap

    use super::*;
    use crate::method::field_names;
    use crate::scenario::PRESETS;

    fn read(text: &str) -> Scenario {
        let value: serde_json::Value = toml::from_str(text).unwrap();
        Scenario::from_value(value).unwrap()
    }

    /// The dump with every commented block uncommented: each `# ` line
    /// that starts a table (`# [`) and the key lines after it, up to the
    /// next comment that is not a key line.
    fn uncommented(text: &str) -> String {
        let mut out = String::new();
        let mut in_block = false;
        for line in text.lines() {
            if let Some(rest) = line.strip_prefix("# ") {
                if rest.starts_with('[') && rest.ends_with(']') {
                    in_block = true;
                } else if !rest.contains(" = ") {
                    in_block = false;
                }
                if in_block {
                    out += rest;
                    out.push('\n');
                    continue;
                }
            } else {
                in_block = false;
            }
            out += line;
            out.push('\n');
        }
        out
    }

    #[test]
    fn every_preset_reads_back_as_itself_commented_and_uncommented() {
        let registry = Registry::builtin();
        for &name in PRESETS {
            let scenario = Scenario::preset(name).unwrap();
            let text = spelled_out(name, &scenario, &registry).unwrap();
            let back = read(&text);
            assert_eq!(
                back, scenario,
                "{name}: the dump reads back as another scenario"
            );

            // Uncommented, every entry gets a table at its defaults and
            // the random agent start is set; everything else is unchanged,
            // and each entry reads the parameters it ran with before.
            let open = uncommented(&text);
            assert!(open.len() < text.len(), "{name}: nothing was uncommented");
            let back = read(&open);
            assert_eq!(back.target, scenario.target, "{name}");
            assert_eq!(back.sensor, scenario.sensor, "{name}");
            assert_eq!(back.control, scenario.control, "{name}");
            let before = registry.param_tables(&scenario);
            let after = registry.param_tables(&back);
            assert_eq!(before.len(), after.len());
            for (b, a) in before.iter().zip(&after) {
                assert_eq!(b.path(), a.path());
                if b.defaults.is_some() {
                    assert_eq!(
                        b.resolved.as_ref().map(|v| at_f32_precision(v.clone())),
                        a.resolved.as_ref().map(|v| at_f32_precision(v.clone())),
                        "{name}: {} reads other parameters uncommented",
                        b.path()
                    );
                }
                let written = match b.kind {
                    "estimators" => back.estimators.contains_key(b.name),
                    _ => back.controllers.contains_key(b.name),
                };
                assert!(
                    written || b.fields.is_none_or(<[_]>::is_empty),
                    "{name}: {} has parameters but no table was uncommented",
                    b.path()
                );
            }
        }
    }

    /// The field names of the scenario and of each of its tables come from
    /// their `Deserialize` impls: a new field that the dump misses fails
    /// here.
    #[test]
    fn every_field_of_the_scenario_and_every_registry_parameter_is_in_the_dump() {
        let registry = Registry::builtin();
        let scenario = Scenario::preset("nonholonomic").unwrap();
        let text = spelled_out("nonholonomic", &scenario, &registry).unwrap();
        let open: toml::Table = toml::from_str(&uncommented(&text)).unwrap();

        let top = field_names::<Scenario>();
        assert!(top.len() >= 15, "{top:?}");
        for field in top {
            assert!(
                open.contains_key(*field),
                "scenario field `{field}` is not in the dump"
            );
        }
        let tables: [(&str, &[&str]); 6] = [
            ("initial", field_names::<InitialState>()),
            ("control", field_names::<ControlParams>()),
            ("noise", field_names::<NoiseParams>()),
            ("sensor", field_names::<SensorSpec>()),
            ("metric", field_names::<MetricSpec>()),
            ("track_loss", field_names::<TrackLossSpec>()),
        ];
        for (table, fields) in tables {
            assert!(!fields.is_empty(), "{table}");
            let written = open[table].as_table().unwrap();
            for field in fields {
                assert!(
                    written.contains_key(*field),
                    "`{table}.{field}` is not in the dump"
                );
            }
        }
        let polar = open["initial"]["agent_polar"].as_table().unwrap();
        for field in field_names::<PolarStart>() {
            assert!(
                polar.contains_key(*field),
                "`initial.agent_polar.{field}` is not in the dump"
            );
        }
        let sensor_fields = field_names::<SensorSpec>();
        assert!(sensor_fields.contains(&"dropout") && sensor_fields.contains(&"latency_steps"));

        let params = registry.param_tables(&scenario);
        assert_eq!(
            params.len(),
            registry.estimators().len() + registry.controllers().len()
        );
        let mut with_fields = 0;
        for t in &params {
            let fields = t
                .fields
                .unwrap_or_else(|| panic!("{} reads no table", t.path()));
            assert!(
                text.contains(&format!("# {}: {}\n", t.name, t.about)),
                "{}",
                t.path()
            );
            let kind = open[t.kind].as_table().unwrap();
            for field in fields {
                let defaults = t.defaults.as_ref().unwrap();
                if defaults[*field].is_null() {
                    assert!(
                        text.contains(&format!("# {field}: optional, unset by default\n")),
                        "{}.{field}",
                        t.path()
                    );
                } else {
                    assert!(
                        kind[t.name].get(*field).is_some(),
                        "{}.{field} is not in the dump",
                        t.path()
                    );
                }
                with_fields += 1;
            }
        }
        assert!(with_fields > 20, "only {with_fields} registry parameters");
    }

    #[test]
    fn a_table_the_scenario_sets_is_not_written_twice() {
        let mut scenario = Scenario::preset("circle").unwrap();
        scenario
            .estimators
            .insert("deghat".into(), serde_json::json!({ "gain": 20.0 }));
        let text = spelled_out("circle", &scenario, &Registry::builtin()).unwrap();
        assert!(
            text.contains("# [estimators.deghat] is set above; its defaults:\n# gain = 12.0\n")
        );
        assert_eq!(read(&text), scenario);
        assert_eq!(read(&uncommented(&text)).estimators["deghat"]["gain"], 20.0);
    }

    #[test]
    fn f32_defaults_are_written_at_f32_precision() {
        let v = serde_json::json!({ "a": f64::from(0.05f32), "b": 0.1, "c": [f64::from(0.3f32)], "d": 3 });
        assert_eq!(
            at_f32_precision(v),
            serde_json::json!({ "a": 0.05, "b": 0.1, "c": [0.3], "d": 3 })
        );
    }
}
