//! A scene seen from above and from the side, with a point cloud and the camera positions:
//! the picture of `cargo xtask scene`.

use anyhow::{Result, anyhow};
use nalgebra::{Point3, Vector3};
use plotters::prelude::*;
use scene::PosedScene;

/// Which two coordinates a view plots.
#[derive(Debug, Clone, Copy)]
enum View {
    /// x to the right, y up.
    Top,
    /// x to the right, z up.
    Side,
}

impl View {
    fn project(self, p: &Vector3<f64>) -> (f64, f64) {
        match self {
            Self::Top => (p.x, p.y),
            Self::Side => (p.x, p.z),
        }
    }

    fn title(self) -> &'static str {
        match self {
            Self::Top => "top view (x, y)",
            Self::Side => "side view (x, z)",
        }
    }
}

/// Top and side views of `posed` (its parts' surfaces, shaded), the `cloud` (blue) and the
/// `cameras` (red), base frame, metres; `title` above. The axes frame the cloud and the
/// cameras with 25 cm around them, at equal scales; an error when both are empty.
pub fn scene_svg(
    title: &str,
    posed: &PosedScene,
    cloud: &[Point3<f64>],
    cameras: &[Point3<f64>],
) -> Result<String> {
    let triangles: Vec<[Vector3<f64>; 3]> =
        posed.parts().iter().flat_map(|p| p.triangles(12)).collect();
    // The axes frame what was seen: the cloud and the cameras, 25 cm around, with equal
    // scales on both axes (a floor or a wall as large as the room would shrink the rest).
    let mut lo = Vector3::repeat(f64::INFINITY);
    let mut hi = Vector3::repeat(f64::NEG_INFINITY);
    for p in cloud.iter().chain(cameras) {
        lo = lo.inf(&p.coords);
        hi = hi.sup(&p.coords);
    }
    if !lo.iter().chain(hi.iter()).all(|v| v.is_finite()) {
        return Err(anyhow!("no points to frame, or a non-finite one"));
    }
    let pad = 0.25;
    let centre = (lo + hi) / 2.0;
    let half = ((hi - lo) / 2.0).max() + pad;
    let (lo, hi) = (centre.add_scalar(-half), centre.add_scalar(half));
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (1280, 660)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
        let root = root
            .titled(title, ("sans-serif", 18))
            .map_err(|e| anyhow!("{e}"))?;
        let panels = root.split_evenly((1, 2));
        for (area, view) in panels.iter().zip([View::Top, View::Side]) {
            let mut chart = scene_panel(area, view, view.title(), &triangles, &lo, &hi)?;
            chart
                .draw_series(
                    cloud
                        .iter()
                        .map(|p| Circle::new(view.project(&p.coords), 1, BLUE.mix(0.6).filled())),
                )
                .map_err(|e| anyhow!("{e}"))?;
            chart
                .draw_series(
                    cameras
                        .iter()
                        .map(|p| Circle::new(view.project(&p.coords), 4, RED.filled())),
                )
                .map_err(|e| anyhow!("{e}"))?;
        }
        root.present().map_err(|e| anyhow!("{e}"))?;
    }
    Ok(svg)
}

/// A chart of one view.
type Chart<'a, 'b> = ChartContext<
    'a,
    SVGBackend<'b>,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// One view's axes over `lo..hi` (base frame, m) with the scene's `triangles` shaded in it
/// (those whose projection misses the frame left out of the file): the chart, for the
/// caller's own series on top.
fn scene_panel<'a, 'b>(
    area: &'a DrawingArea<SVGBackend<'b>, plotters::coord::Shift>,
    view: View,
    caption: &str,
    triangles: &[[Vector3<f64>; 3]],
    lo: &Vector3<f64>,
    hi: &Vector3<f64>,
) -> Result<Chart<'a, 'b>> {
    let (y_lo, y_hi) = match view {
        View::Top => (lo.y, hi.y),
        View::Side => (lo.z, hi.z),
    };
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 14))
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(40)
        .build_cartesian_2d(lo.x..hi.x, y_lo..y_hi)
        .map_err(|e| anyhow!("{e}"))?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("x [m]")
        .y_desc(match view {
            View::Top => "y [m]",
            View::Side => "z [m]",
        })
        .draw()
        .map_err(|e| anyhow!("{e}"))?;
    let shade = RGBColor(90, 90, 90).mix(0.12).filled();
    let inside = |t: &&[Vector3<f64>; 3]| {
        let (a, b): (Vec<f64>, Vec<f64>) = t.iter().map(|p| view.project(p)).unzip();
        let (a_lo, a_hi) = (
            a.iter().copied().fold(f64::INFINITY, f64::min),
            a.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        );
        let (b_lo, b_hi) = (
            b.iter().copied().fold(f64::INFINITY, f64::min),
            b.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        );
        a_hi >= lo.x && a_lo <= hi.x && b_hi >= y_lo && b_lo <= y_hi
    };
    chart
        .draw_series(
            triangles.iter().filter(inside).map(|t| {
                Polygon::new(t.iter().map(|p| view.project(p)).collect::<Vec<_>>(), shade)
            }),
        )
        .map_err(|e| anyhow!("{e}"))?;
    Ok(chart)
}

/// One skill's demonstrations for [`demos_svg`]: its name, the kitchen as the skill sees
/// it, and each demonstration's TCP path (base frame).
#[derive(Debug)]
pub struct DemoPanel<'a> {
    /// The skill's name.
    pub name: &'a str,
    /// The kitchen at the skill's start.
    pub posed: &'a PosedScene,
    /// The TCP positions of each demonstration.
    pub paths: Vec<Vec<Point3<f64>>>,
}

/// The paper's Fig. 16 in simulation: per skill (one row each), the top and side views of
/// its kitchen with every demonstration's TCP path (one colour per demonstration, the start
/// a dot, the goal a cross), each row framed on its paths with 20 cm around; an error when a
/// skill has no finite path.
pub fn demos_svg(title: &str, skills: &[DemoPanel<'_>]) -> Result<String> {
    let rows = skills.len().max(1);
    let mut svg = String::new();
    {
        let root =
            SVGBackend::with_string(&mut svg, (1100, 40 + 420 * rows as u32)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
        let root = root
            .titled(title, ("sans-serif", 18))
            .map_err(|e| anyhow!("{e}"))?;
        let panels = root.split_evenly((rows, 2));
        for (k, skill) in skills.iter().enumerate() {
            let mut lo = Vector3::repeat(f64::INFINITY);
            let mut hi = Vector3::repeat(f64::NEG_INFINITY);
            for p in skill.paths.iter().flatten() {
                lo = lo.inf(&p.coords);
                hi = hi.sup(&p.coords);
            }
            if !lo.iter().chain(hi.iter()).all(|v| v.is_finite()) {
                return Err(anyhow!(
                    "{}: no path to frame, or a non-finite one",
                    skill.name
                ));
            }
            let centre = (lo + hi) / 2.0;
            let half = ((hi - lo) / 2.0).max() + 0.2;
            let (lo, hi) = (centre.add_scalar(-half), centre.add_scalar(half));
            let triangles: Vec<[Vector3<f64>; 3]> = skill
                .posed
                .parts()
                .iter()
                .flat_map(|p| p.triangles(6))
                .collect();
            for (c, view) in [View::Top, View::Side].into_iter().enumerate() {
                let caption = format!("{}: {}", skill.name, view.title());
                let area = &panels[2 * k + c];
                let mut chart = scene_panel(area, view, &caption, &triangles, &lo, &hi)?;
                for (d, path) in skill.paths.iter().enumerate() {
                    let colour = Palette99::pick(d).to_rgba();
                    let line: Vec<(f64, f64)> =
                        path.iter().map(|p| view.project(&p.coords)).collect();
                    chart
                        .draw_series(LineSeries::new(
                            line.iter().copied(),
                            colour.stroke_width(2),
                        ))
                        .map_err(|e| anyhow!("{e}"))?;
                    if let (Some(a), Some(b)) = (line.first(), line.last()) {
                        chart
                            .draw_series([Circle::new(*a, 4, colour.filled())])
                            .map_err(|e| anyhow!("{e}"))?;
                        chart
                            .draw_series([Cross::new(*b, 5, colour.stroke_width(2))])
                            .map_err(|e| anyhow!("{e}"))?;
                    }
                }
            }
        }
        root.present().map_err(|e| anyhow!("{e}"))?;
    }
    Ok(svg)
}
