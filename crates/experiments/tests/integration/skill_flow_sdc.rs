//! SDC with the flow skill is the pullback through `φ ∘ ψ` (decision 0018, step 4): it
//! contracts at the skill's rate in the metric `J_ψᵀ J_φᵀ J_φ J_ψ`. Checked by finite
//! differences of the composite factor and of the SDC field, independent of the models'
//! own derivatives.

use diffeo_flow::{Change, FlowSolver, InverseBarrier, SdfFlow, Transformed};
use fields::{
    Circle, ContractiveSystem, Diffeomorphism, Matrix, PointRobot, Vector, VectorField, fd,
};
use metrics::contraction::{generalised_max_eigenvalue, max_symmetric_eigenvalue};
use skill_flow::{Architecture, FlowSkill, FlowWeights, LatentField, Normalisation};

#[test]
fn sdc_with_the_flow_skill_contracts_in_the_composite_metric() {
    let norm = Normalisation {
        goal: vec![0.0, 0.0],
        scale: 3.0,
        time_scale: 2.0,
    };
    let arch = Architecture {
        layers: 6,
        hidden: 12,
        head_std: 0.3,
        ..Architecture::default()
    };
    let latent = LatentField {
        rate: 2.0,
        speed: 1.0,
        core: 0.2,
    };
    let skill =
        FlowSkill::<2>::new(&FlowWeights::initial(2, &arch, latent, norm, 4).unwrap()).unwrap();
    let rate = skill.claimed_rate().unwrap();
    let scene = PointRobot(Circle::new(Vector::<2>::new(-1.5, 0.5), 0.4).unwrap());
    let flow = SdfFlow::new(scene, InverseBarrier::default(), FlowSolver::Convex);
    let sdc = Transformed {
        base: skill.clone(),
        flow,
        variant: Change::Sdc,
        friction: None,
    };
    let theta = |y: &Vector<2>| -> Matrix<2> {
        let (x, jpsi) = flow.forward_with_jacobian(y).unwrap();
        skill.map().jacobian(&x).unwrap() * jpsi
    };
    let mut identity_flagged = 0;
    let mut checked = 0;
    for i in 0..6 {
        for k in 0..6 {
            let y = Vector::<2>::new(-3.0 + 0.5 * i as f64, -1.0 + 0.45 * k as f64);
            if (y - Vector::<2>::new(-1.5, 0.5)).norm() < 0.6 {
                continue; // next to the barrier the finite differences lose their digits
            }
            let f = sdc.velocity(&y).unwrap();
            let h = 1e-5 / f.norm().max(1e-9);
            let theta_dot = (theta(&(y + f * h)) - theta(&(y - f * h))) / (2.0 * h);
            let df = fd::jacobian_result(|y| sdc.velocity(y), &y, 1e-6).unwrap();
            let mu = generalised_max_eigenvalue(&theta(&y), &theta_dot, &df).unwrap();
            // The generalised Jacobian is the latent field's Dg at φ(ψ(y)) (per second).
            let latent_y = skill.map().forward(&flow.forward(&y).unwrap()).unwrap();
            let expected = max_symmetric_eigenvalue(&(latent.jacobian(&latent_y) / 2.0));
            assert!(
                (mu - expected).abs() < 1e-4 * (1.0 + df.norm()),
                "at {y}: generalised eigenvalue {mu}, expected {expected}"
            );
            assert!(mu <= -rate + 1e-4, "at {y}: {mu} above −{rate}");
            identity_flagged += usize::from(max_symmetric_eigenvalue(&df) > -rate);
            checked += 1;
        }
    }
    assert!(checked > 25);
    // Not a vacuous metric: the identity metric misses the rate at some of these points.
    assert!(
        identity_flagged > 0,
        "the identity metric saw the rate everywhere"
    );
}
