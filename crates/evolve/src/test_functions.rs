//! Classic benchmark functions (all minimised, optimum value 0), as defined in pycma's
//! `cma.fitness_functions.ff`, looked up by name with [`by_name`].

use crate::error::EvolveError;

/// A test function: `f(x) -> value to minimise`.
pub type TestFunction = fn(&[f64]) -> f64;

/// `sum x_i^2` (pycma `sphere`). Optimum 0 at 0.
pub fn sphere(x: &[f64]) -> f64 {
    x.iter().map(|v| v * v).sum()
}

/// pycma's `elli`: `sum 1e6^(i/(n-1)) x_i^2`, condition number 1e6. Optimum 0 at 0.
pub fn ellipsoid(x: &[f64]) -> f64 {
    let n = x.len();
    if n == 1 {
        return x[0] * x[0];
    }
    x.iter()
        .enumerate()
        .map(|(i, v)| 1e6f64.powf(i as f64 / (n - 1) as f64) * v * v)
        .sum()
}

/// pycma's `rosen`: `sum 100 (x_i^2 - x_{i+1})^2 + (1 - x_i)^2`. Optimum 0 at (1, ..., 1).
pub fn rosenbrock(x: &[f64]) -> f64 {
    x.windows(2)
        .map(|w| 100.0 * (w[0] * w[0] - w[1]).powi(2) + (1.0 - w[0]).powi(2))
        .sum()
}

/// pycma's `rastrigin`: `10 n + sum (x_i^2 - 10 cos(2 pi x_i))`. Optimum 0 at 0, highly multimodal.
pub fn rastrigin(x: &[f64]) -> f64 {
    10.0 * x.len() as f64
        + x.iter()
            .map(|v| v * v - 10.0 * (2.0 * std::f64::consts::PI * v).cos())
            .sum::<f64>()
}

/// pycma's `cigar`: `x_0^2 + 1e6 sum_{i>0} x_i^2`. Optimum 0 at 0.
pub fn cigar(x: &[f64]) -> f64 {
    x[0] * x[0] + 1e6 * x[1..].iter().map(|v| v * v).sum::<f64>()
}

/// pycma's `tablet`: `1e6 x_0^2 + sum_{i>0} x_i^2`. Optimum 0 at 0.
pub fn tablet(x: &[f64]) -> f64 {
    1e6 * x[0] * x[0] + x[1..].iter().map(|v| v * v).sum::<f64>()
}

/// Ackley: `-20 exp(-0.2 sqrt(mean x^2)) - exp(mean cos(2 pi x)) + 20 + e`. Optimum 0 at 0.
pub fn ackley(x: &[f64]) -> f64 {
    let n = x.len() as f64;
    let s2 = x.iter().map(|v| v * v).sum::<f64>() / n;
    let sc = x
        .iter()
        .map(|v| (2.0 * std::f64::consts::PI * v).cos())
        .sum::<f64>()
        / n;
    (-20.0 * (-0.2 * s2.sqrt()).exp() - sc.exp() + 20.0 + std::f64::consts::E).max(0.0)
}

/// Different powers: `sum |x_i|^(2 + 4 i/(n-1))`. Optimum 0 at 0.
pub fn diffpow(x: &[f64]) -> f64 {
    let n = x.len();
    x.iter()
        .enumerate()
        .map(|(i, v)| {
            let e = if n > 1 {
                2.0 + 4.0 * i as f64 / (n - 1) as f64
            } else {
                2.0
            };
            v.abs().powf(e)
        })
        .sum()
}

/// Names accepted by [`by_name`] (pycma's names plus long aliases).
pub const NAMES: &[&str] = &[
    "sphere",
    "elli",
    "ellipsoid",
    "rosen",
    "rosenbrock",
    "rastrigin",
    "cigar",
    "tablet",
    "ackley",
    "diffpow",
];

/// Look a test function up by name (`sphere`, `elli`/`ellipsoid`, `rosen`/`rosenbrock`,
/// `rastrigin`, `cigar`, `tablet`, `ackley`, `diffpow`).
pub fn by_name(name: &str) -> Result<TestFunction, EvolveError> {
    Ok(match name {
        "sphere" => sphere,
        "elli" | "ellipsoid" => ellipsoid,
        "rosen" | "rosenbrock" => rosenbrock,
        "rastrigin" => rastrigin,
        "cigar" => cigar,
        "tablet" => tablet,
        "ackley" => ackley,
        "diffpow" => diffpow,
        _ => {
            return Err(EvolveError::UnknownTestFunction {
                name: name.to_string(),
                known: NAMES.join(", "),
            })
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn optima_are_zero() {
        let z = vec![0.0; 10];
        let one = vec![1.0; 10];
        for name in NAMES {
            let f = by_name(name).unwrap();
            let x = if name.starts_with("rosen") { &one } else { &z };
            assert!(f(x).abs() < 1e-12, "{name}");
        }
        assert!(by_name("nope").is_err());
    }
    #[test]
    fn reference_values() {
        // values from pycma: cma.ff.elli([1,1,1]) = 1 + 1e3 + 1e6, cma.ff.rosen([0,0]) = 1
        assert_eq!(ellipsoid(&[1.0, 1.0, 1.0]), 1.0 + 1e3 + 1e6);
        assert_eq!(rosenbrock(&[0.0, 0.0]), 1.0);
        assert!((rastrigin(&[0.5]) - 20.25).abs() < 1e-12);
    }
}
