//! The committed skill scripts (`data/dishwasher/skills/`) against issue 24's requirements:
//! every demonstration of the six skills within 1 mm / 0.5° of its TCP targets, 0.05 rad
//! inside the joint limits, within the Panda's speed limits, 2 cm clear of the kitchen by the
//! exact distance (the touched parts aside), goals within 1 cm, the last sample held 20
//! times (not for MOVE SINE); the files written read back to the same numbers; the scripts
//! read back from their JSON unchanged; a broken script says where.

use std::path::PathBuf;

use experiments::dishwasher::{self, REQUIRED};
use kinematics_panda::{Panda, RobotHulls, RobotMeshes};

fn skills_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/dishwasher/skills")
}

#[test]
fn the_six_skills_demonstrations_meet_the_requirements_and_their_files_read_back() {
    let panda = Panda::new();
    let hulls = RobotHulls::new(&RobotMeshes::new(&panda).unwrap()).unwrap();
    let scene = scene::Scene::from_spec(scene::kitchen::kitchen()).unwrap();
    let scripts = dishwasher::read_scripts(&skills_dir()).unwrap();
    let names: Vec<&str> = scripts.iter().map(|(_, s)| s.name.as_str()).collect();
    for want in [
        "PLACE CUP",
        "PLACE PLATE",
        "PLACE PLATE IN RACK",
        "OPEN DOOR",
        "GRASP DOORHANDLE",
        "MOVE SINE",
    ] {
        assert!(names.contains(&want), "{want} missing from {names:?}");
    }
    let skills = dishwasher::demonstrate_all(&panda, &hulls, &scene, &scripts, &|_| {}).unwrap();
    for s in &skills {
        let w = s.worst();
        println!("{}: {w:?}", s.script.name);
        assert!(s.misses().is_empty(), "{}: {:?}", s.script.name, s.misses());
        assert!((5..=7).contains(&s.demos.len()), "{}", s.script.name);
        assert!(w.ik_position <= REQUIRED.ik_position && w.clearance >= REQUIRED.clearance);
        for d in &s.demos {
            let rest = s.script.rest_repeats;
            assert_eq!(rest, if s.script.name == "MOVE SINE" { 0 } else { 20 });
            let last = d.q[d.q.len() - 1];
            assert!(d.q[d.q.len() - 1 - rest..].iter().all(|q| *q == last));
            if rest == 0 {
                assert_ne!(d.q[d.q.len() - 2], last);
            }
        }
        // The demonstrations differ from one another, and the same script gives the same bits.
        assert_ne!(s.demos[0].q[1], s.demos[1].q[1], "{}", s.script.name);
    }
    let again = dishwasher::demonstrate_all(&panda, &hulls, &scene, &scripts, &|_| {}).unwrap();
    for (a, b) in skills.iter().zip(&again) {
        assert_eq!(a.demos, b.demos);
    }
    // The files: every demonstration's CSV reads back to its joints and the kitchen's joints,
    // with the TCP at the forward kinematics of the row's joints.
    let out = tempfile::tempdir().unwrap();
    dishwasher::write(out.path(), &panda, &scene, &skills).unwrap();
    let tcp = panda.link("panda_hand_tcp").unwrap();
    for s in &skills {
        for (k, d) in s.demos.iter().enumerate() {
            let path = out.path().join(format!("{}-{k}.csv", s.file));
            let text = std::fs::read_to_string(&path).unwrap();
            let table = formats::demo_csv::parse(&text, "demo").unwrap();
            assert_eq!(table.times, d.times);
            for (row, q) in table.joints.iter().zip(&d.q) {
                assert_eq!(row.as_slice(), q.as_slice());
            }
            let p = panda
                .forward_kinematics(&d.q[3])
                .get(tcp)
                .translation
                .vector;
            assert_eq!(&table.tcp[3][..3], p.as_slice());
            for (name, column) in &table.scene {
                assert_eq!(column[5], d.states[5][name]);
            }
        }
    }
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.path().join("report.json")).unwrap())
            .unwrap();
    assert_eq!(report["skills"].as_array().unwrap().len(), 6);
    let svg = std::fs::read_to_string(out.path().join("fig16.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("PLACE PLATE IN RACK"));
}

#[test]
fn scripts_read_back_from_their_json_and_a_broken_one_says_where() {
    for (file, script) in dishwasher::read_scripts(&skills_dir()).unwrap() {
        let text = formats::skill_script::skill_script_json(&script);
        let back = formats::skill_script::parse_skill_script(&text).unwrap();
        assert_eq!(back, script, "{file}");
    }
    let text = std::fs::read_to_string(skills_dir().join("place-cup.json")).unwrap();
    let unknown = text.replacen("\"rate\"", "\"rates\"", 1);
    assert!(matches!(
        formats::skill_script::parse_skill_script(&unknown),
        Err(scene::SceneError::Syntax(_))
    ));
    let later = text.replacen("\"version\": 1", "\"version\": 2", 1);
    assert!(matches!(
        formats::skill_script::parse_skill_script(&later),
        Err(scene::SceneError::Value { at, .. }) if at == "version"
    ));
    // An empty directory is refused with its name.
    let empty = tempfile::tempdir().unwrap();
    let e = dishwasher::read_scripts(empty.path()).unwrap_err();
    assert!(format!("{e}").contains("no skill scripts"));
}
