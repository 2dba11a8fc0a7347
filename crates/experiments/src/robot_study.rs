//! The robot study's execution (issue 24, `docs/decisions/0023-dishwasher-execution.md`): a
//! joint-space skill runs on the simulated Panda as on the robot. Every 200 ms (the paper's
//! 5 Hz) the wrist camera takes a frame, the robot's points are filtered out with its learned
//! field and the rest merged into the 2 cm map; the skill, bent around the map by SDC or SDDC
//! over the robot field, is integrated over the period from the measured state, and its end
//! is the reference the joint tracker follows. The exact robot-scene distance is taken at
//! every tracker sample: the collision truth.

mod chain;
mod control;
mod follow;
mod log;
mod perturb;
mod placements;
mod reach;
mod rollout;
mod spec;
mod study;

pub use chain::{
    Chain, ChainJob, ChainResult, ChainRun, Segment, forget_moved, join, run_chain, run_chains,
    segment_task,
};
pub use control::{pose_error, violations};
pub use follow::{Follow, Followed, Follower, GRIP_SLIP, LET_GO_TOLERANCE};
pub use log::{CYCLE_SCHEMA, CYCLE_TOPIC, LOG_POINT_STRIDE, RolloutLogger};
pub use perturb::{Push, PushKind, Recovery, SeriesPoint, compare};
pub use placements::{Placement, PlacementConfig, STACK, fits, place_stacks};
pub use reach::{
    LINE_CLEARANCE, LINE_SAMPLES, VIA_CLEARANCE, line_clearance, reach_script, reach_via,
};
pub use rollout::{Cycle, CycleTiming, Rollout, Sample};
pub use spec::{EXACT_SPACING, Method, RobotField, RolloutSpec, Solver, TrackerKind};
pub use study::{
    DECIMATION, Job, KeptPaths, Logs, RolloutResult, TaskSetup, camera, dtwd_per_point,
    result_path, run_job, run_jobs,
};

use std::sync::Arc;

use anyhow::{Context, Result, bail};
use control::{avoiding_step, skill_step};
use diffeo_flow::ControllerConfig;
use fields::{Vector, VectorField};
use kinematics_panda::{
    ARM_JOINTS, Attached, NearestFirstCloud, NearestFirstDistance, Panda, Pose, RobotCloudDistance,
    RobotHulls, RobotMeshes, RobotSdf,
};
use nalgebra::Point3;
use scene::{CloudMap, PosedScene, Scene, SceneState, SkillScript, Solid, VOXEL};
use workcell::{JointState, RobotFilter, SEEN_ROBOT, SceneTruth, SelfView, WristCamera};

type Q = Vector<ARM_JOINTS>;

/// The control period (s): the paper's 5 Hz.
pub const PERIOD: f64 = 0.2;
/// Integration steps of the skill per period (the reference is their end).
pub const SUBSTEPS: usize = 10;
/// Tracker samples per period at which the collision truth is taken (100 Hz).
pub const TRACKER_SAMPLES: usize = 20;
/// The camera filter's margin (m): points within it of the robot's learned field are the
/// robot's own (issue 22's choice; no robot point got through at it).
pub const FILTER_MARGIN: f64 = 0.015;
/// Scene points within this distance (m, the learned field) of the robot at the skill's start
/// or goal are left out of the avoidance cloud: what a skill starts among or ends on is its
/// task, not an obstacle (decision 0023). It is where the barrier's support ends, so at its
/// goal no point of the cloud bends the skill, and its goal stays its own; and it is under the
/// stacks' 5 cm clearance from the ends.
pub const CONTACT_ZONE: f64 = SUPPORT[1];
/// Success: the TCP within this distance (m) of the goal's position ...
pub const GOAL_POSITION: f64 = 0.01;
/// ... and within this angle (rad, 5°) of its orientation.
pub const GOAL_ANGLE: f64 = 5.0 * std::f64::consts::PI / 180.0;
/// Surface samples per link for nearest point first.
pub const NEAREST_SAMPLES: usize = 16;
/// Surface samples of the held object for nearest point first (a plate is larger than most
/// links).
pub const HELD_SAMPLES: usize = 64;

/// The barrier of the robot study's SDC/SDDC over the robot field: `s_grad` 0.05 m, `t_save`
/// 0.02 m (the timing scenes').
pub const BARRIER: diffeo_flow::InverseBarrier = crate::timing::ROBOT_BARRIER;
/// The barrier over the configuration-space distance field: the same numbers in radians.
pub const CDF_BARRIER: diffeo_flow::InverseBarrier = crate::timing::CDF_BARRIER;
/// The compact support of [`RolloutSpec::support`], in the barrier's units (m over the robot
/// field, rad over the CDF): the barrier whole up to 2 cm, smoothly zero from 4.5 cm on.
/// Without a support the barrier reaches the surfaces beside a goal (the rack, the counter)
/// and the bent skill settles short of it; chosen on the quick study against 8 cm and 3 cm
/// (`docs/benchmarks/dishwasher.md`, "The pedestal hid the kitchen").
pub const SUPPORT: [f64; 2] = [0.02, 0.045];

/// A configuration-space distance field of a task's rollouts: for the robot holding nothing,
/// and for the robot holding the task's object (the bare one where nothing is held).
#[derive(Clone, Copy)]
pub struct RobotCdf<'a> {
    /// The robot holding nothing.
    pub bare: &'a dyn cdf::PointConfigField,
    /// The robot holding the task's object.
    pub held: &'a dyn cdf::PointConfigField,
}

/// The robot and what is fitted to it, shared by every rollout.
pub struct Robot<'a> {
    /// The robot.
    pub panda: &'a Panda,
    /// Its collision meshes (surface samples of nearest point first).
    pub meshes: &'a RobotMeshes,
    /// The hulls, holding nothing.
    pub hulls: &'a RobotHulls,
    /// The learned robot field, holding nothing.
    pub rdf: &'a RobotSdf,
    /// The configuration-space distance field's stored sets, for rollouts over them.
    pub cdf: Option<RobotCdf<'a>>,
    /// The distilled network, for rollouts over it.
    pub cdf_net: Option<RobotCdf<'a>>,
    /// The bare network with the held object's lever term, for rollouts over it.
    pub cdf_lever: Option<&'a cdf::HeldByLever<'a, dyn cdf::PointConfigField + 'a>>,
}

/// A skill's kitchen for one rollout: its script's scene with any obstacles added, the truth
/// and the robot as it holds the script's object.
pub struct Stage {
    /// The script.
    pub script: SkillScript,
    /// The kitchen as the skill sees it (the held object's place removed, obstacles added).
    pub scene: Scene,
    /// Its joints.
    pub state: SceneState,
    /// Posed.
    pub posed: PosedScene,
    /// The collision truth.
    pub truth: SceneTruth,
    /// The obstacles the truth leaves out (the parts the script touches).
    pub skip: Vec<usize>,
    /// The hulls with the held object.
    pub hulls: RobotHulls,
    /// The robot field with the held object's exact field attached (the camera's filter).
    pub rdf_held: RobotSdf,
    /// The fields the avoidance asks, bare and holding the object: the robot's without its
    /// base, which never moves ([`RobotSdf::without_links`]; the truth leaves it out too).
    avoid: [RobotSdf; 2],
    /// The exact cloud's sample spacing (m; [`EXACT_SPACING`]).
    pub exact_spacing: f64,
    /// The hinged body the hand turns during the skill, if any ([`Stage::with_follow`]).
    pub follow: Option<Follow>,
    /// The robot's base link (left out of the truth).
    base: kinematics_panda::LinkId,
}

/// The held object as the robot field's attachment: the primitive's exact field on the TCP.
pub fn held_field(panda: &Panda, script: &SkillScript) -> Result<Option<Attached>> {
    let Some(h) = &script.held else {
        return Ok(None);
    };
    let solid = Solid::from_spec("held", &h.shape).context("the held object")?;
    let pose = h.tcp_from_object.isometry();
    Ok(Some(Attached {
        name: h.name.clone(),
        link: panda.link("panda_hand_tcp")?,
        link_from_object: pose,
        radius: solid.bounding_radius(),
        field: Arc::new(solid),
    }))
}

/// `count` seeded points on the held object's surface, in the TCP's frame: random points
/// about it projected onto its exact field's zero level (`p − Γ∇Γ`, exact for the
/// primitives).
pub fn held_samples(script: &SkillScript, count: usize, seed: u64) -> Result<Vec<Point3<f64>>> {
    use rand::{Rng, SeedableRng};
    let Some(h) = &script.held else {
        return Ok(Vec::new());
    };
    let solid = Solid::from_spec("held", &h.shape).context("the held object")?;
    let tcp_from_object = h.tcp_from_object.isometry();
    let r = solid.bounding_radius();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    Ok((0..count)
        .map(|_| {
            let x = nalgebra::Vector3::from_fn(|_, _| rng.random_range(-r..=r));
            let (d, g) = fields::DistanceField::distance_and_gradient(&solid, &x);
            tcp_from_object.transform_point(&Point3::from(x - g * d))
        })
        .collect())
}

impl Stage {
    /// The stage of `script` in `kitchen` with `extra` bodies added (stacks of cups).
    pub fn new(
        robot: &Robot,
        kitchen: &Scene,
        script: &SkillScript,
        extra: &[scene::BodySpec],
    ) -> Result<Self> {
        let mut spec = workcell::script_scene(kitchen, script)?.spec().clone();
        spec.bodies.extend(extra.iter().cloned());
        let scene = Scene::from_spec(spec).context("the kitchen with the obstacles")?;
        let state = script.state.clone();
        let posed = scene.posed(&state)?;
        let base = robot.panda.link("panda_link0")?;
        let truth = SceneTruth::new(&scene, &posed, &[base])?;
        let skip = truth.indices(&script.touches)?;
        let mut hulls = robot.hulls.clone();
        hulls.release();
        let mut rdf_held = robot.rdf.clone();
        if let Some(h) = workcell::held_object(robot.panda, script)? {
            hulls.hold(h)?;
        }
        if let Some(a) = held_field(robot.panda, script)? {
            rdf_held.attach(a)?;
        }
        let avoid = [
            robot.rdf.without_links(&[base])?,
            rdf_held.without_links(&[base])?,
        ];
        Ok(Self {
            script: script.clone(),
            scene,
            state,
            posed,
            truth,
            skip,
            hulls,
            rdf_held,
            avoid,
            exact_spacing: EXACT_SPACING,
            follow: None,
            base,
        })
    }

    /// The stage with `follow`'s body turned by the hand (OPEN DOOR's door); an error for a
    /// body the stage does not have on a hinge.
    pub fn with_follow(mut self, follow: Follow) -> Result<Self> {
        match self.scene.body(&follow.body).map(|b| &b.joint) {
            Some(scene::Joint::Hinge { .. }) => {}
            _ => bail!("the stage has no hinged body {:?} to follow", follow.body),
        }
        self.follow = Some(follow);
        Ok(self)
    }

    /// The stage's kitchen posed at `state` (a followed body moved) with its truth.
    pub fn moved(&self, state: &SceneState) -> Result<(PosedScene, SceneTruth)> {
        let posed = self.scene.posed(state)?;
        let truth = SceneTruth::new(&self.scene, &posed, &[self.base])?;
        Ok((posed, truth))
    }

    /// The robot field the avoidance uses: with the held object's field `attached`, or the
    /// bare robot's; without the base link either way.
    pub fn robot_field(&self, attached: bool) -> &RobotSdf {
        &self.avoid[usize::from(attached)]
    }

    /// The robot's base link (it never moves: the truth and the avoidance leave it out).
    pub fn base(&self) -> kinematics_panda::LinkId {
        self.base
    }

    /// `Γ_true` at `q` without the touched parts (`+∞` for an empty scene).
    pub fn clearance(&self, panda: &Panda, q: &Q) -> f64 {
        self.clearance_in(&self.truth, &panda.forward_kinematics(q))
    }

    /// `Γ_true` of the robot at `poses` against `truth` (the stage's, or its kitchen moved)
    /// without the touched parts.
    pub fn clearance_in(&self, truth: &SceneTruth, poses: &kinematics_panda::Poses) -> f64 {
        truth
            .clearance_except(&self.hulls.posed(poses), &self.skip)
            .map_or(f64::INFINITY, |c| c.distance)
    }
}

/// The skill's start, goal and time limit.
#[derive(Debug, Clone, PartialEq)]
pub struct Task {
    /// The start configuration.
    pub start: Q,
    /// The goal configuration (the skill's attractor).
    pub goal: Q,
    /// Longest time (s).
    pub time_limit: f64,
    /// Seed of the camera's noise.
    pub seed: u64,
    /// Pushes of the arm, in time order.
    pub pushes: Vec<Push>,
}

/// What a cycle saw and did, for a log.
pub struct CycleView<'a> {
    /// The cycle's record.
    pub cycle: &'a Cycle,
    /// The robot's link poses at its start.
    pub poses: &'a kinematics_panda::Poses,
    /// The camera's pose.
    pub world_from_camera: Pose,
    /// The frame's points (world frame) with what each saw.
    pub points: &'a [(Point3<f64>, u8)],
    /// The avoidance cloud.
    pub cloud: &'a [Point3<f64>],
}

/// Runs `skill` on `stage` from `task.start` with the camera `camera` (its self view `view`
/// taken with the stage's hulls), on an empty map; `observe` sees every cycle once its
/// reference is known.
#[allow(clippy::too_many_arguments)]
pub fn run<F: VectorField<ARM_JOINTS> + Sync + ?Sized>(
    robot: &Robot,
    stage: &Stage,
    camera: &WristCamera,
    view: &SelfView,
    skill: &F,
    task: &Task,
    spec: &RolloutSpec,
    observe: &mut dyn FnMut(&CycleView<'_>),
) -> Result<Rollout> {
    let mut map = CloudMap::new(VOXEL).context("the voxel size")?;
    run_on(
        robot, stage, camera, view, skill, task, spec, &mut map, observe,
    )
}

/// [`run`] on the map `map` (what the camera saw before: a chain's earlier skills), which
/// the rollout's frames are merged into.
#[allow(clippy::too_many_arguments)]
pub fn run_on<F: VectorField<ARM_JOINTS> + Sync + ?Sized>(
    robot: &Robot,
    stage: &Stage,
    camera: &WristCamera,
    view: &SelfView,
    skill: &F,
    task: &Task,
    spec: &RolloutSpec,
    map: &mut CloudMap,
    observe: &mut dyn FnMut(&CycleView<'_>),
) -> Result<Rollout> {
    let panda = robot.panda;
    let tracker = spec.tracker.tracker();
    tracker.validate()?;
    let tcp = panda.link("panda_hand_tcp")?;
    let goal_pose = *panda.forward_kinematics(&task.goal).get(tcp);
    let field_rdf = stage.robot_field(spec.attached);
    // The CDF's signs come from the hulls of the robot it was made for.
    let field_hulls = if spec.attached {
        &stage.hulls
    } else {
        robot.hulls
    };
    let field_cdf = match spec.field {
        RobotField::Rdf => None,
        RobotField::Cdf | RobotField::CdfNet => {
            let (pair, what) = if spec.field == RobotField::Cdf {
                (robot.cdf, "stored sets")
            } else {
                (robot.cdf_net, "network")
            };
            let Some(c) = pair else {
                bail!(
                    "a rollout over the configuration-space distance field needs the robot's CDF ({what})"
                )
            };
            Some(if spec.attached { c.held } else { c.bare })
        }
        RobotField::CdfNetLever => {
            let Some(l) = robot.cdf_lever else {
                bail!(
                    "a rollout over the configuration-space distance field needs the robot's CDF (network with the held object's lever term)"
                )
            };
            Some(if spec.attached {
                l as &dyn cdf::PointConfigField
            } else {
                l.bare
            })
        }
    };
    // The contact zones: the robot with its object at the start and at the goal.
    let (start_poses, goal_poses) = (
        panda.forward_kinematics(&task.start),
        panda.forward_kinematics(&task.goal),
    );
    let (start_robot, goal_robot) = (
        stage.hulls.posed(&start_poses),
        stage.hulls.posed(&goal_poses),
    );
    let zones = [
        RobotFilter::new(
            &stage.rdf_held,
            panda,
            &start_poses,
            &start_robot,
            CONTACT_ZONE,
        )?,
        RobotFilter::new(
            &stage.rdf_held,
            panda,
            &goal_poses,
            &goal_robot,
            CONTACT_ZONE,
        )?,
    ];
    let held = held_samples(&stage.script, HELD_SAMPLES, task.seed)?;
    // A body the hand turns moves with it: the kitchen as it has moved it (`None`: as staged).
    let mut follower = match &stage.follow {
        Some(f) => {
            let at = panda.forward_kinematics(&task.start);
            let grasp = Point3::from(at.get(tcp).translation.vector);
            Some(Follower::new(&stage.scene, &stage.state, f, &grasp)?)
        }
        None => None,
    };
    let mut moved: Option<(PosedScene, SceneTruth)> = None;
    // What the hand turns is its task, not an obstacle: the camera's points of it are left
    // out as the robot's own are (the robot knows the angle it turned it to).
    let not_followed = |posed: &PosedScene, f: &Option<Follower>, p: &Point3<f64>| {
        f.as_ref()
            .is_none_or(|f| posed.body_distance(f.body(), &p.coords).0 > FILTER_MARGIN)
    };
    // Nor does the map keep what earlier skills saw of it: it will not stay there.
    if follower.is_some() {
        map.forget(|p| !not_followed(&stage.posed, &follower, p));
    }
    if spec.exact_cloud {
        map.merge(
            stage.posed.surface_samples(stage.exact_spacing, task.seed),
            |p| not_followed(&stage.posed, &follower, p),
        );
    }
    let mut state = JointState::at_rest(task.start);
    let first = Sample {
        t: 0.0,
        q: task.start.into(),
        qd: [0.0; ARM_JOINTS],
        gamma_true: stage.clearance(panda, &task.start),
    };
    let mut out = Rollout {
        samples: vec![first],
        cycles: Vec::new(),
        reached: false,
        goal_error_m: f64::INFINITY,
        goal_error_rad: f64::INFINITY,
        stopped: None,
        timings: Vec::new(),
        followed: None,
    };
    let config = ControllerConfig {
        dt: PERIOD / SUBSTEPS as f64,
        fallback: spec.fallback(),
        ..ControllerConfig::default()
    };
    let cycles = (task.time_limit / PERIOD).ceil() as usize;
    'cycles: for k in 0..cycles {
        let t = k as f64 * PERIOD;
        for push in task
            .pushes
            .iter()
            .filter(|p| p.at >= t && p.at < t + PERIOD)
        {
            state.q = push.apply(panda, &state.q)?;
        }
        let poses = panda.forward_kinematics(&state.q);
        let (err_m, err_rad) = pose_error(poses.get(tcp), &goal_pose);
        out.goal_error_m = err_m;
        out.goal_error_rad = err_rad;
        // At the goal, the rollout ends, unless a push is still to come.
        let let_go = follower.as_ref().is_none_or(|f| f.state().released);
        if err_m <= GOAL_POSITION
            && err_rad <= GOAL_ANGLE
            && let_go
            && task.pushes.iter().all(|p| p.at < t)
        {
            out.reached = true;
            break;
        }
        // Perception: one frame, filtered with the robot field holding its object.
        let posed_robot = stage.hulls.posed(&poses);
        let clock = std::time::Instant::now();
        let world_from_camera = camera.world_from_camera(&poses);
        let posed_scene = moved.as_ref().map_or(&stage.posed, |m| &m.0);
        let points = if spec.exact_cloud {
            Vec::new()
        } else {
            camera
                .render_with_self(
                    panda,
                    &poses,
                    posed_scene,
                    &posed_robot,
                    view,
                    task.seed.wrapping_mul(1_000_003).wrapping_add(k as u64),
                )?
                .points(&world_from_camera)
        };
        let frame_ms = lap(&clock, 0.0);
        let filter = RobotFilter::new(&stage.rdf_held, panda, &poses, &posed_robot, FILTER_MARGIN)?;
        let offered: std::borrow::Cow<[(Point3<f64>, u8)]> = if follower.is_some() {
            points
                .iter()
                .filter(|(p, _)| not_followed(posed_scene, &follower, p))
                .copied()
                .collect::<Vec<_>>()
                .into()
        } else {
            points.as_slice().into()
        };
        let (kept, _) = workcell::filter_and_merge(map, &offered, &filter);
        let robot_kept = offered
            .iter()
            .zip(&kept)
            .filter(|((_, seen), k)| **k && *seen == SEEN_ROBOT)
            .count();
        let filter_merge_ms = lap(&clock, frame_ms);
        let cloud: Vec<Point3<f64>> = map
            .points()
            .into_iter()
            .filter(|p| zones.iter().all(|z| z.keep(p)))
            .collect();
        // Control: the skill (bent around the cloud) over the period from the measured state.
        let nearest = if spec.nearest_first && spec.method != Method::Skill && !cloud.is_empty() {
            let mut n =
                NearestFirstCloud::new(robot.meshes, cloud.clone(), NEAREST_SAMPLES, task.seed)?
                    .without_links(&[stage.base])?;
            // Over the lever term the object is seen over every point: the nearest point is
            // the links'.
            if spec.attached && spec.field != RobotField::CdfNetLever {
                n.add_samples(tcp, held.iter().copied())?;
            }
            Some(n)
        } else {
            None
        };
        // Every point over the robot field: the runs the search prunes by, made once for the
        // period's steps (the skill alone searches nothing).
        let runs =
            (spec.method != Method::Skill && spec.field == RobotField::Rdf && nearest.is_none())
                .then(|| kinematics_panda::CloudRuns::new(&cloud));
        let cloud_ms = lap(&clock, frame_ms + filter_merge_ms);
        let mut y = state.q;
        let mut gamma = f64::INFINITY;
        let mut flags = diffeo_flow::Flags::default();
        let mut failed = None;
        for _ in 0..SUBSTEPS {
            let step = match (spec.method, cloud.is_empty()) {
                (Method::Skill, _) | (_, true) => skill_step(skill, &config, &y),
                (method, false) => {
                    let bend =
                        |distance: &dyn fields::ConfigDistanceField<ARM_JOINTS>,
                         barrier: diffeo_flow::InverseBarrier| {
                            if spec.support {
                                let cut = diffeo_flow::CompactSupport {
                                    inner: barrier,
                                    start: SUPPORT[0],
                                    end: SUPPORT[1],
                                };
                                avoiding_step(
                                    skill,
                                    distance,
                                    cut,
                                    method,
                                    spec.solver,
                                    &config,
                                    &y,
                                )
                            } else {
                                avoiding_step(
                                    skill,
                                    distance,
                                    barrier,
                                    method,
                                    spec.solver,
                                    &config,
                                    &y,
                                )
                            }
                        };
                    match (spec.field, &nearest) {
                        (RobotField::CdfNetLever, Some(n)) if spec.attached => {
                            let lever = robot.cdf_lever.expect("checked before the loop");
                            bend(
                                &cdf::HeldCloud {
                                    held: lever,
                                    links: cdf::CdfNearestFirst {
                                        cdf: lever.bare,
                                        panda,
                                        hulls: robot.hulls,
                                        cloud: n,
                                    },
                                    points: &cloud,
                                },
                                CDF_BARRIER,
                            )
                        }
                        (RobotField::Rdf, Some(n)) => bend(
                            &NearestFirstDistance {
                                panda,
                                rdf: field_rdf,
                                cloud: n,
                            },
                            BARRIER,
                        ),
                        (RobotField::Rdf, None) => bend(
                            &RobotCloudDistance {
                                panda,
                                rdf: field_rdf,
                                points: &cloud,
                                parallel: false,
                                runs: runs.as_ref(),
                            },
                            BARRIER,
                        ),
                        (
                            RobotField::Cdf | RobotField::CdfNet | RobotField::CdfNetLever,
                            Some(n),
                        ) => bend(
                            &cdf::CdfNearestFirst {
                                cdf: field_cdf.expect("checked before the loop"),
                                panda,
                                hulls: field_hulls,
                                cloud: n,
                            },
                            CDF_BARRIER,
                        ),
                        (RobotField::Cdf | RobotField::CdfNet | RobotField::CdfNetLever, None) => {
                            bend(
                                &cdf::CdfCloud {
                                    cdf: field_cdf.expect("checked before the loop"),
                                    panda,
                                    hulls: field_hulls,
                                    points: &cloud,
                                },
                                CDF_BARRIER,
                            )
                        }
                    }
                }
            };
            match step {
                Ok((next, g, f)) => {
                    y = next;
                    gamma = gamma.min(g);
                    flags = flags.with(f);
                }
                Err(e) => {
                    failed = Some(format!("the step at {t:.1} s failed: {e}"));
                    break;
                }
            }
        }
        // A step that gave a non-finite state without an error (a skill's velocity that
        // overflowed) stops the rollout where the arm is.
        let finite = y.iter().all(|v| v.is_finite());
        if !finite && failed.is_none() {
            failed = Some(format!("the reference at {t:.1} s is not finite"));
        }
        let reference = if finite { y } else { state.q };
        out.timings.push(CycleTiming {
            frame_ms,
            filter_merge_ms,
            cloud_ms,
            control_ms: lap(&clock, frame_ms + filter_merge_ms + cloud_ms),
            cloud_points: cloud.len(),
        });
        let base_velocity = skill
            .velocity(&state.q)
            .map_or([f64::NAN; ARM_JOINTS], Into::into);
        out.cycles.push(Cycle {
            t,
            q: state.q.into(),
            reference: reference.into(),
            map_points: map.len(),
            cloud_points: cloud.len(),
            robot_kept,
            gamma,
            base_velocity,
            velocity: ((reference - state.q) / PERIOD).into(),
            flags: flags.names().map(String::from).collect(),
            follow_angle: follower.as_ref().map(|f| f.state().angle),
        });
        observe(&CycleView {
            cycle: out.cycles.last().expect("pushed above"),
            poses: &poses,
            world_from_camera,
            points: &points,
            cloud: &cloud,
        });
        if let Some(why) = failed {
            out.stopped = Some(why);
            break;
        }
        for s in 1..=TRACKER_SAMPLES {
            let dt = PERIOD * s as f64 / TRACKER_SAMPLES as f64;
            let at = tracker.at(&state, &reference, PERIOD, dt);
            if !at.q.iter().chain(at.qd.iter()).all(|v| v.is_finite()) {
                out.stopped = Some(format!(
                    "the arm's state became non-finite at {:.2} s",
                    t + dt
                ));
                break 'cycles;
            }
            out.samples.push(Sample {
                t: t + dt,
                q: at.q.into(),
                qd: at.qd.into(),
                gamma_true: match follower.as_mut() {
                    None => stage.clearance(panda, &at.q),
                    Some(f) => {
                        let poses = panda.forward_kinematics(&at.q);
                        if f.follow(&Point3::from(poses.get(tcp).translation.vector)) {
                            moved = Some(stage.moved(&f.scene_state(&stage.state))?);
                        }
                        stage.clearance_in(moved.as_ref().map_or(&stage.truth, |m| &m.1), &poses)
                    }
                },
            });
        }
        state = tracker.at(&state, &reference, PERIOD, PERIOD);
    }
    if !out.reached && out.stopped.is_none() {
        let poses = panda.forward_kinematics(&state.q);
        let (m, r) = pose_error(poses.get(tcp), &goal_pose);
        out.goal_error_m = m;
        out.goal_error_rad = r;
        out.reached = m <= GOAL_POSITION
            && r <= GOAL_ANGLE
            && follower.as_ref().is_none_or(|f| f.state().released);
    }
    out.followed = follower.map(|f| f.state());
    Ok(out)
}

/// Milliseconds since `clock` less `before`.
fn lap(clock: &std::time::Instant, before: f64) -> f64 {
    clock.elapsed().as_secs_f64() * 1e3 - before
}
