//! The scenario's figure: the modulated field's streamlines in data units, the obstacles, the
//! rollouts and their speed profiles.

use anyhow::Result;
use fields::{FieldError, Vector, VectorField};
use formats::lasa::Shape;
use formats::mcap_log::{LogStep, RolloutLog};
use scenario::avoid::*;
use scenario::skill::mean_demo_speed;

/// The modulated field in dataset units (for plots): `f_x(x) = scale · f_z(z(x))`.
pub struct DataView<'a, 'b> {
    /// The field in the scene frame.
    pub field: &'b ScenarioField<'a>,
    /// The frame.
    pub frame: SceneFrame,
}

impl VectorField<2> for DataView<'_, '_> {
    fn velocity(&self, x: &Vector<2>) -> Result<Vector<2>, FieldError> {
        Ok(self.field.velocity(&self.frame.to_scene(x))? * self.frame.scale)
    }
}

/// The scenario's figure (streamlines of the modulated field, obstacle, rollouts, speed
/// profiles) of a finished run, as SVG.
pub fn figure(
    shape: &Shape,
    skill: &scenario::skill::Skill<2>,
    learned: &CanonicalSdf,
    report: &AvoidReport,
    log: &RolloutLog,
) -> Result<String> {
    let config = &report.config;
    let frame = report.frame;
    let field = scenario_field(
        InScene { skill, frame },
        learned,
        config,
        mean_demo_speed(shape),
    )?;
    let truth_canonical = CanonicalSdf::Exact(config.obstacle.shape());
    let ext = &report.extent;
    // As far as the figure may reach (plot::avoid_svg widens to the rollouts, up to one extent).
    let grid = metrics::sdf::Grid2 {
        lower: Vector::<2>::new(ext.lo[0] - ext.size, ext.lo[1] - ext.size),
        upper: Vector::<2>::new(ext.hi[0] + ext.size, ext.hi[1] + ext.size),
        resolution: 600,
    };
    let level = |f: &CanonicalSdf| outlines(f, config, &frame, &grid);
    let obstacle = level(&truth_canonical)?;
    let learned_outline = level(learned)?;
    let mut base = Vec::new();
    let mut modulated = Vec::new();
    let mut base_speed = Vec::new();
    let mut modulated_speed = Vec::new();
    let speed = |steps: &[LogStep], fm: bool| -> Vec<(f64, f64)> {
        steps
            .iter()
            .map(|s| {
                let v = if fm { &s.fm } else { &s.fc };
                (s.t, v.iter().map(|c| c * c).sum::<f64>().sqrt())
            })
            .collect()
    };
    for r in &log.rollouts {
        base.push(trajectory(&r.base)?);
        modulated.push(trajectory(&r.modulated)?);
        base_speed.push(speed(&r.base, false));
        modulated_speed.push(speed(&r.modulated, true));
    }
    let title = format!(
        "{}: {}{}{} with {} SDF, {} solver, {} at ({:.1}, {:.1}) size {:.2}{}",
        report.shape,
        config.method.label(),
        if config.swept { " swept" } else { "" },
        if config.friction.is_some() {
            " + friction"
        } else {
            ""
        },
        config.sdf.name().to_uppercase(),
        config.solver.name(),
        config.obstacle.name(),
        config.center[0],
        config.center[1],
        config.size,
        config
            .extra
            .iter()
            .map(|o| format!(
                " and ({:.1}, {:.1}) size {:.2}",
                o.center[0], o.center[1], o.size
            ))
            .collect::<String>(),
    );
    crate::plot::avoid_svg(
        &DataView {
            field: &field,
            frame,
        },
        &crate::plot::AvoidFigure {
            title: &title,
            extent: ext,
            obstacle: &obstacle,
            learned_outline: &learned_outline,
            base: &base,
            modulated: &modulated,
            base_speed: &base_speed,
            modulated_speed: &modulated_speed,
        },
    )
}
