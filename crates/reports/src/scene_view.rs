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
            let (y_lo, y_hi) = match view {
                View::Top => (lo.y, hi.y),
                View::Side => (lo.z, hi.z),
            };
            let mut chart = ChartBuilder::on(area)
                .caption(view.title(), ("sans-serif", 14))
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
            // Triangles whose projected box misses the frame are left out of the file.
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
                .draw_series(triangles.iter().filter(inside).map(|t| {
                    Polygon::new(t.iter().map(|p| view.project(p)).collect::<Vec<_>>(), shade)
                }))
                .map_err(|e| anyhow!("{e}"))?;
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
