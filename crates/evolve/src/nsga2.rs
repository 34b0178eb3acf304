//! NSGA-II (Deb, Pratap, Agarwal, Meyarivan 2002) with DEAP's semantics: the loop of DEAP's
//! `examples/ga/nsga2.py` with `selNSGA2`, `selTournamentDCD`, `cxSimulatedBinaryBounded` and
//! `mutPolynomialBounded`, and DEAP's parameters.
//!
//! * **Generation 0**: `population` individuals uniform in the box (with `X0::Point(x)`,
//!   individual 0 is `x`), all evaluated, then ordered by `selNSGA2(pop, len(pop))` (which only
//!   assigns fronts and crowding distances).
//! * **Variation** (every later generation): `selTournamentDCD(pop, len(pop))`: two random
//!   permutations of the population, four binary tournaments per four slots (dominance first,
//!   then the larger crowding distance, then a coin flip `u <= 0.5`), giving `population`
//!   parents; then for each pair (0,1), (2,3), ...: with probability `crossover_probability`
//!   (`u <= cxpb`) simulated binary crossover (SBX, bounded, `crossover_eta`), and polynomial
//!   mutation (bounded, `mutation_eta`, each gene with probability `mutation_probability`,
//!   default `1/n`) on both. Every offspring is evaluated (DEAP's example invalidates all).
//! * **Survival**: `selNSGA2(parents + offspring, population)` (elitist (μ+μ)).
//!
//! SBX per gene (DEAP): with probability 1/2 and `|x1 - x2| > 1e-14`, with `u ~ U[0,1)`,
//! `β = 1 + 2 (x1 - l)/(x2 - x1)`, `α = 2 - β^-(η+1)`, `β_q = (uα)^(1/(η+1))` if `u <= 1/α`
//! else `(1/(2 - uα))^(1/(η+1))`, `c1 = (x1 + x2 - β_q (x2 - x1))/2`, and the same with
//! `β = 1 + 2 (u_b - x2)/(x2 - x1)` for `c2 = (x1 + x2 + β_q (x2 - x1))/2` (same u); both
//! clipped; a second coin decides which child gets which value.
//!
//! Polynomial mutation per gene (DEAP): `δ1 = (x - l)/(u_b - l)`, `δ2 = (u_b - x)/(u_b - l)`,
//! `u ~ U[0,1)`; if `u < 1/2`: `δ_q = (2u + (1 - 2u)(1 - δ1)^(η+1))^(1/(η+1)) - 1`, else
//! `δ_q = 1 - (2(1 - u) + 2(u - 1/2)(1 - δ2)^(η+1))^(1/(η+1))`; `x += δ_q (u_b - l)`, clipped.
//!
//! DEAP draws from Python's `random`; this implementation draws the same kinds of numbers in the
//! same order from a seeded ChaCha8 stream, so the two agree in distribution, not bit for bit.

use crate::bounds::Bounds;
use crate::error::EvolveError;
use crate::mo::{check_objectives, check_reference_point, FrontMember, MoGenerationReport};
use crate::pareto::{dominates, select_nsga2};
use crate::termination::TerminationReason;
use crate::{fser, Ask, MultiObjectiveOptimizer, X0};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Options of NSGA-II. Defaults are those of DEAP's NSGA-II example. TOML-friendly.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Nsga2Options {
    /// Individuals per generation (μ, also the number of offspring). Default 100. A positive
    /// multiple of 4 (`selTournamentDCD` fills four slots at a time).
    pub population: usize,
    /// Probability that a pair of parents is crossed (DEAP's `CXPB`). Default 0.9.
    pub crossover_probability: f64,
    /// Distribution index η of SBX. Default 20. Finite, >= 0.
    pub crossover_eta: f64,
    /// Distribution index η of the polynomial mutation. Default 20. Finite, >= 0.
    pub mutation_eta: f64,
    /// Probability that a gene is mutated (DEAP's `indpb`). Default `None` = 1/n.
    pub mutation_probability: Option<f64>,
    /// Stop after this many evaluated generations (generation 0 included). Default `None`.
    pub max_generations: Option<u64>,
    /// Stop once this many evaluations are told. Default `None`.
    pub max_evaluations: Option<u64>,
    /// Reference point for the hypervolume in each generation's report (one value per
    /// objective, finite). Does not affect the search. Default `None` (no hypervolume).
    pub reference_point: Option<Vec<f64>>,
}

impl Default for Nsga2Options {
    fn default() -> Self {
        Nsga2Options {
            population: 100,
            crossover_probability: 0.9,
            crossover_eta: 20.0,
            mutation_eta: 20.0,
            mutation_probability: None,
            max_generations: None,
            max_evaluations: None,
            reference_point: None,
        }
    }
}

impl Nsga2Options {
    /// Validate every option (`objectives` is the number of objectives, for the reference point).
    pub fn validate(&self, objectives: usize) -> Result<(), EvolveError> {
        if self.population == 0 || !self.population.is_multiple_of(4) {
            return Err(EvolveError::PopulationMultiple {
                option: "population",
                value: self.population,
                multiple: 4,
            });
        }
        crate::check_probability("crossover_probability", self.crossover_probability)?;
        for (option, eta) in [
            ("crossover_eta", self.crossover_eta),
            ("mutation_eta", self.mutation_eta),
        ] {
            if !(eta.is_finite() && eta >= 0.0) {
                return Err(EvolveError::DistributionIndex { option, value: eta });
            }
        }
        if let Some(p) = self.mutation_probability {
            crate::check_probability("mutation_probability", p)?;
        }
        crate::check_limit("max_generations", self.max_generations)?;
        crate::check_limit("max_evaluations", self.max_evaluations)?;
        check_reference_point(self.reference_point.as_deref(), objectives)
    }
}

/// One evaluated member of the population.
#[derive(Serialize, Deserialize, Clone, Debug)]
struct Individual {
    x: Vec<f64>,
    #[serde(with = "fser::vec")]
    objectives: Vec<f64>,
    /// Front rank from the last `selNSGA2` (0 = non-dominated).
    rank: usize,
    /// Crowding distance within its front from the last `selNSGA2`.
    #[serde(with = "fser")]
    crowding: f64,
}

/// The NSGA-II state (population, pending offspring, counters, RNG). Serialise it to checkpoint.
#[derive(Serialize, Deserialize, Clone, Debug)]
pub struct Nsga2 {
    options: Nsga2Options,
    n: usize,
    m: usize,
    bounds: Bounds,
    rng: ChaCha8Rng,
    /// The evaluated parents (empty until generation 0 is told).
    population: Vec<Individual>,
    /// The candidates of the pending generation.
    pending: Vec<Vec<f64>>,
    asked: bool,
    generation: u64,
    evaluations: u64,
    termination: Option<TerminationReason>,
}

impl Nsga2 {
    /// A new NSGA-II for `dim` variables and `objectives` objectives. Needs bounds.
    pub fn new(
        options: &Nsga2Options,
        dim: usize,
        objectives: usize,
        bounds: Option<Bounds>,
        x0: X0,
        seed: u64,
    ) -> Result<Nsga2, EvolveError> {
        if dim == 0 {
            return Err(EvolveError::ZeroDimension);
        }
        if objectives == 0 {
            return Err(EvolveError::ZeroObjectives);
        }
        options.validate(objectives)?;
        let bounds = bounds.ok_or(EvolveError::MoNeedsBounds {
            algorithm: "NSGA-II",
        })?;
        bounds.validate(dim)?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let pending = crate::uniform_population(&mut rng, &bounds, options.population, dim, x0)?;
        Ok(Nsga2 {
            options: options.clone(),
            n: dim,
            m: objectives,
            bounds,
            rng,
            population: Vec::new(),
            pending,
            asked: false,
            generation: 0,
            evaluations: 0,
            termination: None,
        })
    }

    pub fn options(&self) -> &Nsga2Options {
        &self.options
    }
    pub fn dim(&self) -> usize {
        self.n
    }

    /// The current (evaluated) population: genes, objectives, front rank and crowding distance.
    pub fn population(&self) -> Vec<(&[f64], &[f64], usize, f64)> {
        self.population
            .iter()
            .map(|i| (&i.x[..], &i.objectives[..], i.rank, i.crowding))
            .collect()
    }

    /// DEAP's `cxSimulatedBinaryBounded` in place on two individuals.
    pub fn sbx<R: Rng>(rng: &mut R, a: &mut [f64], b: &mut [f64], eta: f64, bounds: &Bounds) {
        let ex = 1.0 / (eta + 1.0);
        let beta_q = |beta: f64, u: f64| {
            let alpha = 2.0 - beta.powf(-(eta + 1.0));
            if u <= 1.0 / alpha {
                (u * alpha).powf(ex)
            } else {
                (1.0 / (2.0 - u * alpha)).powf(ex)
            }
        };
        for i in 0..a.len().min(b.len()) {
            if rng.gen::<f64>() <= 0.5 && (a[i] - b[i]).abs() > 1e-14 {
                let (xl, xu) = (bounds.lower[i], bounds.upper[i]);
                let x1 = a[i].min(b[i]);
                let x2 = a[i].max(b[i]);
                let u: f64 = rng.gen();
                let bq = beta_q(1.0 + 2.0 * (x1 - xl) / (x2 - x1), u);
                let c1 = 0.5 * (x1 + x2 - bq * (x2 - x1));
                let bq = beta_q(1.0 + 2.0 * (xu - x2) / (x2 - x1), u);
                let c2 = 0.5 * (x1 + x2 + bq * (x2 - x1));
                let c1 = c1.max(xl).min(xu);
                let c2 = c2.max(xl).min(xu);
                if rng.gen::<f64>() <= 0.5 {
                    a[i] = c2;
                    b[i] = c1;
                } else {
                    a[i] = c1;
                    b[i] = c2;
                }
            }
        }
    }

    /// DEAP's `mutPolynomialBounded` in place.
    pub fn polynomial_mutation<R: Rng>(
        rng: &mut R,
        x: &mut [f64],
        eta: f64,
        probability: f64,
        bounds: &Bounds,
    ) {
        let mut_pow = 1.0 / (eta + 1.0);
        for (i, g) in x.iter_mut().enumerate() {
            if rng.gen::<f64>() <= probability {
                let (xl, xu) = (bounds.lower[i], bounds.upper[i]);
                let delta_1 = (*g - xl) / (xu - xl);
                let delta_2 = (xu - *g) / (xu - xl);
                let u: f64 = rng.gen();
                let delta_q = if u < 0.5 {
                    let xy = 1.0 - delta_1;
                    let val = 2.0 * u + (1.0 - 2.0 * u) * xy.powf(eta + 1.0);
                    val.powf(mut_pow) - 1.0
                } else {
                    let xy = 1.0 - delta_2;
                    let val = 2.0 * (1.0 - u) + 2.0 * (u - 0.5) * xy.powf(eta + 1.0);
                    1.0 - val.powf(mut_pow)
                };
                *g = (*g + delta_q * (xu - xl)).max(xl).min(xu);
            }
        }
    }

    /// DEAP's `selTournamentDCD(pop, len(pop))`: indices of the chosen parents.
    fn tournament_dcd(&mut self) -> Vec<usize> {
        let len = self.population.len();
        let mut first: Vec<usize> = (0..len).collect();
        first.shuffle(&mut self.rng);
        let mut second: Vec<usize> = (0..len).collect();
        second.shuffle(&mut self.rng);
        let mut chosen = Vec::with_capacity(len);
        for i in (0..len).step_by(4) {
            for (list, j) in [(0, i), (0, i + 2), (1, i), (1, i + 2)] {
                let perm = if list == 0 { &first } else { &second };
                let (a, b) = (perm[j], perm[j + 1]);
                let winner = self.binary_tournament(a, b);
                chosen.push(winner);
            }
        }
        chosen
    }

    fn binary_tournament(&mut self, a: usize, b: usize) -> usize {
        let (ia, ib) = (&self.population[a], &self.population[b]);
        if dominates(&ia.objectives, &ib.objectives) {
            return a;
        }
        if dominates(&ib.objectives, &ia.objectives) {
            return b;
        }
        if ia.crowding < ib.crowding {
            return b;
        }
        if ia.crowding > ib.crowding {
            return a;
        }
        if self.rng.gen::<f64>() <= 0.5 {
            a
        } else {
            b
        }
    }

    /// Breed the offspring of the (evaluated, selected) population into `pending`.
    fn breed(&mut self) {
        let chosen = self.tournament_dcd();
        let mut offspring: Vec<Vec<f64>> = chosen
            .iter()
            .map(|&i| self.population[i].x.clone())
            .collect();
        let indpb = self
            .options
            .mutation_probability
            .unwrap_or(1.0 / self.n as f64);
        for pair in offspring.chunks_mut(2) {
            let (l, r) = pair.split_at_mut(1);
            let (a, b) = (&mut l[0], &mut r[0]);
            if self.rng.gen::<f64>() <= self.options.crossover_probability {
                Self::sbx(
                    &mut self.rng,
                    a,
                    b,
                    self.options.crossover_eta,
                    &self.bounds,
                );
            }
            Self::polynomial_mutation(
                &mut self.rng,
                a,
                self.options.mutation_eta,
                indpb,
                &self.bounds,
            );
            Self::polynomial_mutation(
                &mut self.rng,
                b,
                self.options.mutation_eta,
                indpb,
                &self.bounds,
            );
        }
        self.pending = offspring;
    }

    /// Keep `k` of `candidates` by `selNSGA2`, storing ranks and crowding distances.
    fn survive(&mut self, candidates: Vec<Individual>, k: usize) {
        let objectives: Vec<&[f64]> = candidates.iter().map(|c| &c.objectives[..]).collect();
        let sel = select_nsga2(&objectives, k);
        self.population = sel
            .chosen
            .iter()
            .zip(sel.rank.iter().zip(&sel.crowding))
            .map(|(&i, (&rank, &crowding))| Individual {
                rank,
                crowding,
                ..candidates[i].clone()
            })
            .collect();
    }
}

impl Nsga2 {
    /// Checks the invariants of a (restored) state: see [`crate::state::StateError`]. Objective
    /// values may be `+inf` (a failed evaluation), never NaN or `-inf`.
    pub fn validate(&self) -> Result<(), crate::state::StateError> {
        use crate::state::{check_bounds, check_len, check_vector, StateError};
        let (n, m) = (self.n, self.m);
        if n == 0 {
            return Err(StateError::ZeroDimension);
        }
        check_bounds(&self.bounds, n)?;
        check_len("pending", self.pending.len(), self.options.population)?;
        if !self.population.is_empty() {
            check_len("population", self.population.len(), self.options.population)?;
        }
        for (k, x) in self.pending.iter().enumerate() {
            check_vector(&format!("pending[{k}]"), x, n)?;
        }
        for (k, i) in self.population.iter().enumerate() {
            check_vector(&format!("population[{k}].x"), &i.x, n)?;
            crate::mo::check_objective_state(
                &format!("population[{k}].objectives"),
                &i.objectives,
                m,
            )?;
            if i.crowding.is_nan() || i.crowding < 0.0 {
                return Err(StateError::NotFinite {
                    field: format!("population[{k}].crowding"),
                    value: i.crowding,
                });
            }
        }
        Ok(())
    }
}

impl MultiObjectiveOptimizer for Nsga2 {
    /// All `population` candidates of the pending generation (generation 0: the initial
    /// population; later: the offspring).
    fn ask(&mut self) -> Result<Ask, EvolveError> {
        self.asked = true;
        Ok(Ask {
            generation: self.generation,
            candidates: self.pending.clone(),
        })
    }

    fn tell(
        &mut self,
        generation: u64,
        objectives: &[Vec<f64>],
    ) -> Result<MoGenerationReport, EvolveError> {
        if generation != self.generation {
            return Err(EvolveError::StaleGeneration {
                expected: self.generation,
                got: generation,
            });
        }
        if !self.asked {
            return Err(EvolveError::NotAsked { generation });
        }
        let told = check_objectives(objectives, self.pending.len(), self.m)?;
        let fresh: Vec<Individual> = self
            .pending
            .iter()
            .zip(told)
            .map(|(x, o)| Individual {
                x: x.clone(),
                objectives: o,
                rank: 0,
                crowding: 0.0,
            })
            .collect();
        let mut candidates = std::mem::take(&mut self.population);
        candidates.extend(fresh);
        self.survive(candidates, self.options.population);
        self.evaluations += self.pending.len() as u64;
        self.generation += 1;
        self.asked = false;
        let o = &self.options;
        self.termination = crate::budget_termination(
            self.evaluations,
            self.generation,
            o.max_evaluations,
            o.max_generations,
        );
        let report = MoGenerationReport::new(
            generation,
            self.evaluations,
            &self.front(),
            self.options.reference_point.as_deref(),
        );
        self.breed();
        Ok(report)
    }

    fn termination(&self) -> Option<TerminationReason> {
        self.termination
    }
    fn front(&self) -> Vec<FrontMember> {
        crate::mo::front_of(
            self.population
                .iter()
                .map(|i| (&i.x[..], &i.objectives[..])),
        )
    }
    fn objectives(&self) -> usize {
        self.m
    }
    fn generation(&self) -> u64 {
        self.generation
    }
    fn evaluations(&self) -> u64 {
        self.evaluations
    }
}
