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

pub fn regret_svg(path: &Path, summary: &Summary, interactions: usize) -> Result<()> {
    let root = SVGBackend::new(path, (900, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(plot_error)?;
    let top = summary
        .conditions
        .iter()
        .flat_map(|c| c.regret.iter().copied())
        .fold(1.0, f64::max)
        * 1.1;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "REG(k): interactions with an uninformative style",
            ("sans-serif", 22),
        )
        .margin(16)
        .x_label_area_size(44)
        .y_label_area_size(56)
        .build_cartesian_2d(1f64..interactions.max(2) as f64, 0f64..top)
        .map_err(plot_error)?;
    chart
        .configure_mesh()
        .x_desc("interaction k")
        .y_desc("REG(k), mean over participants")
        .draw()
        .map_err(plot_error)?;
    for c in &summary.conditions {
        let line = colour(c.condition);
        chart
            .draw_series(LineSeries::new(
                c.regret
                    .iter()
                    .enumerate()
                    .map(|(k, v)| ((k + 1) as f64, *v)),
                line.stroke_width(2),
            ))
            .map_err(plot_error)?
            .label(c.condition.label())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], line.stroke_width(2))
            });
        if c.condition == StudyCondition::NoAssist
            && let Some(fit) = metrics::log_fit(&c.regret)
        {
            chart
                .draw_series(DashedLineSeries::new(
                    (1..=interactions).map(|k| (k as f64, fit.a + fit.b * (k as f64).ln())),
                    6,
                    4,
                    BLACK.stroke_width(1),
                ))
                .map_err(plot_error)?
                .label(format!(
                    "No Assist fit {:.2} + {:.2} ln k (R² {:.2})",
                    fit.a, fit.b, fit.r_squared
                ))
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
        }
    }
    legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
    root.present().map_err(plot_error)
}

pub fn success_svg(path: &Path, summary: &Summary) -> Result<()> {
    let mut groups: Vec<(String, Vec<(StudyCondition, f64)>)> = summary
        .layouts
        .iter()
        .enumerate()
        .map(|(l, name)| {
            (
                format!("part 1: {name}"),
                summary
                    .conditions
                    .iter()
                    .map(|c| (c.condition, metrics::mean(&c.success_part1[l])))
                    .collect(),
            )
        })
        .collect();
    groups.push((
        "part 3".into(),
        summary
            .conditions
            .iter()
            .map(|c| (c.condition, metrics::mean(&c.success_part3)))
            .collect(),
    ));
    let root = SVGBackend::new(path, (900, 520)).into_drawing_area();
    root.fill(&WHITE).map_err(plot_error)?;
    let n = groups.len() as f64;
    let labels: Vec<String> = groups.iter().map(|g| g.0.clone()).collect();
    let mut chart = ChartBuilder::on(&root)
        .caption("Success Rate per layout and condition", ("sans-serif", 22))
        .margin(16)
        .x_label_area_size(40)
        .y_label_area_size(56)
        // Head-room above 100 % for the legend.
        .build_cartesian_2d(0f64..n, 0f64..125f64)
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
        .y_desc("success rate (%)")
        .draw()
        .map_err(plot_error)?;
    let per_group = summary.conditions.len().max(1) as f64;
    let width = 0.8 / per_group;
    for (g, (_, bars)) in groups.iter().enumerate() {
        for (b, (condition, value)) in bars.iter().enumerate() {
            let x0 = g as f64 + 0.1 + width * b as f64;
            let series = chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(x0, 0.0), (x0 + width * 0.9, 100.0 * value)],
                    colour(*condition).filled(),
                )))
                .map_err(plot_error)?;
            if g == 0 {
                let fill = colour(*condition);
                series.label(condition.label()).legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 14, y + 5)], fill.filled())
                });
            }
        }
    }
    legend(&mut chart, SeriesLabelPosition::UpperRight)?;
    root.present().map_err(plot_error)
}
