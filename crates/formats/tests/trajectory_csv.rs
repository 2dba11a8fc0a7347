//! Trajectory CSVs: parsing, errors that name line and column, and exact round trips.

use fields::{Samples, Trajectory};
use formats::trajectory_csv::{TrajectoryFile, parse, render};
use proptest::prelude::*;

#[test]
fn parses_all_columns_in_any_order() {
    let text = "x1,t,x0,gamma,fm0,fm1,fc1,fc0\n2,0,1,0.5,1,0,0,1\n3, 0.5 ,1.5,0.4,0,1,1,0\n";
    let f = parse(text, "m.csv").unwrap();
    assert_eq!(f.trajectory.times(), &[0.0, 0.5]);
    assert_eq!(f.trajectory.states().get(1), &[1.5, 3.0]);
    assert_eq!(f.base_velocities.unwrap().get(1), &[0.0, 1.0]);
    assert_eq!(f.modulated_velocities.unwrap().get(0), &[1.0, 0.0]);
    assert_eq!(f.gamma.unwrap(), vec![0.5, 0.4]);
    let plain = parse("t,x0\n0,1\n1,2\n", "b.csv").unwrap();
    assert!(plain.base_velocities.is_none() && plain.gamma.is_none());
}

fn error(text: &str) -> (u64, String, String) {
    let e = parse(text, "bad.csv").unwrap_err();
    assert!(e.to_string().starts_with("bad.csv: line "), "{e}");
    (e.line, e.column, e.message)
}

#[test]
fn errors_name_the_line_and_column() {
    assert_eq!(error("t,x0,x1\n0,1,2\n1,abc,3\n").0, 3);
    assert_eq!(error("t,x0,x1\n0,1,2\n1,abc,3\n").1, "x0");
    assert_eq!(error("t,x0,x1\n0,1,2\n1,2,nan\n").1, "x1");
    assert_eq!(error("t,x0,x1\n0,1,2\n1,2,inf\n").1, "x1");
    let (line, column, _) = error("t,x0\n0,1\n0.5,1\n0.5,2\n");
    assert_eq!((line, column.as_str()), (4, "t"));
    assert_eq!(error("t,x0,x1\n0,1,2\n1,2\n").0, 3);
    assert_eq!(error("t,x0,y\n0,1,2\n").1, "y");
    assert_eq!(error("t,x0,x0\n0,1,2\n").1, "x0");
    assert!(error("t,x0,x2\n0,1,2\n").2.contains("missing"));
    assert_eq!(error("x0,x1\n0,1\n").1, "t");
    assert_eq!(error("t\n0\n").1, "x0");
    assert_eq!(error("t,x0,x1,fc0\n0,1,2,3\n").1, "fc0");
    assert!(error("t,x0,fc0\n0,1,2\n").2.contains("together"));
    assert_eq!(error("t,x0\n").0, 2);
    assert_eq!(error("t,x01\n0,1\n").1, "x01");
}

fn file() -> impl Strategy<Value = TrajectoryFile> {
    (1usize..4, 1usize..20, any::<bool>(), any::<bool>()).prop_flat_map(|(dim, n, vel, gamma)| {
        let cols = dim * if vel { 3 } else { 1 } + usize::from(gamma);
        (
            prop::collection::vec(1e-3..10.0f64, n),
            prop::collection::vec(-1e6..1e6f64, n * cols),
        )
            .prop_map(move |(steps, values)| {
                let times: Vec<f64> = steps
                    .iter()
                    .scan(-3.0, |t, s| {
                        *t += s;
                        Some(*t)
                    })
                    .collect();
                let take = |k: usize| -> Vec<f64> {
                    values
                        .chunks(cols)
                        .flat_map(|row| row[k * dim..(k + 1) * dim].to_vec())
                        .collect()
                };
                let trajectory =
                    Trajectory::new(times, Samples::from_flat(dim, take(0)).unwrap()).unwrap();
                TrajectoryFile {
                    trajectory,
                    base_velocities: vel.then(|| Samples::from_flat(dim, take(1)).unwrap()),
                    modulated_velocities: vel.then(|| Samples::from_flat(dim, take(2)).unwrap()),
                    gamma: gamma.then(|| values.chunks(cols).map(|row| row[cols - 1]).collect()),
                }
            })
    })
}

proptest! {
    #[test]
    fn render_then_parse_is_exact(f in file()) {
        prop_assert_eq!(parse(&render(&f), "roundtrip").unwrap(), f);
    }
}
