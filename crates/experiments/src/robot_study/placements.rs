//! Where the robot study puts its stacks of cups: seeded, on the skill's own path, standing
//! on whatever level surface lies below it, tall enough to reach into the path.

use anyhow::{Context, Result, bail};
use kinematics_panda::Panda;
use nalgebra::{Unit, Vector3};
use rand::{Rng, SeedableRng};
use scene::kitchen::{CUP, CUP_STACK_STEP, stacked_cups};
use scene::{BodySpec, Scene, SceneSpec};
use serde::{Deserialize, Serialize};
use workcell::SceneTruth;

use super::{Q, Robot, Rollout, Stage, Task};

/// The stacks' body name.
pub const STACK: &str = "stacked-cups";

/// How the stacks are drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlacementConfig {
    /// Stacks to draw.
    pub count: usize,
    /// Seed (placement `i` draws from its own stream, so a prefix of the placements does not
    /// depend on the count).
    pub seed: u64,
    /// The part of the path's duration the stack is put along (fractions of it).
    pub along: [f64; 2],
    /// Largest horizontal offset of the stack's axis from the path point (m).
    pub lateral: f64,
    /// The stack's top within this much (m) above or below the held object's centre.
    pub height: f64,
    /// Cups in a stack: uniform in this range; a stack that cannot reach the path stands on
    /// a box (a stand).
    pub levels: [usize; 2],
    /// The stack's clearance from the robot at the start and at the goal (m).
    pub clear_ends: f64,
    /// Tries per placement.
    pub tries: usize,
}

impl Default for PlacementConfig {
    /// 40 stacks, seed 0, along the middle 60 % of the path, 6 cm from it, the top within
    /// 4 cm of the held object's centre height, 2 to 5 cups, 5 cm clear at both ends.
    fn default() -> Self {
        Self {
            count: 40,
            seed: 0,
            along: [0.2, 0.8],
            lateral: 0.06,
            height: 0.04,
            levels: [2, 5],
            clear_ends: 0.05,
            tries: 500,
        }
    }
}

/// One stack of cups.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Placement {
    /// Its number.
    pub index: usize,
    /// The bottom cup's base centre (base frame, m): on the support, or on the stand.
    pub at: [f64; 3],
    /// Cups in the stack.
    pub levels: usize,
    /// The height of the box the cups stand on (m; 0: none).
    pub stand: f64,
    /// Where along the base path it was put (fraction of the duration).
    pub along: f64,
    /// How deep the skill alone goes into it (m, the exact distance's minimum, negative).
    pub base_depth: f64,
}

impl Placement {
    /// The stack (and its stand) as a scene body.
    pub fn body(&self) -> BodySpec {
        let mut body = stacked_cups(STACK, self.at, self.levels);
        if self.stand > 0.0 {
            body.parts.push(scene::PartSpec {
                name: "stand".into(),
                shape: scene::ShapeSpec::Box {
                    half_extents: [STAND, STAND, self.stand / 2.0],
                },
                pose: scene::PoseSpec::at(0.0, 0.0, -self.stand / 2.0),
            });
        }
        body
    }

    /// The stack's height above its support (m).
    pub fn height(&self) -> f64 {
        self.stand + stack_height(self.levels)
    }
}

/// Half the side of a stand's square top (m).
pub const STAND: f64 = 0.08;

/// The height of `levels` nested cups (m).
pub fn stack_height(levels: usize) -> f64 {
    2.0 * CUP[1] + levels.saturating_sub(1) as f64 * CUP_STACK_STEP
}

/// The point the stack aims at: the held object's centre, or the TCP.
fn aim(panda: &Panda, stage: &Stage, q: &Q) -> Result<Vector3<f64>> {
    let tcp = panda.link("panda_hand_tcp")?;
    let poses = panda.forward_kinematics(q);
    let at = poses.get(tcp);
    Ok(match &stage.script.held {
        Some(h) => at.transform_point(&nalgebra::Point3::from(h.tcp_from_object.xyz)),
        None => nalgebra::Point3::from(at.translation.vector),
    }
    .coords)
}

/// Whether a part of `posed` other than `support` meets the body `body` (world-mounted).
fn overlaps_kitchen(posed: &scene::PosedScene, body: &BodySpec, support: usize) -> Result<bool> {
    let stack = Scene::from_spec(SceneSpec {
        version: scene::FORMAT_VERSION,
        bodies: vec![body.clone()],
    })?
    .posed(&Default::default())?;
    let kitchen = posed.parry_shapes();
    for (pose, shape) in stack.parry_shapes() {
        for (k, (other_pose, other)) in kitchen.iter().enumerate() {
            if k != support
                && parry3d_f64::query::intersection_test(&pose, &*shape, other_pose, &**other)
                    .ok()
                    .is_none_or(|i| i.intersecting)
            {
                return Ok(true);
            }
        }
    }
    Ok(false)
}

/// The stack alone as the truth's scene.
fn stack_truth(robot: &Robot, body: &BodySpec) -> Result<SceneTruth> {
    let scene = Scene::from_spec(SceneSpec {
        version: scene::FORMAT_VERSION,
        bodies: vec![body.clone()],
    })?;
    let posed = scene.posed(&Default::default())?;
    let base = robot.panda.link("panda_link0")?;
    Ok(SceneTruth::new(&scene, &posed, &[base])?)
}

/// `config.count` stacks on the path of `base` (the skill alone, executed on `stage` without
/// obstacles): each stands on a level surface (a downward ray's hit whose normal is within
/// 18° of up), does not overlap the kitchen, is `config.clear_ends` from the robot at the
/// start and at the goal, and is hit by the skill alone. An error when a stack cannot be
/// placed within `config.tries`.
pub fn place_stacks(
    robot: &Robot,
    stage: &Stage,
    base: &Rollout,
    task: &Task,
    config: &PlacementConfig,
) -> Result<Vec<Placement>> {
    let panda = robot.panda;
    if base.samples.len() < 2 {
        bail!("the skill's own rollout has no path to put stacks on");
    }
    let ends = [task.start, task.goal].map(|q| stage.hulls.posed(&panda.forward_kinematics(&q)));
    let down = Unit::new_normalize(Vector3::new(0.0, 0.0, -1.0));
    let mut out = Vec::with_capacity(config.count);
    for index in 0..config.count {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(
            config
                .seed
                .wrapping_mul(0x9E37_79B9_7F4A_7C15)
                .wrapping_add(index as u64),
        );
        let mut found = None;
        // Why tries were refused: no support, not level, too tall, overlapping the kitchen,
        // too near the robot at an end, not hit by the skill alone.
        let mut refused = [0usize; 6];
        for _ in 0..config.tries {
            let along = rng.random_range(config.along[0]..=config.along[1]);
            let k = (along * (base.samples.len() - 1) as f64).round() as usize;
            let centre = aim(panda, stage, &Q::from(base.samples[k].q))?;
            let (r, phi) = (
                config.lateral * rng.random::<f64>().sqrt(),
                rng.random_range(0.0..std::f64::consts::TAU),
            );
            let top = centre.z + rng.random_range(-config.height..=config.height);
            let origin = Vector3::new(centre.x + r * phi.cos(), centre.y + r * phi.sin(), top);
            let Some((drop, support_part)) = stage.posed.cast_ray(&origin, &down, 2.0) else {
                refused[0] += 1;
                continue;
            };
            if drop <= 0.0 {
                refused[0] += 1;
                continue;
            }
            let support = top - drop;
            let contact = Vector3::new(origin.x, origin.y, support + 1e-4);
            let (_, normal) = fields::DistanceField::distance_and_gradient(&stage.posed, &contact);
            if normal.z < 0.95 {
                refused[1] += 1;
                continue;
            }
            // The drawn number of cups, fewer where the path is lower; a stand below them
            // where it is higher.
            let drawn = rng.random_range(config.levels[0]..=config.levels[1]).max(1);
            let fits = (1..=drawn)
                .rev()
                .find(|&l| stack_height(l) <= top - support)
                .unwrap_or(0);
            if fits == 0 {
                refused[2] += 1;
                continue;
            }
            let stand = if fits == drawn {
                (top - support - stack_height(drawn)).max(0.0)
            } else {
                0.0
            };
            // A stand lower than a cup is not worth a box: the cups sit on the support.
            let stand = if stand < 2.0 * CUP[1] { 0.0 } else { stand };
            let placement = Placement {
                index,
                at: [origin.x, origin.y, support + stand],
                levels: fits,
                stand,
                along,
                base_depth: 0.0,
            };
            // Nothing of the kitchen but the support inside the cups or the stand.
            let overlaps = overlaps_kitchen(&stage.posed, &placement.body(), support_part)?;
            if overlaps {
                refused[3] += 1;
                continue;
            }
            let truth = stack_truth(robot, &placement.body())?;
            let clear = |robot: &kinematics_panda::PosedRobot| {
                truth.clearance(robot).map_or(f64::INFINITY, |c| c.distance)
            };
            if ends.iter().any(|e| clear(e) < config.clear_ends) {
                refused[4] += 1;
                continue;
            }
            let depth = base
                .samples
                .iter()
                .map(|s| clear(&stage.hulls.posed(&panda.forward_kinematics(&Q::from(s.q)))))
                .fold(f64::INFINITY, f64::min);
            if depth >= 0.0 {
                refused[5] += 1;
                continue;
            }
            found = Some(Placement {
                base_depth: depth,
                ..placement
            });
            break;
        }
        out.push(found.with_context(|| {
            format!(
                "no stack of cups could be placed on the path (placement {index}, {} tries: \
                 {} without a support below, {} on a surface that is not level, {} with no room \
                 for a cup, {} overlapping the kitchen, {} within {} m of the robot at the \
                 start or goal, {} missed by the skill alone)",
                config.tries,
                refused[0],
                refused[1],
                refused[2],
                refused[3],
                refused[4],
                config.clear_ends,
                refused[5]
            )
        })?);
    }
    Ok(out)
}

/// Whether `placement` (drawn on another skill's stage) also stands in `stage`: nothing of
/// that kitchen but the surface below it meets the stack or its stand, and the robot (with
/// the stage's held object) at each of `ends` is at least `clear` (m) from it. What a chain
/// asks of the stacks it keeps for its later skills.
pub fn fits(
    robot: &Robot,
    stage: &Stage,
    placement: &Placement,
    ends: &[Q],
    clear: f64,
) -> Result<bool> {
    let down = Unit::new_normalize(Vector3::new(0.0, 0.0, -1.0));
    let bottom = Vector3::new(
        placement.at[0],
        placement.at[1],
        placement.at[2] - placement.stand + 1e-3,
    );
    let Some((_, support)) = stage.posed.cast_ray(&bottom, &down, 2.0) else {
        return Ok(false);
    };
    let body = placement.body();
    if overlaps_kitchen(&stage.posed, &body, support)? {
        return Ok(false);
    }
    let truth = stack_truth(robot, &body)?;
    for q in ends {
        let posed = stage.hulls.posed(&robot.panda.forward_kinematics(q));
        if truth.clearance(&posed).is_some_and(|c| c.distance < clear) {
            return Ok(false);
        }
    }
    Ok(true)
}
