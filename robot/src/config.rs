//! The executor's configuration (TOML; `convey-robot run --show-default-config`).

use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotConfig {
    /// Control loop rate (Hz).
    pub rate_hz: f64,
    /// Robot state publish rate (Hz, 100–500).
    pub state_rate_hz: f64,
    /// A command older than this, or no command for this long, stops the arm (ms).
    pub watchdog_timeout_ms: f64,
    /// Cartesian speed limit of the end effector (m/s).
    pub max_speed: f64,
    /// Acceleration limit while following commands (m/s²).
    pub max_acceleration: f64,
    /// Deceleration used to bring the arm to rest when the watchdog trips or on
    /// shutdown (m/s²).
    pub stop_deceleration: f64,
    /// The end effector is kept inside this box (robot base frame, m).
    pub workspace_min: [f64; 3],
    pub workspace_max: [f64; 3],
    /// Start (home) position of the simulated end effector (m).
    pub start: [f64; 3],
}

impl Default for RobotConfig {
    fn default() -> Self {
        RobotConfig {
            rate_hz: 500.0,
            state_rate_hz: 250.0,
            watchdog_timeout_ms: 100.0,
            max_speed: 0.5,
            max_acceleration: 2.0,
            stop_deceleration: 25.0,
            workspace_min: [-1.2, -1.2, -0.05],
            workspace_max: [1.2, 1.2, 1.2],
            start: [0.3, 0.0, 0.4],
        }
    }
}

impl RobotConfig {
    pub fn validate(&self) -> anyhow::Result<()> {
        let positive = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(anyhow::anyhow!(
                    "{name} must be a finite number > 0, got {v}"
                ))
            }
        };
        positive("rate_hz", self.rate_hz)?;
        positive("watchdog_timeout_ms", self.watchdog_timeout_ms)?;
        positive("max_speed", self.max_speed)?;
        positive("max_acceleration", self.max_acceleration)?;
        positive("stop_deceleration", self.stop_deceleration)?;
        if !(100.0..=500.0).contains(&self.state_rate_hz) {
            anyhow::bail!(
                "state_rate_hz must be between 100 and 500, got {}",
                self.state_rate_hz
            );
        }
        if self.rate_hz > 2000.0 {
            anyhow::bail!("rate_hz must be at most 2000, got {}", self.rate_hz);
        }
        for i in 0..3 {
            let (lo, hi) = (self.workspace_min[i], self.workspace_max[i]);
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                anyhow::bail!("workspace_min[{i}] must be below workspace_max[{i}]");
            }
            if !(self.workspace_min[i]..=self.workspace_max[i]).contains(&self.start[i]) {
                anyhow::bail!("start[{i}] = {} is outside the workspace", self.start[i]);
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_round_trips_through_toml_and_unknown_keys_are_rejected() {
        let text = toml::to_string_pretty(&RobotConfig::default()).unwrap();
        let back: RobotConfig = toml::from_str(&text).unwrap();
        assert_eq!(back, RobotConfig::default());
        assert!(toml::from_str::<RobotConfig>("rate_hz = 500.0\nspeed_limit = 3.0").is_err());
        let bad = RobotConfig {
            state_rate_hz: 1000.0,
            ..Default::default()
        };
        assert!(bad.validate().is_err());
        let bad = RobotConfig {
            start: [5.0, 0.0, 0.0],
            ..Default::default()
        };
        assert!(bad.validate().is_err());
    }
}
