//! The default kitchen, in the Panda's base frame (z up, metres): a full-size dishwasher with a
//! door on a bottom hinge and two racks that slide out, plates in the lower rack, cups on a
//! counter, the floor and the robot's pedestal. The dimensions are the constants below; the
//! layout is decision 0019's.

use std::f64::consts::FRAC_PI_2;

use crate::format::{
    BodySpec, FORMAT_VERSION, JointSpec, PartSpec, PoseSpec, SceneSpec, ShapeSpec,
};

/// The floor's height (the robot's base stands on a low pedestal, this far above it).
pub const FLOOR_Z: f64 = -0.10;
/// The dishwasher's front face (the door's plane when closed) along x.
pub const FRONT_X: f64 = 0.45;
/// The dishwasher's centre along y (beside the robot, so the open door clears the pedestal).
pub const DISHWASHER_Y: f64 = -0.45;
/// Width (y), depth (x) and height (z) of the dishwasher.
pub const DISHWASHER: [f64; 3] = [0.60, 0.55, 0.82];
/// Wall thickness of the tub.
pub const WALL: f64 = 0.02;
/// The door: height, thickness; it turns about its bottom edge up to [`DOOR_MAX`].
pub const DOOR: [f64; 2] = [0.70, 0.03];
/// The height of the door's hinge above the floor (the kick plate below the door).
pub const HINGE_HEIGHT: f64 = 0.10;
/// The door's largest opening angle (75°).
pub const DOOR_MAX: f64 = 75.0 * std::f64::consts::PI / 180.0;
/// The door's angle at which OPEN DOOR lets go of the handle (25°): holding the handle, the
/// door opens clear of the kitchen only to about there (decision 0019).
pub const DOOR_LET_GO: f64 = 25.0 * std::f64::consts::PI / 180.0;
/// Where OPEN DOOR pushes the door on from [`DOOR_LET_GO`] to [`DOOR_MAX`]: a point of the
/// door's inner face, `[along the door from the hinge, across it]` (m, door frame), with the
/// TCP this far off the face.
pub const DOOR_PUSH: [f64; 3] = [0.55, 0.10, 0.015];
/// How far each rack slides out.
pub const RACK_TRAVEL: f64 = 0.35;
/// Heights of the lower and upper rack's floors above the dishwasher's floor.
pub const RACK_HEIGHTS: [f64; 2] = [0.12, 0.45];
/// Radius of the racks' wires and tines (3 mm thick), and their pitch.
pub const WIRE: [f64; 2] = [0.0015, 0.04];
/// Height of the tines.
pub const TINE_HEIGHT: f64 = 0.08;
/// A plate: radius and half thickness (the robot crate's plate cylinder).
pub const PLATE: [f64; 2] = [0.11, 0.005];
/// A cup: radius and half height.
pub const CUP: [f64; 2] = [0.04, 0.05];
/// The counter top: its near edge along x, its y span and its height above the floor.
pub const COUNTER: [f64; 4] = [0.30, 0.25, 1.00, 0.50];

fn part(name: impl Into<String>, shape: ShapeSpec, pose: PoseSpec) -> PartSpec {
    PartSpec {
        name: name.into(),
        shape,
        pose,
    }
}

fn cuboid(hx: f64, hy: f64, hz: f64) -> ShapeSpec {
    ShapeSpec::Box {
        half_extents: [hx, hy, hz],
    }
}

/// A wire along y (a capsule turned from z to y) or a tine along z.
fn wire_along_y(half_length: f64) -> (ShapeSpec, [f64; 3]) {
    (
        ShapeSpec::Capsule {
            radius: WIRE[0],
            half_length,
        },
        [FRAC_PI_2, 0.0, 0.0],
    )
}

/// A rack in its own frame (origin at the centre of its floor): a rim of slats, wires across
/// at the pitch, and rows of tines standing on them.
fn rack_parts() -> Vec<PartSpec> {
    let (depth, width) = (
        DISHWASHER[1] - 2.0 * WALL - 0.02,
        DISHWASHER[0] - 2.0 * WALL - 0.02,
    );
    let mut parts = vec![
        part(
            "rim-front",
            cuboid(WIRE[0], width / 2.0, 0.02),
            PoseSpec::at(-depth / 2.0, 0.0, 0.02),
        ),
        part(
            "rim-back",
            cuboid(WIRE[0], width / 2.0, 0.02),
            PoseSpec::at(depth / 2.0, 0.0, 0.02),
        ),
        part(
            "rim-left",
            cuboid(depth / 2.0, WIRE[0], 0.02),
            PoseSpec::at(0.0, width / 2.0, 0.02),
        ),
        part(
            "rim-right",
            cuboid(depth / 2.0, WIRE[0], 0.02),
            PoseSpec::at(0.0, -width / 2.0, 0.02),
        ),
    ];
    let rows = (depth / WIRE[1]).floor() as usize;
    for i in 0..=rows {
        let x = -depth / 2.0 + i as f64 * depth / rows as f64;
        let (shape, rpy) = wire_along_y(width / 2.0);
        parts.push(part(
            format!("wire-{i}"),
            shape,
            PoseSpec {
                xyz: [x, 0.0, 0.0],
                rpy,
            },
        ));
    }
    // Tines on every other wire, at the pitch across.
    let across = (width / WIRE[1]).floor() as usize;
    for i in (1..rows).step_by(2) {
        let x = -depth / 2.0 + i as f64 * depth / rows as f64;
        for j in 1..across {
            let y = -width / 2.0 + j as f64 * width / across as f64;
            parts.push(part(
                format!("tine-{i}-{j}"),
                ShapeSpec::Capsule {
                    radius: WIRE[0],
                    half_length: TINE_HEIGHT / 2.0,
                },
                PoseSpec::at(x, y, TINE_HEIGHT / 2.0),
            ));
        }
    }
    parts
}

/// The default kitchen.
pub fn kitchen() -> SceneSpec {
    let [w, d, h] = DISHWASHER;
    let (x0, y0, z0) = (FRONT_X, DISHWASHER_Y, FLOOR_Z);
    let tub = BodySpec {
        name: "dishwasher".into(),
        parent: None,
        pose: PoseSpec::at(x0 + d / 2.0, y0, z0 + h / 2.0),
        joint: JointSpec::Fixed,
        parts: vec![
            part(
                "left",
                cuboid(d / 2.0, WALL / 2.0, h / 2.0),
                PoseSpec::at(0.0, w / 2.0 - WALL / 2.0, 0.0),
            ),
            part(
                "right",
                cuboid(d / 2.0, WALL / 2.0, h / 2.0),
                PoseSpec::at(0.0, -w / 2.0 + WALL / 2.0, 0.0),
            ),
            part(
                "back",
                cuboid(WALL / 2.0, w / 2.0, h / 2.0),
                PoseSpec::at(d / 2.0 - WALL / 2.0, 0.0, 0.0),
            ),
            part(
                "top",
                cuboid(d / 2.0, w / 2.0, WALL / 2.0),
                PoseSpec::at(0.0, 0.0, h / 2.0 - WALL / 2.0),
            ),
            part(
                "bottom",
                cuboid(d / 2.0, w / 2.0, 0.025),
                PoseSpec::at(0.0, 0.0, -h / 2.0 + 0.025),
            ),
        ],
    };
    // The door: turning about its bottom front edge towards the robot (−x); at 0 it closes
    // the front. Its handle is a capsule along y near the top of its outer face.
    let door = BodySpec {
        name: "door".into(),
        parent: None,
        pose: PoseSpec::at(x0 - DOOR[1] / 2.0, y0, z0 + HINGE_HEIGHT),
        joint: JointSpec::Hinge {
            axis: [0.0, -1.0, 0.0],
            min: 0.0,
            max: DOOR_MAX,
            default: 0.0,
        },
        parts: vec![
            part(
                "panel",
                cuboid(DOOR[1] / 2.0, w / 2.0, DOOR[0] / 2.0),
                PoseSpec::at(0.0, 0.0, DOOR[0] / 2.0),
            ),
            {
                let (shape, rpy) = (
                    ShapeSpec::Capsule {
                        radius: 0.012,
                        half_length: 0.18,
                    },
                    [FRAC_PI_2, 0.0, 0.0],
                );
                part(
                    "handle",
                    shape,
                    PoseSpec {
                        xyz: [-DOOR[1] / 2.0 - 0.035, 0.0, DOOR[0] - 0.06],
                        rpy,
                    },
                )
            },
        ],
    };
    let rack = |name: &str, height: f64| BodySpec {
        name: name.into(),
        parent: Some("dishwasher".into()),
        // Centred in the tub at its height; sliding out along −x.
        pose: PoseSpec::at(0.0, 0.0, -h / 2.0 + height),
        joint: JointSpec::Slide {
            axis: [-1.0, 0.0, 0.0],
            min: 0.0,
            max: RACK_TRAVEL,
            default: 0.0,
        },
        parts: rack_parts(),
    };
    // Three plates standing across the lower rack between its tines (their faces along x).
    let plates = BodySpec {
        name: "plates".into(),
        parent: Some("lower-rack".into()),
        pose: PoseSpec::default(),
        joint: JointSpec::Fixed,
        parts: (0..3)
            .map(|k| {
                part(
                    format!("plate-{k}"),
                    ShapeSpec::Cylinder {
                        radius: PLATE[0],
                        half_height: PLATE[1],
                    },
                    PoseSpec {
                        xyz: [-0.06 + 0.08 * k as f64, 0.0, PLATE[0] + 0.01],
                        rpy: [0.0, FRAC_PI_2, 0.0],
                    },
                )
            })
            .collect(),
    };
    let [cx, cy0, cy1, ch] = COUNTER;
    let counter_top = z0 + ch;
    let counter = BodySpec {
        name: "counter".into(),
        parent: None,
        pose: PoseSpec::at(cx + 0.3, (cy0 + cy1) / 2.0, counter_top - 0.02),
        joint: JointSpec::Fixed,
        parts: vec![part(
            "top",
            cuboid(0.3, (cy1 - cy0) / 2.0, 0.02),
            PoseSpec::default(),
        )],
    };
    let cups = BodySpec {
        name: "cups".into(),
        parent: None,
        pose: PoseSpec::at(0.0, 0.0, counter_top + CUP[1]),
        joint: JointSpec::Fixed,
        parts: [(0.45, 0.40), (0.55, 0.55)]
            .iter()
            .enumerate()
            .map(|(k, &(x, y))| {
                part(
                    format!("cup-{k}"),
                    ShapeSpec::Cylinder {
                        radius: CUP[0],
                        half_height: CUP[1],
                    },
                    PoseSpec::at(x, y, 0.0),
                )
            })
            .collect(),
    };
    let room = BodySpec {
        name: "room".into(),
        parent: None,
        pose: PoseSpec::default(),
        joint: JointSpec::Fixed,
        parts: vec![
            part(
                "floor",
                cuboid(2.0, 2.0, 0.01),
                PoseSpec::at(0.0, 0.0, z0 - 0.01),
            ),
            // The pedestal stops 1 cm below the base, so the robot never touches it.
            part(
                "pedestal",
                cuboid(0.12, 0.12, (-0.01 - z0) / 2.0),
                PoseSpec::at(0.0, 0.0, (z0 - 0.01) / 2.0),
            ),
        ],
    };
    SceneSpec {
        version: FORMAT_VERSION,
        bodies: vec![
            room,
            tub,
            door,
            rack("lower-rack", RACK_HEIGHTS[0]),
            rack("upper-rack", RACK_HEIGHTS[1]),
            plates,
            counter,
            cups,
        ],
    }
}

/// How much each cup of a stack rises above the one below (cups nest).
pub const CUP_STACK_STEP: f64 = 0.03;

/// A stack of `levels` nested cups standing at `at` (the bottom cup's base centre), as a body
/// named `name` mounted on the world: the placeable obstacle of the robot study.
pub fn stacked_cups(name: &str, at: [f64; 3], levels: usize) -> BodySpec {
    BodySpec {
        name: name.into(),
        parent: None,
        pose: PoseSpec::at(at[0], at[1], at[2]),
        joint: JointSpec::Fixed,
        parts: (0..levels)
            .map(|k| {
                part(
                    format!("cup-{k}"),
                    ShapeSpec::Cylinder {
                        radius: CUP[0],
                        half_height: CUP[1],
                    },
                    PoseSpec::at(0.0, 0.0, CUP[1] + k as f64 * CUP_STACK_STEP),
                )
            })
            .collect(),
    }
}

/// `count` seeded positions, uniform in the rectangle `x ∈ [x0, x1]`, `y ∈ [y0, y1]` at
/// height `z` (e.g. stacks of cups on the counter or in the robot's way); the same seed gives
/// the same positions.
pub fn seeded_positions(
    seed: u64,
    count: usize,
    x: [f64; 2],
    y: [f64; 2],
    z: f64,
) -> Vec<[f64; 3]> {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    (0..count)
        .map(|_| {
            [
                x[0] + (x[1] - x[0]) * rng.random::<f64>(),
                y[0] + (y[1] - y[0]) * rng.random::<f64>(),
                z,
            ]
        })
        .collect()
}

/// A pose the robot study's skills must reach: where the gripper's TCP goes, along which
/// approach axis (the TCP's z) and with its x axis near `x_hint` (the fingers close along the
/// TCP's y), at a state of the kitchen's joints.
#[derive(Debug, Clone, PartialEq)]
pub struct KeyPose {
    /// What the pose is for.
    pub name: &'static str,
    /// The kitchen's joints at that moment.
    pub state: crate::SceneState,
    /// The TCP's position (base frame).
    pub position: nalgebra::Vector3<f64>,
    /// The TCP's z axis.
    pub approach: nalgebra::Vector3<f64>,
    /// Where the TCP's x axis should point (made orthogonal to the approach).
    pub x_hint: nalgebra::Vector3<f64>,
    /// The part the hand touches there (`body`, `part`): what it grasps or pushes, left out
    /// of its clearance.
    pub touches: Option<(&'static str, &'static str)>,
}

/// The six skills' key poses in the default kitchen (decision 0019):
/// - the handle with the door closed, and held as the door turns to [`DOOR_LET_GO`]
///   (approached along the door's inward normal, the fingers closing across the bar);
/// - the door's inner face at [`DOOR_PUSH`] with the door open at [`DOOR_MAX`] (approached
///   into the face): OPEN DOOR lets go at 25° and pushes the door on, because holding the
///   handle the door opens clear of the kitchen only to about 25°;
/// - the top rim of the plate nearest the front of the pulled-out lower rack, and a plate
///   above the counter (from above, the fingers across the plate);
/// - a cup on the counter (from the front and 15° from above, three quarters up its height)
///   and above the pulled-out upper rack (from above, the fingers closing across the rack).
///
/// A rack slides out only through the open door, so the racks' poses have the door at
/// [`DOOR_MAX`].
pub fn key_poses() -> Vec<KeyPose> {
    use nalgebra::Vector3;
    let scene = crate::Scene::from_spec(kitchen()).expect("the default kitchen is valid");
    let at = |state: &crate::SceneState, body: &str, local: Vector3<f64>| {
        let poses = scene.body_poses(state).expect("a state within the limits");
        let k = scene
            .bodies()
            .iter()
            .position(|b| b.name == body)
            .expect("a body of the kitchen");
        (poses[k] * nalgebra::Point3::from(local)).coords
    };
    let door_state = |angle: f64| crate::SceneState::from([("door".to_string(), angle)]);
    // The handle's centre in the door's frame, and the door's inward normal there.
    let handle = Vector3::new(-DOOR[1] / 2.0 - 0.035, 0.0, DOOR[0] - 0.06);
    let inward = |angle: f64| {
        let poses = scene
            .body_poses(&door_state(angle))
            .expect("within the limits");
        let k = scene
            .bodies()
            .iter()
            .position(|b| b.name == "door")
            .expect("a door");
        poses[k].rotation * Vector3::x()
    };
    let down = -Vector3::z();
    // A rack slides out only through the open door.
    let rack_out = |rack: &str| {
        crate::SceneState::from([
            (rack.to_string(), RACK_TRAVEL),
            ("door".to_string(), DOOR_MAX),
        ])
    };
    let plate_rim = Vector3::new(-0.06, 0.0, 2.0 * PLATE[0] + 0.01);
    let counter_top = FLOOR_Z + COUNTER[3];
    let [along, across, off] = DOOR_PUSH;
    let push = Vector3::new(DOOR[1] / 2.0 + off, across, along);
    vec![
        KeyPose {
            name: "handle, door closed",
            state: door_state(0.0),
            position: at(&door_state(0.0), "door", handle),
            approach: inward(0.0),
            x_hint: Vector3::y(),
            touches: Some(("door", "handle")),
        },
        KeyPose {
            name: "handle, door at 25° (let go)",
            state: door_state(DOOR_LET_GO),
            position: at(&door_state(DOOR_LET_GO), "door", handle),
            approach: inward(DOOR_LET_GO),
            x_hint: Vector3::y(),
            touches: Some(("door", "handle")),
        },
        KeyPose {
            name: "door's inner face, door open (push)",
            state: door_state(DOOR_MAX),
            position: at(&door_state(DOOR_MAX), "door", push),
            approach: -inward(DOOR_MAX),
            x_hint: Vector3::y(),
            touches: Some(("door", "panel")),
        },
        KeyPose {
            name: "plate in the pulled-out lower rack",
            state: rack_out("lower-rack"),
            position: at(&rack_out("lower-rack"), "lower-rack", plate_rim),
            approach: down,
            x_hint: Vector3::y(),
            touches: Some(("plates", "plate-0")),
        },
        KeyPose {
            name: "plate above the counter",
            state: crate::SceneState::new(),
            position: Vector3::new(COUNTER[0] + 0.1, 0.30, counter_top + 2.0 * PLATE[0] + 0.02),
            approach: down,
            x_hint: Vector3::y(),
            touches: None,
        },
        KeyPose {
            name: "cup on the counter",
            state: crate::SceneState::new(),
            position: Vector3::new(0.45, 0.40, counter_top + 1.5 * CUP[1]),
            approach: Vector3::new(1.0, 0.0, -0.27),
            x_hint: Vector3::z(),
            touches: Some(("cups", "cup-0")),
        },
        KeyPose {
            name: "cup above the pulled-out upper rack",
            state: rack_out("upper-rack"),
            position: at(
                &rack_out("upper-rack"),
                "upper-rack",
                Vector3::new(0.0, 0.0, TINE_HEIGHT + 2.0 * CUP[1] + 0.02),
            ),
            approach: down,
            x_hint: Vector3::x(),
            touches: None,
        },
    ]
}
