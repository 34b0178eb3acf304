//! Ask/tell contract, stale-generation refusal, option validation, bounds, restarts, config serde.

use magevo_evolve::bounds::{linquad_inverse, linquad_transform};
use magevo_evolve::test_functions::sphere;
use magevo_evolve::*;

fn cma(dim: usize, seed: u64) -> Solver {
    Solver::new(
        &SolverConfig::default(),
        &RestartConfig::None,
        dim,
        None,
        X0::Point(vec![1.0; dim]),
        seed,
    )
    .unwrap()
}

#[test]
fn ask_is_idempotent_and_stale_generations_are_refused() {
    for mut s in [
        cma(5, 1),
        Solver::new(
            &SolverConfig::Ga(GaOptions::default()),
            &RestartConfig::None,
            5,
            Some(Bounds::uniform(5, -1.0, 1.0).unwrap()),
            X0::UniformInBounds,
            1,
        )
        .unwrap(),
    ] {
        // tell before ask
        assert!(matches!(
            s.tell(0, &[]),
            Err(EvolveError::NotAsked { .. }) | Err(EvolveError::WrongLength { .. })
        ));
        let a = s.ask().unwrap();
        assert_eq!(
            s.ask().unwrap(),
            a,
            "ask twice must hand out the same generation"
        );
        let fit: Vec<f64> = a.candidates.iter().map(|x| sphere(x)).collect();
        assert_eq!(
            s.tell(a.generation + 1, &fit),
            Err(EvolveError::StaleGeneration {
                expected: 0,
                got: 1
            })
        );
        assert_eq!(
            s.tell(a.generation, &fit[1..]),
            Err(EvolveError::WrongLength {
                expected: fit.len(),
                got: fit.len() - 1
            })
        );
        s.tell(a.generation, &fit).unwrap();
        // the old generation is now stale
        assert_eq!(
            s.tell(a.generation, &fit),
            Err(EvolveError::StaleGeneration {
                expected: 1,
                got: 0
            })
        );
        assert_eq!(s.generation(), 1);
    }
}

#[test]
fn non_finite_fitness_is_worst() {
    let mut s = cma(4, 2);
    let a = s.ask().unwrap();
    let mut fit: Vec<f64> = a.candidates.iter().map(|x| sphere(x)).collect();
    fit[0] = f64::NAN;
    fit[1] = f64::NEG_INFINITY;
    let r = s.tell(a.generation, &fit).unwrap();
    assert!(r.best.is_finite());
    assert_eq!(r.mean, f64::INFINITY);
    // all non-finite: still serialisable
    let a = s.ask().unwrap();
    let r = s
        .tell(a.generation, &vec![f64::NAN; a.candidates.len()])
        .unwrap();
    assert!(r.best.is_infinite());
    let back = Solver::from_json(&s.to_json()).unwrap();
    assert_eq!(back.best().unwrap().1, s.best().unwrap().1);
}

fn cma_err(o: CmaEsOptions) -> EvolveError {
    CmaEs::new(&o, 3, None, X0::Point(vec![0.0; 3]), 0).unwrap_err()
}
fn ga_err(o: GaOptions) -> EvolveError {
    Ga::new(
        &o,
        3,
        Some(Bounds::uniform(3, -1.0, 1.0).unwrap()),
        X0::UniformInBounds,
        0,
    )
    .unwrap_err()
}

#[test]
fn option_validation() {
    let d = CmaEsOptions::default;
    assert!(matches!(
        cma_err(CmaEsOptions {
            popsize: Some(1),
            ..d()
        }),
        EvolveError::PopulationTooSmall {
            option: "popsize",
            value: 1,
            min: 2
        }
    ));
    assert!(matches!(
        cma_err(CmaEsOptions { sigma0: 0.0, ..d() }),
        EvolveError::NotPositive {
            option: "sigma0",
            ..
        }
    ));
    assert!(matches!(
        cma_err(CmaEsOptions {
            sigma0: f64::NAN,
            ..d()
        }),
        EvolveError::NonFinite {
            option: "sigma0",
            ..
        }
    ));
    assert!(matches!(
        cma_err(CmaEsOptions { tolx: -1.0, ..d() }),
        EvolveError::Negative { option: "tolx", .. }
    ));
    assert!(matches!(
        cma_err(CmaEsOptions {
            max_generations: Some(0),
            ..d()
        }),
        EvolveError::ZeroLimit {
            option: "max_generations"
        }
    ));
    let g = GaOptions::default;
    assert!(matches!(
        ga_err(GaOptions {
            population: 1,
            ..g()
        }),
        EvolveError::PopulationTooSmall {
            option: "population",
            ..
        }
    ));
    assert!(matches!(
        ga_err(GaOptions {
            tournament_size: 0,
            ..g()
        }),
        EvolveError::TournamentSize { value: 0 }
    ));
    assert!(matches!(
        ga_err(GaOptions {
            crossover_probability: 1.5,
            ..g()
        }),
        EvolveError::Probability {
            option: "crossover_probability",
            ..
        }
    ));
    assert!(matches!(
        ga_err(GaOptions {
            blend_alpha: -0.1,
            ..g()
        }),
        EvolveError::Negative {
            option: "blend_alpha",
            ..
        }
    ));
    assert!(matches!(
        ga_err(GaOptions { elitism: 12, ..g() }),
        EvolveError::Elitism {
            value: 12,
            population: 12
        }
    ));
    assert!(matches!(
        ga_err(GaOptions {
            mutation: Mutation::Step {
                per_gene_probability: 0.2,
                step: 0.0
            },
            ..g()
        }),
        EvolveError::NotPositive {
            option: "mutation.step",
            ..
        }
    ));
    assert!(matches!(
        ga_err(GaOptions {
            mutation: Mutation::Code {
                individual_probability: -0.2,
                per_gene_probability: 0.2,
                step: 0.1
            },
            ..g()
        }),
        EvolveError::Probability {
            option: "mutation.individual_probability",
            ..
        }
    ));
    // bounds, x0, dimension, algorithm/strategy mismatch
    assert!(matches!(
        Bounds::new(vec![0.0, 1.0], vec![1.0, 1.0]),
        Err(EvolveError::BoundsOrder { index: 1, .. })
    ));
    let b = Bounds::uniform(2, -1.0, 1.0).unwrap();
    assert!(matches!(
        CmaEs::new(&d(), 3, Some(b.clone()), X0::UniformInBounds, 0),
        Err(EvolveError::BoundsLength { .. })
    ));
    assert!(matches!(
        CmaEs::new(&d(), 2, Some(b.clone()), X0::Point(vec![0.0, 2.0]), 0),
        Err(EvolveError::X0OutsideBounds { index: 1, .. })
    ));
    assert!(matches!(
        CmaEs::new(&d(), 2, None, X0::Point(vec![0.0]), 0),
        Err(EvolveError::X0Length { got: 1, dim: 2 })
    ));
    assert!(matches!(
        CmaEs::new(&d(), 2, None, X0::UniformInBounds, 0),
        Err(EvolveError::X0NeedsBounds)
    ));
    assert!(matches!(
        CmaEs::new(&d(), 0, None, X0::Point(vec![]), 0),
        Err(EvolveError::ZeroDimension)
    ));
    assert!(matches!(
        Ga::new(&g(), 2, None, X0::UniformInBounds, 0),
        Err(EvolveError::GaNeedsBounds)
    ));
    let r = Solver::new(
        &SolverConfig::Ga(g()),
        &RestartConfig::Ipop {
            max_restarts: 1,
            popsize_factor: 2.0,
            max_total_evaluations: None,
        },
        2,
        Some(b),
        X0::UniformInBounds,
        0,
    );
    assert!(matches!(
        r,
        Err(EvolveError::RestartNeedsCmaEs { strategy: "ipop" })
    ));
    // messages name option, value and range
    let msg = ga_err(GaOptions {
        crossover_probability: 1.5,
        ..g()
    })
    .to_string();
    assert!(
        msg.contains("crossover_probability") && msg.contains("1.5") && msg.contains("[0, 1]"),
        "{msg}"
    );
}

#[test]
fn config_serde_is_tagged_and_strict() {
    let c: SolverConfig =
        serde_json::from_str(r#"{"algorithm":"cmaes","sigma0":0.1,"popsize":12}"#).unwrap();
    assert_eq!(
        c,
        SolverConfig::Cmaes(CmaEsOptions {
            sigma0: 0.1,
            popsize: Some(12),
            ..Default::default()
        })
    );
    let c: SolverConfig = serde_json::from_str(
        r#"{"algorithm":"ga","mutation":{"kind":"code","individual_probability":0.2,"per_gene_probability":0.2,"step":0.1}}"#,
    )
    .unwrap();
    assert_eq!(
        c,
        SolverConfig::Ga(GaOptions {
            mutation: Mutation::thesis_code(),
            ..Default::default()
        })
    );
    assert!(serde_json::from_str::<SolverConfig>(r#"{"algorithm":"cmaes","sigma":0.1}"#).is_err());
    let r: RestartConfig =
        serde_json::from_str(r#"{"strategy":"target","target":-0.5,"by_generation":20}"#).unwrap();
    assert_eq!(
        r,
        RestartConfig::Target {
            target: -0.5,
            by_generation: 20,
            max_restarts: 9,
            judge: TargetJudge::BestSoFar,
        }
    );
    let r: RestartConfig = serde_json::from_str(r#"{"strategy":"none"}"#).unwrap();
    assert_eq!(r, RestartConfig::None);
}

#[test]
fn bound_transform_properties() {
    // pycma 4.6.0 BoxConstraintsLinQuadTransformation([[-1, 1]]) and ([[0, 10]]) reference values
    let refs = [
        (-1.2, -0.9000000000000001),
        (-1.05, -1.0),
        (-0.97, -0.968),
        (0.5, 0.5),
        (1.02, 0.9954999999999999),
        (1.1, 0.9874999999999999),
        (3.7, -0.4999999999999991),
        (-10.0, -0.49999999999999867),
        (2.5, -0.4000000000000008),
    ];
    for (x, y) in refs {
        assert!((linquad_transform(x, -1.0, 1.0) - y).abs() < 1e-12, "{x}");
    }
    for (x, y) in [
        (-0.3, 0.2),
        (0.2, 0.2),
        (9.9, 9.82),
        (10.4, 9.995),
        (25.0, 3.8999999999999986),
    ] {
        assert!((linquad_transform(x, 0.0, 10.0) - y).abs() < 1e-12, "{x}");
    }
    for (y, x) in [
        (-1.0, -1.05),
        (-0.99, -1.0052786404500043),
        (0.99, 1.0052786404500043),
        (1.0, 1.05),
    ] {
        assert!((linquad_inverse(y, -1.0, 1.0) - x).abs() < 1e-12, "{y}");
    }
    // always inside, identity in the interior, inverse of the interior
    let mut v = -1e6;
    while v < 1e6 {
        let y = linquad_transform(v, -1.0, 1.0);
        assert!((-1.0..=1.0).contains(&y), "{v} -> {y}");
        v += 0.37 + v.abs() * 0.01;
    }
    for k in 0..=90 {
        let x = -0.95 + k as f64 * 0.02111;
        if x <= 0.95 {
            assert_eq!(linquad_transform(x, -1.0, 1.0), x);
        }
        let y = -1.0 + k as f64 / 45.0;
        assert!((linquad_transform(linquad_inverse(y, -1.0, 1.0), -1.0, 1.0) - y).abs() < 1e-12);
    }
}

#[test]
fn bounded_candidates_are_inside_for_every_handling() {
    for h in [
        BoundHandling::Transform,
        BoundHandling::Clip,
        BoundHandling::Resample,
    ] {
        let o = CmaEsOptions {
            bound_handling: h,
            sigma0: 2.0,
            ..Default::default()
        };
        let b = Bounds::uniform(4, -1.0, 1.0).unwrap();
        let mut es = CmaEs::new(&o, 4, Some(b.clone()), X0::Point(vec![0.9; 4]), 4).unwrap();
        for _ in 0..30 {
            let a = es.ask().unwrap();
            assert!(a.candidates.iter().all(|x| b.contains(x)), "{h:?}");
            // optimum outside the box at (3,...,3): best is at the corner
            let fit: Vec<f64> = a
                .candidates
                .iter()
                .map(|x| x.iter().map(|v| (v - 3.0).powi(2)).sum())
                .collect();
            es.tell(a.generation, &fit).unwrap();
        }
        assert!(es.best().unwrap().1 < 4.0 * 4.5, "{h:?}");
    }
}

#[test]
fn restart_rules() {
    // target rule: never reached -> restart exactly at by_generation of each run, new seed
    let mut s = Solver::new(
        &SolverConfig::default(),
        &RestartConfig::Target {
            target: -1.0,
            by_generation: 4,
            max_restarts: 2,
            judge: TargetJudge::BestSoFar,
        },
        3,
        None,
        X0::Point(vec![1.0; 3]),
        42,
    )
    .unwrap();
    let mut restarted_at = vec![];
    let mut first = vec![];
    for _ in 0..14 {
        let a = s.ask().unwrap();
        if a.generation.is_multiple_of(4) {
            first.push(a.candidates[0].clone());
        }
        let fit: Vec<f64> = a.candidates.iter().map(|x| sphere(x)).collect();
        let r = s.tell(a.generation, &fit).unwrap();
        if r.restarted {
            restarted_at.push((r.generation, r.restart));
        }
    }
    assert_eq!(restarted_at, vec![(3, Some(0)), (7, Some(1))]);
    assert_ne!(first[0], first[1], "restart must use a new seed");
    // restart 0 equals the plain optimizer
    let mut plain = cma(3, 42);
    let mut wrapped = Solver::new(
        &SolverConfig::default(),
        &RestartConfig::Target {
            target: -1.0,
            by_generation: 4,
            max_restarts: 2,
            judge: TargetJudge::BestSoFar,
        },
        3,
        None,
        X0::Point(vec![1.0; 3]),
        42,
    )
    .unwrap();
    assert_eq!(plain.ask().unwrap(), wrapped.ask().unwrap());
    assert_ne!(restart::derive_seed(42, 1), restart::derive_seed(42, 2));

    // IPOP doubles the population on each restart
    let o = CmaEsOptions {
        max_generations: Some(5),
        ..Default::default()
    };
    let mut s = Restarting::new(
        &SolverConfig::Cmaes(o),
        &RestartConfig::Ipop {
            max_restarts: 3,
            popsize_factor: 2.0,
            max_total_evaluations: None,
        },
        10,
        None,
        X0::Point(vec![1.0; 10]),
        1,
    )
    .unwrap();
    let mut sizes = vec![];
    while s.termination().is_none() {
        let a = s.ask().unwrap();
        if sizes.last() != Some(&a.candidates.len()) {
            sizes.push(a.candidates.len());
        }
        let fit: Vec<f64> = a.candidates.iter().map(|x| sphere(x)).collect();
        s.tell(a.generation, &fit).unwrap();
    }
    assert_eq!(sizes, vec![10, 20, 40, 80]);
    assert_eq!(s.termination(), Some(TerminationReason::MaxGenerations));
}

#[test]
fn no_convergence_stop_runs_exactly_max_generations() {
    let o = CmaEsOptions {
        max_generations: Some(100),
        no_convergence_stop: true,
        popsize: Some(12),
        ..Default::default()
    };
    let mut es = CmaEs::new(&o, 2, None, X0::Point(vec![0.0; 2]), 1).unwrap();
    while es.termination().is_none() {
        let a = es.ask().unwrap();
        // a flat function would stop pycma with tolfun immediately
        es.tell(a.generation, &[1.0; 12]).unwrap();
    }
    assert_eq!(es.generation(), 100);
    // with convergence stops on, the flat function stops early
    let mut es = CmaEs::new(
        &CmaEsOptions::default(),
        2,
        None,
        X0::Point(vec![0.0; 2]),
        1,
    )
    .unwrap();
    let a = es.ask().unwrap();
    es.tell(a.generation, &vec![1.0; a.candidates.len()])
        .unwrap();
    assert_eq!(es.termination(), Some(TerminationReason::TolFun));
}

#[test]
fn cmaes_termination_criteria_fire() {
    // tolx on sphere without ftarget
    let mut es = CmaEs::new(
        &CmaEsOptions::default(),
        3,
        None,
        X0::Point(vec![1.0; 3]),
        3,
    )
    .unwrap();
    while es.termination().is_none() {
        let a = es.ask().unwrap();
        let fit: Vec<f64> = a.candidates.iter().map(|x| sphere(x)).collect();
        es.tell(a.generation, &fit).unwrap();
    }
    let t = es.termination().unwrap();
    assert!(t.is_convergence(), "{t:?}");
    assert!(es.best().unwrap().1 < 1e-15);
    let o = CmaEsOptions {
        max_evaluations: Some(50),
        ..Default::default()
    };
    let mut es = CmaEs::new(&o, 3, None, X0::Point(vec![1.0; 3]), 3).unwrap();
    while es.termination().is_none() {
        let a = es.ask().unwrap();
        let fit: Vec<f64> = a.candidates.iter().map(|x| sphere(x)).collect();
        es.tell(a.generation, &fit).unwrap();
    }
    assert_eq!(es.termination(), Some(TerminationReason::MaxEvaluations));
    assert_eq!(es.evaluations(), 56);
}

/// The two judges of the target rule: a run whose best so far reached the target in generation 0
/// but whose generation 3 did not is kept by `best-so-far` (the thesis text) and restarted by
/// `generation` (the published code).
#[test]
fn target_rule_judges_best_so_far_or_the_generation() {
    let restarts = |judge| {
        let mut s = Solver::new(
            &SolverConfig::default(),
            &RestartConfig::Target {
                target: -1.0,
                by_generation: 4,
                max_restarts: 1,
                judge,
            },
            3,
            None,
            X0::Point(vec![1.0; 3]),
            7,
        )
        .unwrap();
        let mut at = vec![];
        for _ in 0..6 {
            let a = s.ask().unwrap();
            let mut fit = vec![0.0; a.candidates.len()];
            if a.generation == 0 {
                fit[0] = -2.0;
            }
            if s.tell(a.generation, &fit).unwrap().restarted {
                at.push(a.generation);
            }
        }
        at
    };
    assert_eq!(restarts(TargetJudge::BestSoFar), Vec::<u64>::new());
    assert_eq!(restarts(TargetJudge::Generation), vec![3]);
    let r: RestartConfig = serde_json::from_str(
        r#"{"strategy":"target","target":-0.5,"by_generation":20,"judge":"generation"}"#,
    )
    .unwrap();
    assert!(matches!(
        r,
        RestartConfig::Target {
            judge: TargetJudge::Generation,
            ..
        }
    ));
}
