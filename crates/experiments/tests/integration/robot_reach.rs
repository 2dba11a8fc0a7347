//! The reach of EMPTYING A DISHWASHER (decision 0023, "The reach's way point"): the straight
//! joint-space line from PLACE PLATE's goal into the cup's grasp passes closer to the
//! dishwasher than any demonstration may, and the way point on PLACE CUP's own way out keeps
//! both of its lines clear.

use experiments::robot_study::{
    LINE_CLEARANCE, LINE_SAMPLES, Stage, VIA_CLEARANCE, line_clearance, reach_script, reach_via,
};
use scene::PartRef;

use crate::robot_study::{fixture, robot};

fn part(body: &str, part: &str) -> PartRef {
    PartRef {
        body: body.into(),
        part: part.into(),
    }
}

#[test]
fn the_reach_goes_through_a_way_point_that_keeps_both_lines_clear() {
    let f = fixture();
    let r = robot(f);
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(experiments::dishwasher::SKILLS_DIR);
    let cups = experiments::dishwasher::demonstrate_named(
        &dir,
        "place-cup",
        &f.panda,
        &f.hulls,
        &f.kitchen,
    )
    .unwrap();
    let way_out = &cups[0].demos[0].q;
    // The reach's kitchen as the chain stages it: the plate gone at the hand-off, nothing
    // held, the cup in its rack, where the fingers close around it.
    let mut next = cups[0].script.clone();
    next.removed.push(part("plates", "plate-0"));
    let cup = part("cups", "cup-0");
    assert!(
        next.removed.contains(&cup),
        "PLACE CUP's kitchen leaves its held cup out"
    );
    let script = reach_script(&next, &cup);
    assert!(script.held.is_none());
    assert!(!script.removed.contains(&cup) && script.touches.contains(&cup));
    let stage = Stage::new(&r, &f.kitchen, &script, &[]).unwrap();
    // PLACE PLATE's goal: the fixture's (its first demonstration's end).
    let from = f.goal;
    let grasp = way_out[0];
    // The one straight line: closer than even the demonstrations' 2 cm.
    let straight = line_clearance(&f.panda, &stage, &from, &grasp, LINE_SAMPLES);
    assert!(straight < 0.02, "{straight}");
    let (k, via) = reach_via(&f.panda, &stage, &from, way_out).unwrap();
    assert_eq!(via, way_out[k]);
    assert!(stage.clearance(&f.panda, &via) >= VIA_CLEARANCE);
    // Both lines, taken four times as finely as the search did, within a millimetre of it.
    for (a, b) in [(from, via), (via, grasp)] {
        let fine = line_clearance(&f.panda, &stage, &a, &b, 4 * LINE_SAMPLES);
        assert!(fine >= LINE_CLEARANCE - 1e-3, "{fine}");
    }
    // It is the first configuration that qualifies: the ones before it are too near.
    for q in &way_out[..k] {
        let near = stage.clearance(&f.panda, q) < VIA_CLEARANCE
            || line_clearance(&f.panda, &stage, &from, q, LINE_SAMPLES) < LINE_CLEARANCE
            || line_clearance(&f.panda, &stage, q, &grasp, LINE_SAMPLES) < LINE_CLEARANCE;
        assert!(near);
    }
    // No way out, and one that never leaves the rack, are errors.
    assert!(reach_via(&f.panda, &stage, &from, &[]).is_err());
    assert!(reach_via(&f.panda, &stage, &from, &[grasp; 3]).is_err());
}
