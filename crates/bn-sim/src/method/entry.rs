//! The registry's entry types: what one estimator, controller or named
//! pair is ([`EstimatorEntry`], [`ControllerEntry`], [`MethodAlias`]) and
//! what its constructor gets ([`Setup`]).
//!
//! They depend on nothing of the registry, the built-ins or the filters:
//! those import them (see [`super::registry`]).

use alloc::format;
use alloc::string::{String, ToString};
use core::cell::RefCell;

use bn_control::Gains;
use bn_estimators::math::Vec2;
use serde::Serialize;
use serde::de::DeserializeOwned;

use super::built::{BuiltController, BuiltEstimator};
use crate::error::{SimError, invalid};
use crate::models::Models;
use crate::rng::{CounterRng, Stream};
use crate::scenario::Scenario;

/// An sRGB colour, the same in figures and in MCAP scenes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Rgb(pub u8, pub u8, pub u8);

impl Rgb {
    /// The components scaled to `[0, 1]` (for Foxglove's colour messages).
    pub fn unit(self) -> [f64; 3] {
        [self.0, self.1, self.2].map(|c| f64::from(c) / 255.0)
    }
}

/// Builds an entry's estimator for one trial (a built-in by value, any
/// other with [`BuiltEstimator::boxed`]). It may borrow from the
/// [`Setup`]'s models (the LSTM's weights).
pub type BuildEstimator = for<'a> fn(&Setup<'a>) -> Result<BuiltEstimator<'a>, SimError>;

/// Builds an entry's controller for one trial (any other than the
/// built-ins with [`BuiltController::boxed`]).
pub type BuildController = fn(&Setup<'_>) -> Result<BuiltController, SimError>;

/// One estimator of the registry.
#[derive(Debug, Clone, Copy)]
pub struct EstimatorEntry {
    /// Name on the command line and in outputs (`[a-z0-9-]`, no `+`).
    pub name: &'static str,
    /// Label in tables, for the method that pairs it with its
    /// [`controller`](Self::controller).
    pub label: &'static str,
    /// One line for help texts.
    pub about: &'static str,
    /// Colour in figures and MCAP scenes.
    pub colour: Rgb,
    /// True if it needs [`Models::lstm`].
    pub needs_weights: bool,
    /// The controller it was published with: the method named after the
    /// estimator alone pairs it with this one.
    pub controller: &'static str,
    /// Constructor; reads `[estimators.NAME]` through [`Setup::params`].
    pub build: BuildEstimator,
}

/// One controller of the registry.
#[derive(Debug, Clone, Copy)]
pub struct ControllerEntry {
    /// Name in `ESTIMATOR+CONTROLLER` (`[a-z0-9-]`, no `+`).
    pub name: &'static str,
    /// Label in tables.
    pub label: &'static str,
    /// One line for help texts.
    pub about: &'static str,
    /// True when the law has a team spacing rule
    /// ([`Controller::control_in_team`](bn_control::Controller::control_in_team)
    /// regulates the gap to the agent ahead), so that in a team it needs a
    /// route to the agent ahead.
    pub spacing: bool,
    /// Constructor; reads `[controllers.NAME]` through [`Setup::params`].
    pub build: BuildController,
}

/// A named pair that is not an estimator with its own controller
/// (`sui-plain` = `sui+sui-p`).
#[derive(Debug, Clone, Copy)]
pub struct MethodAlias {
    /// The method's name.
    pub name: &'static str,
    /// Label in tables.
    pub label: &'static str,
    /// Colour in figures and MCAP scenes.
    pub colour: Rgb,
    /// The estimator's name.
    pub estimator: &'static str,
    /// The controller's name.
    pub controller: &'static str,
}

/// What a constructor gets: the scenario, the models and its own
/// parameter table.
#[derive(Debug, Clone, Copy)]
pub struct Setup<'a> {
    /// The scenario being run.
    pub scenario: &'a Scenario,
    /// The learned models.
    pub models: &'a Models,
    kind: &'static str,
    name: &'static str,
    table: Option<&'a serde_json::Value>,
    trial: usize,
    agent: usize,
    fused: bool,
    probe: Option<&'a ParamProbe>,
}

impl<'a> Setup<'a> {
    /// The setup of estimator `entry`.
    pub fn for_estimator(
        scenario: &'a Scenario,
        models: &'a Models,
        entry: &'static EstimatorEntry,
    ) -> Self {
        Self {
            scenario,
            models,
            kind: "estimators",
            name: entry.name,
            table: scenario.estimators.get(entry.name),
            trial: 0,
            agent: 0,
            fused: false,
            probe: None,
        }
    }

    /// The same setup for trial `index` (default 0).
    pub fn with_trial(mut self, index: usize) -> Self {
        self.trial = index;
        self
    }

    /// The trial index the estimator or controller is built for.
    pub fn trial(&self) -> usize {
        self.trial
    }

    /// The same setup for agent `agent` of a team (default 0, the single
    /// agent).
    pub fn with_agent(mut self, agent: usize) -> Self {
        self.agent = agent;
        self
    }

    /// The agent of the team the estimator or controller is built for.
    pub fn agent(&self) -> usize {
        self.agent
    }

    /// The same setup for a filter that will fuse a team's bearings
    /// (`central` or `distributed`).
    pub fn with_fused(mut self, fused: bool) -> Self {
        self.fused = fused;
        self
    }

    /// True when the filter fuses the bearings of a team of two or more
    /// (its track then starts triangulated).
    pub fn fuses_a_team(&self) -> bool {
        self.fused && self.scenario.team.is_team()
    }

    /// A seed for the estimator's own random stream, a function of the
    /// scenario's seed, the trial index and the agent alone (so results do
    /// not depend on threads or chunking; agent 0's is the single
    /// agent's).
    pub fn random_seed(&self) -> u64 {
        CounterRng::for_agent(
            self.scenario.seed,
            self.trial as u64,
            Stream::Estimator,
            self.agent,
        )
        .next_u64()
    }

    /// The setup of controller `entry`.
    pub fn for_controller(
        scenario: &'a Scenario,
        models: &'a Models,
        entry: &'static ControllerEntry,
    ) -> Self {
        Self {
            scenario,
            models,
            kind: "controllers",
            name: entry.name,
            table: scenario.controllers.get(entry.name),
            trial: 0,
            agent: 0,
            fused: false,
            probe: None,
        }
    }

    /// The entry's parameters: its table in the scenario read over `P`'s
    /// defaults (use `#[serde(default, deny_unknown_fields)]`), or the
    /// defaults when the scenario has no table. Errors name the field, as
    /// in `estimators.deghat.gain`.
    ///
    /// The field names of `P` are what
    /// [`Registry::param_tables`](super::Registry::param_tables) lists for
    /// the entry; use [`documented_params`](Self::documented_params) for a
    /// type that also serialises, so that its defaults are listed too (in
    /// `bn-cli scenario`).
    pub fn params<P: DeserializeOwned + Default>(&self) -> Result<P, SimError> {
        if let Some(probe) = self.probe {
            probe.note_fields(field_names::<P>());
        }
        let Some(table) = self.table else {
            return Ok(P::default());
        };
        serde_path_to_error::deserialize(table).map_err(|e| {
            let path = e.path().to_string();
            let field = if path == "." {
                format!("{}.{}", self.kind, self.name)
            } else {
                format!("{}.{}.{path}", self.kind, self.name)
            };
            invalid(field, e.into_inner().to_string())
        })
    }

    /// [`params`](Self::params) for a type that serialises: the same
    /// parameters, and [`Registry::param_tables`](super::Registry::param_tables)
    /// lists `P::default()` as the entry's defaults (the built-in entries
    /// read their tables so).
    pub fn documented_params<P: DeserializeOwned + Serialize + Default>(
        &self,
    ) -> Result<P, SimError> {
        if let Some(probe) = self.probe {
            probe.note_defaults(serde_json::to_value(P::default()).ok());
        }
        let p: P = self.params()?;
        if let Some(probe) = self.probe {
            probe.note_resolved(serde_json::to_value(&p).ok());
        }
        Ok(p)
    }

    /// This setup, recording what the constructor reads into `probe`.
    pub(crate) fn with_probe(mut self, probe: &'a ParamProbe) -> Self {
        self.probe = Some(probe);
        self
    }

    /// Where the entry's parameters live: `estimators.NAME` or
    /// `controllers.NAME`.
    pub fn table_path(&self) -> String {
        format!("{}.{}", self.kind, self.name)
    }

    /// Checks that parameter `field` is finite and positive, naming it as
    /// `estimators.NAME.field` in the error.
    pub fn positive(&self, field: &str, value: f64) -> Result<f32, SimError> {
        if value.is_finite() && value > 0.0 {
            Ok(value as f32)
        } else {
            Err(invalid(
                format!("{}.{}.{field}", self.kind, self.name),
                format!("must be finite and > 0, got {value}"),
            ))
        }
    }

    /// `value` in `f32` when it is finite and `≥ 0`, else an error naming
    /// `[kind.NAME].field`.
    pub fn non_negative(&self, field: &str, value: f64) -> Result<f32, SimError> {
        if value.is_finite() && value >= 0.0 {
            Ok(value as f32)
        } else {
            Err(invalid(
                format!("{}.{}.{field}", self.kind, self.name),
                format!("must be finite and >= 0, got {value}"),
            ))
        }
    }

    /// The control period `dt` in `f32`.
    pub fn dt(&self) -> f32 {
        self.scenario.dt as f32
    }

    /// The initial target position estimate `p̂_T(0)`.
    pub fn initial_estimate(&self) -> Vec2 {
        self.scenario.initial_estimate()
    }

    /// The circumnavigation gains shared by every method.
    pub fn gains(&self) -> Gains {
        self.scenario.gains()
    }
}

/// What a constructor read of its parameter table, recorded on a probing
/// [`Setup`] (see [`Registry::param_tables`](super::Registry::param_tables)).
#[derive(Debug, Default)]
pub(crate) struct ParamProbe {
    seen: RefCell<Seen>,
}

/// The record of a [`ParamProbe`].
#[derive(Debug, Default, Clone)]
pub(crate) struct Seen {
    /// The parameter type's fields, in declaration order (`Some(&[])` for a
    /// table without parameters); `None` if the constructor never read its
    /// table.
    pub fields: Option<&'static [&'static str]>,
    /// `P::default()` as serialised (read through
    /// [`Setup::documented_params`]).
    pub defaults: Option<serde_json::Value>,
    /// The parameters read from the scenario, as serialised.
    pub resolved: Option<serde_json::Value>,
}

impl ParamProbe {
    /// What was recorded (the first read, if the constructor read twice).
    pub(crate) fn seen(&self) -> Seen {
        self.seen.borrow().clone()
    }

    fn note_fields(&self, fields: &'static [&'static str]) {
        self.seen.borrow_mut().fields.get_or_insert(fields);
    }

    fn note_defaults(&self, defaults: Option<serde_json::Value>) {
        let mut seen = self.seen.borrow_mut();
        if seen.defaults.is_none() {
            seen.defaults = defaults;
        }
    }

    fn note_resolved(&self, resolved: Option<serde_json::Value>) {
        let mut seen = self.seen.borrow_mut();
        if seen.resolved.is_none() {
            seen.resolved = resolved;
        }
    }
}

/// The field names of struct `P`, in declaration order, as its
/// `Deserialize` impl declares them (empty for a type that is not a struct).
pub(crate) fn field_names<P: DeserializeOwned>() -> &'static [&'static str] {
    let fields = core::cell::Cell::new(None);
    // The value is the struct read from an empty table, or an error for a
    // struct with required fields: either way the names were seen.
    let _ignored = P::deserialize(FieldNames(&fields));
    fields.get().unwrap_or(&[])
}

/// A deserializer that offers an empty table and records the fields the
/// struct asks for.
struct FieldNames<'c>(&'c core::cell::Cell<Option<&'static [&'static str]>>);

/// An empty table.
struct EmptyTable;

impl<'de> serde::de::MapAccess<'de> for EmptyTable {
    type Error = serde::de::value::Error;

    fn next_key_seed<K: serde::de::DeserializeSeed<'de>>(
        &mut self,
        _seed: K,
    ) -> Result<Option<K::Value>, Self::Error> {
        Ok(None)
    }

    fn next_value_seed<V: serde::de::DeserializeSeed<'de>>(
        &mut self,
        _seed: V,
    ) -> Result<V::Value, Self::Error> {
        Err(serde::de::Error::custom("an empty table has no values"))
    }
}

impl<'de> serde::Deserializer<'de> for FieldNames<'_> {
    type Error = serde::de::value::Error;

    fn deserialize_any<V: serde::de::Visitor<'de>>(
        self,
        visitor: V,
    ) -> Result<V::Value, Self::Error> {
        visitor.visit_map(EmptyTable)
    }

    fn deserialize_struct<V: serde::de::Visitor<'de>>(
        self,
        _name: &'static str,
        fields: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value, Self::Error> {
        self.0.set(Some(fields));
        visitor.visit_map(EmptyTable)
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string
        bytes byte_buf option unit unit_struct newtype_struct seq tuple
        tuple_struct map enum identifier ignored_any
    }
}
