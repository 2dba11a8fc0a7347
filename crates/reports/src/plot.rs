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

/// One panel of [`lines_svg`]: a title, the y axis's label, whether it is logarithmic, and
/// named series of `(x, y)` points.
#[derive(Debug, Clone, PartialEq)]
pub struct LinePanel {
    /// Caption.
    pub title: String,
    /// The y axis's label.
    pub y_label: String,
    /// A log-scale y axis (non-positive values are left out).
    pub log: bool,
    /// The series.
    pub series: Vec<(String, Vec<(f64, f64)>)>,
}

/// Panels of line series stacked above each other over one x range, with dashed vertical
/// marks at `marks` (e.g. the moments of pushes); an error when a panel has no finite point.
pub fn lines_svg(x_label: &str, panels: &[LinePanel], marks: &[f64]) -> Result<String> {
    let colours = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
    ];
    let finite = |p: &LinePanel| -> Vec<(f64, f64)> {
        p.series
            .iter()
            .flat_map(|(_, s)| s.iter().copied())
            .filter(|(x, y)| x.is_finite() && y.is_finite() && (!p.log || *y > 0.0))
            .collect()
    };
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (900, 280 * panels.len().max(1) as u32))
            .into_drawing_area();
        root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
        let areas = root.split_evenly((panels.len().max(1), 1));
        for (panel, area) in panels.iter().zip(areas.iter()) {
            let pts = finite(panel);
            if pts.is_empty() {
                return Err(anyhow!("panel {:?} has no point to draw", panel.title));
            }
            let (x0, x1) = pts
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
                    (a.min(p.0), b.max(p.0))
                });
            let (y0, y1) = pts
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
                    (a.min(p.1), b.max(p.1))
                });
            let x1 = if x1 > x0 { x1 } else { x0 + 1.0 };
            let mut builder = ChartBuilder::on(area);
            builder
                .caption(&panel.title, ("sans-serif", 14))
                .margin(10)
                .x_label_area_size(32)
                .y_label_area_size(60);
            macro_rules! draw {
                ($chart:expr, $lo:expr, $hi:expr) => {{
                    let mut chart = $chart;
                    chart
                        .configure_mesh()
                        .x_desc(x_label)
                        .y_desc(panel.y_label.as_str())
                        .draw()
                        .map_err(|e| anyhow!("{e}"))?;
                    for &m in marks {
                        chart
                            .draw_series(DashedLineSeries::new(
                                [(m, $lo), (m, $hi)],
                                4,
                                4,
                                BLACK.mix(0.5).stroke_width(1),
                            ))
                            .map_err(|e| anyhow!("{e}"))?;
                    }
                    for ((name, s), colour) in panel.series.iter().zip(colours.iter().cycle()) {
                        let line: Vec<(f64, f64)> = s
                            .iter()
                            .copied()
                            .filter(|(x, y)| {
                                x.is_finite() && y.is_finite() && (!panel.log || *y > 0.0)
                            })
                            .collect();
                        chart
                            .draw_series(LineSeries::new(line, colour.stroke_width(2)))
                            .map_err(|e| anyhow!("{e}"))?
                            .label(name.as_str())
                            .legend(move |(x, y)| {
                                PathElement::new([(x, y), (x + 16, y)], colour.stroke_width(2))
                            });
                    }
                    chart
                        .configure_series_labels()
                        .background_style(WHITE.mix(0.8))
                        .border_style(BLACK)
                        .draw()
                        .map_err(|e| anyhow!("{e}"))?;
                }};
            }
            if panel.log {
                let (lo, hi) = (y0 / 2.0, y1 * 2.0);
                draw!(
                    builder
                        .build_cartesian_2d(x0..x1, (lo..hi).log_scale())
                        .map_err(|e| anyhow!("{e}"))?,
                    lo,
                    hi
                );
            } else {
                let pad = 0.05 * (y1 - y0).abs().max(1e-12);
                let (lo, hi) = (y0 - pad, y1 + pad);
                draw!(
                    builder
                        .build_cartesian_2d(x0..x1, lo..hi)
                        .map_err(|e| anyhow!("{e}"))?,
                    lo,
                    hi
                );
            }
        }
        root.present().map_err(|e| anyhow!("{e}"))?;
    }
    Ok(svg)
}

#[cfg(test)]
mod line_tests {
    use super::*;

    #[test]
    fn line_panels_draw_their_series_and_refuse_an_empty_one() {
        let panel = |log: bool, ys: Vec<f64>| LinePanel {
            title: "d".into(),
            y_label: "m".into(),
            log,
            series: vec![(
                "joints".into(),
                ys.iter().enumerate().map(|(i, y)| (i as f64, *y)).collect(),
            )],
        };
        let svg = lines_svg(
            "t",
            &[
                panel(true, vec![1.0, 0.1, 0.01]),
                panel(false, vec![0.0, 1.0]),
            ],
            &[1.0],
        )
        .unwrap();
        assert!(svg.contains("joints") && svg.contains("<svg"));
        // A log panel with no positive value has nothing to draw.
        assert!(lines_svg("t", &[panel(true, vec![0.0, -1.0])], &[]).is_err());
    }
}
