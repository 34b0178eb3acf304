//! Errors of the engine. A failed step names the step, the time, the particle and the quantity.

use thiserror::Error;

/// Everything that can go wrong when building or stepping a simulation.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SimError {
    /// A parameter is out of its allowed range.
    #[error("invalid parameter `{name}` = {value}: {allowed}")]
    InvalidParameter {
        /// The parameter's name.
        name: String,
        /// The offending value, as text.
        value: String,
        /// What is allowed.
        allowed: String,
    },
    /// A quantity became NaN or infinite.
    #[error("step {step} (t = {time:.6e} s): particle {particle}: {quantity} is not finite")]
    NonFinite {
        /// The step that failed (0-based count of completed steps).
        step: u64,
        /// Simulated time at the start of the failed step, s.
        time: f64,
        /// The particle index.
        particle: usize,
        /// Which quantity ("position", "velocity", "stress", ...).
        quantity: &'static str,
    },
    /// det F ≤ 0: the particle's material was inverted or crushed, usually a too-large time step.
    #[error("step {step} (t = {time:.6e} s): particle {particle}: det F = {det:e} <= 0 (element inverted; reduce dt)")]
    Inverted {
        /// The step that failed.
        step: u64,
        /// Simulated time, s.
        time: f64,
        /// The particle index.
        particle: usize,
        /// The determinant found.
        det: f64,
    },
    /// A particle came within the interpolation stencil of the domain's edge.
    #[error(
        "step {step} (t = {time:.6e} s): particle {particle} left the domain at {position:?} m"
    )]
    LeftDomain {
        /// The step that failed.
        step: u64,
        /// Simulated time, s.
        time: f64,
        /// The particle index.
        particle: usize,
        /// Its position in m.
        position: Vec<f64>,
    },
    /// The simulation already failed; it cannot be stepped again.
    #[error("the simulation failed earlier and cannot continue: {0}")]
    AlreadyFailed(Box<SimError>),
}

impl SimError {
    pub(crate) fn invalid(name: &str, value: impl ToString, allowed: &str) -> Self {
        SimError::InvalidParameter {
            name: name.to_string(),
            value: value.to_string(),
            allowed: allowed.to_string(),
        }
    }

    /// A short machine-readable kind, for logs and files ("non-finite", "inverted", ...).
    pub fn kind(&self) -> &'static str {
        match self {
            SimError::InvalidParameter { .. } => "invalid-parameter",
            SimError::NonFinite { .. } => "non-finite",
            SimError::Inverted { .. } => "inverted",
            SimError::LeftDomain { .. } => "left-domain",
            SimError::AlreadyFailed(e) => e.kind(),
        }
    }
}
