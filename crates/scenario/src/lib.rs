//! # magevo-scenario: robots, field programs, fitness and design encodings
//!
//! The layer between the physics ([`magevo_mpm`]) and the optimizers: it knows what a strip robot
//! is, how a field program drives it, how a run is scored (docs/model.md §4), and how a vector of reals
//! becomes a magnetization design. It knows nothing of optimization algorithms.
//!
//! ## Where things live
//! - [`config`]: the scenario file, every key with its default (the thesis's walker).
//! - [`field`]: field programs (`thesis`, `thesis-code`, `rotating`, `table`).
//! - [`robot`]: segment boxes and particle sampling (lattice or seeded random).
//! - [`design`]: encodings (`components`, `direction`, `direction-levels`) and the design space
//!   (an encoding plus searched scenario keys).
//! - [`simulate`]: one run: stepping, recording, the rules, [`Outcome`].
//! - [`gait`]: the rules: the thesis's backward and height rules, their graded form, no flip, no
//!   jump.
//! - [`robust`]: robust scoring: seeded perturbations of a design and its rig, and how their
//!   scores are aggregated.
//! - [`objectives`]: robot objectives of multi-objective searches and the design measures they
//!   need (distinct directions, magnitude levels, magnetized volume).
//! - [`overrides`]: presets under files under `--set key=value`.

// `!(a > b)` is deliberate throughout: it is true for NaN, which must be refused too.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod config;
pub mod design;
pub mod error;
pub mod field;
pub mod gait;
mod keys;
pub mod limits;
pub mod objectives;
pub mod overrides;
pub mod parse_error;
pub mod robot;
pub mod robust;
pub mod simulate;

pub use config::{human_design, HeightRule, PerCellPerAxis, ScenarioConfig};
pub use design::{Design, DesignSpace, Encoding, SearchKey};
pub use error::ScenarioError;
pub use field::FieldProgram;
pub use gait::{GaitConfig, GaitReport, RuleMode};
pub use robust::{Aggregate, Draws, Perturbation, RobustConfig};
pub use simulate::{
    EngineOptions, Frame, NoObserver, Observer, Outcome, RunLimits, Termination, TrajectoryRow,
};

use std::path::Path;
use toml::Table;

/// The most particle samplings `fitness.samplings` allows (each is a whole simulation).
pub const MAX_SAMPLINGS: u32 = 64;

/// The names of the built-in presets.
pub const PRESETS: [&str; 3] = ["thesis", "thesis-code", "accurate"];

/// The scenario part of a preset, as TOML laid under the user's file.
///
/// `thesis` is the built-in default (the thesis text: smooth field, central-segment height rule,
/// lattice sampling); `thesis-code` is the published code (staircase field with a 20-step hold,
/// random particles at 10¹³ per m³, the all-segment absolute height rule, the strip where the code
/// placed it: 2.7 µm off the mirror plane the other presets are centred on). `accurate` is the
/// `thesis` walker with a floor whose grip does not grow with the number of steps (Coulomb
/// friction, μ = 1, instead of the stick rule) and that acts on the particles at 0.3 mm rather
/// than on the grid nodes (the same contact at every dx and wherever the body sits on the grid),
/// 8 particle rows per cell across the thickness, F updated from the shape functions' gradient
/// (no permanent set under cyclic bending), and the rules checked at the last step too
/// (docs/validation.md, "The step", "The walker's dx dependence" and "The floor's reach").
pub fn preset_scenario(name: &str) -> Result<Table, ScenarioError> {
    let text = match name {
        "thesis" => "",
        "thesis-code" => {
            r#"
[field]
program = "thesis-code"
[sampling]
kind = "random"
per_cell = 10.0
[fitness.height_rule]
rule = "all-absolute"
max_z_mm = 1.840
[robot]
origin_mm = [3.0027, 3.8552, 1.7409]
"#
        }
        "accurate" => {
            r#"
[boundary.floor]
rule = "friction"
mu = 1.0
[sampling]
per_cell_per_axis = [2, 2, 8]
[physics]
strain_update = "shape-gradient"
particle_floor_mm = 0.3
[fitness]
check_final_step = true
"#
        }
        other => {
            return Err(ScenarioError::invalid(
                "--preset",
                "preset",
                other,
                format!("one of {}", PRESETS.join(", ")),
            ))
        }
    };
    overrides::parse_table(text, "preset")
}

/// The built-in defaults as a TOML table, the lowest layer of every scenario.
pub fn default_table() -> Table {
    Table::try_from(ScenarioConfig::default()).expect("the defaults serialize")
}

/// A validated scenario and where it came from.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// The configuration, validated.
    pub config: ScenarioConfig,
    /// Where it came from (a path, or "built-in"), used in every error message.
    pub source: String,
}

impl Scenario {
    /// The built-in walker (thesis preset, human design).
    pub fn builtin() -> Self {
        Self {
            config: ScenarioConfig::default(),
            source: "built-in".into(),
        }
    }

    /// Loads a scenario: the preset (if any) under the file (if any) under the `--set` overrides.
    pub fn load(
        path: Option<&Path>,
        preset: Option<&str>,
        sets: &[String],
    ) -> Result<Self, ScenarioError> {
        let (file_table, source) = match path {
            Some(p) => {
                let file = p.display().to_string();
                let text = std::fs::read_to_string(p).map_err(|source| ScenarioError::Io {
                    file: file.clone(),
                    source,
                })?;
                (overrides::parse_table(&text, &file)?, file)
            }
            None => (Table::new(), "built-in".to_string()),
        };
        Self::from_layers(file_table, preset, sets, &source)
    }

    /// Builds a scenario from an already parsed table (inline in an experiment file, say).
    pub fn from_layers(
        table: Table,
        preset: Option<&str>,
        sets: &[String],
        source: &str,
    ) -> Result<Self, ScenarioError> {
        // Every layer lies over the complete defaults, so `--set field.frequency_hz=5` changes
        // one key of the default field program instead of replacing the program.
        let mut merged = default_table();
        if let Some(p) = preset {
            overrides::merge(&mut merged, preset_scenario(p)?);
        }
        overrides::merge(&mut merged, table);
        for s in sets {
            overrides::apply_set(&mut merged, s)?;
        }
        Self::from_table(merged, source)
    }

    /// Parses and validates a complete table.
    pub fn from_table(table: Table, source: &str) -> Result<Self, ScenarioError> {
        let config: ScenarioConfig =
            toml::Value::Table(table)
                .try_into()
                .map_err(|e: toml::de::Error| ScenarioError::Parse {
                    file: source.to_string(),
                    message: parse_error::describe(&e, None),
                })?;
        let s = Self {
            config,
            source: source.to_string(),
        };
        s.validate()?;
        Ok(s)
    }

    /// This scenario with `sets` (`key=value`, as `--set` takes them) applied over its resolved
    /// configuration, validated again; `source` names the result in errors.
    pub fn with_overrides(&self, sets: &[String], source: &str) -> Result<Self, ScenarioError> {
        let mut table = self.table();
        for s in sets {
            overrides::apply_set(&mut table, s)?;
        }
        Self::from_table(table, source)
    }

    /// The resolved configuration as a TOML table.
    pub fn table(&self) -> Table {
        match toml::Value::try_from(&self.config) {
            Ok(toml::Value::Table(t)) => t,
            _ => unreachable!("a scenario configuration serializes to a table"),
        }
    }

    /// The `k`-th of the `fitness.samplings` particle samplings a design is scored over (k = 0
    /// is this scenario itself). Random sampling takes seed `sampling.seed + k`. Lattice sampling
    /// has no seed: the robot is moved k/samplings of a grid cell along +y instead, so that its
    /// particles sit elsewhere relative to the grid (which is what a lattice's result depends on).
    pub fn sampling_variant(&self, k: u32) -> Result<Self, ScenarioError> {
        let mut s = self.clone();
        if k == 0 {
            return Ok(s);
        }
        let c = &mut s.config;
        if c.sampling.kind == "random" {
            c.sampling.seed = c.sampling.seed.wrapping_add(u64::from(k));
        } else {
            c.robot.origin_mm[1] += c.domain.dx_mm * f64::from(k) / f64::from(c.fitness.samplings);
        }
        s.source = format!("{} (sampling {k})", self.source);
        s.validate()?;
        Ok(s)
    }

    /// The resolved configuration as TOML (what `config.resolved.toml` holds).
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(&self.config).expect("a scenario always serializes")
    }

    /// Checks every value ([`ScenarioConfig::validate`]); the error names the file, the key, the
    /// value and what is allowed.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        self.config
            .validate(self.dt())
            .map_err(|(key, value, allowed)| {
                ScenarioError::invalid(&self.source, &key, value, allowed)
            })?;
        // Before anything is allocated: the particles, grid and memory this scenario would need.
        limits::check(&self.config, &self.source)
    }
}
