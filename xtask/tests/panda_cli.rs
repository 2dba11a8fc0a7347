//! `cargo xtask fit-panda` and `panda-query` end to end with a tiny RDF (n = 4): the report and
//! the model files are written, the query answers with poses equal to the kinematics, exact
//! distances equal to the meshes, and bad inputs fail naming the entry.

use std::process::Command;

use kinematics_panda::{Panda, RobotMeshes};
use nalgebra::Point3;

fn xtask(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn fit_panda_writes_a_report_contours_and_one_model_per_link() {
    let tmp = tempfile::tempdir().unwrap();
    let (cache, out) = (tmp.path().join("cache"), tmp.path().join("out"));
    let args = [
        "fit-panda",
        "--n",
        "4",
        "--near-samples",
        "400",
        "--uniform-samples",
        "200",
        "--cache",
        cache.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    let o = xtask(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["n"], 4);
    assert_eq!(report["cached"], false);
    let links = report["links"].as_array().unwrap();
    assert_eq!(links.len(), 11);
    for l in links {
        let name = l["link"].as_str().unwrap();
        assert!(
            out.join("model")
                .join(name)
                .join("model.safetensors")
                .exists()
        );
        assert_eq!(l["unknowns"], 64);
        assert!(l["near"]["mae"].as_f64().unwrap() < 0.02, "{name}");
    }
    assert!(
        std::fs::read_to_string(out.join("contours.svg"))
            .unwrap()
            .starts_with("<svg")
    );
    let again = xtask(&args);
    assert!(again.status.success());
    assert!(String::from_utf8_lossy(&again.stdout).contains("cached"));
}

#[test]
fn panda_query_answers_with_the_kinematics_and_the_meshes() {
    let tmp = tempfile::tempdir().unwrap();
    let cache = tmp.path().join("cache");
    let input = tmp.path().join("in.json");
    let output = tmp.path().join("out.json");
    std::fs::write(
        &input,
        r#"{"configs": [[0, -0.785, 0, -2.356, 0, 1.571, 0.785], [0.3, 0.1, -0.2, -1.5, 0.4, 1.2, 0.1]],
            "points": [[0.4, 0.0, 0.3], [0.1, 0.2, 0.6], [0.0, 0.0, 1.5]]}"#,
    )
    .unwrap();
    let run_as = |input: &std::path::Path, out_flag: &str| {
        xtask(&[
            "panda-query",
            "--n",
            "4",
            "--cache",
            cache.to_str().unwrap(),
            "--input",
            input.to_str().unwrap(),
            out_flag,
            output.to_str().unwrap(),
        ])
    };
    let run = |input: &std::path::Path| run_as(input, "--out");
    let o = run(&input);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // The old name of --out is kept as an alias, and writes the same answer.
    let first = std::fs::read_to_string(&output).unwrap();
    let alias = run_as(&input, "--output");
    assert!(alias.status.success());
    assert_eq!(std::fs::read_to_string(&output).unwrap(), first);
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&output).unwrap()).unwrap();
    let panda = Panda::new();
    let meshes = RobotMeshes::new(&panda).unwrap();
    let configs = v["configs"].as_array().unwrap();
    assert_eq!(configs.len(), 2);
    let qs = [
        [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785],
        [0.3, 0.1, -0.2, -1.5, 0.4, 1.2, 0.1],
    ];
    let xs = [[0.4, 0.0, 0.3], [0.1, 0.2, 0.6], [0.0, 0.0, 1.5]];
    for (c, q) in configs.iter().zip(qs) {
        let poses = panda.forward_kinematics(&panda.config(&q).unwrap());
        let lp = c["link_poses"].as_object().unwrap();
        assert_eq!(lp.len(), 13);
        let tcp = panda.link("panda_hand_tcp").unwrap();
        let h = poses.get(tcp).to_homogeneous();
        let m = lp["panda_hand_tcp"].as_array().unwrap();
        for r in 0..4 {
            for col in 0..4 {
                assert_eq!(m[4 * r + col].as_f64().unwrap(), h[(r, col)]);
            }
        }
        for (p, x) in c["points"].as_array().unwrap().iter().zip(xs) {
            let exact = meshes.distance(&poses, &Point3::new(x[0], x[1], x[2])).0;
            assert_eq!(p["exact"].as_f64().unwrap(), exact);
            assert_eq!(p["grad_q"].as_array().unwrap().len(), 7);
            assert_eq!(p["grad_x"].as_array().unwrap().len(), 3);
            assert!(panda.link(p["link"].as_str().unwrap()).is_ok());
            // n = 4 is crude, but the sign and the rough size hold away from the surface.
            let rdf = p["rdf"].as_f64().unwrap();
            if exact.abs() > 0.1 {
                assert!((rdf - exact).abs() < 0.5 * exact.abs(), "{rdf} vs {exact}");
            }
        }
    }
    for (bad, needle) in [
        ("{not json", "not valid JSON"),
        (
            r#"{"configs": [[0, 0, 0, -1, 0, 1, 0], [1, 2]], "points": []}"#,
            "configs[1]",
        ),
        (
            r#"{"configs": [[0, 0, 0, 0, 0, 1, 0]], "points": []}"#,
            "panda_joint4",
        ),
        (
            r#"{"configs": [], "points": [[0, 0, "a"]]}"#,
            "points[0][2]",
        ),
        (r#"{"points": []}"#, "configs"),
        (
            r#"{"configs": [], "points": [[0, 0, 0.5], [1e155, 0, 0]]}"#,
            "points[1] = [1.000e155, 0, 0] is 1.000e155 m from the base: the robot field answers within 100 m",
        ),
    ] {
        let f = tmp.path().join("bad.json");
        std::fs::write(&f, bad).unwrap();
        let o = run(&f);
        assert!(!o.status.success(), "{bad}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(needle), "{bad}: {err}");
    }
}

#[test]
fn panda_query_refuses_an_unknown_field_before_making_anything() {
    let tmp = tempfile::tempdir().unwrap();
    let input = tmp.path().join("in.json");
    std::fs::write(
        &input,
        r#"{"configs": [[0, -0.785, 0, -2.356, 0, 1.571, 0.785]], "points": [[0.5, 0, 0.4]]}"#,
    )
    .unwrap();
    let cache = tmp.path().join("cache");
    let o = xtask(&[
        "panda-query",
        "--field",
        "sdf",
        "--input",
        input.to_str().unwrap(),
        "--out",
        tmp.path().join("out.json").to_str().unwrap(),
        "--cache",
        cache.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("--field sdf: expected rdf, cdf or cdf-net"),
        "{err}"
    );
    assert!(!cache.exists(), "nothing is made for an unknown field");
}
