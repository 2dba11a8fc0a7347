//! The kitchen's key poses against the Panda's reach (issue 22): inverse kinematics from the
//! ready pose and other starts to each, within the limits with a 0.1 rad margin, checked
//! through the forward kinematics. Five of the six are reached; the handle of the door open
//! at 75° is not (decision 0019).

use kinematics_panda::{IkConfig, Panda, Pose, orientation};
use nalgebra::{Translation3, Vector3};
use rand::{Rng, SeedableRng};

#[test]
fn five_of_the_six_key_poses_are_reachable_with_margin() {
    let panda = Panda::new();
    let tcp = panda.link("panda_hand_tcp").unwrap();
    let config = IkConfig {
        limit_margin: 0.1,
        ..IkConfig::default()
    };
    let ready = nalgebra::SVector::<f64, 7>::from_column_slice(&config.rest);
    let mut report = Vec::new();
    for key in scene::kitchen::key_poses() {
        let rotation = orientation(&key.approach, &key.x_hint).unwrap();
        let target = Pose::from_parts(Translation3::from(key.position), rotation);
        // From the ready pose, then from it turned towards the target about the base, then
        // from that with the elbow and the wrist opened (a low target, approached upwards).
        let mut turned = ready;
        turned[0] = key.position.y.atan2(key.position.x);
        let mut opened = turned;
        (opened[1], opened[3], opened[5]) = (0.5, -1.2, 0.4);
        // Then seeded random starts within the limits.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(19);
        let random = (0..48).map(|_| {
            nalgebra::SVector::<f64, 7>::from_fn(|i, _| {
                let [lo, hi] = panda.limits()[i];
                rng.random_range(lo + 0.2..hi - 0.2)
            })
        });
        let starts: Vec<_> = [ready, turned, opened].into_iter().chain(random).collect();
        let solved = starts
            .iter()
            .map(|q0| panda.inverse_kinematics(tcp, &target, q0, &config))
            .min_by(|a, b| match (a, b) {
                (Ok(_), _) => std::cmp::Ordering::Less,
                (_, Ok(_)) => std::cmp::Ordering::Greater,
                _ => std::cmp::Ordering::Equal,
            })
            .expect("three starts");
        match solved {
            Ok(s) => {
                let got = *panda.forward_kinematics(&s.q).get(tcp);
                let dp = (got.translation.vector - key.position).norm();
                let dz = (got.rotation * Vector3::z()).angle(&key.approach.normalize());
                assert!(
                    dp < 1e-3 && dz < 0.5f64.to_radians(),
                    "{}: {dp} m, {dz} rad",
                    key.name
                );
                let margin = (0..7)
                    .map(|i| {
                        let [lo, hi] = panda.limits()[i];
                        (s.q[i] - lo).min(hi - s.q[i])
                    })
                    .fold(f64::INFINITY, f64::min);
                assert!(margin >= 0.1 - 1e-9, "{}: margin {margin}", key.name);
            }
            Err(e) => report.push(format!("{}: {e}", key.name)),
        }
    }
    // Measured (decision 0019): with the door open at 75° its handle faces the floor, and no
    // start of 51 finds a configuration that holds it from below within the limits. The
    // other five are reached; the layout is still to be changed for the sixth.
    assert_eq!(report.len(), 1, "unreachable:\n{}", report.join("\n"));
    assert!(report[0].starts_with("handle, door open"), "{}", report[0]);
}
