use fields::testing::any_finite;
use fields::{ContractiveSystem, Diffeomorphism, Matrix, Trajectory, Vector, VectorField, fd};
use nalgebra::{Const, DimMin, SymmetricEigen};
use proptest::prelude::*;

use crate::{
    Architecture, FlowSkill, FlowSkillError, FlowWeights, LatentField, Normalisation, TrainConfig,
};

/// A random map with the linear latent field `−2.5 y`.
fn random_skill<const D: usize>(seed: u64, head_std: f64) -> FlowSkill<D>
where
    Const<D>: DimMin<Const<D>, Output = Const<D>>,
{
    random_skill_with(seed, head_std, 0.0)
}

/// A random map with the braking latent field of cruise speed `speed` (`λ = 2.5`,
/// `r_c = 0.2`).
fn random_skill_with<const D: usize>(seed: u64, head_std: f64, speed: f64) -> FlowSkill<D>
where
    Const<D>: DimMin<Const<D>, Output = Const<D>>,
{
    let norm = Normalisation {
        goal: (0..D).map(|i| 0.5 * i as f64 - 1.0).collect(),
        scale: 3.0,
        time_scale: 2.0,
    };
    let arch = Architecture {
        layers: 6,
        hidden: 12,
        head_std,
        ..Architecture::default()
    };
    let latent = LatentField {
        rate: 2.5,
        speed,
        core: 0.2,
    };
    FlowSkill::new(&FlowWeights::initial(D, &arch, latent, norm, seed).unwrap()).unwrap()
}

fn vec_strategy<const D: usize>() -> impl Strategy<Value = Vector<D>> {
    proptest::collection::vec(-6.0..6.0f64, D).prop_map(|v| Vector::<D>::from_column_slice(&v))
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / (1.0 + b.abs())
}

/// Largest eigenvalue of the symmetric part of `(J̇ + J Df) J⁻¹`, the generalised Jacobian
/// of the contraction argument, with `J̇` by central differences of `J_φ` along `f` (not the
/// model's own derivative) and `Df` by central differences of the velocity.
fn generalised_max_eig<const D: usize>(skill: &FlowSkill<D>, x: &Vector<D>) -> f64
where
    Const<D>: DimMin<Const<D>, Output = Const<D>>,
{
    let f = skill.velocity(x).unwrap();
    let jac = |p: &Vector<D>| skill.map().jacobian(p).unwrap();
    let h = 1e-5 / f.norm().max(1e-12);
    let jd = (jac(&(x + f * h)) - jac(&(x - f * h))) / (2.0 * h);
    let df = fd::jacobian_result(|y| skill.velocity(y), x, 1e-5).unwrap();
    let j = jac(x);
    let g = (jd + j * df) * j.try_inverse().unwrap();
    max_eig(&((g + g.transpose()) * 0.5))
}

fn max_eig<const D: usize>(sym: &Matrix<D>) -> f64 {
    let dm = nalgebra::DMatrix::from_column_slice(D, D, sym.as_slice());
    SymmetricEigen::new(dm).eigenvalues.max()
}

#[test]
fn identity_map_gives_the_linear_field() {
    let skill = random_skill::<3>(1, 0.0);
    let x = Vector::<3>::new(2.0, -1.0, 0.5);
    let goal = skill.attractor();
    // With zero heads φ(x) = (x − x*) / σ, so f(x) = −λ_n (x − x*) / τ.
    let expected = (x - goal) * (-2.5 / 2.0);
    assert!((skill.velocity(&x).unwrap() - expected).norm() < 1e-12);
    let (_, df) = skill.velocity_and_jacobian(&x).unwrap();
    assert!((df + Matrix::<3>::identity() * 1.25).norm() < 1e-12);
    assert_eq!(skill.claimed_rate(), Some(1.25));
    // The braking field: f = −(v₀/(r + r_c) + λ) (x − x*) / τ with r = ‖x − x*‖ / σ.
    let braking = random_skill_with::<3>(1, 0.0, 0.7);
    let r = (x - goal).norm() / 3.0;
    let expected = (x - goal) * (-(0.7 / (r + 0.2) + 2.5) / 2.0);
    assert!((braking.velocity(&x).unwrap() - expected).norm() < 1e-12);
}

#[test]
fn goal_is_the_equilibrium_and_maps_to_the_origin() {
    let skill = random_skill::<2>(3, 0.5);
    let goal = skill.attractor();
    assert!(skill.velocity(&goal).unwrap().norm() < 1e-12);
    assert!(skill.map().forward(&goal).unwrap().norm() < 1e-12);
}

#[test]
fn bad_inputs_are_errors() {
    let skill = random_skill::<2>(3, 0.5);
    let nan = Vector::<2>::new(f64::NAN, 0.0);
    assert!(skill.velocity(&nan).is_err());
    assert!(skill.velocity_and_jacobian(&nan).is_err());
    assert!(skill.map().inverse(&nan).is_err());
    assert_eq!(skill.metric(&nan), Matrix::<2>::identity());
    let mut w = FlowWeights::initial(
        2,
        &Architecture::default(),
        LatentField {
            rate: 1.0,
            speed: 1.0,
            core: 0.1,
        },
        Normalisation {
            goal: vec![0.0, 0.0],
            scale: 1.0,
            time_scale: 1.0,
        },
        0,
    )
    .unwrap();
    assert!(matches!(
        FlowSkill::<3>::new(&w),
        Err(FlowSkillError::InvalidModel(_))
    ));
    w.layers[2].ws[4] = f64::NAN;
    let err = FlowSkill::<2>::new(&w).unwrap_err().to_string();
    assert!(err.contains("layer 2: ws[4]"), "{err}");
    w.layers[2].ws[4] = 0.0;
    w.layers[1].moved = vec![1];
    w.layers[1].fixed = vec![1];
    assert!(FlowSkill::<2>::new(&w).is_err());
    w.layers[1].fixed = vec![0];
    w.rate = 0.0;
    assert!(FlowSkill::<2>::new(&w).is_err());
    w.rate = 1.0;
    w.core = 0.0;
    assert!(FlowSkill::<2>::new(&w).is_err());
    w.core = 0.1;
    w.speed = -1.0;
    assert!(FlowSkill::<2>::new(&w).is_err());
}

fn check_derivatives<const D: usize>(skill: &FlowSkill<D>, x: &Vector<D>)
where
    Const<D>: DimMin<Const<D>, Output = Const<D>>,
{
    let map = skill.map();
    // J_φ against central differences of φ.
    let j = map.jacobian(x).unwrap();
    let j_fd = fd::jacobian(|p: &Vector<D>| map.forward(p).unwrap(), x, 1e-6);
    assert!(
        (j - j_fd).norm() < 1e-7 * (1.0 + j.norm()),
        "J {j} vs {j_fd}"
    );
    // J̇ along a direction against central differences of J.
    let v = Vector::<D>::from_fn(|i, _| 0.3 + 0.2 * i as f64);
    let (_, jd) = map.jacobian_and_derivative(x, &v).unwrap();
    let h = 1e-5;
    let jd_fd =
        (map.jacobian(&(x + v * h)).unwrap() - map.jacobian(&(x - v * h)).unwrap()) / (2.0 * h);
    assert!(
        (jd - jd_fd).norm() < 1e-6 * (1.0 + jd.norm()),
        "J̇ {jd} vs {jd_fd}"
    );
    // Df against central differences of the velocity; the velocity agrees with the
    // velocity-only path bit for bit.
    let (f, df) = skill.velocity_and_jacobian(x).unwrap();
    assert_eq!(f, skill.velocity(x).unwrap());
    let df_fd = fd::jacobian_result(|y| skill.velocity(y), x, 1e-5).unwrap();
    assert!(
        (df - df_fd).norm() < 1e-6 * (1.0 + df.norm()),
        "Df {df} vs {df_fd}"
    );
}

#[test]
fn derivatives_match_finite_differences_in_2d_and_7d() {
    for seed in 0..4 {
        let speed = if seed % 2 == 0 { 0.0 } else { 1.3 };
        let s2 = random_skill_with::<2>(seed, 0.6, speed);
        let s7 = random_skill_with::<7>(seed, 0.3, speed);
        for k in 0..5 {
            let t = seed as f64 + k as f64;
            check_derivatives(&s2, &Vector::<2>::new(2.0 * t.sin(), 3.0 * (1.3 * t).cos()));
            check_derivatives(
                &s7,
                &Vector::<7>::from_fn(|i, _| (t + i as f64).sin() * 2.0),
            );
        }
    }
}

#[test]
fn contracts_in_its_own_metric_at_the_claimed_rate() {
    for seed in 0..3 {
        let skill = random_skill_with::<2>(seed, 0.8, 1.0);
        let rate = skill.claimed_rate().unwrap();
        let latent = skill.latent_field();
        for k in 0..20 {
            let t = k as f64 * 0.7 + seed as f64;
            let x = Vector::<2>::new(4.0 * t.sin(), 4.0 * (0.6 * t).cos());
            // With the model's analytic J̇ and Df: (J̇ + J Df) J⁻¹ = Dg(φ(x)) (per second).
            let (f, df) = skill.velocity_and_jacobian(&x).unwrap();
            let (j, jd) = skill.map().jacobian_and_derivative(&x, &f).unwrap();
            let g = (jd + j * df) * j.try_inverse().unwrap();
            let dg = latent.jacobian(&skill.map().forward(&x).unwrap()) / 2.0;
            assert!(
                (g - dg).norm() < 1e-9 * (1.0 + df.norm()),
                "generalised Jacobian {g} vs Dg {dg} at {x}"
            );
            let sym_max = max_eig(&((dg + dg.transpose()) * 0.5));
            assert!(
                sym_max <= -rate + 1e-12,
                "Dg's largest eigenvalue {sym_max}"
            );
        }
    }
    // An independent check: J̇ and Df by finite differences, not the model's formulas, on a
    // gentler map (finite differences lose digits where J_φ is ill-conditioned): linear
    // latent field, the eigenvalue is −λ exactly; braking, at most −λ.
    for seed in 0..3 {
        for speed in [0.0, 1.0] {
            let skill = random_skill_with::<2>(seed, 0.3, speed);
            let rate = skill.claimed_rate().unwrap();
            for k in 0..20 {
                let t = k as f64 * 0.7 + seed as f64;
                let x = Vector::<2>::new(3.0 * t.sin(), 3.0 * (0.6 * t).cos());
                let lam = generalised_max_eig(&skill, &x);
                if speed == 0.0 {
                    assert!((lam + rate).abs() < 1e-4, "max eig {lam} vs −{rate} at {x}");
                } else {
                    assert!(lam < -rate + 1e-4, "max eig {lam} above −{rate} at {x}");
                }
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn inverse_undoes_the_map_2d(x in vec_strategy::<2>(), seed in 0u64..20) {
        let skill = random_skill::<2>(seed, 0.8);
        let y = skill.map().forward(&x).unwrap();
        let back = skill.map().inverse(&y).unwrap();
        prop_assert!((back - x).norm() < 1e-10 * (1.0 + x.norm()));
        let again = skill.map().forward(&skill.map().inverse(&x).unwrap()).unwrap();
        prop_assert!((again - x).norm() < 1e-10 * (1.0 + x.norm()));
    }

    #[test]
    fn inverse_undoes_the_map_7d(x in vec_strategy::<7>(), seed in 0u64..20) {
        let skill = random_skill::<7>(seed, 0.5);
        let back = skill.map().inverse(&skill.map().forward(&x).unwrap()).unwrap();
        prop_assert!((back - x).norm() < 1e-10 * (1.0 + x.norm()));
    }

    #[test]
    fn the_jacobian_is_invertible_with_the_product_of_scales(x in vec_strategy::<2>(), seed in 0u64..20) {
        // det J_Φ = Π exp(s): bounded by e^{±K s_max} (K layers of one moved coordinate).
        let skill = random_skill::<2>(seed, 0.8);
        let det = skill.map().jacobian(&x).unwrap().determinant() * 9.0; // σ² = 9
        prop_assert!(det > (-6.0f64).exp() * 0.999 && det < 6.0f64.exp() * 1.001);
    }

    #[test]
    fn latent_distance_of_rollout_pairs_decays_at_the_rate(
        a in vec_strategy::<2>(), b in vec_strategy::<2>(), seed in 0u64..10
    ) {
        // The latent image of a rollout is y(t) = e^{−λt} y(0) exactly; RK4 keeps it to
        // its truncation error, so ‖φ(x₁(t)) − φ(x₂(t))‖ follows e^{−λt}.
        use fields::{IntegrateConfig, OdeSolver, Rk4ThreeEighths};
        // A gentle map (random maps with larger heads are stiff: speeds of 10⁴ where J_φ is
        // nearly singular in one direction, and RK4's error there is not the map's).
        let skill = random_skill::<2>(seed, 0.2);
        let cfg = IntegrateConfig { dt: 0.002, max_steps: 1000, stop_speed: None };
        let ra = Rk4ThreeEighths.integrate(&skill, &a, &cfg).unwrap().trajectory;
        let rb = Rk4ThreeEighths.integrate(&skill, &b, &cfg).unwrap().trajectory;
        let lat = |t: &Trajectory, i: usize| skill.map().forward(&t.states().vector::<2>(i).unwrap()).unwrap();
        let d0 = (lat(&ra, 0) - lat(&rb, 0)).norm();
        let rate = skill.claimed_rate().unwrap();
        for i in [250, 500, 1000] {
            let d = (lat(&ra, i) - lat(&rb, i)).norm();
            let expected = d0 * (-rate * ra.times()[i]).exp();
            // RK4's own error, not the map's: 1e-4 relative (seen up to 7e-6 on gentle maps).
            prop_assert!(rel(d, expected) < 1e-4, "step {}: {} vs {}", i, d, expected);
        }
        // The braking field contracts faster than λ: the latent distance stays below e^{−λt}.
        let braking = random_skill_with::<2>(seed, 0.2, 1.0);
        let ra = Rk4ThreeEighths.integrate(&braking, &a, &cfg).unwrap().trajectory;
        let rb = Rk4ThreeEighths.integrate(&braking, &b, &cfg).unwrap().trajectory;
        let lat = |t: &Trajectory, i: usize| braking.map().forward(&t.states().vector::<2>(i).unwrap()).unwrap();
        let d0 = (lat(&ra, 0) - lat(&rb, 0)).norm();
        for i in [250, 500, 1000] {
            let d = (lat(&ra, i) - lat(&rb, i)).norm();
            prop_assert!(d <= d0 * (-rate * ra.times()[i]).exp() * (1.0 + 1e-4), "step {}: {}", i, d);
        }
    }
}

fn sine_demos() -> Vec<Trajectory> {
    // Three demonstrations of a path that first swings away from the goal (the Euclidean
    // distance grows), which the NCDS cannot follow.
    (0..3)
        .map(|k| {
            let n = 120;
            let times: Vec<f64> = (0..n).map(|i| i as f64 * 0.05).collect();
            let mut states = Vec::new();
            for i in 0..n {
                let s = i as f64 / (n - 1) as f64;
                let off = 0.05 * k as f64;
                states.push(-3.0 + 3.0 * s + off * (1.0 - s));
                states.push(2.5 * (std::f64::consts::PI * s).sin() * (1.0 - s) + off * (1.0 - s));
            }
            Trajectory::new(times, fields::Samples::from_flat(2, states).unwrap()).unwrap()
        })
        .collect()
}

#[test]
fn a_short_training_follows_a_swinging_path_and_is_deterministic() {
    use fields::{IntegrateConfig, OdeSolver, Rk4ThreeEighths};
    let demos = sine_demos();
    let config = TrainConfig {
        arch: Architecture {
            layers: 6,
            hidden: 16,
            ..Architecture::default()
        },
        steps: 300,
        samples_per_demo: 40,
        ..TrainConfig::default()
    };
    let (w, report) = crate::train(&demos, &config, &mut |_, _| {}).unwrap();
    let (w2, _) = crate::train(&demos, &config, &mut |_, _| {}).unwrap();
    assert_eq!(w, w2, "the same config and data give the same weights");
    let first = report.loss_history[0];
    let last = *report.loss_history.last().unwrap();
    assert!(last < 0.2 * first, "loss {first} → {last}");
    let skill = FlowSkill::<2>::new(&w).unwrap();
    // Reproduce demo 0 from its start: the path's highest point is reached (the radial
    // field of the initial map would go straight to the goal, never above y = 0.5).
    let x0 = demos[0].states().vector::<2>(0).unwrap();
    let cfg = IntegrateConfig {
        dt: 0.05,
        max_steps: 400,
        stop_speed: None,
    };
    let r = Rk4ThreeEighths
        .integrate(&skill, &x0, &cfg)
        .unwrap()
        .trajectory;
    let top = r.states().iter().map(|p| p[1]).fold(f64::MIN, f64::max);
    assert!(top > 0.9, "highest point {top}");
    let end = r.states().vector::<2>(r.len() - 1).unwrap();
    assert!((end - skill.attractor()).norm() < 1e-2, "end {end}");
}

#[test]
fn training_rejects_bad_data_and_settings() {
    let demos = sine_demos();
    let bad_steps = TrainConfig {
        steps: 0,
        ..TrainConfig::default()
    };
    assert!(matches!(
        crate::train(&demos, &bad_steps, &mut |_, _| {}),
        Err(FlowSkillError::InvalidConfig(_))
    ));
    assert!(matches!(
        crate::train(&[], &TrainConfig::default(), &mut |_, _| {}),
        Err(FlowSkillError::InvalidData(_))
    ));
    let bad_time = TrainConfig {
        time_weight: -1.0,
        ..TrainConfig::default()
    };
    assert!(matches!(
        crate::train(&demos, &bad_time, &mut |_, _| {}),
        Err(FlowSkillError::InvalidConfig(_))
    ));
    let still = Trajectory::new(
        vec![0.0, 1.0, 2.0],
        fields::Samples::from_flat(2, vec![1.0; 6]).unwrap(),
    )
    .unwrap();
    assert!(matches!(
        crate::train(&[still], &TrainConfig::default(), &mut |_, _| {}),
        Err(FlowSkillError::InvalidData(_))
    ));
}

/// Small random weights of dimension `dim` around the origin (goal 0, scale 1).
fn small_weights(dim: usize, seed: u64) -> FlowWeights {
    let norm = Normalisation {
        goal: vec![0.0; dim],
        scale: 1.0,
        time_scale: 1.0,
    };
    let arch = Architecture {
        layers: 5,
        hidden: 9,
        head_std: 0.5,
        ..Architecture::default()
    };
    let latent = LatentField {
        rate: 1.7,
        speed: 0.8,
        core: 0.3,
    };
    FlowWeights::initial(dim, &arch, latent, norm, seed).unwrap()
}

/// Checks, in 2-D and 7-D, that the trainer's batch computation `trainer` (candle) of a map
/// of points (flat, `dim` per point) agrees with the inference path `inference2` /
/// `inference7` point by point.
fn trainer_agrees_with_inference(
    trainer: impl Fn(&FlowWeights, &[f64]) -> Vec<f64>,
    inference2: impl Fn(&FlowWeights, &Vector<2>) -> Vector<2>,
    inference7: impl Fn(&FlowWeights, &Vector<7>) -> Vector<7>,
) {
    for (seed, dim) in [(1u64, 2usize), (2, 7)] {
        let w = small_weights(dim, seed);
        let points: Vec<f64> = (0..20 * dim)
            .map(|i| (i as f64 * 0.37).sin() * 1.5)
            .collect();
        let reference = trainer(&w, &points);
        for (x, r) in points.chunks(dim).zip(reference.chunks(dim)) {
            let v = match dim {
                2 => inference2(&w, &Vector::<2>::from_column_slice(x))
                    .as_slice()
                    .to_vec(),
                _ => inference7(&w, &Vector::<7>::from_column_slice(x))
                    .as_slice()
                    .to_vec(),
            };
            for (a, b) in v.iter().zip(r) {
                assert!((a - b).abs() < 1e-9 * (1.0 + b.abs()), "{v:?} vs {r:?}");
            }
        }
    }
}

#[test]
fn the_trainers_velocity_is_the_inference_velocity() {
    // Training computes J_Φ⁻¹ g by a tangent pass through the inverse layers; inference by an
    // LU solve with the forward Jacobian. Same function, two computations.
    trainer_agrees_with_inference(
        |w, x| crate::reference_velocities(w, x).unwrap(),
        |w, x| FlowSkill::<2>::new(w).unwrap().velocity(x).unwrap(),
        |w, x| FlowSkill::<7>::new(w).unwrap().velocity(x).unwrap(),
    );
}

#[test]
fn the_trainers_inverse_is_the_closed_form_inverse() {
    // The state-space path loss maps latent points back with candle; inference with
    // `CouplingMap::state`. Same function, two implementations.
    trainer_agrees_with_inference(
        |w, y| crate::train::reference_states(w, y).unwrap(),
        |w, y| crate::CouplingMap::<2>::new(w).unwrap().state(y).unwrap(),
        |w, y| crate::CouplingMap::<7>::new(w).unwrap().state(y).unwrap(),
    );
}

#[test]
fn the_state_path_loss_counts_samples_beyond_the_start_as_off_the_path() {
    // One demonstration along the x axis, out from x = 1 to x = 3 and back to the goal at 0.
    // With φ the identity every sample lies on its start's ray, so the angular path loss is
    // 0; the reproduction from the start runs only over [0, 1], so the state-space loss is
    // the mean squared distance of the samples beyond x = 1 from the start.
    let n = 61;
    let times: Vec<f64> = (0..n).map(|i| i as f64 * 0.1).collect();
    let states: Vec<f64> = (0..n)
        .flat_map(|i| {
            let s = i as f64 / (n - 1) as f64;
            let x = if s < 0.25 {
                1.0 + 8.0 * s
            } else {
                3.0 * (1.0 - s) / 0.75
            };
            [x, 0.0]
        })
        .collect();
    let demo = Trajectory::new(times, fields::Samples::from_flat(2, states).unwrap()).unwrap();
    let config = TrainConfig {
        arch: Architecture {
            layers: 2,
            hidden: 4,
            ..Architecture::default()
        },
        steps: 1,
        samples_per_demo: 31,
        state_path_weight: 1.0,
        double_precision: true,
        ..TrainConfig::default()
    };
    let set = crate::TrainingSet::new(std::slice::from_ref(&demo), 31, 0.2).unwrap();
    let start = set.states[0];
    let expected = set
        .states
        .chunks(2)
        .map(|x| (x[0] - x[0].clamp(0.0, start)).powi(2) + x[1] * x[1])
        .sum::<f64>()
        / set.len() as f64;
    assert!(
        expected > 0.05,
        "the test needs samples beyond the start: {expected}"
    );
    let (_, report) = crate::train(&[demo], &config, &mut |_, _| {}).unwrap();
    let [_, angular, state] = report.final_components;
    assert!(angular.abs() < 1e-12, "angular path loss {angular}");
    assert!((state - expected).abs() < 1e-12, "{state} vs {expected}");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(1500))]

    // A query is total: at any finite state the skill answers with a finite velocity and
    // Jacobian, or with a typed error, never a NaN or an infinity.
    #[test]
    fn every_finite_state_has_a_finite_answer_or_an_error(x in any_finite(), y in any_finite()) {
        let skill = FlowSkill::<2>::new(&small_weights(2, 3)).unwrap();
        let p = Vector::<2>::new(x, y);
        match skill.velocity_and_jacobian(&p) {
            Ok((v, j)) => prop_assert!(
                v.iter().chain(j.iter()).all(|c| c.is_finite()),
                "{p:?}: {v:?} {j:?}"
            ),
            // Refusing is for states far outside the data, never for ordinary ones.
            Err(e) => prop_assert!(p.amax() > 1e3, "{p:?}: {e}"),
        }
        if let Ok(v) = skill.velocity(&p) {
            prop_assert!(v.iter().all(|c| c.is_finite()), "{p:?}: {v:?}");
        }
    }
}
