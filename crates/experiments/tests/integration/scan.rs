//! `cargo xtask scene`'s computation and files: a short noiseless scan of the open kitchen,
//! its cloud on the scene's surfaces and clear of the robot, and its MCAP through the raw
//! `mcap` reader (no sdt code): the topics, the Foxglove schemas, the clouds' bytes.

use std::collections::BTreeMap;
use std::sync::OnceLock;

use base64::Engine;
use experiments::scan::{ScanOptions, Scanned, cloud_csv, scan, write_scan};
use kinematics_panda::{Panda, RdfConfig, RobotMeshes, RobotSdf};
use scene::{CloudMap, Scene, VOXEL, kitchen};

fn scanned() -> &'static (Scene, Scanned) {
    static SCAN: OnceLock<(Scene, Scanned)> = OnceLock::new();
    SCAN.get_or_init(|| {
        let panda = Panda::new();
        let config = RdfConfig {
            n: 8,
            near_samples: 3_000,
            uniform_samples: 1_000,
            ..RdfConfig::default()
        };
        let (rdf, _): (RobotSdf, _) =
            RobotSdf::fit(&RobotMeshes::new(&panda).unwrap(), &config, |_, _| {}).unwrap();
        let scene = Scene::from_spec(kitchen::kitchen()).unwrap();
        let options = ScanOptions {
            poses: 3,
            noise: false,
            decimation: 4,
            ..ScanOptions::default()
        };
        let s = scan(&scene, &rdf, &options, |_, _| {}).unwrap();
        (scene, s)
    })
}

#[test]
fn a_noiseless_scan_lies_on_the_scene_and_clear_of_the_robot() {
    let (_, s) = scanned();
    let r = &s.report;
    assert_eq!(r.views, 3);
    assert_eq!(r.resolution, [212, 120]);
    assert!(r.cloud_points > 500, "{} points", r.cloud_points);
    assert_eq!(r.cloud_points, s.cloud.len());
    assert!(r.surface_error_max < 1e-9, "{}", r.surface_error_max);
    // The robot is in the images, and nothing of it, nor anything within the margin of it by
    // the exact distance, reaches the map.
    assert!(r.robot_points > 0);
    assert_eq!(r.robot_kept[1], 0);
    assert!(
        r.frames
            .iter()
            .all(|f| f.within_margin == 0 && f.gamma_true > 0.0)
    );
    assert!(r.robot_kept[0] >= r.robot_kept[1]);
    // One point per voxel, and the map grows frame by frame.
    let map = CloudMap::new(VOXEL).unwrap();
    let mut cells: Vec<[i64; 3]> = s.cloud.iter().map(|p| map.cell(p)).collect();
    cells.sort_unstable();
    cells.dedup();
    assert_eq!(cells.len(), s.cloud.len());
    assert!(
        r.frames
            .windows(2)
            .all(|w| w[0].map_points <= w[1].map_points)
    );
    assert_eq!(r.frames.last().unwrap().map_points, s.cloud.len());
}

#[test]
fn the_scan_log_is_a_foxglove_3d_scene_to_a_raw_reader() {
    let (_, s) = scanned();
    let bytes = formats::scan_log::encode_scan(&s.log).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let frames = s.report.views;
    assert_eq!(
        summary.stats.as_ref().unwrap().message_count as usize,
        1 + 3 * frames
    );
    let mut per_topic: BTreeMap<String, (String, usize)> = BTreeMap::new();
    let mut last_merged = Vec::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        assert_eq!(m.channel.message_encoding, "json");
        let schema = m.channel.schema.as_ref().unwrap();
        let entry = per_topic
            .entry(m.channel.topic.clone())
            .or_insert((schema.name.clone(), 0));
        entry.1 += 1;
        let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        match m.channel.topic.as_str() {
            "/scene" => {
                let ids: Vec<&str> = v["entities"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|e| e["id"].as_str().unwrap())
                    .collect();
                assert!(ids.contains(&"scene/door") && ids.contains(&"robot/panda_link3"));
                let link3 = v["entities"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .find(|e| e["id"] == "robot/panda_link3")
                    .unwrap();
                assert_eq!(link3["frame_id"], "panda_link3");
                assert_eq!(link3["frame_locked"], true);
                let points = link3["triangles"][0]["points"].as_array().unwrap();
                assert!(points.len() > 30 && points.len() % 3 == 0);
                let door = v["entities"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .find(|e| e["id"] == "scene/door")
                    .unwrap();
                // The panel is a cube, the handle a capsule: a cylinder and two spheres.
                assert!(!door["cubes"].as_array().unwrap().is_empty());
                assert_eq!(door["cylinders"].as_array().unwrap().len(), 1);
                assert_eq!(door["spheres"].as_array().unwrap().len(), 2);
            }
            "/tf" => {
                let children: Vec<&str> = v["transforms"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|t| t["child_frame_id"].as_str().unwrap())
                    .collect();
                assert!(children.contains(&"camera") && children.contains(&"panda_hand"));
            }
            "/camera/points" | "/cloud/merged" => {
                assert_eq!(v["point_stride"], 12);
                assert_eq!(v["fields"][2]["name"], "z");
                assert_eq!(v["fields"][2]["type"], 7);
                let data = base64::engine::general_purpose::STANDARD
                    .decode(v["data"].as_str().unwrap())
                    .unwrap();
                let points: Vec<[f32; 3]> = data
                    .chunks_exact(12)
                    .map(|c| {
                        let f = |k: usize| f32::from_le_bytes(c[k..k + 4].try_into().unwrap());
                        [f(0), f(4), f(8)]
                    })
                    .collect();
                if m.channel.topic == "/cloud/merged" {
                    last_merged = points;
                }
            }
            other => panic!("unexpected topic {other}"),
        }
    }
    let schemas: BTreeMap<&str, (&str, usize)> = per_topic
        .iter()
        .map(|(t, (s, n))| (t.as_str(), (s.as_str(), *n)))
        .collect();
    assert_eq!(schemas["/scene"], ("foxglove.SceneUpdate", 1));
    assert_eq!(schemas["/tf"], ("foxglove.FrameTransforms", frames));
    assert_eq!(schemas["/camera/points"], ("foxglove.PointCloud", frames));
    assert_eq!(schemas["/cloud/merged"], ("foxglove.PointCloud", frames));
    // The last merged cloud is the written cloud, to float32.
    assert_eq!(last_merged.len(), s.cloud.len());
    for (a, b) in last_merged.iter().zip(&s.cloud) {
        assert!((f64::from(a[0]) - b.x).abs() < 1e-6 && (f64::from(a[2]) - b.z).abs() < 1e-6);
    }
}

#[test]
fn the_scan_writes_its_five_files() {
    let (scene, s) = scanned();
    let dir = tempfile::tempdir().unwrap();
    write_scan(dir.path(), scene, s).unwrap();
    for name in [
        "scene.json",
        "cloud.csv",
        "scan.mcap",
        "scene.svg",
        "report.json",
    ] {
        assert!(dir.path().join(name).is_file(), "{name}");
    }
    // The scene file reads back as the scene it was written from.
    let text = std::fs::read_to_string(dir.path().join("scene.json")).unwrap();
    assert_eq!(
        formats::scene::parse_scene(&text).unwrap().spec(),
        scene.spec()
    );
    let csv = std::fs::read_to_string(dir.path().join("cloud.csv")).unwrap();
    assert_eq!(csv, cloud_csv(&s.cloud));
    assert_eq!(csv.lines().count(), s.cloud.len() + 1);
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("report.json")).unwrap()).unwrap();
    assert_eq!(report["cloud_points"], s.cloud.len());
}
