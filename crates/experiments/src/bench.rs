//! The LASA benchmark's runner (the plan is `scenario::bench`'s, the tables `reports::tables`'):
//! every job's result is a file of its own (`runs/<id>.json`, written atomically), so an
//! interrupted run resumes where it stopped and shards of a job array merge into exactly the
//! results of one machine. Choices: `docs/decisions/0012-lasa-benchmark.md`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use formats::lasa::Shape;
use rayon::prelude::*;
use scenario::avoid::{self, CanonicalSdf, SdfKind};
use scenario::bench::{Job, JobResult};
use scenario::obstacles::ObstacleKind;
use scenario::skill::{Skill, extent};

/// Which share of the jobs this process runs: every `count`-th job from `index`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// 0-based.
    pub index: usize,
    /// Number of shards (≥ 1).
    pub count: usize,
}

impl Shard {
    /// The whole run.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// Parses `I/N` (1-based `I`, as job arrays number their tasks).
    pub fn parse(text: &str) -> Result<Self> {
        let (i, n) = text
            .split_once('/')
            .with_context(|| format!("a shard is I/N, not {text:?}"))?;
        let (i, n): (usize, usize) = (
            i.trim()
                .parse()
                .with_context(|| format!("shard {text:?}"))?,
            n.trim()
                .parse()
                .with_context(|| format!("shard {text:?}"))?,
        );
        if n == 0 || i == 0 || i > n {
            bail!("shard {text:?}: need 1 ≤ I ≤ N");
        }
        Ok(Self {
            index: i - 1,
            count: n,
        })
    }

    /// Whether job number `k` (in plan order) belongs to this shard.
    pub fn owns(self, k: usize) -> bool {
        k % self.count == self.index
    }
}

/// The result file of a job in an output directory.
pub fn result_path(dir: &Path, job: &Job) -> PathBuf {
    dir.join("runs").join(format!("{}.json", job.id()))
}

/// Runs (or, where a result file exists, reloads) this shard's jobs in parallel; `fields`
/// holds the learned field of every (obstacle, kind) the jobs use. `logs`: write the MCAP log
/// of every failed job and of placement 0 of every (method, field, obstacle) into
/// `dir/logs`. `done` is called once per finished job (from any thread). The result does not
/// depend on the number of threads: every job is independent and deterministic.
pub fn run_jobs(
    shape: &Shape,
    skill: &Skill<2>,
    fields: &BTreeMap<(ObstacleKind, SdfKind), CanonicalSdf>,
    jobs: &[Job],
    shard: Shard,
    dir: &Path,
    done: &(dyn Fn() + Sync),
) -> Result<Vec<JobResult>> {
    let mine: Vec<&Job> = jobs
        .iter()
        .enumerate()
        .filter(|(k, _)| shard.owns(*k))
        .map(|(_, j)| j)
        .collect();
    // The skill's own rollouts are the same for every job (they do not see the obstacle):
    // integrated once, by the first job that needs them.
    let skill_rollouts = std::sync::OnceLock::new();
    mine.par_iter()
        .map(|job| {
            let path = result_path(dir, job);
            if let Ok(text) = std::fs::read_to_string(&path)
                && let Ok(r) = serde_json::from_str::<JobResult>(&text)
                && r.job == **job
            {
                done();
                return Ok(r);
            }
            let learned = fields
                .get(&(job.placement.obstacle, job.sdf))
                .with_context(|| {
                    format!(
                        "no {} field of the {}",
                        job.sdf.name(),
                        job.placement.obstacle.name()
                    )
                })?;
            let config = job.config();
            // A scenario that cannot be run is a result (an error), not the end of the run.
            let shared = skill_rollouts
                .get_or_init(|| avoid::SkillRollouts::new(shape, skill, &config).ok())
                .as_ref();
            let result = match avoid::run_with(
                shape,
                skill,
                learned,
                &config,
                shared,
                &crate::WallClock::start(),
            ) {
                Ok((report, log)) => {
                    let metrics = report
                        .pairs
                        .first()
                        .cloned()
                        .with_context(|| format!("job {} gave no rollout", job.id()))?;
                    let result = JobResult {
                        id: job.id(),
                        job: (*job).clone(),
                        s_grad: config.s_grad,
                        scale: report.frame.scale,
                        metrics: Some(metrics),
                        error: None,
                    };
                    if !result.success() || job.placement.index == 0 {
                        let path = dir.join("logs").join(format!("{}.mcap", job.id()));
                        crate::files::write_log(&path, &log)
                            .with_context(|| format!("writing the log of job {}", job.id()))?;
                    }
                    // Fig. 6/8/9-style panels: placement 0 of every method, field and obstacle.
                    if job.placement.index == 0 && job.s_grad.is_none() {
                        let path = dir.join("figures").join(format!("{}.svg", job.id()));
                        let svg = reports::avoid::figure(shape, skill, learned, &report, &log)
                            .with_context(|| format!("drawing the figure of job {}", job.id()))?;
                        crate::files::write_atomic(&path, svg.as_bytes())
                            .with_context(|| format!("writing {}", path.display()))?;
                    }
                    result
                }
                Err(e) => JobResult {
                    id: job.id(),
                    job: (*job).clone(),
                    s_grad: config.s_grad,
                    scale: scenario::avoid::SceneFrame::new(
                        &fields::ContractiveSystem::attractor(skill),
                        &extent(shape),
                    )
                    .scale,
                    metrics: None,
                    error: Some(format!("{e:#}")),
                },
            };
            crate::files::write_atomic(&path, serde_json::to_string_pretty(&result)?.as_bytes())
                .with_context(|| format!("writing {}", path.display()))?;
            done();
            Ok(result)
        })
        .collect()
}

/// Every result file under `dir/runs`, in identifier order (the merge of any set of shards).
pub fn collect_results(dir: &Path) -> Result<Vec<JobResult>> {
    let runs = dir.join("runs");
    let mut out = Vec::new();
    for entry in std::fs::read_dir(&runs).with_context(|| format!("reading {}", runs.display()))? {
        let path = entry?.path();
        if path.extension().is_some_and(|e| e == "json") {
            let text = std::fs::read_to_string(&path)?;
            out.push(
                serde_json::from_str::<JobResult>(&text)
                    .with_context(|| format!("parsing {}", path.display()))?,
            );
        }
    }
    out.sort_by(|a, b| a.id.cmp(&b.id));
    Ok(out)
}
