//! The gait rules: the thesis's backward and height rules, which stop a run and score it
//! penalty / t, and beside them a graded form of the same two rules and a physically stated
//! "no flip, no jump" rule, so that a design a micrometre over the height limit and a design that
//! somersaults are told apart (see `docs/robustness.md`).
//!
//! All of it is chosen by `[fitness.gait]` keys; the defaults are the thesis's rules alone, which
//! the `thesis` presets use, and they give the same results, bit for bit, as before these keys.

use crate::config::HeightRule;
use crate::simulate::Termination;
use crate::ScenarioConfig;
use serde::{Deserialize, Serialize};

/// How the backward and height rules act.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RuleMode {
    /// The thesis's: the first check at which a rule is broken stops the run, which scores
    /// `penalty_mm_s / t`, however little the rule was exceeded.
    Stop,
    /// The rules never stop the run; the fitness is the distance less `height_penalty_per_mm`
    /// times the largest height excess and `backward_penalty_per_mm` times the largest backward
    /// excess seen at any check.
    Graded,
}

/// The `[fitness.gait]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GaitConfig {
    /// "stop" (default, the thesis's) or "graded".
    #[serde(default = "d_rules")]
    pub rules: RuleMode,
    /// Graded rules: fitness lost per mm the height rule's limit is exceeded by (its largest
    /// excess over the run). Default 100: one µm over costs 0.1 mm.
    #[serde(default = "d_height_penalty")]
    pub height_penalty_per_mm: f64,
    /// Graded rules: fitness lost per mm the robot went further back than
    /// `fitness.backward_limit_mm` (its largest excess). Default 10: 0.1 mm further costs 1 mm.
    #[serde(default = "d_backward_penalty")]
    pub backward_penalty_per_mm: f64,
    /// Stop with "flip" (scored `penalty_mm_s / t`) when the body's end segments swap their order
    /// along the walking axis (+y): the back segment's mean ahead of the front segment's. A walker
    /// arches but never turns over; a somersault must pass through that order. Default false.
    #[serde(default)]
    pub no_flip: bool,
    /// Stop with "jump" (scored `penalty_mm_s / t`) at the end of a field cycle in which the
    /// body's lowest particle never came within `contact_gap_mm` of the floor: a walker pushes
    /// off the floor every cycle, a jumper or a hopper leaves it. Default false.
    #[serde(default)]
    pub floor_contact: bool,
    /// Floor contact: how far above the floor the lowest particle may stay and still count as
    /// touching it, mm, above [`ScenarioConfig::floor_z_mm`] (the plane of a floor on the
    /// particles, or where a particle's stencil reaches the grid floor's nodes). Default 0.05.
    #[serde(default = "d_gap")]
    pub contact_gap_mm: f64,
    /// Floor contact: the cycle length, s. Default: the field program's period (1 / frequency;
    /// a periodic table's length). Required when the field has no period.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cycle_s: Option<f64>,
}

fn d_rules() -> RuleMode {
    RuleMode::Stop
}
fn d_height_penalty() -> f64 {
    100.0
}
fn d_backward_penalty() -> f64 {
    10.0
}
fn d_gap() -> f64 {
    0.05
}

impl Default for GaitConfig {
    fn default() -> Self {
        Self {
            rules: d_rules(),
            height_penalty_per_mm: d_height_penalty(),
            backward_penalty_per_mm: d_backward_penalty(),
            no_flip: false,
            floor_contact: false,
            contact_gap_mm: d_gap(),
            cycle_s: None,
        }
    }
}

impl GaitConfig {
    /// Checks the keys against the scenario; returns (key, value, allowed) of the first problem.
    pub fn validate(&self, c: &ScenarioConfig) -> Result<(), (String, String, String)> {
        let bad =
            |k: &str, v: String, a: &str| Err((format!("fitness.gait.{k}"), v, a.to_string()));
        for (key, v) in [
            ("height_penalty_per_mm", self.height_penalty_per_mm),
            ("backward_penalty_per_mm", self.backward_penalty_per_mm),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(
                    key,
                    v.to_string(),
                    "a finite weight >= 0 (mm of fitness per mm)",
                );
            }
        }
        if !(self.contact_gap_mm.is_finite() && self.contact_gap_mm >= 0.0) {
            return bad(
                "contact_gap_mm",
                self.contact_gap_mm.to_string(),
                "a finite distance >= 0 mm",
            );
        }
        if let Some(t) = self.cycle_s {
            if !(t.is_finite() && t > 0.0) {
                return bad("cycle_s", t.to_string(), "a finite time > 0 s");
            }
        }
        if self.floor_contact && self.cycle(c).is_none() {
            return bad(
                "cycle_s",
                "unset".into(),
                &format!(
                    "a cycle length in s: the field program `{}` has no period",
                    c.field.name()
                ),
            );
        }
        Ok(())
    }

    /// The cycle the floor-contact rule checks, s: `cycle_s`, or the field's period.
    pub fn cycle(&self, c: &ScenarioConfig) -> Option<f64> {
        self.cycle_s.or_else(|| c.field.period_s())
    }

    /// One line for outputs: which gait rules were applied.
    pub fn describe(&self) -> String {
        let mut parts = vec![match self.rules {
            RuleMode::Stop => "backward and height rules stop the run".to_string(),
            RuleMode::Graded => format!(
                "graded backward and height rules ({} mm per mm over the height limit, {} mm per \
                 mm over the backward limit)",
                self.height_penalty_per_mm, self.backward_penalty_per_mm
            ),
        }];
        if self.no_flip {
            parts.push("no flip (end segments keep their order along y)".into());
        }
        if self.floor_contact {
            parts.push(format!(
                "no jump (the lowest point within {} mm of the floor once per cycle)",
                self.contact_gap_mm
            ));
        }
        parts.join("; ")
    }
}

/// What the gait rules saw during one run.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct GaitReport {
    /// The largest amount by which the height rule's limit was exceeded at a check, mm (0 when it
    /// never was). Under the stop rules, the excess at the check that stopped the run.
    pub height_excess_mm: f64,
    /// The largest amount by which the robot was further back than `backward_limit_mm`, mm.
    pub backward_excess_mm: f64,
    /// The fitness taken off by the graded rules, mm (0 under the stop rules).
    pub penalty_mm: f64,
    /// The smallest lead of the front segment's mean over the back segment's along y seen at a
    /// check, mm; negative means the body turned over.
    pub min_end_lead_mm: f64,
    /// Per field cycle checked for floor contact (complete cycles only), the lowest particle's
    /// lowest height at a check in it, mm; a value above the contact height
    /// ([`ScenarioConfig::floor_z_mm`] plus `contact_gap_mm`) is a cycle in the air.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub cycle_lowest_mm: Vec<f64>,
}

/// Applies the gait rules at each check of one run.
pub(crate) struct GaitMonitor {
    gait: GaitConfig,
    backward_limit_mm: f64,
    height_rule: HeightRule,
    /// The height rule is judged from this time on (`fitness.height_from_s`).
    height_from_s: f64,
    /// Lowest-particle height that counts as touching the floor, mm.
    contact_z_mm: f64,
    cycle_s: Option<f64>,
    /// The cycle the checks are in, and whether the body touched the floor in it.
    cycle: u64,
    touched: bool,
    lowest_in_cycle_mm: f64,
    report: GaitReport,
}

impl GaitMonitor {
    pub(crate) fn new(c: &ScenarioConfig) -> Self {
        let gait = c.fitness.gait.clone();
        let cycle_s = gait.floor_contact.then(|| gait.cycle(c)).flatten();
        Self {
            backward_limit_mm: c.fitness.backward_limit_mm,
            height_rule: c.fitness.height_rule.clone(),
            height_from_s: c.fitness.height_from_s,
            contact_z_mm: c.floor_z_mm() + gait.contact_gap_mm,
            cycle_s,
            cycle: 0,
            touched: false,
            lowest_in_cycle_mm: f64::INFINITY,
            report: GaitReport {
                min_end_lead_mm: f64::INFINITY,
                ..GaitReport::default()
            },
            gait,
        }
    }

    /// Whether the checks need the lowest particle's height.
    pub(crate) fn needs_lowest(&self) -> bool {
        self.cycle_s.is_some()
    }

    /// The rules at one check, `now` being the segment means (mm) at time `t_s` and `lowest_mm`
    /// the lowest particle's height (when [`Self::needs_lowest`]); Some(termination) if the run
    /// must stop.
    pub(crate) fn check(
        &mut self,
        initial: &[[f64; 3]],
        now: &[[f64; 3]],
        fit_seg: usize,
        t_s: f64,
        lowest_mm: Option<f64>,
    ) -> Option<Termination> {
        let displacement = now[fit_seg][1] - initial[fit_seg][1];
        if !displacement.is_finite() {
            return Some(Termination::SimulationFailed {
                t_s,
                error: "segment position is not finite".into(),
            });
        }
        let backward_excess = -self.backward_limit_mm - displacement;
        let limits = if t_s >= self.height_from_s {
            watched(&self.height_rule, initial, fit_seg)
        } else {
            Vec::new()
        };
        match self.gait.rules {
            RuleMode::Stop => {
                if displacement < -self.backward_limit_mm {
                    self.report.backward_excess_mm = backward_excess;
                    return Some(Termination::Backward {
                        t_s,
                        displacement_mm: displacement,
                    });
                }
                // The first segment over its limit, as the thesis's check.
                let over = limits.iter().find(|&&(s, limit)| now[s][2] > limit);
                if let Some(&(segment, limit_mm)) = over {
                    let z_mm = now[segment][2];
                    self.report.height_excess_mm = z_mm - limit_mm;
                    return Some(Termination::HeightExceeded {
                        t_s,
                        segment,
                        z_mm,
                        limit_mm,
                    });
                }
            }
            RuleMode::Graded => {
                let r = &mut self.report;
                r.backward_excess_mm = r.backward_excess_mm.max(backward_excess);
                for &(s, limit) in &limits {
                    r.height_excess_mm = r.height_excess_mm.max(now[s][2] - limit);
                }
            }
        }
        let last = now.len() - 1;
        let lead = now[last][1] - now[0][1];
        self.report.min_end_lead_mm = self.report.min_end_lead_mm.min(lead);
        if self.gait.no_flip && lead < 0.0 {
            return Some(Termination::Flipped {
                t_s,
                back_y_mm: now[0][1],
                front_y_mm: now[last][1],
            });
        }
        if let (Some(cycle_s), Some(z)) = (self.cycle_s, lowest_mm) {
            let cycle = (t_s / cycle_s).floor() as u64;
            if cycle > self.cycle {
                if let Some(t) = self.end_cycle(t_s) {
                    return Some(t);
                }
                self.cycle = cycle;
            }
            self.touch(z);
        }
        None
    }

    /// The floor-contact rule at the end of a run that completed: its last cycle is judged when
    /// the run reached that cycle's end (to within a step, `dt_s`).
    pub(crate) fn finish(
        &mut self,
        t_s: f64,
        dt_s: f64,
        lowest_mm: Option<f64>,
    ) -> Option<Termination> {
        let (Some(cycle_s), Some(z)) = (self.cycle_s, lowest_mm) else {
            return None;
        };
        self.touch(z);
        if t_s + dt_s * 0.5 >= (self.cycle + 1) as f64 * cycle_s {
            return self.end_cycle(t_s);
        }
        None
    }

    fn touch(&mut self, lowest_mm: f64) {
        self.lowest_in_cycle_mm = self.lowest_in_cycle_mm.min(lowest_mm);
        if lowest_mm <= self.contact_z_mm {
            self.touched = true;
        }
    }

    /// Judges the cycle the checks were in; starts the next one.
    fn end_cycle(&mut self, t_s: f64) -> Option<Termination> {
        self.report.cycle_lowest_mm.push(self.lowest_in_cycle_mm);
        if !self.touched {
            return Some(Termination::LeftFloor {
                t_s,
                cycle: self.cycle,
                lowest_mm: self.lowest_in_cycle_mm,
                contact_mm: self.contact_z_mm,
            });
        }
        self.touched = false;
        self.lowest_in_cycle_mm = f64::INFINITY;
        None
    }

    /// The fitness the graded rules take off, mm.
    pub(crate) fn penalty_mm(&self) -> f64 {
        match self.gait.rules {
            RuleMode::Stop => 0.0,
            RuleMode::Graded => {
                self.gait.height_penalty_per_mm * self.report.height_excess_mm
                    + self.gait.backward_penalty_per_mm * self.report.backward_excess_mm
            }
        }
    }

    pub(crate) fn report(&self) -> GaitReport {
        let mut r = self.report.clone();
        r.penalty_mm = self.penalty_mm();
        if !r.min_end_lead_mm.is_finite() {
            r.min_end_lead_mm = 0.0;
        }
        r
    }
}

/// The segments the height rule watches, each with its limit (mm), in segment order.
fn watched(rule: &HeightRule, initial: &[[f64; 3]], fit_seg: usize) -> Vec<(usize, f64)> {
    match *rule {
        HeightRule::None => Vec::new(),
        HeightRule::CentralRelative { max_rise_mm } => {
            vec![(fit_seg, initial[fit_seg][2] + max_rise_mm)]
        }
        HeightRule::AllAbsolute { max_z_mm } => (0..initial.len()).map(|s| (s, max_z_mm)).collect(),
        HeightRule::AllRelative { max_rise_mm } => (0..initial.len())
            .map(|s| (s, initial[s][2] + max_rise_mm))
            .collect(),
    }
}
