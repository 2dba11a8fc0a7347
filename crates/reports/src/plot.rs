//! SVG figures: a 2-D vector field as streamlines, with demonstrations and reproductions.

use anyhow::{Result, anyhow};
use fields::{DistanceField, Trajectory, Vector, VectorField};
use metrics::sdf::{Grid2, level_set};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use scenario::skill::{Extent, velocity_or_zero};

/// Streamlines of `field` over the padded extent (gray), demonstrations (black) and
/// reproductions (blue), as SVG.
pub fn field_svg<F: VectorField<2>>(
    title: &str,
    field: &F,
    ext: &Extent,
    demos: &[&Trajectory],
    reproductions: &[Trajectory],
) -> Result<String> {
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
        streamlines(&mut chart, field, (x0, x1, y0, y1), ext.size / 150.0)?;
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
    Ok(svg)
}

type Chart<'a, 'b> = ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Streamlines of `field` (gray): from a 24 × 24 grid of seeds over `bounds`, follow the
/// normalised direction for 25 steps of length `h`; a dot marks each end (the flow goes there).
fn streamlines<F: VectorField<2>>(
    chart: &mut Chart<'_, '_>,
    field: &F,
    (x0, x1, y0, y1): (f64, f64, f64, f64),
    h: f64,
) -> Result<()> {
    let seeds = 24;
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
            chart
                .draw_series(std::iter::once(Circle::new((p.x, p.y), 2, gray.filled())))
                .map_err(|e| anyhow!("{e}"))?;
        }
    }
    Ok(())
}

/// What the avoidance figure shows besides the field.
pub struct AvoidFigure<'a> {
    /// Title.
    pub title: &'a str,
    /// Plot bounds (the padded extent).
    pub extent: &'a Extent,
    /// The obstacle's zero level set (filled red), dataset units.
    pub obstacle: &'a [Vec<Vector<2>>],
    /// The learned field's zero level set (dark red outline).
    pub learned_outline: &'a [Vec<Vector<2>>],
    /// Base rollouts (gray dashes in the field, gray speed curves).
    pub base: &'a [Trajectory],
    /// Modulated rollouts (blue).
    pub modulated: &'a [Trajectory],
    /// Speed profiles `(t, ‖f‖)` of the base rollouts.
    pub base_speed: &'a [Vec<(f64, f64)>],
    /// Speed profiles of the modulated rollouts.
    pub modulated_speed: &'a [Vec<(f64, f64)>],
}

/// The modulated field as streamlines with the obstacle, base and modulated rollouts, and the
/// rollouts' speed profiles below (the paper's Fig. 6/9), as SVG.
pub fn avoid_svg<F: VectorField<2>>(field: &F, fig: &AvoidFigure<'_>) -> Result<String> {
    let ext = fig.extent;
    let pad = 0.25 * ext.size;
    let (mut x0, mut x1, mut y0, mut y1) = (
        ext.lo[0] - pad,
        ext.hi[0] + pad,
        ext.lo[1] - pad,
        ext.hi[1] + pad,
    );
    // Widen to every rollout (with a margin), but never beyond one extent on each side.
    for r in fig.modulated.iter().chain(fig.base) {
        for p in r.states().iter() {
            let m = 0.02 * ext.size;
            x0 = x0.min(p[0] - m).max(ext.lo[0] - ext.size);
            x1 = x1.max(p[0] + m).min(ext.hi[0] + ext.size);
            y0 = y0.min(p[1] - m).max(ext.lo[1] - ext.size);
            y1 = y1.max(p[1] + m).min(ext.hi[1] + ext.size);
        }
    }
    let width = 800u32;
    let field_height = (width as f64 * (y1 - y0) / (x1 - x0)).clamp(300.0, 1200.0) as u32;
    let speed_height = 260u32;
    let e = |e: &dyn std::fmt::Display| anyhow!("{e}");
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (width, field_height + speed_height))
            .into_drawing_area();
        root.fill(&WHITE).map_err(|x| e(&x))?;
        let (top, bottom) = root.split_vertically(field_height);
        let mut chart = ChartBuilder::on(&top)
            .caption(fig.title, ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(40)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|x| e(&x))?;
        chart
            .configure_mesh()
            .disable_mesh()
            .draw()
            .map_err(|x| e(&x))?;
        streamlines(&mut chart, field, (x0, x1, y0, y1), ext.size / 150.0)?;
        let red = RGBColor(220, 40, 40);
        for poly in fig.obstacle {
            chart
                .draw_series(std::iter::once(Polygon::new(
                    poly.iter().map(|p| (p.x, p.y)).collect::<Vec<_>>(),
                    red.mix(0.6).filled(),
                )))
                .map_err(|x| e(&x))?;
        }
        for line in fig.learned_outline {
            chart
                .draw_series(LineSeries::new(
                    line.iter().map(|p| (p.x, p.y)),
                    RGBColor(120, 0, 0).stroke_width(1),
                ))
                .map_err(|x| e(&x))?;
        }
        let dark = RGBColor(90, 90, 90);
        for r in fig.base {
            let pts: Vec<(f64, f64)> = r.states().iter().map(|p| (p[0], p[1])).collect();
            // Dashes: every other short run of samples.
            for (k, seg) in pts.chunks(12).enumerate() {
                if k % 2 == 0 {
                    chart
                        .draw_series(LineSeries::new(seg.to_vec(), dark.stroke_width(2)))
                        .map_err(|x| e(&x))?;
                }
            }
        }
        for r in fig.modulated {
            chart
                .draw_series(LineSeries::new(
                    r.states().iter().map(|p| (p[0], p[1])),
                    BLUE.stroke_width(2),
                ))
                .map_err(|x| e(&x))?;
        }
        let t_max = fig
            .base_speed
            .iter()
            .chain(fig.modulated_speed)
            .flat_map(|c| c.iter().map(|p| p.0))
            .fold(1e-9, f64::max);
        let v_max = fig
            .base_speed
            .iter()
            .chain(fig.modulated_speed)
            .flat_map(|c| c.iter().map(|p| p.1))
            .fold(1e-9, f64::max);
        let mut speed = ChartBuilder::on(&bottom)
            .caption(
                "speed (gray: skill alone, blue: with the obstacle)",
                ("sans-serif", 14),
            )
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(40)
            .build_cartesian_2d(0.0..t_max, 0.0..1.05 * v_max)
            .map_err(|x| e(&x))?;
        speed
            .configure_mesh()
            .disable_mesh()
            .x_desc("t [s]")
            .y_desc("|f|")
            .draw()
            .map_err(|x| e(&x))?;
        for c in fig.base_speed {
            speed
                .draw_series(LineSeries::new(
                    c.iter().copied(),
                    RGBColor(150, 150, 150).stroke_width(1),
                ))
                .map_err(|x| e(&x))?;
        }
        for c in fig.modulated_speed {
            speed
                .draw_series(LineSeries::new(c.iter().copied(), BLUE.stroke_width(1)))
                .map_err(|x| e(&x))?;
        }
        root.present().map_err(|x| e(&x))?;
    }
    Ok(svg)
}

/// Learned (red) against true (black) level sets of two 2-D fields at `levels` over `grid`
/// (the zero level thicker), as a 640 × 640 SVG with optional axis names.
pub fn contours_svg(
    title: &str,
    learned: &dyn DistanceField<2>,
    truth: &dyn DistanceField<2>,
    grid: &Grid2,
    levels: &[f64],
    axes: Option<(&str, &str)>,
) -> Result<String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (640, 640)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 16))
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(40)
            .build_cartesian_2d(grid.lower.x..grid.upper.x, grid.lower.y..grid.upper.y)
            .map_err(|e| anyhow!("{e}"))?;
        let mut mesh = chart.configure_mesh();
        mesh.disable_mesh();
        if let Some((x, y)) = axes {
            mesh.x_desc(x).y_desc(y);
        }
        mesh.draw().map_err(|e| anyhow!("{e}"))?;
        for &level in levels {
            let width = if level == 0.0 { 3 } else { 1 };
            for (field, colour) in [(truth, BLACK), (learned, RED)] {
                for line in level_set(&field, grid, level)? {
                    chart
                        .draw_series(LineSeries::new(
                            line.iter().map(|p| (p.x, p.y)),
                            colour.stroke_width(width),
                        ))
                        .map_err(|e| anyhow!("{e}"))?;
                }
            }
        }
        root.present().map_err(|e| anyhow!("{e}"))?;
    }
    Ok(svg)
}

/// Grouped bars, one panel per metric: for each panel `(title, values)` with `values[s][c]` the
/// value of series `s` (named in `series`) for category `c` (named in `categories`).
pub fn bars_svg(
    categories: &[String],
    series: &[String],
    panels: &[(String, Vec<Vec<f64>>)],
) -> Result<String> {
    let colours = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
    ];
    let columns = 3usize;
    let rows = panels.len().div_ceil(columns).max(1);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (420 * columns as u32, 300 * rows as u32))
            .into_drawing_area();
        root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
        let areas = root.split_evenly((rows, columns));
        for ((title, values), area) in panels.iter().zip(areas.iter()) {
            let top = values
                .iter()
                .flatten()
                .copied()
                .filter(|v| v.is_finite())
                .fold(0.0f64, f64::max);
            let top = if top > 0.0 { top * 1.1 } else { 1.0 };
            let n = categories.len() as f64;
            let mut chart = ChartBuilder::on(area)
                .caption(title, ("sans-serif", 14))
                .margin(8)
                .x_label_area_size(30)
                .y_label_area_size(50)
                .build_cartesian_2d(-0.5..n - 0.5, 0.0..top)
                .map_err(|e| anyhow!("{e}"))?;
            let labels = categories.to_vec();
            chart
                .configure_mesh()
                .disable_x_mesh()
                .x_labels(categories.len())
                .x_label_formatter(&|x: &f64| {
                    let i = x.round();
                    if (x - i).abs() < 1e-6 && i >= 0.0 {
                        labels.get(i as usize).cloned().unwrap_or_default()
                    } else {
                        String::new()
                    }
                })
                .x_label_style(("sans-serif", 10))
                .draw()
                .map_err(|e| anyhow!("{e}"))?;
            let width = 0.8 / series.len().max(1) as f64;
            for (s, (name, colour)) in series.iter().zip(colours.iter().cycle()).enumerate() {
                let bars = values.get(s).cloned().unwrap_or_default();
                chart
                    .draw_series(bars.iter().enumerate().filter(|(_, v)| v.is_finite()).map(
                        |(c, &v)| {
                            let x0 = c as f64 - 0.4 + s as f64 * width;
                            Rectangle::new([(x0, 0.0), (x0 + width, v)], colour.filled())
                        },
                    ))
                    .map_err(|e| anyhow!("{e}"))?
                    .label(name.as_str())
                    .legend(move |(x, y)| {
                        Rectangle::new([(x, y - 4), (x + 8, y + 4)], colour.filled())
                    });
            }
            chart
                .configure_series_labels()
                .border_style(BLACK)
                .background_style(WHITE.mix(0.8))
                .draw()
                .map_err(|e| anyhow!("{e}"))?;
        }
        root.present().map_err(|e| anyhow!("{e}"))?;
    }
    Ok(svg)
}
