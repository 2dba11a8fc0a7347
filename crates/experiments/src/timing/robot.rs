//! The robot's timing: the scene the Panda's SDC steps are timed in (Table VI, Fig. 13).

use anyhow::{Context, Result};
use diffeo_flow::FlowSolver;
use fields::Vector;
use kinematics_panda::{NearestFirstCloud, NearestFirstDistance, RobotCloudDistance};
use ncds::Ncds;
use reports::cost_model::CostRow;
use reports::timing::{TimingCell, paper_table_vi, solver_label};

use super::median_pass_us;

/// The robot's timing scene: a 7-D skill, the configurations steps are timed at and the scene
/// cloud drawn around them.
pub struct RobotScene<'a> {
    /// The robot.
    pub panda: &'a kinematics_panda::Panda,
    /// Its collision meshes (ground truth for the cloud's clearance, surface samples).
    pub meshes: &'a kinematics_panda::RobotMeshes,
    /// Its distance field.
    pub rdf: &'a kinematics_panda::RobotSdf,
    /// The joint-space skill (an NCDS of the default size; the cost of a step does not depend
    /// on its weights).
    pub skill: Ncds<7>,
    /// Configurations the steps are timed at.
    pub configurations: Vec<Vector<7>>,
}

/// Barrier of the robot scenes: `s_grad` 0.05 m, `t_save` 0.02 m.
pub const ROBOT_BARRIER: diffeo_flow::InverseBarrier = diffeo_flow::InverseBarrier {
    s_grad: 0.05,
    t_save: 0.02,
};

/// Barrier of the configuration-space distance field's steps: the robot field's numbers read
/// in radians (`s_grad` 0.05 rad, `t_save` 0.02 rad).
pub const CDF_BARRIER: diffeo_flow::InverseBarrier = diffeo_flow::InverseBarrier {
    s_grad: 0.05,
    t_save: 0.02,
};

/// Table VI's CDF row in the paper (ms per SDC step against 1000 points).
pub fn paper_table_vi_cdf(solver: FlowSolver) -> f64 {
    match solver {
        FlowSolver::Convex => 2.4,
        FlowSolver::Euler { .. } => 4.5,
        FlowSolver::Rk4 { .. } => 9.3,
    }
}

/// The configuration-space distance fields timed beside the robot field: the
/// exact-by-construction one (stored sets) and the distilled network.
#[derive(Clone, Copy)]
pub struct CdfFields<'a> {
    /// The stored sets, read as the caller chose.
    pub stored: &'a cdf::Cdf,
    /// The network.
    pub net: &'a cdf::CdfNet,
    /// The robot's hulls (the stored sets' signs).
    pub hulls: &'a kinematics_panda::RobotHulls,
}

/// Clearance (m, exact mesh distance) every scene point keeps from the robot at every timed
/// configuration, so each step runs the method rather than its inside-the-margin fallback.
pub const CLOUD_CLEARANCE: f64 = 0.05;

impl<'a> RobotScene<'a> {
    /// `count` configurations on the straight joint-space line from the ready pose to a second
    /// pose (shoulder and elbow moved by 0.4 rad, wrist by 0.3), and an untrained NCDS
    /// (2 × 100 tanh, 8 nodes) converging to the ready pose.
    pub fn new(
        panda: &'a kinematics_panda::Panda,
        meshes: &'a kinematics_panda::RobotMeshes,
        rdf: &'a kinematics_panda::RobotSdf,
        count: usize,
    ) -> Result<Self> {
        let ready = crate::panda::ready();
        let offset = Vector::<7>::from_column_slice(&[0.4, 0.4, 0.0, 0.4, 0.0, 0.3, 0.0]);
        let configurations = (0..count.max(1))
            .map(|k| ready + offset * (k as f64 / count.max(2).saturating_sub(1) as f64))
            .collect();
        let norm = ncds::Normalisation {
            goal: ready.as_slice().to_vec(),
            scale: 1.0,
            time_scale: 1.0,
        };
        let weights = ncds::NcdsWeights::initial(7, &[100, 100], 8, 1e-3, norm, 0)?;
        Ok(Self {
            panda,
            meshes,
            rdf,
            skill: Ncds::<7>::new(&weights)?,
            configurations,
        })
    }

    /// `count` seeded scene points, uniform in the box `[0.1, 1.0] × [−0.6, 0.6] × [0, 1.0]` m
    /// in front of the robot, each at least [`CLOUD_CLEARANCE`] from it at every timed
    /// configuration.
    pub fn cloud(&self, count: usize, seed: u64) -> Vec<nalgebra::Point3<f64>> {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let poses: Vec<_> = self
            .configurations
            .iter()
            .map(|q| self.panda.forward_kinematics(q))
            .collect();
        let mut out = Vec::with_capacity(count);
        while out.len() < count {
            let x = nalgebra::Point3::new(
                rng.random_range(0.1..1.0),
                rng.random_range(-0.6..0.6),
                rng.random_range(0.0..1.0),
            );
            if poses
                .iter()
                .all(|p| self.meshes.distance(p, &x).0 > CLOUD_CLEARANCE)
            {
                out.push(x);
            }
        }
        out
    }

    /// The median time (µs) of one lean SDC control step against `distance` with `solver`
    /// over the first `configurations` timed configurations.
    pub fn sdc_step_us<G: fields::ConfigDistanceField<7> + Copy>(
        &self,
        distance: G,
        solver: FlowSolver,
        configurations: usize,
        passes: usize,
    ) -> Result<f64> {
        self.sdc_step_with_us(distance, ROBOT_BARRIER, solver, configurations, passes)
    }

    /// [`RobotScene::sdc_step_us`] with another barrier (the configuration-space field's is
    /// in radians).
    pub fn sdc_step_with_us<G: fields::ConfigDistanceField<7> + Copy>(
        &self,
        distance: G,
        barrier: diffeo_flow::InverseBarrier,
        solver: FlowSolver,
        configurations: usize,
        passes: usize,
    ) -> Result<f64> {
        let controller = diffeo_flow::Controller {
            field: diffeo_flow::Transformed {
                base: &self.skill,
                flow: diffeo_flow::SdfFlow::new(distance, barrier, solver),
                variant: diffeo_flow::Change::Sdc,
                friction: None,
            },
            config: diffeo_flow::ControllerConfig {
                base_at_state: false,
                ..diffeo_flow::ControllerConfig::default()
            },
        };
        let n = configurations.clamp(1, self.configurations.len());
        median_pass_us(&self.configurations[..n], passes, |q| {
            let _ = std::hint::black_box(controller.step(std::hint::black_box(q)));
        })
    }
}

/// Surface samples per link for nearest point first.
pub const SURFACE_SAMPLES: usize = 16;

/// The cloud size whose exact search the cost model counts (Table VI's).
pub const COUNTED_CLOUD: usize = 1000;

/// What the robot's cells are measured with: the robot, its meshes and its distance field
/// (fitted or loaded by the caller), and the protocol's settings.
pub struct RobotCells<'a> {
    /// The robot.
    pub panda: &'a kinematics_panda::Panda,
    /// Its collision meshes.
    pub meshes: &'a kinematics_panda::RobotMeshes,
    /// Its distance field.
    pub rdf: &'a kinematics_panda::RobotSdf,
    /// Fig. 13 up to 1000 points only (a smoke run).
    pub quick: bool,
    /// Passes over the configurations per cell and round.
    pub passes: usize,
    /// Rounds (each cell is the median of its rounds).
    pub rounds: usize,
    /// Measure Table VI (1000 points, each solver).
    pub table_vi: bool,
    /// Measure Fig. 13 (every point and nearest point first against the cloud size).
    pub fig13: bool,
    /// Seed of the clouds and the surface samples.
    pub seed: u64,
    /// Also time the configuration-space distance fields.
    pub cdf: Option<CdfFields<'a>>,
}

/// Measures the robot's cells of `c`: the lean SDC step against scene clouds, every point (the
/// exact search) and nearest point first, and the exact search's counted work for the cost
/// model. `note` hears each finding as it is made (how often nearest point first chose
/// another point, the search's work), which are returned too.
pub fn measure_robot_cells(
    c: &RobotCells<'_>,
    note: &mut dyn FnMut(&str),
) -> Result<(Vec<TimingCell>, Vec<String>, Vec<CostRow>)> {
    let (panda, meshes, rdf) = (c.panda, c.meshes, c.rdf);
    let scene = RobotScene::new(panda, meshes, rdf, 4)?;
    let passes = c.passes;
    let solvers = [
        FlowSolver::Convex,
        FlowSolver::Euler { steps: 10 },
        FlowSolver::Rk4 { steps: 10 },
    ];
    // (table, cloud size, solver): Table VI at 1000 points per solver, Fig. 13 per size.
    let mut cases: Vec<(&str, usize, FlowSolver)> = Vec::new();
    if c.table_vi {
        cases.extend(solvers.map(|s| ("VI", 1000, s)));
    }
    if c.fig13 {
        let sizes: &[usize] = if c.quick {
            &[10, 100, 1000]
        } else {
            &[10, 100, 1000, 10_000, 100_000]
        };
        cases.extend(sizes.iter().map(|&n| ("Fig13", n, FlowSolver::Convex)));
    }
    let mut sizes: Vec<usize> = cases.iter().map(|c| c.1).collect();
    sizes.sort_unstable();
    sizes.dedup();
    let mut clouds = Vec::with_capacity(sizes.len());
    let mut notes = Vec::with_capacity(sizes.len());
    for &n in &sizes {
        let cloud =
            NearestFirstCloud::new(meshes, scene.cloud(n, c.seed), SURFACE_SAMPLES, c.seed)?;
        let e = NearestFirstDistance {
            panda,
            rdf,
            cloud: &cloud,
        }
        .exactness(&scene.configurations);
        let line = format!(
            "{n} points: nearest point first chose another point than the exact search at {} of {} configurations, Γ up to {:.1} mm larger",
            e.other_point,
            e.configurations,
            1e3 * e.max_excess
        );
        note(&line);
        notes.push(line);
        if let Some(f) = c.cdf {
            use fields::ConfigDistanceField;
            let every = cdf::CdfCloud {
                cdf: f.net,
                panda,
                hulls: f.hulls,
                points: cloud.points(),
            };
            let gammas: Vec<f64> = scene
                .configurations
                .iter()
                .map(|q| every.distance_and_grad_q(q).0)
                .collect();
            let line = format!(
                "{n} points: the CDF network's Γ at the timed configurations {:.3} to {:.3} rad (barrier t_save {} rad: below it a step takes the fallback)",
                gammas.iter().copied().fold(f64::INFINITY, f64::min),
                gammas.iter().copied().fold(f64::NEG_INFINITY, f64::max),
                CDF_BARRIER.t_save
            );
            note(&line);
            notes.push(line);
        }
        clouds.push((n, cloud));
    }
    // The exact search's counted work at the configurations its steps are timed at.
    let poses: Vec<_> = scene
        .configurations
        .iter()
        .map(|q| panda.forward_kinematics(q))
        .collect();
    let mut costs = Vec::new();
    let counted_row = format!("Panda exact cloud search, {COUNTED_CLOUD} points");
    if let Some((_, cloud)) = clouds.iter().find(|c| c.0 == COUNTED_CLOUD) {
        let works: Vec<kinematics_panda::CloudWork> = poses
            .iter()
            .map(|p| {
                rdf.cloud_query_counted(panda, p, cloud.points())
                    .map(|w| w.2)
                    .context("a search of a non-empty cloud")
            })
            .collect::<Result<_>>()?;
        let mean = |f: &dyn Fn(&kinematics_panda::CloudWork) -> u64| {
            works.iter().map(f).sum::<u64>() as f64 / works.len() as f64
        };
        let evaluations = mean(&|w| w.link_evaluations());
        let line = format!(
            "{COUNTED_CLOUD} points, exact search: {:.2} link fields evaluated per point (of {}) after the bounds, {:.0} FLOP per search (mean over the {} configurations)",
            evaluations / (COUNTED_CLOUD as f64 + 1.0),
            rdf.links().len(),
            mean(&|w| w.arithmetic),
            works.len()
        );
        note(&line);
        notes.push(line);
        let n = rdf.links().first().map_or(0, |l| l.field.n());
        costs.push(CostRow {
            label: format!("{counted_row} (RDF n = {n}, ≥: fields counted in their boxes)"),
            cell: ("cost", counted_row.clone(), "µs".into()),
            flops: fields::FlopCount::arithmetic(mean(&|w| w.arithmetic).round() as u64),
            at_least: true,
            weight_bytes: rdf
                .links()
                .iter()
                .map(|l| 8 * l.field.weights().len())
                .sum(),
        });
    }
    let mut cells = Vec::new();
    super::in_rounds(c.rounds, &mut cells, || {
        let mut round = Vec::with_capacity(2 * cases.len() + 1);
        if let Some((_, cloud)) = clouds.iter().find(|c| c.0 == COUNTED_CLOUD) {
            let us = median_pass_us(&poses, passes, |p| {
                std::hint::black_box(rdf.cloud_query(
                    panda,
                    p,
                    std::hint::black_box(cloud.points()),
                ));
            })?;
            round.push(TimingCell::new("cost", &counted_row, "µs", us, None));
        }
        for &(table, n, solver) in &cases {
            let cloud = &clouds
                .iter()
                .find(|c| c.0 == n)
                .context("a prepared cloud")?
                .1;
            let nearest = NearestFirstDistance { panda, rdf, cloud };
            let all = RobotCloudDistance {
                panda,
                rdf,
                points: cloud.points(),
                parallel: false,
                runs: None,
            };
            // Every configuration, every pass: the exact search over 10⁵ points takes a few
            // milliseconds a step since its cell bounds (decision 0010, amended).
            let (configs, exact_passes) = (scene.configurations.len(), passes);
            let t_all = scene.sdc_step_us(all, solver, configs, exact_passes)?;
            let t_near = scene.sdc_step_us(nearest, solver, scene.configurations.len(), passes)?;
            let (col, paper, rows) = if table == "VI" {
                (
                    solver_label(solver),
                    Some(paper_table_vi(solver)),
                    [
                        "RDF, every point (exact search)",
                        "RDF, nearest point first",
                    ],
                )
            } else {
                (
                    format!("{n} points"),
                    None,
                    ["every point (exact search)", "nearest point first"],
                )
            };
            round.push(TimingCell::new(table, rows[0], &col, t_all, paper));
            round.push(TimingCell::new(table, rows[1], &col, t_near, paper));
            if let Some(f) = c.cdf {
                let paper = (table == "VI").then(|| paper_table_vi_cdf(solver));
                let every = cdf::CdfCloud {
                    cdf: f.net,
                    panda,
                    hulls: f.hulls,
                    points: cloud.points(),
                };
                let first = cdf::CdfNearestFirst {
                    cdf: f.net,
                    panda,
                    hulls: f.hulls,
                    cloud,
                };
                let t_every =
                    scene.sdc_step_with_us(every, CDF_BARRIER, solver, configs, passes)?;
                let t_first =
                    scene.sdc_step_with_us(first, CDF_BARRIER, solver, configs, passes)?;
                round.push(TimingCell::new(
                    table,
                    "CDF network, every point",
                    &col,
                    t_every,
                    paper,
                ));
                round.push(TimingCell::new(
                    table,
                    "CDF network, nearest point first",
                    &col,
                    t_first,
                    paper,
                ));
                // The stored sets search four nodes' prefixes per point: up to 1000 points.
                if n <= 1000 {
                    let stored = cdf::CdfCloud {
                        cdf: f.stored,
                        panda,
                        hulls: f.hulls,
                        points: cloud.points(),
                    };
                    let t = scene.sdc_step_with_us(stored, CDF_BARRIER, solver, configs, passes)?;
                    round.push(TimingCell::new(
                        table,
                        "CDF stored sets, every point",
                        &col,
                        t,
                        paper,
                    ));
                }
            }
            if table == "Fig13" && n >= 1000 {
                // The batch path: the same exact search over blocks of the cloud on every core.
                let par = RobotCloudDistance {
                    parallel: true,
                    runs: None,
                    ..all
                };
                let t_par = scene.sdc_step_us(par, solver, configs, exact_passes)?;
                let row = format!(
                    "every point, {} threads (`cloud_query_par`)",
                    rayon::current_num_threads()
                );
                round.push(TimingCell::new(table, &row, &col, t_par, paper));
            }
        }
        Ok(round)
    })?;
    Ok((cells, notes, costs))
}
