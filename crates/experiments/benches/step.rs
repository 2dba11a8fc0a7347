//! One SDC step (Convex solver) over each distance-field kind: the exact circle, a Bernstein
//! field fitted to the circle (n = 8) and the hourglass network (softplus), all placed and
//! scaled as in a scene — first with a linear skill (the transform alone), then the whole
//! control step of a scenario with an NCDS skill of the default size (2 × 100, 8 nodes), and
//! one step of every method (SDC, SDDC, DT, MM, ARPF) over every field kind including the
//! Hilbert map.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use diffeo_flow::{
    Change, Controller, ControllerConfig, FlowSolver, InverseBarrier, SdfFlow, Transformed,
};
use experiments::sdf_fit::{BpSettings, fit_bp, fit_hilbert};
use fields::{DistanceFieldHessian, LinearSystem, Placed2, PointRobot, Scaled, VectorField};
use nalgebra::{Matrix2, Vector2};
use ncds::{Ncds, NcdsWeights, Normalisation};
use scenario::avoid::FittedSdf;
use scenario::avoid::MethodField;
use scenario::avoid::{self, AvoidConfig, CanonicalSdf, InScene, Method, SceneFrame, SolverKind};
use scenario::obstacles::{ObstacleKind, training_grid};
use sdf_mlp::{Activation, MlpSdf, MlpWeights};

fn step<F: DistanceFieldHessian<2>>(c: &mut Criterion, name: &str, field: F) {
    let placed = Placed2::new(Scaled { field, scale: 1.0 }, Vector2::new(0.2, 0.1), 0.3);
    let flow = SdfFlow::new(
        PointRobot(placed),
        InverseBarrier::default(),
        FlowSolver::Convex,
    );
    let skill = LinearSystem::new(-Matrix2::identity(), Vector2::new(2.0, 0.0)).expect("stable");
    let sdc = Transformed {
        base: skill,
        flow,
        variant: Change::Sdc,
        friction: None,
    };
    let y = Vector2::new(-1.2, 0.4);
    c.bench_function(name, |b| b.iter(|| sdc.velocity(black_box(&y))));
}

fn bench(c: &mut Criterion) {
    let circle = ObstacleKind::Circle.shape();
    step(c, "sdc_step_gp_circle", circle);
    let (bp, _, _) = fit_bp(&BpSettings::default(), &training_grid(&circle, 200)).expect("fit");
    step(c, "sdc_step_bp_n8", &bp);
    let w = MlpWeights::initial(
        2,
        &[128, 64, 32, 32],
        Activation::Softplus { beta: 100.0 },
        vec![0.0, 0.0],
        1.0,
        0,
    )
    .expect("valid weights");
    let mlp = MlpSdf::<2>::new(w).expect("2-D");
    step(c, "sdc_step_mlp", mlp.clone());
    // Whole control steps with an NCDS skill (dataset units, scene frame of extent 10).
    let norm = Normalisation {
        goal: vec![0.0, 0.0],
        scale: 10.0,
        time_scale: 0.005,
    };
    let skill = scenario::skill::Skill::Ncds(
        Ncds::<2>::new(&NcdsWeights::initial(2, &[100, 100], 8, 1e-5, norm, 0).expect("valid"))
            .expect("2-D"),
    );
    let frame = SceneFrame {
        origin: [0.0, 0.0],
        scale: 1.0,
    };
    let fields = [
        ("gp", CanonicalSdf::Exact(circle)),
        ("bp", CanonicalSdf::Fitted(FittedSdf::Bp(bp))),
        ("mlp", CanonicalSdf::Fitted(FittedSdf::Mlp(mlp))),
    ];
    let y = Vector2::new(-6.5, 0.4);
    for (name, sdf) in &fields {
        // `lean`: the step evaluates the skill only at ψ(y) (`base_at_state: false`).
        let variants: &[(&str, SolverKind, bool, bool)] = if *name == "gp" {
            &[
                ("convex", SolverKind::Convex, false, false),
                ("convex_lean", SolverKind::Convex, false, true),
                ("convex_swept", SolverKind::Convex, true, false),
                ("rk4_10", SolverKind::Rk4, false, false),
                ("rk4_10_lean", SolverKind::Rk4, false, true),
            ]
        } else {
            &[
                ("convex", SolverKind::Convex, false, false),
                ("convex_lean", SolverKind::Convex, false, true),
            ]
        };
        for (label, solver, swept, lean) in variants {
            let mut config = AvoidConfig::new(ObstacleKind::Circle, [-5.0, 0.0], 2.0, Method::Sdc);
            config.solver = *solver;
            config.swept = *swept;
            let field = avoid::scenario_field(
                InScene {
                    skill: &skill,
                    frame,
                },
                sdf,
                &config,
                5.0,
            )
            .expect("valid scenario");
            let controller = Controller {
                field,
                config: ControllerConfig {
                    base_at_state: !lean,
                    ..ControllerConfig::default()
                },
            };
            c.bench_function(&format!("control_step_ncds_{name}_{label}"), |b| {
                b.iter(|| controller.step(black_box(&y)))
            });
        }
    }
    c.bench_function("ncds_velocity_2x100", |b| {
        b.iter(|| skill.velocity(black_box(&y)))
    });
    // One step of every method over every field kind, the Hilbert map included: the pure
    // modulated velocity (no execution fallback) with the same NCDS skill, Convex flow.
    // The untrained network is not the circle's distance: each field gets the first point of
    // a ray through the obstacle where every method is defined (the cost of a query does not
    // depend on where it is made; an early error would be a different code path).
    let hm = CanonicalSdf::Occupancy(fit_hilbert(ObstacleKind::Circle).expect("fit").0);
    let methods = [
        Method::Sdc,
        Method::Sddc,
        Method::Dt,
        Method::Mm,
        Method::Arpf,
    ];
    for (name, sdf) in fields.iter().map(|(n, f)| (*n, f)).chain([("hm", &hm)]) {
        let built: Vec<_> = methods
            .iter()
            .map(|&method| {
                let config = AvoidConfig::new(ObstacleKind::Circle, [-5.0, 0.0], 2.0, method);
                let field = avoid::scenario_field(
                    InScene {
                        skill: &skill,
                        frame,
                    },
                    sdf,
                    &config,
                    5.0,
                )
                .expect("valid scenario");
                (method, config.t_save, field)
            })
            .collect();
        let pure = |i: usize| MethodField {
            field: &built[i].2,
            method: built[i].0,
            t_safe: built[i].1,
        };
        let at = (0..40)
            .map(|k| Vector2::new(-6.5 + 0.05 * k as f64, 0.4))
            .find(|p| (0..methods.len()).all(|i| pure(i).velocity(p).is_ok()))
            .unwrap_or_else(|| panic!("no bench point where every method is defined over {name}"));
        for (i, method) in methods.iter().enumerate() {
            let label = method.label().to_lowercase();
            let f = pure(i);
            c.bench_function(&format!("method_step_{label}_{name}"), |b| {
                b.iter(|| f.velocity(black_box(&at)))
            });
            // The same method through the one execution step (its checks and the log's
            // values; no fallback is taken at this point).
            let config = ControllerConfig::default();
            c.bench_function(&format!("execute_{label}_{name}"), |b| {
                b.iter(|| diffeo_flow::execute(&f, &config, black_box(&at)))
            });
        }
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
