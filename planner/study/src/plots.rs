//! The study's figures as SVG (plotters): REG(k) per condition with the log fit for
//! No Assist, and success-rate bars per layout and condition.

use super::StudyCondition;
use super::metrics;
use super::report::Summary;
use anyhow::{Result, anyhow};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use std::path::Path;

fn colour(condition: StudyCondition) -> RGBColor {
    match condition {
        StudyCondition::NoAssist => RGBColor(120, 120, 120),
        StudyCondition::Written => RGBColor(230, 159, 0),
        StudyCondition::Ours => RGBColor(0, 114, 178),
        StudyCondition::OursWritten => RGBColor(0, 158, 115),
        StudyCondition::OursAdaptive => RGBColor(86, 180, 233),
        StudyCondition::OursAutoWritten => RGBColor(204, 121, 167),
        StudyCondition::OursAdaptiveAutoWritten => RGBColor(213, 94, 0),
    }
}

fn plot_error(e: impl std::fmt::Display) -> anyhow::Error {
    anyhow!("drawing the plot: {e}")
}

/// Draws the legend at `position`.
fn legend<'a, DB: DrawingBackend + 'a>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    position: SeriesLabelPosition,
) -> Result<()> {
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(plot_error)
}

/// Mean and standard error of `values` (s.e. 0 for fewer than two).
fn mean_and_error(values: &[f64]) -> (f64, f64) {
    let n = values.len();
    let mean = metrics::mean(values);
    if n < 2 {
        return (mean, 0.0);
    }
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    (mean, (var / n as f64).sqrt())
}

/// REG(k) per condition on the headline layout: the mean over participants with a band
/// of ± one standard error, n in the legend, and No Assist's log fit dashed as in the
/// legend.
pub fn regret_svg(path: &Path, summary: &Summary, interactions: usize) -> Result<()> {
    let root = SVGBackend::new(path, (900, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(plot_error)?;
    let k_max = interactions.max(2);
    let bands: Vec<Vec<(f64, f64)>> = summary
        .conditions
        .iter()
        .map(|c| {
            (0..k_max)
                .map(|k| {
                    let at_k: Vec<f64> = c
                        .regret_curves
                        .iter()
                        .filter_map(|curve| curve.get(k).copied())
                        .collect();
                    mean_and_error(&at_k)
                })
                .collect()
        })
        .collect();
    let top = bands
        .iter()
        .flatten()
        .map(|(m, e)| m + e)
        .fold(1.0, f64::max)
        .max(k_max as f64 * 0.1)
        * 1.1;
    let layout = summary
        .layouts
        .get(summary.regret_layout)
        .cloned()
        .unwrap_or_default();
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("REG(k) at the {layout} layout: reaches with an uninformative input"),
            ("sans-serif", 22),
        )
        .margin(16)
        .x_label_area_size(44)
        .y_label_area_size(56)
        .build_cartesian_2d(1f64..k_max as f64, 0f64..top)
        .map_err(plot_error)?;
    chart
        .configure_mesh()
        .x_desc("reach k")
        .y_desc("REG(k), mean ± s.e. over participants")
        .x_label_formatter(&|x| format!("{}", x.round() as i64))
        .y_label_formatter(&|y| format!("{}", y.round() as i64))
        .draw()
        .map_err(plot_error)?;
    for (c, band) in summary.conditions.iter().zip(&bands) {
        let line = colour(c.condition);
        let upper = band
            .iter()
            .enumerate()
            .map(|(k, (m, e))| ((k + 1) as f64, m + e));
        let lower = band
            .iter()
            .enumerate()
            .rev()
            .map(|(k, (m, e))| ((k + 1) as f64, m - e));
        chart
            .draw_series(std::iter::once(Polygon::new(
                upper.chain(lower).collect::<Vec<_>>(),
                line.mix(0.18).filled(),
            )))
            .map_err(plot_error)?;
        chart
            .draw_series(LineSeries::new(
                band.iter()
                    .enumerate()
                    .map(|(k, (m, _))| ((k + 1) as f64, *m)),
                line.stroke_width(2),
            ))
            .map_err(plot_error)?
            .label(format!(
                "{} (n = {})",
                c.condition.label(),
                c.regret_curves.len()
            ))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], line.stroke_width(2))
            });
        if c.condition == StudyCondition::NoAssist
            && let Some(fit) = metrics::log_fit(&c.regret)
        {
            chart
                .draw_series(DashedLineSeries::new(
                    (1..=k_max).map(|k| (k as f64, fit.a + fit.b * (k as f64).ln())),
                    6,
                    4,
                    BLACK.stroke_width(1),
                ))
                .map_err(plot_error)?
                .label(format!(
                    "No Assist fit {:.2} + {:.2} ln k (R² {:.2})",
                    fit.a, fit.b, fit.r_squared
                ))
                .legend(|(x, y)| {
                    // Dashed, as the fit is drawn.
                    EmptyElement::at((x, y))
                        + PathElement::new(vec![(0, 0), (6, 0)], BLACK)
                        + PathElement::new(vec![(10, 0), (16, 0)], BLACK)
                });
        }
    }
    legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
    root.present().map_err(plot_error)
}

/// A group of bars: its label, and per condition the per-participant values.
type BarGroup = (String, Vec<(StudyCondition, Vec<f64>)>);

/// Success Rate per layout and condition: the mean over participants with ± one
/// standard error, n in the legend, on an axis that ends at 100 %.
pub fn success_svg(path: &Path, summary: &Summary) -> Result<()> {
    let mut groups: Vec<BarGroup> = summary
        .layouts
        .iter()
        .enumerate()
        .map(|(l, name)| {
            (
                format!("part 1: {name}"),
                summary
                    .conditions
                    .iter()
                    .map(|c| (c.condition, c.success_part1[l].clone()))
                    .collect(),
            )
        })
        .collect();
    groups.push((
        "part 3".into(),
        summary
            .conditions
            .iter()
            .map(|c| (c.condition, c.success_part3.clone()))
            .collect(),
    ));
    let root = SVGBackend::new(path, (900, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(plot_error)?;
    let (plot, key) = root.split_vertically(490);
    let n = groups.len() as f64;
    let labels: Vec<String> = groups.iter().map(|g| g.0.clone()).collect();
    let mut chart = ChartBuilder::on(&plot)
        .caption("Success Rate per layout and condition", ("sans-serif", 22))
        .margin(16)
        .x_label_area_size(40)
        .y_label_area_size(64)
        .build_cartesian_2d(0f64..n, 0f64..100f64)
        .map_err(plot_error)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(groups.len() * 2 + 1)
        .x_label_formatter(&|x| {
            let centre = x - x.floor();
            if (centre - 0.5).abs() < 1e-6 {
                labels.get(x.floor() as usize).cloned().unwrap_or_default()
            } else {
                String::new()
            }
        })
        .y_label_formatter(&|y| format!("{}", y.round() as i64))
        .y_desc("reaches with fewer inputs than the average (%)")
        .draw()
        .map_err(plot_error)?;
    let per_group = summary.conditions.len().max(1) as f64;
    let width = 0.8 / per_group;
    for (g, (_, bars)) in groups.iter().enumerate() {
        for (b, (condition, values)) in bars.iter().enumerate() {
            let (mean, error) = mean_and_error(values);
            let x0 = g as f64 + 0.1 + width * b as f64;
            let centre = x0 + width * 0.45;
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(x0, 0.0), (x0 + width * 0.9, 100.0 * mean)],
                    colour(*condition).filled(),
                )))
                .map_err(plot_error)?;
            let (low, high) = (
                (100.0 * (mean - error)).max(0.0),
                (100.0 * (mean + error)).min(100.0),
            );
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(centre, low), (centre, high)],
                    BLACK.stroke_width(1),
                )))
                .map_err(plot_error)?;
        }
    }
    // The key below the plot, so that no bar hides behind it.
    let mut x = 70;
    for c in &summary.conditions {
        let fill = colour(c.condition);
        key.draw(&Rectangle::new([(x, 24), (x + 14, 36)], fill.filled()))
            .map_err(plot_error)?;
        let label = format!("{} (n = {})", c.condition.label(), c.success_part3.len());
        key.draw(&Text::new(label.clone(), (x + 20, 24), ("sans-serif", 15)))
            .map_err(plot_error)?;
        x += 40 + 8 * label.chars().count() as i32;
    }
    key.draw(&Text::new(
        "bars: mean over participants; whiskers: ± one standard error",
        (70, 48),
        ("sans-serif", 13),
    ))
    .map_err(plot_error)?;
    root.present().map_err(plot_error)
}
