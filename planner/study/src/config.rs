//! The study's set-up: geometry, conventions, ε, the operators' styles and the
//! population. The defaults are the paper's protocol in the service's own scene
//! (`deploy/scenes/paper.toml`), reduced exactly to the plane that holds the start and
//! a layout's goals ([`in_plane`]: x along the shared descent toward the objects, y
//! left, metres); a TOML file can replace any of it (`--config`, unknown keys are
//! refused).

use anyhow::{Result, bail, ensure};
use convey_assist::assistance::ActionSpace;
use convey_math::task::validate_tasks;
use convey_math::{Blend, ConventionSpec, EpsilonSchedule, Task, Vector};
use convey_operator_models::{Population, StyleSpace};
use serde::{Deserialize, Serialize};

/// The study's set-up (`--config`, `--show-default-config`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudyConfig {
    /// Control period of the simulated teleoperation (s).
    pub dt: f64,
    /// Speed limit and full stick tilt (m/s).
    pub v_max: f64,
    /// The robot's actions: `count` joystick directions at full speed (exact
    /// enumeration of eq. (opt)), or the ball.
    pub actions: ActionSpace,
    /// Where every interaction starts (m).
    pub start: Vector,
    /// An interaction is complete within this distance of the end of the task (m).
    pub goal_tolerance: f64,
    /// An interaction that is not complete after this long has failed (s).
    pub max_seconds: f64,
    /// How the robot's action and the operator's are blended.
    pub blend: Blend,
    /// Models and weights, e.g. `"mimic=0.45,explorer-ucb=0.1,canceller=0.1"`.
    pub population: String,
    /// Part 1: reaching under Boltzmann.
    pub part1: Part1,
    /// Part 2: Belief Change.
    pub part2: Part2,
    /// Part 3: the amplitude convention.
    pub part3: Part3,
    /// The REG(k) run.
    pub regret: RegretRun,
    /// Factors on the participants' drawn parameters (all 1: as drawn), for
    /// sensitivity runs (`--sensitivity`).
    #[serde(default)]
    pub operator_scales: convey_operator_models::ParameterScales,
    /// The fighting detector of the conditions that run it (the service's defaults).
    #[serde(default)]
    pub fighting: convey_assist::adaptation::FightingDetector,
}

/// Reaching the soup can or the notepad under Boltzmann, layouts moving closer.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Part1 {
    /// The robot's convention.
    pub convention: ConventionSpec,
    /// ε over a reach.
    pub epsilon: EpsilonSchedule,
    /// The operators' input styles.
    pub styles: StyleSpace,
    /// Interactions per layout and task.
    pub interactions_per_layout: usize,
    /// The layouts, in the order they are run.
    pub layouts: Vec<StudyLayout>,
    /// The lay descriptions of the convention a reading participant gets one of
    /// (`planner/study/descriptions/part1.txt`).
    pub descriptions: Vec<String>,
}

/// A new layout without assistance, before and after part 1: Belief Change.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Part2 {
    /// Interactions before part 1, and again after it.
    pub interactions: usize,
    /// The new layout.
    pub layout: StudyLayout,
}

/// The amplitude ("sinusoidal") convention: drawer vs soup can.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Part3 {
    /// The robot's convention.
    pub convention: ConventionSpec,
    /// ε over a reach.
    pub epsilon: EpsilonSchedule,
    /// The operators' input styles.
    pub styles: StyleSpace,
    /// Interactions per task.
    pub interactions: usize,
    /// The objects.
    pub layout: StudyLayout,
    /// The lay descriptions of the convention (`planner/study/descriptions/part3.txt`).
    pub descriptions: Vec<String>,
}

/// The long runs behind REG(k): K interactions on every part-1 layout, each from a
/// fresh start; `layout` is the headline.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RegretRun {
    /// Name of the part-1 layout whose REG run is the headline.
    pub layout: String,
    /// ε for the whole reach. Constant, so that the convention's most informative input
    /// for a task is one style over the whole reach: the stationary bandit of the paper's
    /// regret argument (a decaying ε would make the revealed style change along the way).
    pub epsilon: EpsilonSchedule,
}

/// A named set of tasks.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudyLayout {
    /// Its name.
    pub name: String,
    /// Its tasks.
    pub tasks: Vec<Task>,
}

/// The lines of a description pool that are not comments or blank.
pub fn description_pool(text: &str) -> Vec<String> {
    text.lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#'))
        .map(str::to_string)
        .collect()
}

/// The built-in pools: 16 lay descriptions each, written for convey the way the paper
/// made its 15 (short free text, no numbers; several vague, a few wrong-sided).
pub const PART1_DESCRIPTIONS: &str = include_str!("../descriptions/part1.txt");
/// See [`PART1_DESCRIPTIONS`].
pub const PART3_DESCRIPTIONS: &str = include_str!("../descriptions/part3.txt");

fn reach(name: &str, x: f64, y: f64) -> Task {
    Task::reach(name, Vector::new2(x, y))
}

/// The start of the service's scene (`deploy/scenes/paper.toml`, base frame, m).
pub const SCENE_START: [f64; 3] = [0.50, 0.0, 0.40];
/// Where the scene's objects stand: forward of the base and the table's height (m).
const SCENE_OBJECTS_X: f64 = 0.75;
const SCENE_OBJECTS_Z: f64 = 0.10;

/// A goal of a layout whose goals all share their forward and height coordinates, in
/// the plane through `start` that holds them: x is the start's x plus the distance
/// along the shared forward-and-down direction, y is the goal's own left-right.
/// Distances and angles from any point of that plane are those of the 3-D scene, so a
/// reach in the plane is the 3-D reach exactly (the descent every reach shares kept).
pub fn in_plane(start: [f64; 3], goal: [f64; 3]) -> Vector {
    let along = (goal[0] - start[0]).hypot(goal[2] - start[2]);
    Vector::new2(start[0] + along, goal[1])
}

/// A soup can on the left and a notepad on the right, `y` either side of the middle,
/// on the table at forward `x` (base frame), in the plane of [`in_plane`].
fn table_layout(name: &str, x: f64, y: f64) -> StudyLayout {
    let on_table = |y: f64| in_plane(SCENE_START, [x, y, SCENE_OBJECTS_Z]);
    StudyLayout {
        name: name.into(),
        tasks: vec![
            Task::reach("soup_can", on_table(y)),
            Task::reach("notepad", on_table(-y)),
        ],
    }
}

impl Default for StudyConfig {
    fn default() -> Self {
        let paper_epsilon = EpsilonSchedule {
            start: 0.04,
            decay_distance: 0.15,
        };
        StudyConfig {
            dt: 0.02,
            v_max: 0.25,
            actions: ActionSpace::Directions { count: 72 },
            start: Vector::new2(SCENE_START[0], SCENE_START[1]),
            goal_tolerance: 0.02,
            max_seconds: 15.0,
            blend: Blend::Arbitrated {
                low_certainty: convey_math::blend::DEFAULT_LOW_CERTAINTY,
                high_certainty: 0.8,
                min_human_share: 0.3,
            },
            population: Population::default().to_string(),
            part1: Part1 {
                convention: ConventionSpec::Boltzmann { beta: 100.0 },
                epsilon: paper_epsilon,
                styles: StyleSpace::rotation_grid(13, 90.0),
                interactions_per_layout: 3,
                // The scene's three layouts (a test checks them against the file):
                // 40, 30 and 20 cm apart. The paper: "exaggerated inputs conveyed the
                // human's task more efficiently" at each location, the objects "far
                // apart" at first and "gradually moved closer together". At 70 cm
                // apart the direct push needs 5 inputs to confidence and the best
                // style 4: no location where exaggerating pays (the discriminability
                // test holds every location to it).
                layouts: vec![
                    table_layout("far", SCENE_OBJECTS_X, 0.20),
                    table_layout("middle", SCENE_OBJECTS_X, 0.15),
                    table_layout("near", SCENE_OBJECTS_X, 0.10),
                ],
                descriptions: description_pool(PART1_DESCRIPTIONS),
            },
            part2: Part2 {
                interactions: 2,
                // A place not seen in part 1: the objects nearer the base, 35 cm
                // apart, on the same table; exaggerating pays there too (direct 10
                // inputs to confidence, the best style 5), or part 2 could not show
                // that a convention carried over.
                layout: table_layout("transfer", 0.65, 0.175),
            },
            part3: Part3 {
                // The paper's sinusoidal convention with the service's defaults (phase
                // fitted to the previous 8 inputs, a wiggle twice a second); the
                // operators wiggle sinusoidally at that rate (25 inputs at 50 Hz). β
                // gives a peak input the evidence the earlier absolute-penalty version
                // gave it at β = 10 /(m/s): 125·0.08² = 0.8 nats. Fixed before any
                // comparison.
                convention: ConventionSpec::Amplitude {
                    beta: 125.0,
                    axis: Vector::new2(0.0, 1.0),
                    amplitudes: vec![0.04, 0.12],
                    window: 8,
                    period_s: 0.5,
                },
                epsilon: paper_epsilon,
                styles: StyleSpace::wiggle_grid(7, 0.6, 25),
                interactions: 3,
                // Both objects nearly straight ahead, so that the approach itself adds
                // little left-right input: the convention reads only the left-right RMS.
                layout: StudyLayout {
                    name: "drawer".into(),
                    tasks: vec![
                        Task {
                            name: "drawer".into(),
                            kind: convey_math::TaskKind::Axis {
                                handle: Vector::new2(0.90, 0.04),
                                axis: Vector::new2(-1.0, 0.0),
                                stroke: 0.10,
                                capture_radius: 0.03,
                            },
                            grasp: false,
                            tolerance: convey_math::task::DEFAULT_TOLERANCE,
                        },
                        reach("soup_can", 0.90, -0.04),
                    ],
                },
                descriptions: description_pool(PART3_DESCRIPTIONS),
            },
            // The layout the discriminability table shows can tell the methods apart
            // best (direct 26 inputs to confidence, the best style 9).
            regret: RegretRun {
                layout: "near".into(),
                epsilon: EpsilonSchedule {
                    start: 0.04,
                    decay_distance: 0.0,
                },
            },
            operator_scales: convey_operator_models::ParameterScales::default(),
            fighting: convey_assist::adaptation::FightingDetector::default(),
        }
    }
}

impl StudyConfig {
    /// The parsed population.
    pub fn population(&self) -> Result<Population> {
        Ok(self.population.parse()?)
    }

    /// Ticks after which an interaction has failed.
    pub fn max_ticks(&self) -> u32 {
        (self.max_seconds / self.dt).ceil() as u32
    }

    /// The part-1 layout the REG run uses.
    pub fn regret_layout(&self) -> Result<&StudyLayout> {
        self.part1
            .layouts
            .iter()
            .find(|l| l.name == self.regret.layout)
            .ok_or_else(|| {
                anyhow::anyhow!(
                    "regret.layout: {:?} is not a part-1 layout",
                    self.regret.layout
                )
            })
    }

    /// Checks every number, layout and convention of the set-up.
    pub fn validate(&self) -> Result<()> {
        ensure!(
            self.dt.is_finite() && self.dt > 0.0 && self.dt <= 1.0,
            "dt: must be in (0, 1] s"
        );
        ensure!(
            self.v_max.is_finite() && self.v_max > 0.0,
            "v_max: must be positive"
        );
        ensure!(
            self.goal_tolerance.is_finite() && self.goal_tolerance > 0.0,
            "goal_tolerance: must be positive"
        );
        ensure!(
            self.max_seconds.is_finite() && self.max_seconds > 0.0 && self.max_seconds <= 600.0,
            "max_seconds: must be in (0, 600]"
        );
        ensure!(
            self.start.dim() == 2 && self.start.is_finite(),
            "start: must be a finite [x, y]"
        );
        self.blend.validate().map_err(convey_node::zenoh_error)?;
        self.fighting.validate().map_err(convey_node::zenoh_error)?;
        self.population()?;
        self.operator_scales
            .validate()
            .map_err(|e| anyhow::anyhow!(e))?;
        self.actions
            .build(2, self.v_max)
            .map_err(convey_node::zenoh_error)?;
        ensure!(
            !self.part1.layouts.is_empty(),
            "part1.layouts: at least one layout"
        );
        ensure!(
            (1..=100).contains(&self.part1.interactions_per_layout),
            "part1.interactions_per_layout: 1 to 100"
        );
        ensure!(
            (1..=100).contains(&self.part2.interactions),
            "part2.interactions: 1 to 100"
        );
        ensure!(
            (1..=100).contains(&self.part3.interactions),
            "part3.interactions: 1 to 100"
        );
        for (part, pool) in [
            ("part1", &self.part1.descriptions),
            ("part3", &self.part3.descriptions),
        ] {
            ensure!(
                !pool.is_empty() && pool.iter().all(|d| !d.trim().is_empty()),
                "{part}.descriptions: at least one description, none empty"
            );
        }
        for (part, styles) in [("part1", &self.part1.styles), ("part3", &self.part3.styles)] {
            styles
                .validate()
                .map_err(|e| anyhow::anyhow!("{part}.{e}"))?;
        }
        for (part, epsilon) in [
            ("part1", &self.part1.epsilon),
            ("part3", &self.part3.epsilon),
            ("regret", &self.regret.epsilon),
        ] {
            epsilon
                .validate()
                .map_err(|e| anyhow::anyhow!("{part}.{e}"))?;
        }
        let mut layouts: Vec<(&str, &StudyLayout, &ConventionSpec)> = self
            .part1
            .layouts
            .iter()
            .map(|l| ("part1", l, &self.part1.convention))
            .collect();
        layouts.push(("part2", &self.part2.layout, &self.part1.convention));
        layouts.push(("part3", &self.part3.layout, &self.part3.convention));
        for (part, layout, convention) in layouts {
            validate_tasks(&layout.tasks, 2)
                .map_err(|e| anyhow::anyhow!("{part} layout {:?}: {e}", layout.name))?;
            if layout.tasks.len() < 2 {
                bail!(
                    "{part} layout {:?}: needs at least two tasks to tell apart",
                    layout.name
                );
            }
            convention
                .build(&layout.tasks)
                .map_err(|e| anyhow::anyhow!("{part} layout {:?}: {e}", layout.name))?;
            if let Some(task) = layout
                .tasks
                .iter()
                .find(|t| t.cost_to_go(&self.start) <= self.goal_tolerance)
            {
                bail!(
                    "{part} layout {:?}: task {:?} is already complete at the start",
                    layout.name,
                    task.name
                );
            }
        }
        self.regret_layout()?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate_and_round_trip_through_toml() {
        let config = StudyConfig::default();
        config.validate().unwrap();
        let text = toml::to_string(&config).unwrap();
        let back: StudyConfig = toml::from_str(&text).unwrap();
        assert_eq!(back, config);
        assert!(toml::from_str::<StudyConfig>(&format!("{text}\ncolour = 1")).is_err());
    }

    /// The study's part-1 layouts are the service's scene, reduced to its plane: the
    /// same distances from the start, so the descent every reach shares is kept.
    #[test]
    fn part1_layouts_are_the_scenes_layouts_in_their_plane() {
        let scene = convey_assist::scene::Scene::load(std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../deploy/scenes/paper.toml"
        )))
        .unwrap();
        assert_eq!(scene.start, SCENE_START);
        let config = StudyConfig::default();
        // The reaching layouts (the grasp layout is the demo's, not part 1's).
        let reaching: Vec<_> = scene
            .layouts
            .iter()
            .filter(|l| l.tasks.iter().all(|t| !t.grasp))
            .collect();
        assert_eq!(config.part1.layouts.len(), reaching.len());
        for (study, scene_layout) in config.part1.layouts.iter().zip(reaching) {
            assert_eq!(study.name, scene_layout.name);
            for (planar, spatial) in study.tasks.iter().zip(&scene_layout.tasks) {
                assert_eq!(planar.name, spatial.name);
                let (p, g) = (planar.final_point(), spatial.final_point());
                let start3 = Vector::from(SCENE_START);
                assert!(((p - config.start).norm() - (g - start3).norm()).abs() < 1e-12);
                assert!((p.get(1) - g.get(1)).abs() < 1e-12);
            }
        }
        // Near: the goals 29° apart seen from the start, as in 3-D (not 44° as flat).
        let near = &config.part1.layouts[2].tasks;
        let (a, b) = (
            near[0].final_point() - config.start,
            near[1].final_point() - config.start,
        );
        let angle = (a.dot(&b) / (a.norm() * b.norm())).acos().to_degrees();
        assert!((angle - 28.7).abs() < 0.1, "{angle}");
    }

    #[test]
    fn bad_configs_name_the_field() {
        let mut c = StudyConfig::default();
        c.regret.layout = "nowhere".into();
        assert!(
            c.validate()
                .unwrap_err()
                .to_string()
                .contains("regret.layout")
        );
        let c = StudyConfig {
            population: "wizard=1".into(),
            ..StudyConfig::default()
        };
        assert!(c.validate().unwrap_err().to_string().contains("wizard"));
        let c = StudyConfig {
            dt: f64::NAN,
            ..StudyConfig::default()
        };
        assert!(c.validate().unwrap_err().to_string().contains("dt"));
        let mut c = StudyConfig::default();
        c.part1.layouts[0].tasks.truncate(1);
        assert!(c.validate().unwrap_err().to_string().contains("two tasks"));
    }
}
