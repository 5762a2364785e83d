//! The registry of estimators and controllers that methods are made of.
//!
//! An entry carries everything the rest of the project needs to know about
//! one estimator or controller: its name (on the command line, in outputs),
//! its label (in tables), its colour (figures and MCAP scenes), what it
//! needs (weights), and its constructor, which reads the entry's parameters
//! from the scenario's `[estimators.NAME]` / `[controllers.NAME]` table.
//! Every list of methods the project prints is generated from here.
//!
//! Adding an estimator is one file with one `static` [`EstimatorEntry`],
//! registered with [`Registry::with_estimator`]; see
//! `examples/custom_estimator.rs`.

use alloc::borrow::Cow;
use alloc::format;
use alloc::string::{String, ToString};
use alloc::vec::Vec;

use bn_control::Gains;
use bn_estimators::math::Vec2;
use serde::de::DeserializeOwned;

use crate::error::{SimError, invalid};
use crate::models::Models;
use crate::rng::{CounterRng, Stream};
use crate::scenario::Scenario;

use super::Method;
use super::built::{BuiltController, BuiltEstimator};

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

    /// A seed for the estimator's own random stream, a function of the
    /// scenario's seed and the trial index alone (so results do not depend
    /// on threads or chunking).
    pub fn random_seed(&self) -> u64 {
        CounterRng::new(self.scenario.seed, self.trial as u64, Stream::Estimator).next_u64()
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
        }
    }

    /// The entry's parameters: its table in the scenario read over `P`'s
    /// defaults (use `#[serde(default, deny_unknown_fields)]`), or the
    /// defaults when the scenario has no table. Errors name the field, as
    /// in `estimators.deghat.gain`.
    pub fn params<P: DeserializeOwned + Default>(&self) -> Result<P, SimError> {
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

/// The estimators, controllers and named pairs a front end can choose
/// from. [`Registry::builtin`] holds the project's; add your own with
/// [`with_estimator`](Self::with_estimator) and
/// [`with_controller`](Self::with_controller).
#[derive(Debug, Clone)]
pub struct Registry {
    estimators: Vec<&'static EstimatorEntry>,
    controllers: Vec<&'static ControllerEntry>,
    aliases: Vec<&'static MethodAlias>,
}

impl Default for Registry {
    fn default() -> Self {
        Self::builtin()
    }
}

fn check_name(name: &str) -> Result<(), SimError> {
    let ok = !name.is_empty()
        && name
            .chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-');
    if ok {
        Ok(())
    } else {
        Err(SimError::BadEntryName(name.into()))
    }
}

impl Registry {
    /// The project's estimators, controllers and named pairs.
    pub fn builtin() -> Self {
        Self {
            estimators: super::builtin::ESTIMATORS.to_vec(),
            controllers: super::builtin::CONTROLLERS.to_vec(),
            aliases: super::builtin::ALIASES.to_vec(),
        }
    }

    /// This registry with one more estimator. Fails if the name is taken
    /// (by an estimator or a named pair) or is not `[a-z0-9-]+`.
    pub fn with_estimator(mut self, entry: &'static EstimatorEntry) -> Result<Self, SimError> {
        check_name(entry.name)?;
        check_name(entry.controller)?;
        if self.method_names().iter().any(|n| n == entry.name) {
            return Err(SimError::DuplicateEntry(entry.name.into()));
        }
        self.estimators.push(entry);
        Ok(self)
    }

    /// This registry with one more controller. Fails if the name is taken
    /// or is not `[a-z0-9-]+`.
    pub fn with_controller(mut self, entry: &'static ControllerEntry) -> Result<Self, SimError> {
        check_name(entry.name)?;
        if self.controllers.iter().any(|c| c.name == entry.name) {
            return Err(SimError::DuplicateEntry(entry.name.into()));
        }
        self.controllers.push(entry);
        Ok(self)
    }

    /// Every estimator, in registration order.
    pub fn estimators(&self) -> &[&'static EstimatorEntry] {
        &self.estimators
    }

    /// Every controller, in registration order.
    pub fn controllers(&self) -> &[&'static ControllerEntry] {
        &self.controllers
    }

    /// The estimator called `name` (case-insensitive).
    pub fn estimator(&self, name: &str) -> Result<&'static EstimatorEntry, SimError> {
        self.estimators
            .iter()
            .copied()
            .find(|e| e.name.eq_ignore_ascii_case(name))
            .ok_or_else(|| SimError::UnknownEstimator {
                name: name.into(),
                known: self.estimator_names(),
            })
    }

    /// The controller called `name` (case-insensitive).
    pub fn controller(&self, name: &str) -> Result<&'static ControllerEntry, SimError> {
        self.controllers
            .iter()
            .copied()
            .find(|c| c.name.eq_ignore_ascii_case(name))
            .ok_or_else(|| SimError::UnknownController {
                name: name.into(),
                known: self.controller_names(),
            })
    }

    /// The names of the named methods: each estimator with its own
    /// controller, then the named pairs.
    pub fn method_names(&self) -> Vec<String> {
        let mut names: Vec<String> = self.estimators.iter().map(|e| e.name.into()).collect();
        names.extend(self.aliases.iter().map(|a| a.name.to_string()));
        names
    }

    /// The method called `name`: an estimator's name (with its own
    /// controller), a named pair such as `sui-plain`, or
    /// `ESTIMATOR+CONTROLLER` such as `oracle+sui-t-pi`.
    pub fn method(&self, name: &str) -> Result<Method, SimError> {
        let name = name.trim();
        if let Some((e, c)) = name.split_once('+') {
            let estimator = self.estimator(e.trim())?;
            let controller = self.controller(c.trim())?;
            return Ok(Method::new(estimator, controller));
        }
        if let Some(alias) = self
            .aliases
            .iter()
            .find(|a| a.name.eq_ignore_ascii_case(name))
        {
            return Ok(Method::new(
                self.estimator(alias.estimator)?,
                self.controller(alias.controller)?,
            ));
        }
        match self.estimator(name) {
            Ok(estimator) => Ok(Method::new(
                estimator,
                self.controller(estimator.controller)?,
            )),
            Err(_) => Err(SimError::UnknownMethod {
                name: name.into(),
                known: self.method_names().join(", ") + ", or ESTIMATOR+CONTROLLER",
            }),
        }
    }

    /// Parses a comma-separated list such as `deghat,sui,oracle+sui-t-pi`
    /// (duplicates dropped, order kept). Two group names expand in place:
    /// `filters` (every Bayesian filter of [`super::filters`] with its own
    /// controller) and `all` (every estimator of this registry with its own
    /// controller, then the named pairs).
    pub fn methods(&self, list: &str) -> Result<Vec<Method>, SimError> {
        let mut methods = Vec::new();
        for name in list.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            let group: Vec<Method> = if name.eq_ignore_ascii_case("filters") {
                super::filters::ALL
                    .iter()
                    .map(|e| self.method(e.name))
                    .collect::<Result<_, _>>()?
            } else if name.eq_ignore_ascii_case("all") {
                self.estimators
                    .iter()
                    .map(|e| self.method(e.name))
                    .chain(self.aliases.iter().map(|a| self.method(a.name)))
                    .collect::<Result<_, _>>()?
            } else {
                alloc::vec![self.method(name)?]
            };
            for m in group {
                if !methods.contains(&m) {
                    methods.push(m);
                }
            }
        }
        if methods.is_empty() {
            return Err(SimError::NoMethods);
        }
        Ok(methods)
    }

    /// Checks that every `[estimators.NAME]` / `[controllers.NAME]` table of
    /// `scenario` names an entry of this registry and that its parameters
    /// parse (a misspelt table would otherwise be ignored).
    pub fn check_tables(&self, scenario: &Scenario, models: &Models) -> Result<(), SimError> {
        for name in scenario.estimators.keys() {
            // Tables are read by the entry's exact name.
            let exact = self
                .estimators
                .iter()
                .copied()
                .find(|e| e.name == name.as_str());
            let entry = exact.ok_or(()).map_err(|_| {
                invalid(
                    format!("estimators.{name}"),
                    format!("is not an estimator; known: {}", self.estimator_names()),
                )
            })?;
            if !entry.needs_weights || models.lstm.is_some() {
                (entry.build)(&Setup::for_estimator(scenario, models, entry))?;
            }
        }
        for name in scenario.controllers.keys() {
            let exact = self
                .controllers
                .iter()
                .copied()
                .find(|c| c.name == name.as_str());
            let entry = exact.ok_or(()).map_err(|_| {
                invalid(
                    format!("controllers.{name}"),
                    format!("is not a controller; known: {}", self.controller_names()),
                )
            })?;
            (entry.build)(&Setup::for_controller(scenario, models, entry))?;
        }
        Ok(())
    }

    fn estimator_names(&self) -> String {
        self.estimators
            .iter()
            .map(|e| e.name)
            .collect::<Vec<_>>()
            .join(", ")
    }

    fn controller_names(&self) -> String {
        self.controllers
            .iter()
            .map(|c| c.name)
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// A help text listing every named method, estimator and controller,
    /// one per line (for `--help`, docstrings and error messages).
    pub fn describe(&self) -> String {
        let mut out = String::from("methods (ESTIMATOR or ESTIMATOR+CONTROLLER):\n");
        for e in &self.estimators {
            out += &format!(
                "  {:<10} {} (with controller `{}`)\n",
                e.name, e.about, e.controller
            );
        }
        for a in &self.aliases {
            out += &format!("  {:<10} = {}+{}\n", a.name, a.estimator, a.controller);
        }
        out += "controllers:\n";
        for c in &self.controllers {
            out += &format!("  {:<10} {}\n", c.name, c.about);
        }
        out += "groups:\n  filters    every Bayesian filter with its own controller\n  all        every method above\n";
        out
    }

    /// The named pair for `(estimator, controller)`, if there is one.
    pub(crate) fn alias_of(estimator: &str, controller: &str) -> Option<&'static MethodAlias> {
        super::builtin::ALIASES
            .iter()
            .copied()
            .find(|a| a.estimator == estimator && a.controller == controller)
    }
}

/// `Cow` for a name that is static for named methods.
pub(crate) fn owned_or(
    name: Option<&'static str>,
    f: impl FnOnce() -> String,
) -> Cow<'static, str> {
    match name {
        Some(n) => Cow::Borrowed(n),
        None => Cow::Owned(f()),
    }
}
