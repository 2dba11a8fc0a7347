//! SVG figures: a 2-D vector field as streamlines, with demonstrations and reproductions.

use std::path::Path;

use anyhow::{Result, anyhow};
use fields::{Trajectory, Vector, VectorField};
use plotters::prelude::*;

use crate::skill::{Extent, velocity_or_zero};

/// Streamlines of `field` over the padded extent (gray), demonstrations (black) and
/// reproductions (blue), written as SVG to `path`.
pub fn field_svg<F: VectorField<2>>(
    path: &Path,
    title: &str,
    field: &F,
    ext: &Extent,
    demos: &[&Trajectory],
    reproductions: &[Trajectory],
) -> Result<()> {
    let pad = 0.25 * ext.size;
    let (x0, x1, y0, y1) = (
        ext.lo[0] - pad,
        ext.hi[0] + pad,
        ext.lo[1] - pad,
        ext.hi[1] + pad,
    );
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(
            &mut svg,
            (
                800,
                (800.0 * (y1 - y0) / (x1 - x0)).clamp(300.0, 1200.0) as u32,
            ),
        )
        .into_drawing_area();
        root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 20))
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(40)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| anyhow!("{e}"))?;
        chart
            .configure_mesh()
            .disable_mesh()
            .draw()
            .map_err(|e| anyhow!("{e}"))?;
        // Streamlines: from a grid of seeds, follow the normalised direction for a fixed length.
        let seeds = 24;
        let h = ext.size / 150.0;
        let gray = RGBColor(170, 170, 170);
        for i in 0..seeds {
            for j in 0..seeds {
                let mut p = Vector::<2>::new(
                    x0 + (x1 - x0) * (i as f64 + 0.5) / seeds as f64,
                    y0 + (y1 - y0) * (j as f64 + 0.5) / seeds as f64,
                );
                let mut line = vec![(p.x, p.y)];
                for _ in 0..25 {
                    let v = velocity_or_zero(field, &p);
                    let n = v.norm();
                    if n < 1e-12 {
                        break;
                    }
                    p += v / n * h;
                    line.push((p.x, p.y));
                }
                chart
                    .draw_series(LineSeries::new(line, gray.stroke_width(1)))
                    .map_err(|e| anyhow!("{e}"))?;
                // A dot marks where each streamline ends: the flow goes towards it.
                chart
                    .draw_series(std::iter::once(Circle::new((p.x, p.y), 2, gray.filled())))
                    .map_err(|e| anyhow!("{e}"))?;
            }
        }
        for d in demos {
            chart
                .draw_series(LineSeries::new(
                    d.states().iter().map(|p| (p[0], p[1])),
                    BLACK.stroke_width(2),
                ))
                .map_err(|e| anyhow!("{e}"))?;
        }
        for r in reproductions {
            chart
                .draw_series(LineSeries::new(
                    r.states().iter().map(|p| (p[0], p[1])),
                    BLUE.stroke_width(2),
                ))
                .map_err(|e| anyhow!("{e}"))?;
        }
        root.present().map_err(|e| anyhow!("{e}"))?;
    }
    crate::files::write_atomic(path, svg.as_bytes())?;
    Ok(())
}
