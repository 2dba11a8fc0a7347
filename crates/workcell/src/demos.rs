//! Demonstrations from a skill script (decision 0022): the script's timed TCP waypoints,
//! varied per demonstration from a seeded stream, joined by a C¹ cubic spline in time (zero
//! velocity at both ends), sampled at the script's rate and followed by damped-least-squares
//! inverse kinematics from the previous sample, pulled towards the script's posture so that
//! every demonstration stays on one branch; then the last sample held. [`audit`] measures
//! what a demonstration must satisfy: the inverse kinematics' residual, the joint-limit
//! margin, the Panda's joint speeds and the clearance from the kitchen by the exact distance.

use kinematics_panda::{ARM_JOINTS, Held, IkConfig, Panda, Piece, Pose, RobotHulls, orientation};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use scene::{Scene, SceneState, SkillScript, Solid};
use splines::{Interpolation, Key, Spline};

use crate::error::WorkcellError;
use crate::truth::SceneTruth;

type Q = nalgebra::SVector<f64, ARM_JOINTS>;

/// One demonstration: uniformly spaced samples of the joints, the TCP and the kitchen.
#[derive(Debug, Clone, PartialEq)]
pub struct Demo {
    /// Seconds from the start (uniform steps; the held rest continues them).
    pub times: Vec<f64>,
    /// The arm's joints at each sample.
    pub q: Vec<Q>,
    /// The TCP pose the inverse kinematics aimed at, at each sample (base frame).
    pub targets: Vec<Pose>,
    /// The kitchen's joints at each sample.
    pub states: Vec<SceneState>,
}

/// What a demonstration measured against its requirements (issue 24).
#[derive(Debug, Clone, PartialEq)]
pub struct DemoAudit {
    /// The largest TCP position error of the inverse kinematics (m).
    pub ik_position: f64,
    /// The largest TCP orientation error (rad).
    pub ik_angle: f64,
    /// The smallest distance of a joint from its limits (rad).
    pub limit_margin: f64,
    /// The largest joint speed over its limit (finite differences of the samples).
    pub speed_ratio: f64,
    /// The smallest exact distance between the robot (with what it holds) and the kitchen,
    /// the touched parts and the base aside (m), and where: sample, piece, `body/part`.
    pub clearance: f64,
    /// Where the clearance is smallest.
    pub nearest: (usize, Piece, String),
}

/// The kitchen of a script: its removed parts taken out.
pub fn script_scene(scene: &Scene, script: &SkillScript) -> Result<Scene, WorkcellError> {
    let mut spec = scene.spec().clone();
    for r in &script.removed {
        let body = spec
            .bodies
            .iter_mut()
            .find(|b| b.name == r.body)
            .ok_or_else(|| WorkcellError::UnknownPart(format!("{}/{}", r.body, r.part)))?;
        let before = body.parts.len();
        body.parts.retain(|p| p.name != r.part);
        if body.parts.len() == before {
            return Err(WorkcellError::UnknownPart(format!("{}/{}", r.body, r.part)));
        }
    }
    Ok(Scene::from_spec(spec)?)
}

/// The object a script's hand holds, attached to the TCP.
pub fn held_object(panda: &Panda, script: &SkillScript) -> Result<Option<Held>, WorkcellError> {
    let Some(h) = &script.held else {
        return Ok(None);
    };
    let solid = Solid::from_spec("held", &h.shape)?;
    let (local, shape) = solid.parry_shape();
    let p = &h.tcp_from_object;
    if !p.xyz.iter().chain(&p.rpy).all(|v| v.is_finite()) {
        return Err(script_error("held.tcp_from_object", "must be finite"));
    }
    let tcp_from_object = p.isometry();
    Ok(Some(Held {
        name: h.name.clone(),
        link: panda.link("panda_hand_tcp")?,
        link_from_object: tcp_from_object * local,
        shape,
    }))
}

fn script_error(at: &str, problem: &str) -> WorkcellError {
    WorkcellError::Script {
        at: at.into(),
        problem: problem.into(),
    }
}

/// A waypoint resolved in the base frame: time, TCP pose, kitchen state, how far it varies.
#[derive(Debug, Clone)]
pub(crate) struct Resolved {
    pub(crate) time: f64,
    pub(crate) pose: Pose,
    pub(crate) state: SceneState,
    pub(crate) vary: f64,
}

/// Checks the script's numbers and resolves its waypoints in the base frame.
pub(crate) fn resolve(scene: &Scene, script: &SkillScript) -> Result<Vec<Resolved>, WorkcellError> {
    let v = &script.variation;
    let finite = |x: f64| x.is_finite() && x >= 0.0;
    if !(script.rate.is_finite() && script.rate > 0.0) {
        return Err(script_error("rate", "must be a positive number"));
    }
    if v.demos == 0
        || ![
            v.start_m,
            v.start_deg,
            v.waypoint_m,
            v.goal_m,
            v.time_fraction,
        ]
        .into_iter()
        .all(finite)
        || v.time_fraction >= 0.5
    {
        return Err(script_error(
            "variation",
            "needs at least one demonstration, finite non-negative amplitudes and a time fraction below 0.5",
        ));
    }
    if !script.posture.iter().all(|x| x.is_finite()) {
        return Err(script_error("posture", "must be finite"));
    }
    let w = &script.waypoints;
    if w.len() < 2 || w[0].time != 0.0 {
        return Err(script_error(
            "waypoints",
            "needs at least two, the first at time 0",
        ));
    }
    let mut out = Vec::with_capacity(w.len());
    for (i, p) in w.iter().enumerate() {
        let at = format!("waypoints[{i}]");
        let numbers = p.position.iter().chain(&p.approach).chain(&p.x_hint);
        if !numbers.copied().all(f64::is_finite) || !p.time.is_finite() {
            return Err(script_error(&at, "has a number that is not finite"));
        }
        if i > 0 && p.time <= w[i - 1].time {
            return Err(script_error(&at, "is not later than the one before"));
        }
        let vary = p.vary.unwrap_or(if i == 0 {
            v.start_m
        } else if i + 1 == w.len() {
            v.goal_m
        } else {
            v.waypoint_m
        });
        if !finite(vary) {
            return Err(script_error(
                &at,
                "varies by a negative or non-finite amount",
            ));
        }
        let mut state = script.state.clone();
        state.extend(p.state.iter().map(|(k, x)| (k.clone(), *x)));
        let frame = match &p.frame {
            None => Isometry3::identity(),
            Some(body) => {
                let k = scene
                    .bodies()
                    .iter()
                    .position(|b| &b.name == body)
                    .ok_or_else(|| script_error(&at, &format!("no body {body:?}")))?;
                scene.body_poses(&state)?[k]
            }
        };
        let v3 = |a: [f64; 3]| frame.rotation * Vector3::from(a);
        let rotation = orientation(&v3(p.approach), &v3(p.x_hint))
            .ok_or_else(|| script_error(&at, "approach is zero or along the x hint"))?;
        let position = frame * nalgebra::Point3::from(p.position);
        out.push(Resolved {
            time: p.time,
            pose: Pose::from_parts(Translation3::from(position.coords), rotation),
            state,
            vary,
        });
    }
    // Every joint a waypoint sets takes a value at every waypoint: the first value it is
    // given before that waypoint, the last one given after it.
    let names: std::collections::BTreeSet<String> =
        out.iter().flat_map(|r| r.state.keys().cloned()).collect();
    for name in &names {
        let first = out
            .iter()
            .find_map(|r| r.state.get(name).copied())
            .expect("set at some waypoint");
        let mut held = first;
        for r in &mut out {
            held = *r.state.entry(name.clone()).or_insert(held);
        }
    }
    for r in &out {
        scene.body_poses(&r.state)?;
    }
    Ok(out)
}

/// A point uniform in the ball of radius `r`.
fn in_ball(rng: &mut impl Rng, r: f64) -> Vector3<f64> {
    loop {
        let v = Vector3::from_fn(|_, _| rng.random_range(-1.0..=1.0));
        if v.norm_squared() <= 1.0 {
            return v * r;
        }
    }
}

/// A C¹ cubic through `(tᵢ, vᵢ)` with zero slope at both ends (non-uniform Catmull-Rom:
/// the slope at a key is the chord between its neighbours).
fn spline(times: &[f64], values: &[f64]) -> Spline<f64, f64> {
    let n = times.len();
    let mut keys = Vec::with_capacity(n + 2);
    // Phantom keys mirror the neighbours, so the slopes at both ends are zero.
    keys.push(Key::new(
        2.0 * times[0] - times[1],
        values[1],
        Interpolation::CatmullRom,
    ));
    keys.extend(
        times
            .iter()
            .zip(values)
            .map(|(&t, &v)| Key::new(t, v, Interpolation::CatmullRom)),
    );
    keys.push(Key::new(
        2.0 * times[n - 1] - times[n - 2],
        values[n - 2],
        Interpolation::CatmullRom,
    ));
    Spline::from_vec(keys)
}

/// The TCP path through `poses` at `times`: position and the rotation vector from the first
/// orientation, each coordinate a [`spline`]; at `t` beyond the last time, the last pose.
pub(crate) struct Path {
    coords: Vec<Spline<f64, f64>>,
    start: UnitQuaternion<f64>,
    end: f64,
    last: Pose,
}

impl Path {
    pub(crate) fn new(times: &[f64], poses: &[Pose]) -> Result<Self, WorkcellError> {
        let start = poses[0].rotation;
        let mut columns: Vec<Vec<f64>> = (0..6).map(|_| Vec::with_capacity(poses.len())).collect();
        for p in poses {
            let r = (p.rotation * start.inverse()).scaled_axis();
            if r.norm() > 0.9 * std::f64::consts::PI {
                return Err(script_error(
                    "waypoints",
                    "turn more than 162° from the first orientation",
                ));
            }
            let t = p.translation.vector;
            for (c, x) in columns.iter_mut().zip([t.x, t.y, t.z, r.x, r.y, r.z]) {
                c.push(x);
            }
        }
        Ok(Self {
            coords: columns.iter().map(|c| spline(times, c)).collect(),
            start,
            end: times[times.len() - 1],
            last: poses[poses.len() - 1],
        })
    }

    pub(crate) fn at(&self, t: f64) -> Result<Pose, WorkcellError> {
        if t >= self.end {
            return Ok(self.last);
        }
        let v = self
            .coords
            .iter()
            .map(|s| s.sample(t))
            .collect::<Option<Vec<f64>>>()
            .ok_or_else(|| script_error("waypoints", &format!("no path at {t} s")))?;
        Ok(Pose::from_parts(
            Translation3::new(v[0], v[1], v[2]),
            UnitQuaternion::from_scaled_axis(Vector3::new(v[3], v[4], v[5])) * self.start,
        ))
    }
}

/// The kitchen's joints in time: each through its waypoint values with the same cubic as the
/// TCP path ([`spline`]), so that a door and the hand that pulls it keep pace; kept within
/// the range of its waypoint values (a cubic may overshoot them, and a joint at its limit
/// must not pass it).
pub(crate) struct States {
    joints: Vec<JointInTime>,
    end: f64,
}

/// One joint of the kitchen in time: its name, cubic, range and last value.
type JointInTime = (String, Spline<f64, f64>, [f64; 2], f64);

impl States {
    pub(crate) fn new(resolved: &[Resolved], times: &[f64]) -> Self {
        let names: Vec<&String> = resolved[0].state.keys().collect();
        let joints = names
            .into_iter()
            .map(|name| {
                let values: Vec<f64> = resolved
                    .iter()
                    .map(|r| {
                        r.state
                            .get(name)
                            .copied()
                            .unwrap_or(resolved[0].state[name])
                    })
                    .collect();
                let last = values[values.len() - 1];
                let range = [
                    values.iter().copied().fold(f64::INFINITY, f64::min),
                    values.iter().copied().fold(f64::NEG_INFINITY, f64::max),
                ];
                (name.clone(), spline(times, &values), range, last)
            })
            .collect();
        Self {
            joints,
            end: times[times.len() - 1],
        }
    }

    /// The joints at `t` (their last values from the last waypoint on).
    pub(crate) fn at(&self, t: f64) -> SceneState {
        self.joints
            .iter()
            .map(|(name, s, [lo, hi], last)| {
                let v = if t >= self.end {
                    *last
                } else {
                    s.sample(t).unwrap_or(*last).clamp(*lo, *hi)
                };
                (name.clone(), v)
            })
            .collect()
    }
}

/// The previous sample's joints that are near their limits, for an error.
fn at_limits(panda: &Panda, q: &Q) -> String {
    let near: Vec<String> = panda
        .limits()
        .iter()
        .enumerate()
        .filter(|(i, [lo, hi])| (q[*i] - lo).min(hi - q[*i]) < 0.1)
        .map(|(i, _)| format!("q{} = {:.3}", i + 1, q[i]))
        .collect();
    if near.is_empty() {
        "no joint within 0.1 rad of a limit)".into()
    } else {
        format!("{} near the limits)", near.join(", "))
    }
}

/// The inverse kinematics of the demonstrations: the default's, pulled towards `posture`.
pub fn demo_ik(script: &SkillScript) -> IkConfig {
    IkConfig {
        rest: script.posture,
        ..IkConfig::default()
    }
}

/// The script's demonstrations (see the module's docs). An unknown body, a joint value
/// outside its limits, a waypoint the arm cannot follow within its limits: errors that say
/// which demonstration and when.
pub fn demonstrate(
    panda: &Panda,
    scene: &Scene,
    script: &SkillScript,
) -> Result<Vec<Demo>, WorkcellError> {
    let resolved = resolve(scene, script)?;
    let tcp = panda.link("panda_hand_tcp")?;
    let config = demo_ik(script);
    let posture = Q::from_column_slice(&script.posture);
    let v = &script.variation;
    (0..v.demos)
        .map(|k| {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(v.seed);
            rng.set_stream(k as u64);
            let scale = 1.0 + v.time_fraction * rng.random_range(-1.0..=1.0);
            let times: Vec<f64> = resolved.iter().map(|r| r.time * scale).collect();
            let poses: Vec<Pose> = resolved
                .iter()
                .enumerate()
                .map(|(i, r)| {
                    let mut pose = r.pose;
                    pose.translation.vector += in_ball(&mut rng, r.vary);
                    if i == 0 && v.start_deg > 0.0 {
                        let axis = in_ball(&mut rng, 1.0)
                            .try_normalize(1e-9)
                            .unwrap_or_else(Vector3::z);
                        let angle = v.start_deg.to_radians() * rng.random_range(0.0..=1.0);
                        pose.rotation =
                            UnitQuaternion::from_scaled_axis(axis * angle) * pose.rotation;
                    }
                    pose
                })
                .collect();
            let path = Path::new(&times, &poses)?;
            let states = States::new(&resolved, &times);
            let end = times[times.len() - 1];
            let steps = (end * script.rate).ceil().max(1.0) as usize;
            let dt = end / steps as f64;
            let mut demo = Demo {
                times: Vec::new(),
                q: Vec::new(),
                targets: Vec::new(),
                states: Vec::new(),
            };
            let mut q = posture;
            for j in 0..=steps {
                let t = j as f64 * dt;
                let target = path.at(t)?;
                let s = panda
                    .inverse_kinematics(tcp, &target, &q, &config)
                    .map_err(|e| WorkcellError::Script {
                        at: format!("demonstration {k} at {t:.2} s"),
                        problem: format!("{e} (from {}", at_limits(panda, &q)),
                    })?;
                q = s.q;
                demo.times.push(t);
                demo.q.push(q);
                demo.targets.push(target);
                demo.states.push(states.at(t));
            }
            for r in 1..=script.rest_repeats {
                demo.times.push(end + r as f64 * dt);
                demo.q.push(q);
                demo.targets.push(path.last);
                demo.states.push(demo.states[demo.states.len() - 1].clone());
            }
            Ok(demo)
        })
        .collect()
}

/// Measures a demonstration (see [`DemoAudit`]): the robot's hulls holding the script's
/// object, against the script's kitchen at each sample's state.
pub fn audit(
    panda: &Panda,
    hulls: &RobotHulls,
    scene: &Scene,
    script: &SkillScript,
    demo: &Demo,
) -> Result<DemoAudit, WorkcellError> {
    let kitchen = script_scene(scene, script)?;
    let mut hulls = hulls.clone();
    hulls.release();
    if let Some(h) = held_object(panda, script)? {
        hulls.hold(h)?;
    }
    let tcp = panda.link("panda_hand_tcp")?;
    let base = panda.link("panda_link0")?;
    let mut out = DemoAudit {
        ik_position: 0.0,
        ik_angle: 0.0,
        limit_margin: f64::INFINITY,
        speed_ratio: 0.0,
        clearance: f64::INFINITY,
        nearest: (0, Piece::Link(base), String::new()),
    };
    let mut truth: Option<(SceneState, SceneTruth, Vec<usize>)> = None;
    for (j, q) in demo.q.iter().enumerate() {
        let poses = panda.forward_kinematics(q);
        let got = poses.get(tcp);
        let target = &demo.targets[j];
        out.ik_position = out
            .ik_position
            .max((got.translation.vector - target.translation.vector).norm());
        out.ik_angle = out.ik_angle.max(got.rotation.angle_to(&target.rotation));
        for (i, [lo, hi]) in panda.limits().iter().enumerate() {
            out.limit_margin = out.limit_margin.min((q[i] - lo).min(hi - q[i]));
        }
        if j > 0 {
            let dt = demo.times[j] - demo.times[j - 1];
            for (i, vmax) in panda.velocity_limits().iter().enumerate() {
                let speed = (q[i] - demo.q[j - 1][i]).abs() / dt;
                out.speed_ratio = out.speed_ratio.max(speed / vmax);
            }
        }
        let state = &demo.states[j];
        if truth.as_ref().is_none_or(|t| &t.0 != state) {
            let posed = kitchen.posed(state)?;
            let t = SceneTruth::new(&kitchen, &posed, &[base])?;
            let skip = t.indices(&script.touches)?;
            truth = Some((state.clone(), t, skip));
        }
        let (_, t, skip) = truth.as_ref().expect("made above");
        let robot = hulls.posed(&poses);
        let nearest = robot.clearance(t.obstacles(), |p, k| {
            p == Piece::Link(base) || skip.contains(&k)
        });
        if let Some(c) = nearest
            && c.distance < out.clearance
        {
            let (body, part) = t.name(c.obstacle);
            out.clearance = c.distance;
            out.nearest = (j, c.piece, format!("{body}/{part}"));
        }
    }
    Ok(out)
}

/// The largest distance between two demonstrations' goals (their last TCP targets, m).
pub fn goal_spread(demos: &[Demo]) -> f64 {
    let goals: Vec<Vector3<f64>> = demos
        .iter()
        .filter_map(|d| d.targets.last().map(|p| p.translation.vector))
        .collect();
    let mut spread: f64 = 0.0;
    for (i, a) in goals.iter().enumerate() {
        for b in &goals[i + 1..] {
            spread = spread.max((a - b).norm());
        }
    }
    spread
}
