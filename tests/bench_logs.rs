//! Every metric of a benchmark result can be recomputed from its MCAP log by a reader that
//! knows only the documented format (docs/mcap.md): the raw `mcap` reader, JSON values and the
//! metric definitions of the `metrics` crate — none of the writer's types.

use std::path::Path;

use experiments::bench::{self, Shard};
use fields::{Samples, Trajectory};
use metrics::CurvatureConfig;
use scenario::avoid::{CanonicalSdf, SdfKind, SolverKind};
use scenario::bench::{Job, TABLE_II};
use scenario::obstacles::{ALL_OBSTACLES, ObstacleKind};

#[path = "../crates/experiments/tests/integration/common/synthetic.rs"]
mod synthetic;

/// One logged topic: times, states, skill velocities, executed velocities, true distances.
#[derive(Default)]
struct Topic {
    t: Vec<f64>,
    q: Vec<f64>,
    fc: Vec<f64>,
    fm: Vec<f64>,
    gamma_true: Vec<f64>,
}

fn read(path: &Path) -> (Topic, Topic) {
    let bytes = std::fs::read(path).unwrap();
    let (mut base, mut modulated) = (Topic::default(), Topic::default());
    let mut messages: Vec<_> = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .collect();
    messages.sort_by_key(|m| (m.channel.topic.clone(), m.sequence));
    for m in messages {
        let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        let topic = match m.channel.topic.as_str() {
            "/rollout/base" => &mut base,
            "/rollout/modulated" => &mut modulated,
            // Foxglove's scene and transforms (docs/mcap.md): the same states, for a player.
            "/scene" | "/tf" => continue,
            other => panic!("unexpected topic {other}"),
        };
        assert_eq!(v["rollout"], 0);
        let nums = |key: &str| -> Vec<f64> {
            v[key]
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect()
        };
        topic.t.push(v["t"].as_f64().unwrap());
        topic.q.extend(nums("q"));
        topic.fc.extend(nums("fc"));
        topic.fm.extend(nums("fm"));
        topic.gamma_true.push(v["gamma_true"].as_f64().unwrap());
    }
    (base, modulated)
}

fn trajectory(t: &Topic) -> Trajectory {
    Trajectory::new(t.t.clone(), Samples::from_flat(2, t.q.clone()).unwrap()).unwrap()
}

#[test]
fn every_metric_of_the_results_comes_back_from_the_logs() {
    let (shape, skill) = (synthetic::shape(), synthetic::skill());
    let placements =
        scenario::bench::placements(&shape, &skill, ObstacleKind::Circle, 2, 5).unwrap();
    let fields = ALL_OBSTACLES
        .iter()
        .map(|&k| ((k, SdfKind::Gp), CanonicalSdf::Exact(k.shape())))
        .collect();
    let jobs: Vec<Job> = placements
        .iter()
        .flat_map(|p| {
            TABLE_II.iter().map(|v| Job {
                shape: "Line".into(),
                placement: *p,
                variant: *v,
                sdf: SdfKind::Gp,
                solver: SolverKind::Convex,
                s_grad: None,
            })
        })
        .collect();
    let dir = tempfile::tempdir().unwrap();
    bench::run_jobs(
        &shape,
        &skill,
        &fields,
        &jobs,
        Shard::ALL,
        dir.path(),
        &|| {},
    )
    .unwrap();
    // results.json as a third party sees it: JSON.
    let results = bench::collect_results(dir.path()).unwrap();
    let json: serde_json::Value = serde_json::to_value(&results).unwrap();
    let mut checked = 0;
    for r in json.as_array().unwrap() {
        let log = dir
            .path()
            .join("logs")
            .join(format!("{}.mcap", r["id"].as_str().unwrap()));
        if !log.exists() {
            continue;
        }
        let m = &r["metrics"];
        let (base, modulated) = read(&log);
        let (b, mo) = (trajectory(&base), trajectory(&modulated));
        let f = |k: &str| m[k].as_f64().unwrap();
        assert_eq!(metrics::dtwd(b.states(), mo.states()).unwrap(), f("dtwd"));
        assert_eq!(metrics::dtw(b.states(), mo.states()).unwrap(), f("dtw"));
        assert_eq!(
            metrics::rfc(&b, &mo, &CurvatureConfig::default()).unwrap(),
            f("rfc")
        );
        assert_eq!(metrics::mj(&b, &mo).unwrap(), f("mj"));
        let fc = Samples::from_flat(2, modulated.fc.clone()).unwrap();
        let fm = Samples::from_flat(2, modulated.fm.clone()).unwrap();
        assert_eq!(metrics::vm(&fc, &fm).unwrap(), f("vm"));
        assert_eq!(metrics::d_min(&modulated.gamma_true).unwrap(), f("dmin"));
        assert_eq!(metrics::d_min(&base.gamma_true).unwrap(), f("dmin_base"));
        assert_eq!(m["steps"].as_u64().unwrap() as usize, modulated.t.len());
        assert_eq!(m["collision_free"].as_bool().unwrap(), f("dmin") > 0.0);
        checked += 1;
    }
    // Placement 0 of every method is logged, and every failure.
    assert!(checked >= TABLE_II.len(), "{checked}");
}
