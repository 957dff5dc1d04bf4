//! `convey-robot step-response`: the control tick's answer to a step in the commanded
//! twist, on the kinematic arm from home. The operator pushes the stick to a steady
//! speed along +y, holds it, then lets go of the deadman (a stop). Reports the tip's
//! speed and acceleration and the joints' largest jerk over time, as CSV and as an
//! SVG figure (the README's).

use anyhow::{Context, Result, anyhow};
use convey_arm::{DOF, Joints};
use convey_math::Vector;
use convey_robot::arm_control::Motion;
use convey_robot::backend::Measured;
use convey_robot::config::RobotConfig;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// `convey-robot step-response`'s options.
#[derive(Clone, Debug, clap::Args)]
pub struct StepResponseArgs {
    /// The robot configuration whose limits to use (default: the built-in one).
    #[arg(long)]
    pub robot_config: Option<PathBuf>,
    /// The commanded speed of the step (m/s).
    #[arg(long, default_value_t = 0.25)]
    pub speed: f64,
    /// Write the figure here (SVG).
    #[arg(long, default_value = "step-response.svg")]
    pub out: PathBuf,
    /// Also write the samples here (CSV).
    #[arg(long)]
    pub csv: Option<PathBuf>,
}

/// When the step starts and ends (s); the run lasts until `END`.
const STEP_START: f64 = 0.05;
const STEP_END: f64 = 0.65;
const END: f64 = 1.0;

/// One control tick of the response.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    /// Time since the start (s).
    pub t: f64,
    /// The commanded speed (m/s).
    pub commanded: f64,
    /// The tip's speed (m/s).
    pub speed: f64,
    /// The tip's acceleration, the norm of its rate of change of velocity (m/s²).
    pub acceleration: f64,
    /// The largest joint jerk this tick (rad/s³).
    pub joint_jerk: f64,
}

/// The response of the control tick under `config` to a step of `speed` (m/s).
pub fn simulate(config: &RobotConfig, speed: f64) -> Result<Vec<Sample>> {
    if !(speed.is_finite() && speed > 0.0) {
        return Err(anyhow!("--speed must be > 0 (got {speed})"));
    }
    let chain = config.chain()?;
    let home = config.home_joints(&chain)?;
    let mut controller = config.controller(chain, home);
    let dt = 1.0 / config.rate_hz;
    let (mut q, mut qd): (Joints, Joints) = (home, [0.0; DOF]);
    let mut qdd = [0.0; DOF];
    let tip = |c: &convey_robot::arm_control::ArmController, q: &Joints| {
        let p = c.chain.forward(q).tip.translation.vector;
        Vector::new3(p.x, p.y, p.z)
    };
    let mut position = tip(&controller, &q);
    let mut velocity = Vector::zeros(3);
    let ticks = (END / dt).round() as usize;
    let mut samples = Vec::with_capacity(ticks);
    for k in 0..ticks {
        let t = k as f64 * dt;
        let pushed = (STEP_START..STEP_END).contains(&t);
        let motion = if pushed {
            Motion::Follow {
                linear: Vector::new3(0.0, speed, 0.0),
                angular: [0.0; 3],
                speed_scale: 1.0,
            }
        } else {
            Motion::Rest
        };
        let measured = Measured {
            q,
            qd,
            refused: None,
            known: true,
        };
        let step = controller.step(&measured, motion, dt);
        let mut joint_jerk: f64 = 0.0;
        for i in 0..DOF {
            let acceleration = (step.qd[i] - qd[i]) / dt;
            joint_jerk = joint_jerk.max(((acceleration - qdd[i]) / dt).abs());
            qdd[i] = acceleration;
            q[i] += step.qd[i] * dt;
        }
        qd = step.qd;
        let next = tip(&controller, &q);
        let next_velocity = (next - position) * (1.0 / dt);
        samples.push(Sample {
            t,
            commanded: if pushed { speed } else { 0.0 },
            speed: next_velocity.norm(),
            acceleration: (next_velocity - velocity).norm() / dt,
            joint_jerk,
        });
        position = next;
        velocity = next_velocity;
    }
    Ok(samples)
}

/// Runs `convey-robot step-response`.
pub fn run(args: StepResponseArgs) -> Result<()> {
    let config: RobotConfig = convey_node::load_config(args.robot_config.as_deref())?;
    let samples = simulate(&config, args.speed)?;
    if let Some(path) = &args.csv {
        let mut text =
            String::from("t_s,commanded_m_s,speed_m_s,acceleration_m_s2,joint_jerk_rad_s3\n");
        for s in &samples {
            text.push_str(&format!(
                "{:.4},{:.6},{:.6},{:.6},{:.3}\n",
                s.t, s.commanded, s.speed, s.acceleration, s.joint_jerk
            ));
        }
        std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))?;
    }
    figure(&args.out, &samples, &config)?;
    let settle = samples
        .iter()
        .find(|s| s.t >= STEP_START && (s.speed - args.speed).abs() < 0.01 * args.speed)
        .map(|s| s.t - STEP_START);
    let stop = samples
        .iter()
        .find(|s| s.t >= STEP_END && s.speed < 1e-4)
        .map(|s| s.t - STEP_END);
    let peak = |f: fn(&Sample) -> f64| samples.iter().map(f).fold(0.0, f64::max);
    println!(
        "step to {:.3} m/s: within 1 % after {}, stopped {} after release; peak tip \
         acceleration {:.2} m/s², peak joint jerk {:.0} rad/s³ (bound {:.0}); wrote {}",
        args.speed,
        settle.map_or("never".into(), |t| format!("{:.3} s", t)),
        stop.map_or("never".into(), |t| format!("{:.3} s", t)),
        peak(|s| s.acceleration),
        peak(|s| s.joint_jerk),
        config.joint_max_jerk,
        args.out.display()
    );
    Ok(())
}

fn plot_error(e: impl std::fmt::Display) -> anyhow::Error {
    anyhow!("drawing the step response: {e}")
}

/// Three panels over time: commanded and tip speed, tip acceleration, largest joint
/// jerk against its bound.
fn figure(path: &Path, samples: &[Sample], config: &RobotConfig) -> Result<()> {
    let root = SVGBackend::new(path, (900, 780)).into_drawing_area();
    root.fill(&WHITE).map_err(plot_error)?;
    let panels = root.split_evenly((3, 1));
    let blue = RGBColor(0, 114, 178);
    let orange = RGBColor(213, 94, 0);
    let grey = RGBColor(120, 120, 120);
    let top_speed = samples
        .iter()
        .map(|s| s.commanded.max(s.speed))
        .fold(0.0, f64::max);
    let top_acceleration = samples.iter().map(|s| s.acceleration).fold(0.0, f64::max);
    let braking = format!(
        "tip acceleration (following limit dashed; a stop may brake at up to {} m/s²)",
        config.stop_deceleration
    );
    let rows: [(&str, &str, f64); 3] = [
        (
            "tip speed: commanded (grey) and realised (blue)",
            "m/s",
            top_speed,
        ),
        (
            braking.as_str(),
            "m/s²",
            top_acceleration.max(config.max_acceleration),
        ),
        (
            "largest joint jerk (bound dashed)",
            "rad/s³",
            config.joint_max_jerk,
        ),
    ];
    for (row, (panel, (title, unit, top))) in panels.iter().zip(rows).enumerate() {
        let mut chart = ChartBuilder::on(panel)
            .caption(title, ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(32)
            .y_label_area_size(60)
            .build_cartesian_2d(0f64..END, 0f64..top * 1.1)
            .map_err(plot_error)?;
        chart
            .configure_mesh()
            .x_desc("time (s)")
            .y_desc(unit)
            .draw()
            .map_err(plot_error)?;
        let value = |s: &Sample| match row {
            0 => s.speed,
            1 => s.acceleration,
            _ => s.joint_jerk,
        };
        if row == 0 {
            chart
                .draw_series(LineSeries::new(
                    samples.iter().map(|s| (s.t, s.commanded)),
                    grey.stroke_width(2),
                ))
                .map_err(plot_error)?;
        } else {
            let limit = if row == 1 {
                config.max_acceleration
            } else {
                config.joint_max_jerk
            };
            chart
                .draw_series(DashedLineSeries::new(
                    [(0.0, limit), (END, limit)],
                    6,
                    4,
                    orange.stroke_width(1),
                ))
                .map_err(plot_error)?;
        }
        chart
            .draw_series(LineSeries::new(
                samples.iter().map(|s| (s.t, value(s))),
                blue.stroke_width(2),
            ))
            .map_err(plot_error)?;
    }
    root.present().map_err(plot_error)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The default limits' step response: the tip reaches the commanded speed without
    /// overshoot, its acceleration stays within the Cartesian limit while following,
    /// no joint's jerk passes its bound, and after the release the arm comes to rest.
    #[test]
    fn the_step_response_is_smooth_and_settles() {
        let config = RobotConfig::default();
        let samples = simulate(&config, 0.25).unwrap();
        let following: Vec<_> = samples
            .iter()
            .filter(|s| s.t >= STEP_START && s.t < STEP_END)
            .collect();
        let reached = following.iter().find(|s| (s.speed - 0.25).abs() < 0.0025);
        let reached_at = reached.expect("reaches the commanded speed").t - STEP_START;
        // Trapezoid in acceleration: v/a + a/j = 0.125 + 0.1 s, a little more for
        // the joints' tracking.
        assert!(
            (0.2..0.3).contains(&reached_at),
            "reached after {reached_at} s"
        );
        for s in &following {
            assert!(s.speed <= 0.25 * 1.01, "{} m/s at {} s", s.speed, s.t);
            assert!(s.acceleration <= config.max_acceleration * 1.05);
        }
        for s in &samples {
            assert!(s.joint_jerk <= config.joint_max_jerk * (1.0 + 1e-9));
        }
        let last = samples.last().unwrap();
        assert!(last.speed < 1e-6, "still moving at {} m/s", last.speed);
    }

    #[test]
    fn a_speed_that_is_not_positive_is_refused() {
        let config = RobotConfig::default();
        assert!(simulate(&config, 0.0).is_err());
        assert!(simulate(&config, f64::NAN).is_err());
    }
}
