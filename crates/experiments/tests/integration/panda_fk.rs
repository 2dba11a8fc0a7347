//! Forward kinematics of the vendored Panda URDF against an independent implementation:
//! Pinocchio 3.9 on the same file (`fixtures/pinocchio_fk.py` wrote `fixtures/pinocchio_fk.json`:
//! every link's base-frame pose for 25 seeded configurations within the limits).

use kinematics_panda::Panda;

#[test]
fn link_poses_equal_pinocchio_to_1e_9() {
    let text = include_str!("fixtures/pinocchio_fk.json");
    let fixture: serde_json::Value = serde_json::from_str(text).unwrap();
    let mut p = Panda::new();
    p.set_finger_opening(fixture["finger_opening"].as_f64().unwrap())
        .unwrap();
    let configs = fixture["configs"].as_array().unwrap();
    assert!(configs.len() >= 20);
    let mut worst: f64 = 0.0;
    for (c, expected) in configs
        .iter()
        .zip(fixture["link_poses"].as_array().unwrap())
    {
        let q: Vec<f64> = c
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        let poses = p.forward_kinematics(&p.config(&q).unwrap());
        let expected = expected.as_object().unwrap();
        assert_eq!(expected.len(), 13);
        for (name, m) in expected {
            let m: Vec<f64> = m
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect();
            let h = poses.get(p.link(name).unwrap()).to_homogeneous();
            for r in 0..4 {
                for col in 0..4 {
                    worst = worst.max((h[(r, col)] - m[4 * r + col]).abs());
                }
            }
        }
    }
    eprintln!("largest difference from Pinocchio: {worst:e}");
    assert!(worst < 1e-9, "largest difference {worst}");
}

#[test]
fn loading_a_robot_field_names_what_is_missing() {
    let panda = Panda::new();
    let meshes = kinematics_panda::RobotMeshes::new(&panda).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let err = experiments::panda::load(tmp.path(), &panda, &meshes).unwrap_err();
    assert!(format!("{err:#}").contains("panda_link0"), "{err:#}");
    // A 2-D model where a link's 3-D field should be.
    let field =
        sdf_bp::BernsteinSdf::<2>::new(2, [0.0, 0.0].into(), [1.0, 1.0].into(), vec![0.0; 4])
            .unwrap();
    experiments::sdf_file::save_bernstein(
        &tmp.path().join("panda_link0"),
        &field,
        None,
        Default::default(),
    )
    .unwrap();
    let err = experiments::panda::load(tmp.path(), &panda, &meshes).unwrap_err();
    assert!(
        format!("{err:#}").contains("not a 3-D Bernstein field"),
        "{err:#}"
    );
}
