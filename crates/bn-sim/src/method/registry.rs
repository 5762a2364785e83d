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

use alloc::string::{String, ToString};
use alloc::vec::Vec;
use alloc::{format, vec};
use core::str::FromStr;

use serde::{Deserialize, Deserializer};

use super::builtin;
use super::entry::{ParamProbe, Seen};
use super::filters;
use super::pair::Method;
use crate::error::{SimError, invalid};
use crate::models::Models;
use crate::scenario::Scenario;

pub use super::entry::{
    BuildController, BuildEstimator, ControllerEntry, EstimatorEntry, MethodAlias, Rgb, Setup,
};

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
            estimators: builtin::ESTIMATORS.to_vec(),
            controllers: builtin::CONTROLLERS.to_vec(),
            aliases: builtin::ALIASES.to_vec(),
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
        if let Some((rule, rest)) = name.split_once(':') {
            let Some(fusion) = super::team::Fusion::parse(rule) else {
                return Err(SimError::UnknownMethod {
                    name: name.into(),
                    known: format!(
                        "a fusion rule ({}) before `:`",
                        super::team::Fusion::ALL.map(|f| f.name()).join(", ")
                    ),
                });
            };
            return Ok(self.method(rest)?.with_fusion(fusion));
        }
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
                filters::ALL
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
                vec![self.method(name)?]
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
        out += "fusion rules for a team ([team] agents = N), as FUSION:METHOD (e.g. central:bearing-nav):\n";
        for f in super::team::Fusion::ALL {
            out += &format!("  {:<11} {}\n", f.name(), f.about());
        }
        out
    }

    /// The parameter table of every estimator, then every controller, of
    /// this registry, as `scenario` sets it: the fields each constructor
    /// reads (through [`Setup::params`]), their defaults (for a type read
    /// through [`Setup::documented_params`], as every built-in's is) and the
    /// values the entry runs with in `scenario`.
    ///
    /// Each constructor is run once, without the learned models, on a setup
    /// that records what it reads; whatever it builds (or fails to build
    /// after reading its table) is dropped.
    ///
    /// ```
    /// use bn_sim::{Scenario, method::Registry};
    /// let scenario = Scenario::preset("nonholonomic")?;
    /// let tables = Registry::builtin().param_tables(&scenario);
    /// let deghat = tables.iter().find(|t| t.path() == "estimators.deghat").unwrap();
    /// assert_eq!(deghat.fields, Some(["gain"].as_slice()));
    /// assert_eq!(deghat.defaults.as_ref().unwrap()["gain"], 12.0);
    /// # Ok::<(), bn_sim::SimError>(())
    /// ```
    pub fn param_tables(&self, scenario: &Scenario) -> Vec<ParamTable> {
        let models = Models::default();
        let mut tables = Vec::new();
        for e in &self.estimators {
            let probe = ParamProbe::default();
            let setup = Setup::for_estimator(scenario, &models, e).with_probe(&probe);
            // Only what the constructor read matters, not what it built.
            let _built = (e.build)(&setup);
            tables.push(ParamTable::new("estimators", e.name, e.about, probe.seen()));
        }
        for c in &self.controllers {
            let probe = ParamProbe::default();
            let setup = Setup::for_controller(scenario, &models, c).with_probe(&probe);
            let _built = (c.build)(&setup);
            tables.push(ParamTable::new(
                "controllers",
                c.name,
                c.about,
                probe.seen(),
            ));
        }
        tables
    }
}

/// One entry's parameter table, as [`Registry::param_tables`] finds it.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamTable {
    /// `"estimators"` or `"controllers"`.
    pub kind: &'static str,
    /// The entry's name (the table is `[KIND.NAME]`).
    pub name: &'static str,
    /// The entry's one-line description.
    pub about: &'static str,
    /// The fields of the table, in declaration order (empty for an entry
    /// without parameters); `None` if the constructor did not read its
    /// table.
    pub fields: Option<&'static [&'static str]>,
    /// Each field's default, as serialised (`null` for an optional field
    /// that is unset by default); `None` if the entry's parameter type does
    /// not serialise (read through [`Setup::params`]).
    pub defaults: Option<serde_json::Value>,
    /// The parameters the entry runs with in the scenario (its table read
    /// over the defaults), as serialised; `None` where `defaults` is, or
    /// where the table does not parse.
    pub resolved: Option<serde_json::Value>,
}

impl ParamTable {
    fn new(kind: &'static str, name: &'static str, about: &'static str, seen: Seen) -> Self {
        Self {
            kind,
            name,
            about,
            fields: seen.fields,
            defaults: seen.defaults,
            resolved: seen.resolved,
        }
    }

    /// `KIND.NAME`, as in `estimators.deghat`.
    pub fn path(&self) -> String {
        format!("{}.{}", self.kind, self.name)
    }
}

impl Method {
    /// Parses a comma-separated list such as `deghat,sui` with the built-in
    /// registry (see [`Registry::methods`]).
    pub fn parse_list(list: &str) -> Result<Vec<Self>, SimError> {
        Registry::builtin().methods(list)
    }
}

impl FromStr for Method {
    type Err = SimError;

    /// Parses a method name with the built-in registry.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Registry::builtin().method(s)
    }
}

impl<'de> Deserialize<'de> for Method {
    /// Reads a method name with the built-in registry (methods of a
    /// user's registry are written as names but read back only through
    /// that registry).
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let name = String::deserialize(d)?;
        name.parse().map_err(serde::de::Error::custom)
    }
}
