//! The scenario file: every key, its default (the thesis's walker, docs/model.md §1) and its meaning.
//!
//! All lengths are in mm, times in s, fields in mT, moduli in Pa, densities in kg/m³. Vectors are
//! always written in 3D (x, y, z); the 2D model works in the y–z plane and drops x.

use crate::field::FieldProgram;
use crate::MAX_SAMPLINGS;
use magevo_mpm::{Boundary, WallRule};
use serde::{Deserialize, Serialize};

/// One robot scenario: what is simulated, for how long, and how it is scored.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioConfig {
    /// Free text shown in outputs.
    #[serde(default = "d_name")]
    pub name: String,
    /// 2 (plane strain in the y–z plane, fast) or 3. Default 3.
    #[serde(default = "d_dim")]
    pub dim: usize,
    /// Simulated time in s. Default 0.2 (two field periods of the thesis's program).
    #[serde(default = "d_duration")]
    pub duration_s: f64,
    /// The domain and its grid.
    #[serde(default)]
    pub domain: DomainConfig,
    /// The time step.
    #[serde(default)]
    pub time: TimeConfig,
    /// Gravity and damping.
    #[serde(default)]
    pub physics: PhysicsConfig,
    /// Wall and floor rules.
    #[serde(default = "d_boundary")]
    pub boundary: Boundary,
    /// Named materials; segments refer to them by name. Default: the walker's elastomer.
    #[serde(default = "d_materials")]
    pub materials: Vec<MaterialConfig>,
    /// The robot.
    #[serde(default)]
    pub robot: RobotConfig,
    /// How particles fill the robot.
    #[serde(default)]
    pub sampling: SamplingConfig,
    /// The applied field over time.
    #[serde(default)]
    pub field: FieldProgram,
    /// How the run is scored.
    #[serde(default)]
    pub fitness: FitnessConfig,
    /// What is recorded.
    #[serde(default)]
    pub output: OutputConfig,
    /// Resource caps checked before allocation (`limits.*`); left out of resolved files at their
    /// defaults.
    #[serde(
        default,
        skip_serializing_if = "crate::limits::LimitsConfig::is_default"
    )]
    pub limits: crate::limits::LimitsConfig,
}

fn d_name() -> String {
    "walker".into()
}
fn d_dim() -> usize {
    3
}
fn d_duration() -> f64 {
    0.2
}
fn d_boundary() -> Boundary {
    Boundary {
        floor: WallRule::Stick,
        walls: WallRule::Stick,
        low_layers: 2,
    }
}

impl Default for ScenarioConfig {
    fn default() -> Self {
        toml::from_str("").expect("the built-in defaults parse")
    }
}

/// The simulation domain: a box from the origin, and the grid spacing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DomainConfig {
    /// Size (x, y, z) in mm. Default 25 mm cube (the original's). A bigger domain costs nothing:
    /// the grid only covers the body.
    #[serde(default = "d_size")]
    pub size_mm: [f64; 3],
    /// Grid spacing in mm. Default 0.1. The strip is then under 2 cells thick; halving dx resolves
    /// bending better and costs 4× (2D) or 8× (3D) the particles at the same particles per cell,
    /// and a twice smaller step.
    #[serde(default = "d_dx")]
    pub dx_mm: f64,
    /// Mirror symmetry across the strip's width (3D only; ignored in 2D): "auto" (default), "on"
    /// or "off". With it the 3D model simulates the half of the strip at x above its centre against
    /// a symmetry plane, at about half the cost (docs/performance.md). "auto" uses it only where
    /// the half model is the full one to round-off: lattice sampling with an even count across the
    /// width, no clamps, no x component in the field program or gravity, and the strip's centre on
    /// a multiple of dx/2. "on" also moves the strip along x by up to dx/4 to centre it so (the
    /// thesis walker: by −0.0027 mm), and refuses the scenarios "auto" leaves whole.
    #[serde(default = "d_mirror")]
    pub mirror_x: String,
}

fn d_mirror() -> String {
    "auto".into()
}

fn d_size() -> [f64; 3] {
    [25.0; 3]
}
fn d_dx() -> f64 {
    0.1
}

impl Default for DomainConfig {
    fn default() -> Self {
        Self {
            size_mm: d_size(),
            dx_mm: d_dx(),
            mirror_x: d_mirror(),
        }
    }
}

/// The time step: a fixed `dt_s`, or one derived from a CFL number.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimeConfig {
    /// Fixed step in s. Default 7e-7 (the original's; CFL ≈ 0.13). Ignored when `cfl` is set.
    #[serde(default = "d_dt")]
    pub dt_s: f64,
    /// If set, dt = cfl·dx/c with c the fastest p-wave speed. Values above 0.5 are refused.
    #[serde(default)]
    pub cfl: Option<f64>,
}

fn d_dt() -> f64 {
    7e-7
}

impl Default for TimeConfig {
    fn default() -> Self {
        Self {
            dt_s: d_dt(),
            cfl: None,
        }
    }
}

/// Gravity and grid damping.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhysicsConfig {
    /// Gravity (x, y, z) in m/s². Default (0, 0, −9.81).
    #[serde(default = "d_gravity")]
    pub gravity: [f64; 3],
    /// Grid velocity damping γ in 1/s. Default 180 (the original's).
    #[serde(default = "d_damping")]
    pub damping: f64,
    /// Relaxation time τ in s of the part of each particle's velocity that the grid cannot hold
    /// (FLIP with a rate). Default 0: APIC, the original's transfer, which loses that part at every
    /// step, so that results depend on the step (docs/validation.md, "FLIP"). With τ > 0 a step of
    /// dt keeps the fraction exp(−dt/τ) of it (`SimParams::flip`), the same loss per unit time for
    /// every dt well below τ; `inf` keeps all of it (pure FLIP, which lets noise build up).
    /// Costs 1.56× the instructions of a 2D step. Written into resolved files only when not 0.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub flip_time_s: f64,
    /// What each particle's deformation gradient F is updated from: `"affine"` (default, the
    /// original's MLS-MPM: the transfer's affine matrix C) or `"shape-gradient"` (the B-spline's
    /// own velocity gradient Σ v_i ⊗ ∇w_i). Under cyclic bending "affine" lets F drift from the
    /// positions (a strip bent and released keeps 8% of its arch per cycle at dx 0.1 mm, against
    /// 0.4%: docs/validation.md, "A permanent set of the scheme"); the `accurate` preset uses
    /// "shape-gradient". Written into resolved files only when not "affine".
    #[serde(default = "d_strain_update", skip_serializing_if = "is_affine")]
    pub strain_update: String,
    /// The 2D model's out-of-plane condition: `"strain"` (default, the original's: no stretch
    /// across the strip's width, as in a strip infinitely wide) or `"stress"` (no stress across it,
    /// as in a narrow one), the latter as the plane-strain model with the bulk modulus that gives
    /// plane stress's small-strain response, K' = 2λG/(λ + 2G) + 2G/3 with λ = K − 2G/3 (the same
    /// shear modulus; bending stiffness E instead of E/(1 − ν²), 1.29× less at ν = 0.475). The
    /// walker's 1.5 mm wide strip lies between the two (docs/validation.md). Ignored in 3D.
    /// Written into resolved files only when not "strain".
    #[serde(default = "d_plane", skip_serializing_if = "is_plane_strain")]
    pub plane: String,
    /// Height in mm of a floor that acts on the particles instead of the grid nodes (default none:
    /// the grid floor, the original's, at the nodes z = 0 and dx). The grid floor reaches every
    /// particle within 1.5 cells of its top node layer, a depth of the body proportional to dx; a
    /// floor on the particles (`SimParams::particle_floor`) reaches only those that touch it, the
    /// same at every dx. `boundary.floor`'s rule acts on each particle that would end a step below
    /// the plane. It must lie at least (`boundary.low_layers` + 0.5)·dx above z = 0 and below the
    /// robot's lowest particles at the start. Heights in the height rules stay measured from
    /// z = 0. Written into resolved files only when set.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub particle_floor_mm: Option<f64>,
    /// Shear viscosity η of the robot's material in Pa·s, a Kelvin–Voigt term beside its elastic
    /// stress (`SimParams::viscosity`; default 0, purely elastic, the original's). It damps the
    /// strip's fast compression through its thickness, whose rebound when the strip lands the
    /// discretization keeps more of the finer dx and dt are (docs/validation.md, "The floor's
    /// reach", the landing); the field's slow cycle hardly feels it, the strip's fast flip at the
    /// snap does. Needs dt below about ρ·dx²/(4η). Written into resolved files only when not 0.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub viscosity_pa_s: f64,
}

fn d_plane() -> String {
    "strain".into()
}

fn is_plane_strain(s: &str) -> bool {
    s == "strain"
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

fn d_strain_update() -> String {
    "affine".into()
}

fn is_affine(s: &str) -> bool {
    s == "affine"
}

fn d_gravity() -> [f64; 3] {
    [0.0, 0.0, -9.81]
}
fn d_damping() -> f64 {
    180.0
}

impl Default for PhysicsConfig {
    fn default() -> Self {
        Self {
            gravity: d_gravity(),
            damping: d_damping(),
            flip_time_s: 0.0,
            strain_update: d_strain_update(),
            plane: d_plane(),
            particle_floor_mm: None,
            viscosity_pa_s: 0.0,
        }
    }
}

/// A named material.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialConfig {
    /// Name that segments refer to.
    pub name: String,
    /// "neo-hookean" (default) or "linear-elastic".
    #[serde(default = "d_law")]
    pub law: String,
    /// Shear modulus G in Pa. The walker: 28 166.
    pub shear_modulus: f64,
    /// Bulk modulus K in Pa. The walker: 20 G.
    pub bulk_modulus: f64,
    /// Density in kg/m³. The walker: 1860.
    pub density: f64,
}

fn d_law() -> String {
    "neo-hookean".into()
}

fn d_materials() -> Vec<MaterialConfig> {
    vec![MaterialConfig {
        name: "elastomer".into(),
        law: d_law(),
        shear_modulus: 28_166.0,
        bulk_modulus: 20.0 * 28_166.0,
        density: 1860.0,
    }]
}

/// A strip robot: `segments` equal boxes along +y.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotConfig {
    /// Length along y (the walking axis), mm. Default 3.7.
    #[serde(default = "d_length")]
    pub length_mm: f64,
    /// Width along x, mm (3D only). Default 1.5.
    #[serde(default = "d_width")]
    pub width_mm: f64,
    /// Thickness along z, mm. Default 0.185.
    #[serde(default = "d_thickness")]
    pub thickness_mm: f64,
    /// Number of equal segments along +y; segment 0 is at the back. Default 9.
    #[serde(default = "d_segments")]
    pub segments: usize,
    /// Lower corner (x, y, z) of the robot's box, mm. Default (3.0, 3.8552, 1.7409): about
    /// 1.7 mm above the floor, so the robot falls for the first ~30 ms, and its centre across the
    /// width on x = 3.75 mm, half-way between two node planes, so that a 3D model can simulate
    /// half of it against the mirror plane there (`domain.mirror_x`). The published code placed it
    /// 2.7 µm further along x (3.0027), which the `thesis-code` preset keeps.
    #[serde(default = "d_origin")]
    pub origin_mm: [f64; 3],
    /// Remanent flux density |B_r| in T that a magnetization of length 1 stands for. Default 0.0778.
    #[serde(default = "d_remanence")]
    pub remanence_t: f64,
    /// Material of every segment (a name from `materials`). Default "elastomer".
    #[serde(default = "d_material")]
    pub material: String,
    /// Per-segment materials, overriding `material` (one name per segment).
    #[serde(default)]
    pub segment_materials: Option<Vec<String>>,
    /// Per-segment magnetization (y, z) in units of `remanence_t`. Default: the human design
    /// (docs/model.md §1). `simulate --design` replaces it.
    #[serde(default = "human_design")]
    pub magnetization: Vec<[f64; 2]>,
    /// Clamped boxes (mm): grid nodes inside are held still and particles inside do not move.
    #[serde(default)]
    pub clamps: Vec<ClampConfig>,
}

fn d_length() -> f64 {
    3.7
}
fn d_width() -> f64 {
    1.5
}
fn d_thickness() -> f64 {
    0.185
}
fn d_segments() -> usize {
    9
}
fn d_origin() -> [f64; 3] {
    [3.0, 3.8552, 1.7409]
}
fn d_remanence() -> f64 {
    0.0778
}
fn d_material() -> String {
    "elastomer".into()
}

/// The human design of Hu et al. (Nature 2018): directions turning +45° per segment along +y, with
/// 0.707 used literally as in the thesis.
pub fn human_design() -> Vec<[f64; 2]> {
    vec![
        [0.707, 0.707],
        [0.0, 1.0],
        [-0.707, 0.707],
        [-1.0, 0.0],
        [-0.707, -0.707],
        [0.0, -1.0],
        [0.707, -0.707],
        [1.0, 0.0],
        [0.707, 0.707],
    ]
}

impl Default for RobotConfig {
    fn default() -> Self {
        toml::from_str("").expect("the built-in defaults parse")
    }
}

/// A clamped box.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClampConfig {
    /// Lower corner (x, y, z), mm.
    pub min_mm: [f64; 3],
    /// Upper corner (x, y, z), mm.
    pub max_mm: [f64; 3],
}

/// How particles are placed in each segment's box.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SamplingConfig {
    /// "lattice" (default: a regular grid, deterministic, the least noisy) or "random" (uniform
    /// random points, as the original).
    #[serde(default = "d_kind")]
    pub kind: String,
    /// Lattice: particles per cell along each axis, one number for all axes or
    /// `[along, width, thickness]` (along the strip = y, across its width = x, across its
    /// thickness = z; 2D, the y–z plane, uses `along` and `thickness` and ignores `width`).
    /// Default 2 (8 per cell in 3D, 4 in 2D). The count per segment and axis is rounded to a whole
    /// number and spread evenly over the segment.
    #[serde(default = "d_per_axis")]
    pub per_cell_per_axis: PerCellPerAxis,
    /// Random: mean particles per grid cell (dx^dim). Default 10, which is the original's
    /// 1e13 per m³ at dx = 0.1 mm (1140 per segment in 3D).
    #[serde(default = "d_per_cell")]
    pub per_cell: f64,
    /// Seed of the random placement. Default 0.
    #[serde(default)]
    pub seed: u64,
}

fn d_kind() -> String {
    "lattice".into()
}
fn d_per_axis() -> PerCellPerAxis {
    PerCellPerAxis::Uniform(2)
}

/// Lattice particles per cell along each axis: `sampling.per_cell_per_axis`.
///
/// Written as one whole number (every axis the same, the form older files use, and what such a
/// file still resolves to) or as `[along, width, thickness]`, so that rows across the thickness,
/// which the bending accuracy needs (docs/validation.md), cost no particles along the strip.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PerCellPerAxis {
    /// The same count on every axis.
    Uniform(usize),
    /// Along the strip (y), across its width (x), across its thickness (z).
    Axes {
        /// Along the strip, the y axis.
        along: usize,
        /// Across the width, the x axis (3D only).
        width: usize,
        /// Across the thickness, the z axis.
        thickness: usize,
    },
}

impl PerCellPerAxis {
    /// The counts on the axes (x, y, z) = (width, along, thickness).
    pub fn xyz(&self) -> [usize; 3] {
        match *self {
            Self::Uniform(n) => [n; 3],
            Self::Axes {
                along,
                width,
                thickness,
            } => [width, along, thickness],
        }
    }

    /// The counts as written, `[along, width, thickness]`.
    pub fn along_width_thickness(&self) -> [usize; 3] {
        let [x, y, z] = self.xyz();
        [y, x, z]
    }
}

impl std::fmt::Display for PerCellPerAxis {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Uniform(n) => write!(f, "{n}"),
            Self::Axes { .. } => {
                let [a, w, t] = self.along_width_thickness();
                write!(f, "[{a}, {w}, {t}]")
            }
        }
    }
}

impl Serialize for PerCellPerAxis {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Self::Uniform(n) => s.serialize_u64(*n as u64),
            Self::Axes { .. } => self.along_width_thickness().serialize(s),
        }
    }
}

/// What `sampling.per_cell_per_axis` accepts, in every deserialization error.
const PER_AXIS_EXPECTED: &str =
    "a whole number of particles per cell and axis (1 to 16) or [along, width, thickness], \
     e.g. [2, 2, 6]";

impl<'de> Deserialize<'de> for PerCellPerAxis {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Visitor;
        impl<'de> serde::de::Visitor<'de> for Visitor {
            type Value = PerCellPerAxis;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(PER_AXIS_EXPECTED)
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<Self::Value, E> {
                // Zero and values above 16 parse, so that validation can name file, key and range.
                usize::try_from(v)
                    .map(PerCellPerAxis::Uniform)
                    .map_err(|_| {
                        E::custom(format!(
                            "sampling.per_cell_per_axis = {v}: expected {PER_AXIS_EXPECTED}"
                        ))
                    })
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<Self::Value, E> {
                self.visit_i64(i64::try_from(v).unwrap_or(i64::MIN))
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                mut seq: A,
            ) -> Result<Self::Value, A::Error> {
                let mut counts = Vec::new();
                while let Some(v) = seq.next_element::<i64>().map_err(|_| {
                    serde::de::Error::custom(format!(
                        "sampling.per_cell_per_axis: every entry must be a whole number; \
                         expected {PER_AXIS_EXPECTED}"
                    ))
                })? {
                    counts.push(v);
                }
                let as_written = format!("{counts:?}");
                let entries = counts.len();
                let [along, width, thickness] = <[i64; 3]>::try_from(counts).map_err(|_| {
                    serde::de::Error::custom(format!(
                        "sampling.per_cell_per_axis = {as_written}: {entries} entries, expected \
                         three, [along, width, thickness] (2D too: it ignores width)"
                    ))
                })?;
                let count = |v: i64| {
                    usize::try_from(v).map_err(|_| {
                        serde::de::Error::custom(format!(
                            "sampling.per_cell_per_axis = {as_written}: expected {PER_AXIS_EXPECTED}"
                        ))
                    })
                };
                Ok(PerCellPerAxis::Axes {
                    along: count(along)?,
                    width: count(width)?,
                    thickness: count(thickness)?,
                })
            }
        }
        d.deserialize_any(Visitor)
    }
}
fn d_per_cell() -> f64 {
    10.0
}

impl Default for SamplingConfig {
    fn default() -> Self {
        toml::from_str("").expect("the built-in defaults parse")
    }
}

/// Which segments the height rule watches, and against what.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "rule", rename_all = "kebab-case", deny_unknown_fields)]
pub enum HeightRule {
    /// No height limit (the optimizer then evolves flips, thesis Fig. 3.2–3.3).
    None,
    /// The thesis text's rule: the central segment's mean height may not rise more than
    /// `max_rise_mm` above its own initial mean height.
    CentralRelative {
        /// Allowed rise in mm. Default 0.0066 (the code's 1.840 mm limit above the walker's
        /// initial centre height of 1.8334 mm).
        #[serde(default = "d_rise")]
        max_rise_mm: f64,
    },
    /// The published code's rule: no segment's mean height may exceed `max_z_mm` (absolute).
    /// With coarse sampling the segment means scatter by more than the few-µm margin and the rule
    /// can fire at t = 0; prefer `all-relative` then.
    AllAbsolute {
        /// Limit in mm. Default 1.840.
        #[serde(default = "d_max_z")]
        max_z_mm: f64,
    },
    /// Like the code's rule, but each segment's limit is its own initial mean height plus
    /// `max_rise_mm`.
    AllRelative {
        /// Allowed rise in mm. Default 0.0066.
        #[serde(default = "d_rise")]
        max_rise_mm: f64,
    },
}

fn d_rise() -> f64 {
    0.0066
}
fn d_max_z() -> f64 {
    1.840
}

impl HeightRule {
    /// A one-line description for outputs ("which rule was applied").
    pub fn describe(&self) -> String {
        match self {
            HeightRule::None => "none".into(),
            HeightRule::CentralRelative { max_rise_mm } => {
                format!(
                    "central segment may rise at most {max_rise_mm} mm above its initial height"
                )
            }
            HeightRule::AllAbsolute { max_z_mm } => {
                format!("every segment's mean height must stay <= {max_z_mm} mm (absolute)")
            }
            HeightRule::AllRelative { max_rise_mm } => {
                format!("every segment may rise at most {max_rise_mm} mm above its initial height")
            }
        }
    }
}

/// How a run is scored (docs/model.md §4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FitnessConfig {
    /// The segment whose mean position is "the robot's position". Default: the central one
    /// (segments / 2, i.e. 4 of 9).
    #[serde(default)]
    pub segment: Option<usize>,
    /// Stop and penalise when the displacement along y falls below −`backward_limit_mm`.
    /// Default 0.3. A very large value (1e9) disables the rule.
    #[serde(default = "d_backward")]
    pub backward_limit_mm: f64,
    /// The height rule. Default: the thesis text's central-segment rule.
    #[serde(default = "d_height")]
    pub height_rule: HeightRule,
    /// Steps between rule checks. Default 2000 (1.4 ms, the original's).
    #[serde(default = "d_check")]
    pub check_every_steps: u64,
    /// Check the rules at the run's last step too, not only every `check_every_steps`. Default
    /// false (the thesis: with 2000 steps between checks the last check of a 0.2 s run is at
    /// 0.1988 s, and a design may break the height rule in the last 1.2 ms unseen); the
    /// `accurate` preset sets it. Written into resolved files only when true, so that the files of
    /// the thesis presets stay as they were.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub check_final_step: bool,
    /// The time from which the height rule is judged, s. Default 0: from the start, as the
    /// thesis. The walker starts in the air and falls about 1.2 mm onto the floor first, so a
    /// limit below the start height (a negative `max_rise_mm`, a margin against a higher-fidelity
    /// check) needs the rule to wait until the body has landed: 0.05 s does for the walker.
    /// Written into resolved files only when set, so that older files read as they were.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub height_from_s: f64,
    /// Penalty P in mm·s; a run stopped at time t scores P/t (sooner is worse). Default −3.
    #[serde(default = "d_penalty")]
    pub penalty_mm_s: f64,
    /// Particle samplings a design is scored over, its fitness being their mean (see
    /// `Scenario::sampling_variant`). Default 1. With random sampling one sample lets a search
    /// tune a design to it; more cost proportionally more.
    #[serde(default = "d_samplings")]
    pub samplings: u32,
    /// The time from which the fitness measures the distance walked, s. Default 0: from the start,
    /// as the thesis. A later start scores steady walking rather than the first strides: with
    /// `duration_s = 0.6` and 0.2 here the fitness is the distance over cycles 3 to 6 of the 10 Hz
    /// field. The rules still measure from t = 0. Must be below `duration_s`.
    #[serde(default)]
    pub measure_from_s: f64,
    /// The length of the window over which each end of the measured distance is averaged, s.
    /// Default 0: the position at one instant, as the thesis. A walker rocks back and forth
    /// within each field cycle, so an instant reads the cycle's phase as well as the distance;
    /// one field period here (0.1 s at 10 Hz) scores the distance between cycle-mean positions
    /// instead. The end is averaged over the run's last `average_over_s`, the start over the
    /// first `average_over_s` from `measure_from_s` on, or is the rest position when that is 0.
    /// `measure_from_s + average_over_s` must not exceed `duration_s`.
    #[serde(default)]
    pub average_over_s: f64,
    /// The gait rules beside the thesis's: graded backward and height rules, no flip, no jump
    /// (see [`crate::gait`]). Default: the thesis's rules alone.
    #[serde(default)]
    pub gait: crate::gait::GaitConfig,
    /// Robust scoring over seeded perturbations of the design, field, floor and sampling (see
    /// [`crate::robust`]). Default: off.
    #[serde(default)]
    pub robust: crate::robust::RobustConfig,
}

fn d_backward() -> f64 {
    0.3
}
fn d_height() -> HeightRule {
    HeightRule::CentralRelative {
        max_rise_mm: d_rise(),
    }
}
fn d_check() -> u64 {
    2000
}
fn d_penalty() -> f64 {
    -3.0
}
fn d_samplings() -> u32 {
    1
}

impl Default for FitnessConfig {
    fn default() -> Self {
        toml::from_str("").expect("the built-in defaults parse")
    }
}

/// What is recorded during a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputConfig {
    /// Steps between rows of the trajectory (segment mean positions). Default 1000 (0.7 ms).
    #[serde(default = "d_record")]
    pub record_every_steps: u64,
}

fn d_record() -> u64 {
    1000
}

impl Default for OutputConfig {
    fn default() -> Self {
        Self {
            record_every_steps: d_record(),
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Validation, next to the types it checks. Each check gives the dotted key, the value and what is
// allowed ([`Invalid`]); `Scenario::validate` adds the file. `!(a > b)` is deliberate throughout:
// it is true for NaN, which must be refused too.
// ---------------------------------------------------------------------------------------------

/// A value out of its range: the dotted key, the value as written, and what is allowed.
pub type Invalid = (String, String, String);

fn bad(key: &str, value: String, allowed: &str) -> Result<(), Invalid> {
    Err((key.to_string(), value, allowed.to_string()))
}

fn positive(key: &str, v: f64) -> Result<(), Invalid> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        bad(key, v.to_string(), "a finite number > 0")
    }
}

impl ScenarioConfig {
    /// Where the floor is for a particle's centre, mm: the plane of `physics.particle_floor_mm`,
    /// or, on the grid floor, where a particle's interpolation stencil reaches the floor's node
    /// layers, `(boundary.low_layers + 0.5) · domain.dx_mm`.
    pub fn floor_z_mm(&self) -> f64 {
        self.physics
            .particle_floor_mm
            .unwrap_or_else(|| self.grid_floor_reach_mm())
    }

    /// How high above z = 0 the grid floor reaches a particle's centre, mm:
    /// `(boundary.low_layers + 0.5) · domain.dx_mm`.
    fn grid_floor_reach_mm(&self) -> f64 {
        (self.boundary.low_layers as f64 + 0.5) * self.domain.dx_mm
    }

    /// Checks every value, section by section in the order of the file; the first value out of
    /// range is the error. `dt` is the time step the scenario runs with (`Scenario::dt`).
    pub fn validate(&self, dt: f64) -> Result<(), Invalid> {
        let c = self;
        if c.dim != 2 && c.dim != 3 {
            return bad("dim", c.dim.to_string(), "2 or 3");
        }
        positive("duration_s", c.duration_s)?;
        c.domain.validate()?;
        c.time.validate()?;
        c.physics.validate(dt)?;
        validate_boundary(&c.boundary)?;
        validate_materials(&c.materials)?;
        c.robot.validate(c)?;
        c.sampling.validate()?;
        if let Err((key, value, allowed)) = c.field.validate() {
            return bad(&key, value, &allowed);
        }
        c.fitness.validate(c)?;
        if c.output.record_every_steps == 0 {
            return bad("output.record_every_steps", "0".into(), "at least 1");
        }
        Ok(())
    }
}

impl DomainConfig {
    /// The grid spacing, the mirror setting and a domain of at least 8 cells per axis.
    fn validate(&self) -> Result<(), Invalid> {
        positive("domain.dx_mm", self.dx_mm)?;
        if !["auto", "on", "off"].contains(&self.mirror_x.as_str()) {
            return bad(
                "domain.mirror_x",
                self.mirror_x.clone(),
                "\"auto\", \"on\" or \"off\"",
            );
        }
        for (a, s) in self.size_mm.iter().enumerate() {
            positive(&format!("domain.size_mm[{a}]"), *s)?;
            if s / self.dx_mm < 8.0 {
                return bad(
                    &format!("domain.size_mm[{a}]"),
                    s.to_string(),
                    "at least 8 grid cells (8·dx)",
                );
            }
        }
        Ok(())
    }
}

impl TimeConfig {
    /// The time step, and the CFL number when one sets the step.
    fn validate(&self) -> Result<(), Invalid> {
        positive("time.dt_s", self.dt_s)?;
        if let Some(cfl) = self.cfl {
            if !(cfl.is_finite() && cfl > 0.0 && cfl <= magevo_mpm::timestep::DEFAULT_MAX_CFL) {
                return bad("time.cfl", cfl.to_string(), "a CFL number in (0, 0.5]");
            }
        }
        Ok(())
    }
}

impl PhysicsConfig {
    /// The FLIP fraction of a step `dt`: exp(−dt/τ), 0 for τ = 0 (APIC) and 1 for τ = ∞.
    pub fn flip_fraction(&self, dt: f64) -> f64 {
        if self.flip_time_s == 0.0 {
            0.0
        } else {
            (-dt / self.flip_time_s).exp()
        }
    }

    /// Finite gravity, damping below 1/dt, and a FLIP time ≥ 0.
    fn validate(&self, dt: f64) -> Result<(), Invalid> {
        if self.gravity.iter().any(|g| !g.is_finite()) {
            return bad(
                "physics.gravity",
                format!("{:?}", self.gravity),
                "three finite values in m/s^2",
            );
        }
        if !(self.damping.is_finite() && self.damping >= 0.0 && self.damping * dt < 1.0) {
            return bad(
                "physics.damping",
                self.damping.to_string(),
                "finite, >= 0 and < 1/dt (1/s)",
            );
        }
        if !(self.flip_time_s >= 0.0) {
            return bad(
                "physics.flip_time_s",
                self.flip_time_s.to_string(),
                ">= 0 s (0: APIC, inf: pure FLIP)",
            );
        }
        if !["affine", "shape-gradient"].contains(&self.strain_update.as_str()) {
            return bad(
                "physics.strain_update",
                self.strain_update.clone(),
                "\"affine\" or \"shape-gradient\"",
            );
        }
        if !["strain", "stress"].contains(&self.plane.as_str()) {
            return bad(
                "physics.plane",
                self.plane.clone(),
                "\"strain\" or \"stress\" (the 2D model's out-of-plane condition)",
            );
        }
        Ok(())
    }
}

/// The floor's and the walls' rules, and at least one wall layer.
fn validate_boundary(b: &Boundary) -> Result<(), Invalid> {
    for (name, rule) in [("boundary.floor", b.floor), ("boundary.walls", b.walls)] {
        if let Err(e) = rule.validate() {
            return bad(name, format!("{rule:?}"), &e);
        }
    }
    if b.low_layers == 0 {
        return bad("boundary.low_layers", "0".into(), "at least 1");
    }
    Ok(())
}

/// At least one material, each with a known law, positive moduli and density, and its own name.
fn validate_materials(materials: &[MaterialConfig]) -> Result<(), Invalid> {
    if materials.is_empty() {
        return bad("materials", "[]".into(), "at least one [[materials]] entry");
    }
    for (i, m) in materials.iter().enumerate() {
        if !["neo-hookean", "linear-elastic"].contains(&m.law.as_str()) {
            return bad(
                &format!("materials[{i}].law"),
                m.law.clone(),
                "\"neo-hookean\" or \"linear-elastic\"",
            );
        }
        positive(&format!("materials[{i}].shear_modulus"), m.shear_modulus)?;
        positive(&format!("materials[{i}].bulk_modulus"), m.bulk_modulus)?;
        positive(&format!("materials[{i}].density"), m.density)?;
        if materials[..i].iter().any(|o| o.name == m.name) {
            return bad(
                &format!("materials[{i}].name"),
                m.name.clone(),
                "a name not used by another material",
            );
        }
    }
    Ok(())
}

impl RobotConfig {
    /// The body's size, segments, remanence, magnetization and materials, and a robot inside the
    /// domain of `c` with the margin its stencil needs.
    fn validate(&self, c: &ScenarioConfig) -> Result<(), Invalid> {
        let r = self;
        positive("robot.length_mm", r.length_mm)?;
        positive("robot.thickness_mm", r.thickness_mm)?;
        if c.dim == 3 {
            positive("robot.width_mm", r.width_mm)?;
        }
        if r.segments == 0 || r.segments > 10_000 {
            return bad(
                "robot.segments",
                r.segments.to_string(),
                "between 1 and 10000",
            );
        }
        if !(r.remanence_t.is_finite() && r.remanence_t >= 0.0) {
            return bad(
                "robot.remanence_t",
                r.remanence_t.to_string(),
                "a finite flux density >= 0 T",
            );
        }
        if r.magnetization.len() != r.segments {
            return bad(
                "robot.magnetization",
                format!("{} vectors", r.magnetization.len()),
                &format!("one (y, z) pair per segment ({})", r.segments),
            );
        }
        // The element that is wrong, not the whole list.
        for (i, m) in r.magnetization.iter().enumerate() {
            if let Some(j) = m.iter().position(|v| !v.is_finite()) {
                return bad(
                    &format!("robot.magnetization[{i}][{j}]"),
                    m[j].to_string(),
                    &format!(
                        "a finite value (segment {}'s y, z in units of robot.remanence_t)",
                        i + 1
                    ),
                );
            }
        }
        let known = |n: &String| c.materials.iter().any(|m| &m.name == n);
        if !known(&r.material) {
            return bad(
                "robot.material",
                r.material.clone(),
                "the name of one of the [[materials]]",
            );
        }
        if let Some(list) = &r.segment_materials {
            if list.len() != r.segments {
                return bad(
                    "robot.segment_materials",
                    format!("{} names", list.len()),
                    "one name per segment",
                );
            }
            if let Some(n) = list.iter().find(|n| !known(n)) {
                return bad(
                    "robot.segment_materials",
                    n.clone(),
                    "names of [[materials]] entries",
                );
            }
        }
        // The robot, with its interpolation stencil, must fit inside the domain.
        let dx = c.domain.dx_mm;
        let extent = [r.width_mm, r.length_mm, r.thickness_mm];
        for &a in crate::robot::model_axes(c.dim) {
            let (lo, hi) = (r.origin_mm[a], r.origin_mm[a] + extent[a]);
            if lo < dx || hi > c.domain.size_mm[a] - 3.0 * dx {
                return bad(
                    "robot.origin_mm",
                    format!(
                        "{:?} (robot spans {lo}..{hi} mm on axis {})",
                        r.origin_mm,
                        ["x", "y", "z"][a]
                    ),
                    &format!(
                        "the robot inside the domain with a margin: {dx}..{} mm",
                        c.domain.size_mm[a] - 3.0 * dx
                    ),
                );
            }
        }
        let eta = c.physics.viscosity_pa_s;
        if !(eta.is_finite() && eta >= 0.0) {
            return bad(
                "physics.viscosity_pa_s",
                eta.to_string(),
                "a finite viscosity in Pa·s >= 0",
            );
        }
        if let Some(h) = c.physics.particle_floor_mm {
            let lowest = c.grid_floor_reach_mm();
            if !(h.is_finite() && h >= lowest && h <= r.origin_mm[2]) {
                return bad(
                    "physics.particle_floor_mm",
                    h.to_string(),
                    &format!(
                        "a height in mm from (boundary.low_layers + 0.5)·dx = {lowest} (out of \
                         the grid floor's reach) to the robot's bottom, robot.origin_mm[2] = {}",
                        r.origin_mm[2]
                    ),
                );
            }
        }
        for (i, k) in r.clamps.iter().enumerate() {
            if (0..3).any(|a| !(k.min_mm[a] <= k.max_mm[a])) {
                return bad(
                    &format!("robot.clamps[{i}]"),
                    format!("{k:?}"),
                    "min_mm <= max_mm on every axis",
                );
            }
        }
        Ok(())
    }
}

impl SamplingConfig {
    /// A known kind and its density.
    fn validate(&self) -> Result<(), Invalid> {
        let s = self;
        match s.kind.as_str() {
            "lattice" => {
                if s.per_cell_per_axis
                    .xyz()
                    .iter()
                    .any(|n| !(1..=16).contains(n))
                {
                    return bad(
                        "sampling.per_cell_per_axis",
                        s.per_cell_per_axis.to_string(),
                        "between 1 and 16 on every axis ([along, width, thickness]; 2D ignores \
                         width, which must still be in range)",
                    );
                }
            }
            "random" => positive("sampling.per_cell", s.per_cell)?,
            other => {
                return bad(
                    "sampling.kind",
                    other.to_string(),
                    "\"lattice\" or \"random\"",
                )
            }
        }
        Ok(())
    }
}

impl FitnessConfig {
    /// The measured segment, the rules, the window inside `c`'s duration, the penalty, and the
    /// gait and robust settings.
    fn validate(&self, c: &ScenarioConfig) -> Result<(), Invalid> {
        let fit = self;
        let r = &c.robot;
        if let Some(seg) = fit.segment {
            if seg >= r.segments {
                return bad(
                    "fitness.segment",
                    seg.to_string(),
                    &format!("a segment index < {}", r.segments),
                );
            }
        }
        if !(fit.backward_limit_mm.is_finite() && fit.backward_limit_mm >= 0.0) {
            return bad(
                "fitness.backward_limit_mm",
                fit.backward_limit_mm.to_string(),
                "a finite distance >= 0 mm",
            );
        }
        if fit.check_every_steps == 0 {
            return bad("fitness.check_every_steps", "0".into(), "at least 1");
        }
        if !(1..=MAX_SAMPLINGS).contains(&fit.samplings) {
            return bad(
                "fitness.samplings",
                fit.samplings.to_string(),
                &format!("1 to {MAX_SAMPLINGS}"),
            );
        }
        for (key, t) in [
            ("fitness.measure_from_s", fit.measure_from_s),
            ("fitness.height_from_s", fit.height_from_s),
        ] {
            if !(t.is_finite() && t >= 0.0 && t < c.duration_s) {
                return bad(
                    key,
                    t.to_string(),
                    &format!("a time >= 0 s and below duration_s ({} s)", c.duration_s),
                );
            }
        }
        if !(fit.average_over_s.is_finite()
            && fit.average_over_s >= 0.0
            && fit.measure_from_s + fit.average_over_s <= c.duration_s)
        {
            return bad(
                "fitness.average_over_s",
                fit.average_over_s.to_string(),
                &format!(
                    "a time >= 0 s with measure_from_s + average_over_s <= duration_s ({} s)",
                    c.duration_s
                ),
            );
        }
        if !(fit.penalty_mm_s.is_finite() && fit.penalty_mm_s <= 0.0) {
            return bad(
                "fitness.penalty_mm_s",
                fit.penalty_mm_s.to_string(),
                "a finite penalty <= 0 mm·s",
            );
        }
        match fit.height_rule {
            HeightRule::CentralRelative { max_rise_mm }
            | HeightRule::AllRelative { max_rise_mm }
                if !max_rise_mm.is_finite() =>
            {
                return bad(
                    "fitness.height_rule.max_rise_mm",
                    max_rise_mm.to_string(),
                    "a finite height in mm",
                );
            }
            HeightRule::AllAbsolute { max_z_mm } if !max_z_mm.is_finite() => {
                return bad(
                    "fitness.height_rule.max_z_mm",
                    max_z_mm.to_string(),
                    "a finite height in mm",
                );
            }
            _ => {}
        }
        if let Err((key, value, allowed)) = fit.gait.validate(c) {
            return bad(&key, value, &allowed);
        }
        if let Err((key, value, allowed)) = fit.robust.validate(c) {
            return bad(&key, value, &allowed);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::PerCellPerAxis;
    use crate::Scenario;

    fn load(sets: &[&str]) -> Result<Scenario, String> {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        Scenario::from_layers(toml::Table::new(), None, &sets, "test.toml")
            .map_err(|e| e.to_string())
    }

    #[test]
    fn per_cell_per_axis_takes_a_number_or_three_counts() {
        let s = load(&[]).unwrap();
        assert_eq!(
            s.config.sampling.per_cell_per_axis,
            PerCellPerAxis::Uniform(2)
        );
        let s = load(&["sampling.per_cell_per_axis=3"]).unwrap();
        assert_eq!(s.config.sampling.per_cell_per_axis.xyz(), [3, 3, 3]);
        let s = load(&["sampling.per_cell_per_axis=[2, 4, 6]"]).unwrap();
        assert_eq!(s.config.sampling.per_cell_per_axis.xyz(), [4, 2, 6]);
        assert_eq!(
            s.config.sampling.per_cell_per_axis.along_width_thickness(),
            [2, 4, 6]
        );
        // The resolved file writes each form back as it was given, and reads back the same.
        let text = s.to_toml();
        let table: toml::Table = text.parse().unwrap();
        assert_eq!(
            table["sampling"]["per_cell_per_axis"],
            toml::Value::Array(vec![2.into(), 4.into(), 6.into()])
        );
        let again = Scenario::from_table(table, "resolved").unwrap();
        assert_eq!(again.config, s.config);
        let uniform = load(&[]).unwrap().to_toml();
        assert!(uniform.contains("per_cell_per_axis = 2\n"), "{uniform}");
    }

    #[test]
    fn bad_per_cell_per_axis_values_are_refused_by_name() {
        for (set, needle) in [
            (
                "sampling.per_cell_per_axis=[2, 6]",
                "2 entries, expected three",
            ),
            ("sampling.per_cell_per_axis=[2, 2, 2, 2]", "4 entries"),
            (
                "sampling.per_cell_per_axis=-1",
                "sampling.per_cell_per_axis = -1",
            ),
            ("sampling.per_cell_per_axis=[2, -3, 6]", "[2, -3, 6]"),
            (
                "sampling.per_cell_per_axis=2.5",
                "[along, width, thickness]",
            ),
            ("sampling.per_cell_per_axis=[2, 2.5, 6]", "whole number"),
            ("sampling.per_cell_per_axis=0", "between 1 and 16"),
            (
                "sampling.per_cell_per_axis=[2, 0, 6]",
                "between 1 and 16 on every axis",
            ),
            ("sampling.per_cell_per_axis=[2, 2, 17]", "[2, 2, 17]"),
        ] {
            let err = load(&[set]).expect_err(set);
            assert!(err.contains("test.toml"), "{set}: {err}");
            assert!(err.contains(needle), "{set}: {err}");
            assert!(err.contains("per_cell_per_axis"), "{set}: {err}");
        }
    }
}
