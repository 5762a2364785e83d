//! A grid of scenarios: one scenario field stepped through a list of
//! values, everything else fixed — the form of the sensor-fault curves
//! (`configs/eval/faults-*.toml`).
//!
//! A grid is a scenario document with a `[grid]` table naming the field by
//! its dotted path and the values it takes:
//!
//! ```toml
//! base = "nonholonomic"
//! trials = 200
//! [grid]
//! parameter = "sensor.dropout"
//! values = [0.0, 0.1, 0.2, 0.3]
//! ```
//!
//! Point `i` is the base scenario with the field set to `values[i]`,
//! validated like any scenario. The points share the seed, so they see the
//! same targets and the same per-trial random streams: a sensor fault
//! draws from its own stream, so stepping its level changes nothing else.
//!
//! ```
//! use bn_sim::grid::Grid;
//!
//! let doc = serde_json::json!({
//!     "base": "nonholonomic",
//!     "trials": 4,
//!     "grid": { "parameter": "sensor.latency_steps", "values": [0, 2, 5] },
//! });
//! let grid = Grid::from_value(doc).unwrap().expect("a [grid] table");
//! let points = grid.points().unwrap();
//! assert_eq!(points.len(), 3);
//! assert_eq!(points[2].sensor.latency_steps, 5);
//! assert_eq!(grid.value(1), 2.0);
//! ```

use std::path::Path;

use serde::{Deserialize, Serialize};
use serde_json::{Map, Number, Value};

use crate::error::SimError;
use crate::scenario::{Scenario, in_file, read_document};

/// The most values a grid may step through.
pub const MAX_VALUES: usize = 64;

/// The `[grid]` table: which field, and its values.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridSpec {
    /// The stepped field's dotted path in the scenario document, such as
    /// `sensor.dropout` or `noise.input_std`.
    pub parameter: String,
    /// Its values, in order (numbers, as written: an integer field takes
    /// integers).
    pub values: Vec<Number>,
}

/// A base scenario and one field stepped through a list of values.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    /// The field and its values.
    pub spec: GridSpec,
    /// The scenario every point starts from (the document without its
    /// `[grid]` table). Change its fields (trials, steps, seed) before
    /// taking the points; the points are validated, the base is not.
    pub base: Scenario,
}

impl Grid {
    /// Reads a scenario file (as [`Scenario::parse_file`]): `Ok(None)` when
    /// it has no `[grid]` table (it is a single scenario).
    pub fn parse_file(path: &Path) -> Result<Option<Self>, SimError> {
        Self::parse_value(read_document(path)?).map_err(|e| in_file(path, e))
    }

    /// A grid from a parsed document: `Ok(None)` without a `[grid]` table.
    /// The points are checked too (a field that does not exist, or a value
    /// out of its range, is an error here rather than in the middle of a
    /// run).
    pub fn from_value(value: Value) -> Result<Option<Self>, SimError> {
        let Some(grid) = Self::parse_value(value)? else {
            return Ok(None);
        };
        grid.points()?;
        Ok(Some(grid))
    }

    /// Like [`from_value`](Self::from_value) without checking the points.
    pub fn parse_value(value: Value) -> Result<Option<Self>, SimError> {
        let document = |message: String| SimError::Document { message };
        let Value::Object(mut doc) = value else {
            return Err(document("a scenario must be a table/object".into()));
        };
        let Some(spec) = doc.remove("grid") else {
            return Ok(None);
        };
        let spec: GridSpec = serde_path_to_error::deserialize(spec).map_err(|e| {
            let at = e.path().to_string();
            let at = if at == "." {
                "grid".to_string()
            } else {
                format!("grid.{at}")
            };
            document(format!("at `{at}`: {}", e.into_inner()))
        })?;
        check_parameter(&spec.parameter).map_err(|problem| {
            document(format!(
                "at `grid.parameter`: {problem}, got `{}`",
                spec.parameter
            ))
        })?;
        if spec.values.is_empty() || spec.values.len() > MAX_VALUES {
            return Err(document(format!(
                "at `grid.values`: must hold 1 to {MAX_VALUES} numbers, got {}",
                spec.values.len()
            )));
        }
        let base = Scenario::parse_value(Value::Object(doc))?;
        Ok(Some(Self { spec, base }))
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.spec.values.len()
    }

    /// Always false: a grid has at least one value.
    pub fn is_empty(&self) -> bool {
        self.spec.values.is_empty()
    }

    /// Value `index` as a number (for a table or a plot's axis); NaN past
    /// the end.
    pub fn value(&self, index: usize) -> f64 {
        self.spec
            .values
            .get(index)
            .and_then(Number::as_f64)
            .unwrap_or(f64::NAN)
    }

    /// The base scenario with the stepped field at value `index`, validated.
    pub fn point(&self, index: usize) -> Result<Scenario, SimError> {
        let Some(value) = self.spec.values.get(index) else {
            return Err(crate::error::invalid(
                "grid.values",
                format!("has {} values, no value {index}", self.len()),
            ));
        };
        let mut overrides = Value::Number(value.clone());
        for key in self.spec.parameter.rsplit('.') {
            let mut table = Map::new();
            table.insert(key.to_string(), overrides);
            overrides = Value::Object(table);
        }
        let at = format!("{} = {value}", self.spec.parameter);
        self.base.with_overrides(overrides).map_err(|e| match e {
            SimError::Overrides { message } => SimError::Document {
                message: format!("`[grid]` value `{at}`: {message}"),
            },
            SimError::InvalidScenario { field, problem } => SimError::InvalidScenario {
                field,
                problem: format!("{problem} (the `[grid]` value `{at}`)"),
            },
            other => other,
        })
    }

    /// Every point, in the order of the values.
    pub fn points(&self) -> Result<Vec<Scenario>, SimError> {
        (0..self.len()).map(|i| self.point(i)).collect()
    }
}

/// `Ok` for a dotted path of field names that a grid may step (not `base`,
/// `name` or `grid` itself).
fn check_parameter(parameter: &str) -> Result<(), &'static str> {
    let ident = |k: &str| {
        !k.is_empty()
            && k.chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
    };
    if !parameter.split('.').all(ident) {
        return Err("must be a dotted path of field names, such as `sensor.dropout`");
    }
    if matches!(parameter, "base" | "name" | "grid") || parameter.starts_with("grid.") {
        return Err("must name a numeric field of the scenario");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use serde_json::json;

    use super::*;

    fn grid(parameter: &str, values: Value) -> Result<Option<Grid>, SimError> {
        Grid::from_value(json!({
            "base": "nonholonomic",
            "trials": 3,
            "grid": { "parameter": parameter, "values": values },
        }))
    }

    #[test]
    fn a_document_without_a_grid_is_none() {
        let doc = json!({ "base": "circle" });
        assert_eq!(Grid::from_value(doc).unwrap(), None);
    }

    #[test]
    fn points_differ_only_in_the_stepped_field() {
        let g = grid("sensor.dropout", json!([0.0, 0.25])).unwrap().unwrap();
        let points = g.points().unwrap();
        assert_eq!(points[0], g.base);
        assert_eq!(points[1].sensor.dropout, 0.25);
        let mut back = points[1].clone();
        back.sensor.dropout = 0.0;
        assert_eq!(back, g.base);
        assert_eq!(g.value(1), 0.25);
        assert!(g.value(2).is_nan());
        assert!(!g.is_empty());
    }

    #[test]
    fn an_integer_field_takes_integers_and_refuses_fractions() {
        let g = grid("sensor.latency_steps", json!([0, 3]))
            .unwrap()
            .unwrap();
        assert_eq!(g.point(1).unwrap().sensor.latency_steps, 3);
        let e = grid("sensor.latency_steps", json!([0, 1.5])).unwrap_err();
        assert!(e.to_string().contains("sensor.latency_steps = 1.5"), "{e}");
    }

    #[test]
    fn bad_grids_name_the_problem() {
        for (parameter, values, needle) in [
            ("sensor.dropuot", json!([0.1]), "dropuot"),
            ("sensor.dropout", json!([]), "grid.values"),
            ("sensor.dropout", json!(["a"]), "grid.values"),
            ("sensor.dropout", json!([1.5]), "sensor.dropout"),
            ("sensor..dropout", json!([0.1]), "grid.parameter"),
            ("base", json!([0.1]), "grid.parameter"),
        ] {
            let e = grid(parameter, values).unwrap_err().to_string();
            assert!(e.contains(needle), "{parameter}: {e}");
        }
        let e = Grid::from_value(json!({
            "base": "circle",
            "grid": { "parameter": "sensor.bias", "values": [0.1], "junk": 1 },
        }))
        .unwrap_err()
        .to_string();
        assert!(e.contains("junk"), "{e}");
        let too_many: Vec<f64> = (0..=MAX_VALUES).map(|i| i as f64 * 1e-3).collect();
        let e = grid("sensor.bias", json!(too_many))
            .unwrap_err()
            .to_string();
        assert!(e.contains("1 to 64"), "{e}");
    }

    /// Every committed grid file parses, and every value is a valid
    /// scenario.
    #[test]
    fn committed_grids_parse_and_every_point_validates() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/eval");
        let mut grids = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_none_or(|e| e != "toml") {
                continue;
            }
            if let Some(grid) = Grid::parse_file(&path).unwrap() {
                let points = grid
                    .points()
                    .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
                assert!(points.len() >= 2, "{}", path.display());
                grids += 1;
            }
        }
        assert!(grids >= 7, "{grids} grids in configs/eval");
    }

    #[test]
    fn a_single_scenario_reader_refuses_a_grid() {
        let e = Scenario::from_value(json!({
            "base": "circle",
            "grid": { "parameter": "sensor.bias", "values": [0.1] },
        }))
        .unwrap_err()
        .to_string();
        assert!(e.contains("grid of scenarios"), "{e}");
    }
}
