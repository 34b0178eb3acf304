//! CMA-ES with pycma 4.x's defaults.
//!
//! What is reproduced from pycma 4.x (`cma.CMAEvolutionStrategy` with default options):
//!
//! * population `λ = 4 + ⌊3 ln n⌋`, parents `μ = ⌊λ/2⌋`, weights `w'_i = ln((λ+1)/2) − ln i`,
//!   positive ones normalised to sum 1, `μ_eff = 1/Σ w_i⁺²`;
//! * `c_c = (4 + μ_eff/n)/(n + 4 + 2 μ_eff/n)`, `c_1 = 2/((n+1.3)² + μ_eff)`,
//!   `c_μ = min(1 − c_1, 2 (0.25 + μ_eff + 1/μ_eff − 2)/((n+2)² + μ_eff))`;
//! * CSA: `c_σ = min(1/2, (μ_eff+2)/(n+μ_eff+3))`, pycma 4.x's damping
//!   `d_σ = 1 + 2 max(0, d_in √((μ_eff−1)/(n+1)) − 1) + c_σ` with
//!   `d_in = max(1, 3 (1 − 2^(−n/9)))`, and the step-size change clipped to `exp(±1)`;
//! * active CMA (Hansen 2016, eq. 46–53): negative weights scaled to sum to
//!   `−min(1 + c_1/c_μ, 1 + 2 μ⁻_eff/(μ_eff+2), (1 − c_1 − c_μ)/(n c_μ))`, and each negative
//!   weight multiplied by `n/‖C^{-1/2} y_i‖²`;
//! * `h_σ` stall of the rank-one update with pycma's test, and the variance-loss correction;
//! * the eigendecomposition of C done lazily, when at least `1/((c_1 + c_μ) n 10)` updates
//!   have happened since the last one (pycma's `lazy_update_gap`);
//! * termination criteria `maxfevals, maxiter, ftarget, tolfun, tolfunhist, tolx, tolstagnation,
//!   tolconditioncov, tolupsigma` with pycma's default values and formulas.
//!
//! Not reproduced: mirrored sampling (pycma uses it for λ < 6, i.e. only n = 1), `tolflatfitness`,
//! `tolfacupx`, `noeffectaxis`/`noeffectcoord`, `tolxstagnation`, integer handling,
//! diagonal decoding (off by default in pycma anyway).

use crate::bounds::{BoundHandling, Bounds};
use crate::error::EvolveError;
use crate::termination::TerminationReason;
use crate::{best_so_far, fser, sanitize, Ask, GenerationReport, Optimizer, X0};
use nalgebra::{DMatrix, SymmetricEigen};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

/// Options of the CMA-ES. Defaults are pycma 4.x's. TOML-friendly: every field may be omitted.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct CmaEsOptions {
    /// Population size λ. Default `None` = `4 + ⌊3 ln n⌋`. At least 2.
    pub popsize: Option<usize>,
    /// Initial step size σ0 (in the units of x; with bounds [−1, 1] the thesis text uses 1, its
    /// code 0.1). Default 1.0. Must be > 0.
    pub sigma0: f64,
    /// Active covariance update (negative weights). Default true (pycma `CMA_active`).
    pub active: bool,
    /// How box bounds are kept: `transform` (default, pycma's BoundTransform), `clip`, `resample`.
    pub bound_handling: BoundHandling,
    /// Stop after this many generations (pycma `maxiter`). Default `None` = pycma's
    /// `100 + ⌊150 (n+3)² / √popsize⌋` (popsize `4 + 3 ln n` unless set).
    pub max_generations: Option<u64>,
    /// Stop once this many evaluations are told (pycma `maxfevals`). Default `None` = no limit.
    pub max_evaluations: Option<u64>,
    /// Stop once the best fitness is `<= ftarget`. Default `None`.
    pub ftarget: Option<f64>,
    /// Stop if the fitness range of the last generation and of the recent best-fitness history
    /// is below this. Default 1e-11. 0 switches it off.
    pub tolfun: f64,
    /// Stop if the range of the best fitness over the last 10+ generations is below this.
    /// Default 1e-12. 0 switches it off.
    pub tolfunhist: f64,
    /// Stop if all σ·√C_ii and σ·|p_c,i| are below this. Default 1e-11. 0 switches it off.
    pub tolx: f64,
    /// Stagnation window in generations. Default `None` = pycma's `⌊100 + 100 n^1.5 / popsize⌋`.
    /// `Some(0)` switches it off.
    pub tolstagnation: Option<u64>,
    /// Stop if the condition number of C exceeds this. Default 1e14. 0 switches it off.
    pub tolconditioncov: f64,
    /// Stop if σ/σ0 exceeds this times the largest √eigenvalue of C. Default 1e20. 0 switches
    /// it off.
    pub tolupsigma: f64,
    /// Switch off every convergence criterion (tolfun, tolfunhist, tolx, tolstagnation,
    /// tolconditioncov, tolupsigma), keeping only max_generations, max_evaluations and ftarget.
    /// Default false. The thesis runs exactly 100 generations this way.
    pub no_convergence_stop: bool,
}

impl Default for CmaEsOptions {
    fn default() -> Self {
        CmaEsOptions {
            popsize: None,
            sigma0: 1.0,
            active: true,
            bound_handling: BoundHandling::Transform,
            max_generations: None,
            max_evaluations: None,
            ftarget: None,
            tolfun: 1e-11,
            tolfunhist: 1e-12,
            tolx: 1e-11,
            tolstagnation: None,
            tolconditioncov: 1e14,
            tolupsigma: 1e20,
            no_convergence_stop: false,
        }
    }
}

impl CmaEsOptions {
    /// Validate every option (dimension-independent checks).
    pub fn validate(&self) -> Result<(), EvolveError> {
        if let Some(p) = self.popsize {
            if p < 2 {
                return Err(EvolveError::PopulationTooSmall {
                    option: "popsize",
                    value: p,
                    min: 2,
                });
            }
        }
        crate::check_positive("sigma0", self.sigma0)?;
        crate::check_limit("max_generations", self.max_generations)?;
        crate::check_limit("max_evaluations", self.max_evaluations)?;
        if let Some(t) = self.ftarget {
            if t.is_nan() {
                return Err(EvolveError::NonFinite {
                    option: "ftarget",
                    value: t,
                });
            }
        }
        crate::check_nonnegative("tolfun", self.tolfun)?;
        crate::check_nonnegative("tolfunhist", self.tolfunhist)?;
        crate::check_nonnegative("tolx", self.tolx)?;
        crate::check_nonnegative("tolconditioncov", self.tolconditioncov)?;
        crate::check_nonnegative("tolupsigma", self.tolupsigma)?;
        Ok(())
    }
}

/// The strategy parameters derived from n and λ (read-only view, for inspection and tests).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct StrategyParameters {
    pub lambda: usize,
    pub mu: usize,
    /// All λ recombination weights (positive ones sum to 1; negative ones finalised for active
    /// CMA, or zero if `active` is off).
    pub weights: Vec<f64>,
    pub mueff: f64,
    pub cs: f64,
    pub damps: f64,
    pub cc: f64,
    pub c1: f64,
    pub cmu: f64,
    pub chi_n: f64,
    /// Minimum number of C updates between two eigendecompositions.
    pub lazy_gap: f64,
    /// Resolved `max_generations`.
    pub max_generations: u64,
    /// Resolved `tolstagnation`.
    pub tolstagnation: u64,
}

impl StrategyParameters {
    /// pycma 4.x's parameters for dimension n (popsize as given or default).
    pub fn new(n: usize, options: &CmaEsOptions) -> Self {
        let nf = n as f64;
        let lambda = options
            .popsize
            .unwrap_or(4 + (3.0 * nf.ln()).floor() as usize);
        // pycma evaluates its maxiter/tolstagnation formulas with the option value, which by
        // default is the unrounded 4 + 3 ln n
        let popsize_opt = options
            .popsize
            .map(|p| p as f64)
            .unwrap_or(4.0 + 3.0 * nf.ln());
        let raw: Vec<f64> = (1..=lambda)
            .map(|i| ((lambda as f64 + 1.0) / 2.0).ln() - (i as f64).ln())
            .collect();
        let mu = raw.iter().filter(|&&w| w > 0.0).count();
        let spos: f64 = raw[..mu].iter().sum();
        let mut weights: Vec<f64> = raw.iter().map(|w| w / spos).collect();
        let mueff = 1.0 / weights[..mu].iter().map(|w| w * w).sum::<f64>();
        let neg: Vec<f64> = weights.iter().copied().filter(|&w| w < 0.0).collect();
        let mueff_minus = if neg.is_empty() {
            0.0
        } else {
            neg.iter().sum::<f64>().powi(2) / neg.iter().map(|w| w * w).sum::<f64>()
        };

        let alphacov = 2.0;
        let cc = (4.0 + mueff / nf) / (nf + 4.0 + 2.0 * mueff / nf);
        let c1 = alphacov / ((nf + 1.3).powi(2) + mueff);
        let cmu = (1.0 - c1).min(
            alphacov * (0.25 + mueff + 1.0 / mueff - 2.0)
                / ((nf + 2.0).powi(2) + alphacov * mueff / 2.0),
        );
        let cs = 0.5f64.min((mueff + 2.0) / (nf + mueff + 3.0));
        let damp_in = 3.0f64;
        let ref_dim = 9.0f64;
        let damp_in_eff = 1.0f64.max(damp_in * (1.0 - 0.5f64.powf(nf / ref_dim)));
        // the mirror term of pycma is min(1, (0/(0.159 λ) - 1)²)/2 = 1/2 without mirrors
        let damps = 0.5
            + 0.5
            + 2.0 * (damp_in_eff * ((mueff - 1.0) / (nf + 1.0)).sqrt() - 1.0).max(0.0)
            + cs;

        // finalise negative weights (pycma RecombinationWeights.finalize_negative_weights)
        if options.active && !neg.is_empty() && cmu > 0.0 {
            let sneg: f64 = -neg.iter().sum::<f64>();
            let mut target = 1.0 + c1 / cmu;
            target = target.min((1.0 - c1 - cmu) / cmu / nf);
            target = target.min(1.0 + 2.0 * mueff_minus / (mueff + 2.0));
            for w in weights.iter_mut().skip(mu) {
                if *w < 0.0 {
                    *w *= target / sneg;
                }
            }
        } else {
            for w in weights.iter_mut().skip(mu) {
                *w = 0.0;
            }
        }
        let chi_n = nf.sqrt() * (1.0 - 1.0 / (4.0 * nf) + 1.0 / (21.0 * nf * nf));
        let lazy_gap = 1.0 / (c1 + cmu + 1e-23) / nf / 10.0;
        let max_generations = options
            .max_generations
            .unwrap_or(100 + (150.0 * (nf + 3.0).powi(2) / popsize_opt.sqrt()).floor() as u64);
        let tolstagnation = options
            .tolstagnation
            .unwrap_or((100.0 + 100.0 * nf.powf(1.5) / popsize_opt) as u64);
        StrategyParameters {
            lambda,
            mu,
            weights,
            mueff,
            cs,
            damps,
            cc,
            c1,
            cmu,
            chi_n,
            lazy_gap,
            max_generations,
            tolstagnation,
        }
    }
}

#[derive(Serialize, Deserialize, Clone, Debug)]
struct Pending {
    generation: u64,
    /// The untransformed samples (what the update learns from).
    genotypes: Vec<Vec<f64>>,
    /// What was handed out (inside the bounds).
    candidates: Vec<Vec<f64>>,
}

/// The CMA-ES state. Serialise it (serde) to checkpoint; the RNG state is included.
#[derive(Serialize, Deserialize, Clone, Debug)]
pub struct CmaEs {
    options: CmaEsOptions,
    n: usize,
    bounds: Option<Bounds>,
    sp: StrategyParameters,
    mean: Vec<f64>,
    sigma: f64,
    sigma0: f64,
    c: DMatrix<f64>,
    b: DMatrix<f64>,
    /// √eigenvalues of C (from the last decomposition).
    d: Vec<f64>,
    pc: Vec<f64>,
    ps: Vec<f64>,
    count_tell: u64,
    last_eigen: u64,
    generation: u64,
    evaluations: u64,
    rng: ChaCha8Rng,
    pending: Option<Pending>,
    best_x: Vec<f64>,
    #[serde(with = "fser")]
    best_f: f64,
    best_evals: u64,
    /// Best fitness per generation, newest first (pycma `fit.hist`).
    #[serde(with = "fser::vec")]
    hist: Vec<f64>,
    /// Every 5th generation's best and median, newest first (pycma `fit.histbest/histmedian`).
    #[serde(with = "fser::vec")]
    histbest: Vec<f64>,
    #[serde(with = "fser::vec")]
    histmedian: Vec<f64>,
    termination: Option<TerminationReason>,
}

impl CmaEs {
    /// A new CMA-ES in `dim` dimensions. `x0` must lie inside `bounds`; `UniformInBounds` draws
    /// it from the seeded stream (before anything else).
    pub fn new(
        options: &CmaEsOptions,
        dim: usize,
        bounds: Option<Bounds>,
        x0: X0,
        seed: u64,
    ) -> Result<CmaEs, EvolveError> {
        if dim == 0 {
            return Err(EvolveError::ZeroDimension);
        }
        options.validate()?;
        if let Some(b) = &bounds {
            b.validate(dim)?;
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let x0 = match x0 {
            X0::Point(x) => {
                crate::check_x0(&x, dim, bounds.as_ref())?;
                x
            }
            X0::UniformInBounds => {
                let b = bounds.as_ref().ok_or(EvolveError::X0NeedsBounds)?;
                (0..dim)
                    .map(|i| rng.gen_range(b.lower[i]..b.upper[i]))
                    .collect()
            }
        };
        let mean = match (&bounds, options.bound_handling) {
            (Some(b), BoundHandling::Transform) => b.inverse(&x0),
            _ => x0,
        };
        let sp = StrategyParameters::new(dim, options);
        Ok(CmaEs {
            options: options.clone(),
            n: dim,
            bounds,
            sp,
            mean,
            sigma: options.sigma0,
            sigma0: options.sigma0,
            c: DMatrix::identity(dim, dim),
            b: DMatrix::identity(dim, dim),
            d: vec![1.0; dim],
            pc: vec![0.0; dim],
            ps: vec![0.0; dim],
            count_tell: 0,
            last_eigen: 0,
            generation: 0,
            evaluations: 0,
            rng,
            pending: None,
            best_x: Vec::new(),
            best_f: f64::INFINITY,
            best_evals: 0,
            hist: Vec::new(),
            histbest: Vec::new(),
            histmedian: Vec::new(),
            termination: None,
        })
    }

    pub fn options(&self) -> &CmaEsOptions {
        &self.options
    }
    pub fn parameters(&self) -> &StrategyParameters {
        &self.sp
    }
    pub fn popsize(&self) -> usize {
        self.sp.lambda
    }
    pub fn dim(&self) -> usize {
        self.n
    }
    /// Current step size σ.
    pub fn sigma(&self) -> f64 {
        self.sigma
    }
    /// Current mean in the user's space (transformed into the box with BoundTransform).
    pub fn mean(&self) -> Vec<f64> {
        match (&self.bounds, self.options.bound_handling) {
            (Some(b), BoundHandling::Transform) => b.transform(&self.mean),
            _ => self.mean.clone(),
        }
    }
    /// The covariance matrix C (σ² C is the sample covariance in genotype space).
    pub fn covariance(&self) -> &DMatrix<f64> {
        &self.c
    }
    /// Condition number of C as of the last eigendecomposition.
    pub fn condition_number(&self) -> f64 {
        let (lo, hi) = min_max(&self.d);
        (hi / lo).powi(2)
    }

    fn update_eigen_if_due(&mut self) {
        let since = (self.count_tell - self.last_eigen) as f64;
        if since < self.sp.lazy_gap || (self.sp.lazy_gap == 0.0 && since == 0.0) {
            return;
        }
        let n = self.n;
        let d_old_min = min_max(&self.d).0;
        for _ in 0..10 {
            let sym = (&self.c + self.c.transpose()) * 0.5;
            self.c = sym;
            let eig = SymmetricEigen::new(self.c.clone());
            let ev = eig.eigenvalues;
            if ev.iter().all(|&v| v > 0.0 && v.is_finite()) {
                self.d = ev.iter().map(|v| v.sqrt()).collect();
                self.b = eig.eigenvectors;
                break;
            }
            // pycma's repair: add the smallest previous eigenvalue to the diagonal
            for i in 0..n {
                self.c[(i, i)] += d_old_min * d_old_min;
            }
        }
        self.last_eigen = self.count_tell;
    }

    /// C^{-1/2} v = B D^{-1} Bᵀ v with the current B, D.
    fn inv_sqrt_c(&self, v: &[f64]) -> Vec<f64> {
        let n = self.n;
        let mut t = vec![0.0; n];
        for (j, tj) in t.iter_mut().enumerate() {
            let mut s = 0.0;
            for (i, vi) in v.iter().enumerate() {
                s += self.b[(i, j)] * vi;
            }
            *tj = s / self.d[j];
        }
        let mut out = vec![0.0; n];
        for (i, o) in out.iter_mut().enumerate() {
            let mut s = 0.0;
            for (j, tj) in t.iter().enumerate() {
                s += self.b[(i, j)] * tj;
            }
            *o = s;
        }
        out
    }

    fn sample_genotype(&mut self) -> Vec<f64> {
        let n = self.n;
        let z: Vec<f64> = (0..n).map(|_| self.rng.sample(StandardNormal)).collect();
        let mut x = self.mean.clone();
        for (i, xi) in x.iter_mut().enumerate() {
            let mut y = 0.0;
            for (j, zj) in z.iter().enumerate() {
                y += self.b[(i, j)] * self.d[j] * zj;
            }
            *xi += self.sigma * y;
        }
        x
    }

    fn check_termination(&self, fit_sorted: &[f64]) -> Option<TerminationReason> {
        use TerminationReason::*;
        let o = &self.options;
        let n = self.n as f64;
        let lam = self.sp.lambda as f64;
        if let Some(t) = o.ftarget {
            if self.best_f <= t {
                return Some(FTarget);
            }
        }
        if let Some(m) = o.max_evaluations {
            if self.evaluations >= m {
                return Some(MaxEvaluations);
            }
        }
        if self.generation >= self.sp.max_generations {
            return Some(MaxGenerations);
        }
        if o.no_convergence_stop {
            return None;
        }
        let diag_ok = (0..self.n).all(|i| self.sigma * self.c[(i, i)].sqrt() < o.tolx);
        if o.tolx > 0.0 && diag_ok && self.pc.iter().all(|p| self.sigma * p.abs() < o.tolx) {
            return Some(TolX);
        }
        let range = |v: &[f64]| {
            let (lo, hi) = min_max(v);
            hi - lo
        };
        let cur = range(fit_sorted);
        let hist = range(&self.hist);
        if o.tolfun > 0.0 && cur < o.tolfun && hist < o.tolfun {
            return Some(TolFun);
        }
        if o.tolfunhist > 0.0 && self.hist.len() > 9 && hist < o.tolfunhist {
            return Some(TolFunHist);
        }
        let tolstag = self.sp.tolstagnation as f64;
        if tolstag > 0.0 {
            let l = (tolstag / 5.0 / 2.0).max(self.histbest.len() as f64 / 10.0);
            if l <= self.generation as f64 {
                let l = l as usize;
                let nb = self.histbest.len();
                if self.generation as f64 > n * (5.0 + 100.0 / lam)
                    && (self.evaluations - self.best_evals) as f64 / lam > tolstag / 2.0
                    && nb > 100
                    && 2 * l < nb
                    && median(&self.histmedian[..l]) >= median(&self.histmedian[l..2 * l])
                    && median(&self.histbest[..l]) >= median(&self.histbest[l..2 * l])
                {
                    return Some(TolStagnation);
                }
            }
        }
        let (dmin, dmax) = min_max(&self.d);
        if o.tolconditioncov > 0.0 && dmax > o.tolconditioncov.sqrt() * dmin {
            return Some(TolConditionCov);
        }
        if o.tolupsigma > 1.0 && self.sigma / self.sigma0 / dmax > o.tolupsigma {
            return Some(TolUpSigma);
        }
        None
    }
}

fn min_max(v: &[f64]) -> (f64, f64) {
    v.iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| {
            (lo.min(x), hi.max(x))
        })
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(|a, b| a.total_cmp(b));
    let k = s.len();
    if k == 0 {
        return f64::NAN;
    }
    if k % 2 == 1 {
        s[k / 2]
    } else {
        (s[k / 2 - 1] + s[k / 2]) / 2.0
    }
}

/// Indices sorting `f` ascending (stable; ties keep ask order).
pub(crate) fn argsort(f: &[f64]) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..f.len()).collect();
    idx.sort_by(|&a, &b| f[a].total_cmp(&f[b]));
    idx
}

pub(crate) fn mean_of(f: &[f64]) -> f64 {
    f.iter().sum::<f64>() / f.len() as f64
}

/// The steps of [`CmaEs::tell`], in the order it takes them (pycma's `tell`).
impl CmaEs {
    /// A tell for the pending generation with one value per candidate; nothing changes otherwise.
    fn check_tell(&self, generation: u64, fitness: &[f64]) -> Result<(), EvolveError> {
        if generation != self.generation {
            return Err(EvolveError::StaleGeneration {
                expected: self.generation,
                got: generation,
            });
        }
        let Some(p) = self.pending.as_ref() else {
            return Err(EvolveError::NotAsked { generation });
        };
        if fitness.len() != p.candidates.len() {
            return Err(EvolveError::WrongLength {
                expected: p.candidates.len(),
                got: fitness.len(),
            });
        }
        Ok(())
    }

    /// The best so far (the first occurrence wins ties); `ib` is this generation's best.
    fn update_best(&mut self, f: &[f64], ib: usize, p: &Pending) {
        if self.best_x.is_empty() || f[ib] < self.best_f {
            self.best_f = f[ib];
            self.best_x = p.candidates[ib].clone();
            self.best_evals = self.evaluations;
        }
    }

    /// The new mean, a weighted recombination of the μ best genotypes; gives the old mean and
    /// the mean's shift in units of σ.
    fn update_mean(&mut self, order: &[usize], p: &Pending) -> (Vec<f64>, Vec<f64>) {
        let mold = self.mean.clone();
        let mut mean = vec![0.0; self.n];
        for (k, &i) in order.iter().take(self.sp.mu).enumerate() {
            let w = self.sp.weights[k];
            for (m, g) in mean.iter_mut().zip(&p.genotypes[i]) {
                *m += w * g;
            }
        }
        self.mean = mean;
        let sigma = self.sigma;
        let dm: Vec<f64> = self
            .mean
            .iter()
            .zip(&mold)
            .map(|(a, b)| (a - b) / sigma)
            .collect();
        (mold, dm)
    }

    /// The step-size (CSA) path; gives |p_σ|² and h_σ (1 or 0), the stall indicator of the
    /// covariance path.
    fn update_evolution_path_sigma(&mut self, dm: &[f64]) -> (f64, f64) {
        let nf = self.n as f64;
        let cs = self.sp.cs;
        let mueff = self.sp.mueff;
        let shift = self.inv_sqrt_c(dm);
        let a = (cs * (2.0 - cs)).sqrt() * mueff.sqrt();
        for (psi, s) in self.ps.iter_mut().zip(&shift) {
            *psi = (1.0 - cs) * *psi + a * s;
        }
        let ps2: f64 = self.ps.iter().map(|v| v * v).sum();
        let squared_sum = ps2 / (1.0 - (1.0 - cs).powf(2.0 * self.generation as f64));
        let hsig = squared_sum / nf - 1.0 < 1.0 + 4.0 / (nf + 1.0);
        (ps2, if hsig { 1.0 } else { 0.0 })
    }

    /// The covariance path and matrix: decay, the rank-one update and the (active) rank-μ
    /// update from the genotypes' steps off the old mean.
    fn update_covariance(
        &mut self,
        order: &[usize],
        p: &Pending,
        mold: &[f64],
        dm: &[f64],
        h: f64,
    ) {
        let n = self.n;
        let nf = n as f64;
        let mueff = self.sp.mueff;
        let sigma_old = self.sigma;
        let (cc, c1, cmu) = (self.sp.cc, self.sp.c1, self.sp.cmu);
        let c1a = c1 * (1.0 - (1.0 - h * h) * cc * (2.0 - cc));
        let apc = h * (cc * (2.0 - cc) * mueff).sqrt();
        for (pci, d) in self.pc.iter_mut().zip(dm) {
            *pci = (1.0 - cc) * *pci + apc * d;
        }
        let wsum: f64 = self.sp.weights.iter().sum();
        let decay = 1.0 - c1a - cmu * wsum;
        self.c *= decay;
        // rank one: c1a * (sqrt(c1/c1a) pc)(...)ᵀ = c1 pc pcᵀ
        for i in 0..n {
            for j in 0..n {
                self.c[(i, j)] += c1 * self.pc[i] * self.pc[j];
            }
        }
        for (k, &i) in order.iter().enumerate() {
            let mut w = cmu * self.sp.weights[k];
            if w == 0.0 {
                continue;
            }
            let y: Vec<f64> = p.genotypes[i]
                .iter()
                .zip(mold)
                .map(|(a, b)| (a - b) / sigma_old)
                .collect();
            if w < 0.0 {
                let z = self.inv_sqrt_c(&y);
                let norm = z.iter().map(|v| v * v).sum::<f64>().sqrt();
                w *= nf / (norm + 1e-9).powi(2);
            }
            for (r, yr) in y.iter().enumerate() {
                let wr = w * yr;
                for (s, ys) in y.iter().enumerate() {
                    self.c[(r, s)] += wr * ys;
                }
            }
        }
    }

    /// σ by cumulative step-size adaptation, the change bounded by e^±1.
    fn update_step_size(&mut self, ps2: f64) {
        let psn = ps2.sqrt();
        let cs = self.sp.cs;
        let s = ((psn / self.sp.chi_n - 1.0) * cs / self.sp.damps).clamp(-1.0, 1.0);
        self.sigma *= s.exp();
    }

    /// The fitness histories the termination criteria read.
    fn update_histories(&mut self, fit_sorted: &[f64]) {
        let nf = self.n as f64;
        self.hist.insert(0, fit_sorted[0]);
        if self.hist.len() as f64 > 10.0 + 30.0 * nf / self.sp.lambda as f64 {
            self.hist.pop();
        }
        if self.generation.is_multiple_of(5) {
            self.histbest.insert(0, fit_sorted[0]);
            self.histmedian.insert(0, median(fit_sorted));
            if self.histbest.len() > 20000 {
                self.histbest.pop();
                self.histmedian.pop();
            }
        }
    }
}

impl Optimizer for CmaEs {
    fn ask(&mut self) -> Result<Ask, EvolveError> {
        if let Some(p) = &self.pending {
            return Ok(Ask {
                generation: p.generation,
                candidates: p.candidates.clone(),
            });
        }
        self.update_eigen_if_due();
        let lambda = self.sp.lambda;
        let mut genotypes = Vec::with_capacity(lambda);
        let mut candidates = Vec::with_capacity(lambda);
        for _ in 0..lambda {
            let handling = self.options.bound_handling;
            let (g, c) = match self.bounds.clone() {
                None => {
                    let g = self.sample_genotype();
                    (g.clone(), g)
                }
                Some(b) => match handling {
                    BoundHandling::Transform => {
                        let g = self.sample_genotype();
                        let c = b.transform(&g);
                        (g, c)
                    }
                    BoundHandling::Clip => {
                        let mut g = self.sample_genotype();
                        b.clip(&mut g);
                        (g.clone(), g)
                    }
                    BoundHandling::Resample => {
                        let mut g = self.sample_genotype();
                        let mut tries = 1;
                        while !b.contains(&g) && tries < 100 {
                            g = self.sample_genotype();
                            tries += 1;
                        }
                        b.clip(&mut g);
                        (g.clone(), g)
                    }
                },
            };
            genotypes.push(g);
            candidates.push(c);
        }
        let p = Pending {
            generation: self.generation,
            genotypes,
            candidates,
        };
        let ask = Ask {
            generation: p.generation,
            candidates: p.candidates.clone(),
        };
        self.pending = Some(p);
        Ok(ask)
    }

    fn tell(&mut self, generation: u64, fitness: &[f64]) -> Result<GenerationReport, EvolveError> {
        self.check_tell(generation, fitness)?;
        let p = self.pending.take().expect("checked above");
        let f: Vec<f64> = fitness.iter().map(|&v| sanitize(v)).collect();
        let order = argsort(&f);
        self.generation += 1;
        self.evaluations += self.sp.lambda as u64;
        let ib = order[0];
        self.update_best(&f, ib, &p);
        let (mold, dm) = self.update_mean(&order, &p);
        let (ps2, h) = self.update_evolution_path_sigma(&dm);
        self.update_covariance(&order, &p, &mold, &dm, h);
        self.count_tell += 1;
        self.update_step_size(ps2);
        let fit_sorted: Vec<f64> = order.iter().map(|&i| f[i]).collect();
        self.update_histories(&fit_sorted);
        self.termination = self.check_termination(&fit_sorted);

        Ok(GenerationReport {
            generation,
            evaluations: self.evaluations,
            best: f[ib],
            best_x: p.candidates[ib].clone(),
            mean: mean_of(&f),
            best_so_far: self.best_f,
            best_so_far_x: self.best_x.clone(),
            sigma: Some(self.sigma),
            restart: None,
            restarted: false,
        })
    }

    fn termination(&self) -> Option<TerminationReason> {
        self.termination
    }
    fn best(&self) -> Option<(&[f64], f64)> {
        best_so_far(&self.best_x, self.best_f)
    }
    fn generation(&self) -> u64 {
        self.generation
    }
    fn evaluations(&self) -> u64 {
        self.evaluations
    }
}

impl CmaEs {
    /// The dimension of the search space.
    pub fn dimension(&self) -> usize {
        self.n
    }

    /// Checks the invariants of a (restored) state: see [`crate::state::StateError`].
    pub fn validate(&self) -> Result<(), crate::state::StateError> {
        use crate::state::{check_bounds, check_len, check_value, check_vector, StateError};
        let n = self.n;
        if n == 0 {
            return Err(StateError::ZeroDimension);
        }
        check_vector("mean", &self.mean, n)?;
        check_value("sigma", self.sigma)?;
        if self.sigma <= 0.0 {
            return Err(StateError::NotPositive {
                field: "sigma".into(),
                value: self.sigma,
            });
        }
        for (name, m) in [("c", &self.c), ("b", &self.b)] {
            check_len(&format!("{name} rows"), m.nrows(), n)?;
            check_len(&format!("{name} columns"), m.ncols(), n)?;
            for i in 0..n {
                for j in 0..n {
                    check_value(&format!("{name}[{i}][{j}]"), m[(i, j)])?;
                }
            }
        }
        for i in 0..n {
            for j in 0..i {
                let (a, b) = (self.c[(i, j)], self.c[(j, i)]);
                if (a - b).abs() > 1e-9 * a.abs().max(b.abs()).max(f64::MIN_POSITIVE) {
                    return Err(StateError::NotSymmetric {
                        row: i,
                        col: j,
                        a,
                        b,
                    });
                }
            }
        }
        check_vector("d", &self.d, n)?;
        if let Some((i, &v)) = self.d.iter().enumerate().find(|(_, &v)| v <= 0.0) {
            return Err(StateError::NotPositive {
                field: format!("d[{i}]"),
                value: v,
            });
        }
        check_vector("pc", &self.pc, n)?;
        check_vector("ps", &self.ps, n)?;
        if let Some(b) = &self.bounds {
            check_bounds(b, n)?;
        }
        if !self.best_x.is_empty() {
            check_vector("best_x", &self.best_x, n)?;
        }
        if let Some(p) = &self.pending {
            for (name, rows) in [("genotypes", &p.genotypes), ("candidates", &p.candidates)] {
                check_len(&format!("pending.{name}"), rows.len(), self.sp.lambda)?;
                for (k, x) in rows.iter().enumerate() {
                    check_vector(&format!("pending.{name}[{k}]"), x, n)?;
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parameters_match_pycma() {
        // values printed by pycma 4.6.0 (es.sp, es.adapt_sigma) for n = 2, 10, 18
        #[allow(clippy::type_complexity)]
        let cases: [(usize, usize, f64, f64, f64, f64, f64, f64, f64); 3] = [
            (
                2,
                6,
                2.0286114646100617,
                0.5,
                1.5,
                0.6245545390268264,
                0.1548153998964136,
                0.08559277942666424,
                -1.1559817781589212,
            ),
            (
                10,
                10,
                3.1672992814107017,
                0.3196142529106334,
                1.3196142529106334,
                0.29499038303562225,
                0.015283824524751714,
                0.02355177665041747,
                -0.5497499176973853,
            ),
            (
                18,
                12,
                3.729458934303067,
                0.23168557587628985,
                1.23168557587629,
                0.18770054540959677,
                0.005316046133459694,
                0.011134160732889073,
                -0.4160638328603331,
            ),
        ];
        for (n, lam, mueff, cs, damps, cc, c1, cmu, wlast) in cases {
            let sp = StrategyParameters::new(n, &CmaEsOptions::default());
            let close = |a: f64, b: f64| (a - b).abs() < 1e-12 * b.abs().max(1.0);
            assert_eq!(sp.lambda, lam);
            assert!(close(sp.mueff, mueff), "mueff {n}");
            assert!(close(sp.cs, cs), "cs {n}");
            assert!(close(sp.damps, damps), "damps {n}");
            assert!(close(sp.cc, cc), "cc {n}");
            assert!(close(sp.c1, c1), "c1 {n}");
            assert!(close(sp.cmu, cmu), "cmu {n}");
            assert!(close(*sp.weights.last().unwrap(), wlast), "w {n}");
        }
        let sp = StrategyParameters::new(10, &CmaEsOptions::default());
        assert_eq!(sp.max_generations, 7775);
        assert_eq!(sp.tolstagnation, 389);
        // pycma doctest: damps for n = 4
        let sp4 = StrategyParameters::new(4, &CmaEsOptions::default());
        assert!(1.479176368423 < sp4.damps && sp4.damps < 1.479176368424);
    }
}
