//! The real-valued scenario keys as typed values: a dotted key (`field.frequency_hz`) names a field
//! of the configuration, which a searched key's value is written into directly, so that a
//! candidate's scenario is its base with a few numbers changed rather than a table serialized,
//! edited, parsed and checked again.
//!
//! The keys are those that hold a real in the scenario's resolved TOML (tables only: the entries of
//! `materials` and the components of vectors have no dotted key). A test compares this list with
//! the TOML of every preset and every variant, so that a new real key cannot be left out.

use crate::config::{HeightRule, ScenarioConfig};
use crate::error::ScenarioError;
use crate::field::FieldProgram;
use crate::Scenario;
use magevo_mpm::WallRule;

impl ScenarioConfig {
    /// The real at a dotted key, to write into; None when the key does not name a real of this
    /// configuration (an unknown key, a key of another field program or rule, an integer).
    pub fn real_mut(&mut self, key: &str) -> Option<&mut f64> {
        let (section, rest) = key.split_once('.').unwrap_or((key, ""));
        match (section, rest) {
            ("duration_s", "") => Some(&mut self.duration_s),
            ("domain", "dx_mm") => Some(&mut self.domain.dx_mm),
            ("time", "dt_s") => Some(&mut self.time.dt_s),
            ("time", "cfl") => self.time.cfl.as_mut(),
            ("physics", "damping") => Some(&mut self.physics.damping),
            ("physics", "flip_time_s") => Some(&mut self.physics.flip_time_s),
            ("physics", "particle_floor_mm") => self.physics.particle_floor_mm.as_mut(),
            ("physics", "viscosity_pa_s") => Some(&mut self.physics.viscosity_pa_s),
            ("boundary", wall) => {
                let (side, field) = wall.split_once('.')?;
                let rule = match side {
                    "floor" => &mut self.boundary.floor,
                    "walls" => &mut self.boundary.walls,
                    _ => return None,
                };
                match (rule, field) {
                    (WallRule::Friction { mu }, "mu") => Some(mu),
                    (WallRule::Grip { time_s }, "time_s") => Some(time_s),
                    _ => None,
                }
            }
            ("robot", field) => {
                let r = &mut self.robot;
                match field {
                    "length_mm" => Some(&mut r.length_mm),
                    "width_mm" => Some(&mut r.width_mm),
                    "thickness_mm" => Some(&mut r.thickness_mm),
                    "remanence_t" => Some(&mut r.remanence_t),
                    _ => None,
                }
            }
            ("sampling", "per_cell") => Some(&mut self.sampling.per_cell),
            ("field", field) => self.field.real_mut(field),
            ("fitness", field) => {
                let f = &mut self.fitness;
                match field {
                    "backward_limit_mm" => Some(&mut f.backward_limit_mm),
                    "penalty_mm_s" => Some(&mut f.penalty_mm_s),
                    "measure_from_s" => Some(&mut f.measure_from_s),
                    "height_from_s" => Some(&mut f.height_from_s),
                    "average_over_s" => Some(&mut f.average_over_s),
                    "gait.height_penalty_per_mm" => Some(&mut f.gait.height_penalty_per_mm),
                    "gait.backward_penalty_per_mm" => Some(&mut f.gait.backward_penalty_per_mm),
                    "gait.contact_gap_mm" => Some(&mut f.gait.contact_gap_mm),
                    "gait.cycle_s" => f.gait.cycle_s.as_mut(),
                    "robust.angle_deg" => Some(&mut f.robust.angle_deg),
                    "robust.magnitude_pct" => Some(&mut f.robust.magnitude_pct),
                    "robust.frequency_pct" => Some(&mut f.robust.frequency_pct),
                    "robust.peak_pct" => Some(&mut f.robust.peak_pct),
                    "robust.friction_pct" => Some(&mut f.robust.friction_pct),
                    "robust.cvar_fraction" => Some(&mut f.robust.cvar_fraction),
                    _ => match (&mut f.height_rule, field.strip_prefix("height_rule.")?) {
                        (HeightRule::CentralRelative { max_rise_mm }, "max_rise_mm")
                        | (HeightRule::AllRelative { max_rise_mm }, "max_rise_mm") => {
                            Some(max_rise_mm)
                        }
                        (HeightRule::AllAbsolute { max_z_mm }, "max_z_mm") => Some(max_z_mm),
                        _ => None,
                    },
                }
            }
            _ => None,
        }
    }

    /// The real at a dotted key ([`ScenarioConfig::real_mut`]), or None.
    pub fn real(&self, key: &str) -> Option<f64> {
        self.clone().real_mut(key).map(|v| *v)
    }
}

impl FieldProgram {
    /// The real of this program called `field` (`frequency_hz`), to write into.
    fn real_mut(&mut self, field: &str) -> Option<&mut f64> {
        match self {
            FieldProgram::Thesis(s) | FieldProgram::ThesisCode(s) => match field {
                "frequency_hz" => Some(&mut s.frequency_hz),
                "b_max_mt" => Some(&mut s.b_max_mt),
                "start_angle_deg" => Some(&mut s.start_angle_deg),
                "sweep_deg" => Some(&mut s.sweep_deg),
                _ => None,
            },
            FieldProgram::Rotating(r) => match field {
                "magnitude_mt" => Some(&mut r.magnitude_mt),
                "frequency_hz" => Some(&mut r.frequency_hz),
                "phase_deg" => Some(&mut r.phase_deg),
                _ => None,
            },
            FieldProgram::Table(_) => None,
        }
    }
}

impl Scenario {
    /// This scenario with the reals at the dotted keys of `settings` set to their values and
    /// checked again ([`Scenario::validate`]); `source` names the result in errors. Gives the same
    /// scenario as [`Scenario::with_overrides`] of the same settings written as `key=value`, without
    /// the text in between.
    pub fn with_reals(
        &self,
        settings: &[(String, f64)],
        source: &str,
    ) -> Result<Self, ScenarioError> {
        let mut s = Self {
            config: self.config.clone(),
            source: source.to_string(),
        };
        for (key, value) in settings {
            let slot = s.config.real_mut(key).ok_or_else(|| {
                ScenarioError::invalid(
                    source,
                    key,
                    value,
                    "a dotted scenario key whose value is a real, e.g. field.frequency_hz",
                )
            })?;
            *slot = *value;
        }
        s.validate()?;
        Ok(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use toml::{Table, Value};

    /// Every dotted key whose value is a real in a TOML table, with its value.
    fn real_keys(table: &Table, prefix: &str, out: &mut Vec<(String, f64)>) {
        for (k, v) in table {
            let key = if prefix.is_empty() {
                k.clone()
            } else {
                format!("{prefix}.{k}")
            };
            match v {
                Value::Float(f) => out.push((key, *f)),
                Value::Table(t) => real_keys(t, &key, out),
                _ => {}
            }
        }
    }

    /// Scenarios that between them hold every variant with reals: the presets, each field
    /// program, each height rule, friction and grip walls, a CFL limit, FLIP's time and a floor on
    /// the particles.
    fn variants() -> Vec<Scenario> {
        let sets: Vec<Vec<&str>> = vec![
            vec![],
            vec!["field.program=\"thesis-code\""],
            vec!["field={ program = \"rotating\", magnitude_mt = 8.0, frequency_hz = 5.0 }"],
            vec!["fitness.height_rule={ rule = \"all-absolute\" }"],
            vec!["fitness.height_rule={ rule = \"all-relative\" }"],
            vec![
                "boundary.floor={ rule = \"friction\", mu = 0.4 }",
                "boundary.walls={ rule = \"friction\", mu = 0.2 }",
            ],
            vec![
                "boundary.floor={ rule = \"grip\", time_s = 1e-5 }",
                "boundary.walls={ rule = \"grip\", time_s = 2e-5 }",
            ],
            vec!["time.cfl=0.3"],
            vec!["physics.flip_time_s=7e-5", "physics.particle_floor_mm=0.3"],
            vec!["dim=2"],
            vec!["fitness.gait.cycle_s=0.1"],
        ];
        let mut out: Vec<Scenario> = sets
            .iter()
            .map(|s| {
                let s: Vec<String> = s.iter().map(|x| x.to_string()).collect();
                Scenario::from_layers(Table::new(), None, &s, "test").unwrap()
            })
            .collect();
        for p in crate::PRESETS {
            out.push(Scenario::from_layers(Table::new(), Some(p), &[], "test").unwrap());
        }
        out
    }

    /// The typed keys are exactly the reals of the resolved TOML, with the same values; and
    /// setting one gives the scenario that the same `key=value` override gives, to the bit.
    #[test]
    fn typed_keys_are_the_toml_reals_and_set_them_as_overrides_do() {
        for s in variants() {
            let mut keys = Vec::new();
            real_keys(&s.table(), "", &mut keys);
            assert!(keys.len() > 10, "{keys:?}");
            for (key, value) in &keys {
                assert_eq!(
                    s.config.real(key).map(f64::to_bits),
                    Some(value.to_bits()),
                    "{key} in {}",
                    s.to_toml()
                );
                let changed = value * 1.03 + 1e-3;
                let typed = s.with_reals(&[(key.clone(), changed)], "x");
                let text = s.with_overrides(&[crate::overrides::set_real(key, changed)], "x");
                match (typed, text) {
                    (Ok(a), Ok(b)) => assert_eq!(a, b, "{key}"),
                    (Err(a), Err(b)) => assert_eq!(a.to_string(), b.to_string(), "{key}"),
                    (a, b) => panic!("{key}: typed {a:?}, text {b:?}"),
                }
            }
            // Nothing else answers: integers, strings, other variants' keys.
            for key in [
                "dim",
                "robot.segments",
                "name",
                "field.program",
                "field.times_s",
                "x",
            ] {
                assert_eq!(s.config.real(key), None, "{key}");
            }
        }
    }

    #[test]
    fn an_unknown_key_is_refused_naming_it() {
        let s = Scenario::builtin();
        let e = s
            .with_reals(&[("field.frequency".into(), 5.0)], "search")
            .unwrap_err()
            .to_string();
        assert!(e.contains("field.frequency") && e.contains("search"), "{e}");
        let e = s
            .with_reals(&[("field.frequency_hz".into(), -1.0)], "search")
            .unwrap_err()
            .to_string();
        assert!(e.contains("frequency_hz"), "{e}");
    }
}
