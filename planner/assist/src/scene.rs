//! Scenes: task sets in the robot base frame, read from TOML (`deploy/scenes/`). A
//! scene has a start (home) position, the operator's frame (which base-frame
//! directions the operator calls forward, left and up — used for written hints) and
//! one or more layouts of tasks, each with the objects on the table (capsules: the
//! dashboard draws them, and the executor keeps the arm clear of them when given them
//! as `[[obstacles]]`, as the demo does).

use anyhow::{Context, Result, bail};
use convey_math::task::validate_tasks;
use convey_math::{Task, Vector};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The scenes shipped in `deploy/scenes/`, built in: (file name, TOML).
const SHIPPED: [(&str, &str); 1] = [(
    "paper.toml",
    include_str!("../../../deploy/scenes/paper.toml"),
)];

/// A scene file: the start, the operator's frame, and named layouts of tasks.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// The scene's name.
    pub name: String,
    /// Home position of the end effector (m, base frame).
    pub start: [f64; 3],
    /// How the operator's forward, left and up lie in the base frame.
    #[serde(default)]
    pub operator_frame: OperatorFrame,
    /// The layouts.
    pub layouts: Vec<Layout>,
}

/// The operator's axes in the robot's base frame (unit vectors).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OperatorFrame {
    /// The operator's forward.
    pub forward: [f64; 3],
    /// The operator's left.
    pub left: [f64; 3],
    /// The operator's up.
    pub up: [f64; 3],
}

impl Default for OperatorFrame {
    fn default() -> Self {
        OperatorFrame {
            forward: [1.0, 0.0, 0.0],
            left: [0.0, 1.0, 0.0],
            up: [0.0, 0.0, 1.0],
        }
    }
}

/// A named task set.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Layout {
    /// Its name (`far`, `middle`, `near`).
    pub name: String,
    /// Its tasks.
    pub tasks: Vec<Task>,
    /// The objects on the table (base frame): graspable ones may be reached by the
    /// flange, the others are kept clear of the whole arm.
    #[serde(default)]
    pub objects: Vec<convey_arm::collision::Obstacle>,
}

impl Scene {
    /// Reads and validates a scene file.
    ///
    /// A path that does not exist but names a shipped scene (`deploy/scenes/paper.toml`,
    /// or any path ending in `paper.toml`) is read from the copy built into the program,
    /// so an installed binary run from anywhere finds it; any other missing path is an
    /// error naming where it was looked for.
    pub fn load(path: &Path) -> Result<Scene> {
        let text = match std::fs::read_to_string(path) {
            Ok(text) => text,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                let shipped = path
                    .file_name()
                    .and_then(|name| SHIPPED.iter().find(|(n, _)| name == *n));
                let Some((name, text)) = shipped else {
                    let cwd = std::env::current_dir().unwrap_or_default();
                    bail!(
                        "scene {} not found (relative paths are taken from the working directory, {}; \
                         the shipped scenes, built in, are: {})",
                        path.display(),
                        cwd.display(),
                        SHIPPED.map(|(n, _)| n).join(", ")
                    );
                };
                tracing::info!(
                    "scene {}: not on disk, using the built-in {name}",
                    path.display()
                );
                text.to_string()
            }
            Err(e) => {
                return Err(e).with_context(|| format!("reading scene {}", path.display()));
            }
        };
        Scene::parse(&text).with_context(|| format!("invalid scene {}", path.display()))
    }

    /// Parses and validates scene TOML.
    pub fn parse(text: &str) -> Result<Scene> {
        let scene: Scene = toml::from_str(text)?;
        scene.validate()?;
        Ok(scene)
    }

    /// Checks names, dimensions, the frame's axes and every task.
    pub fn validate(&self) -> Result<()> {
        if !self.start.iter().all(|c| c.is_finite()) {
            bail!("start: coordinates must be finite");
        }
        if self.layouts.is_empty() {
            bail!("layouts: at least one layout is required");
        }
        for (i, layout) in self.layouts.iter().enumerate() {
            validate_tasks(&layout.tasks, 3)
                .map_err(|e| anyhow::anyhow!("layouts[{i}] ({}): {e}", layout.name))?;
            if self.layouts[..i].iter().any(|l| l.name == layout.name) {
                bail!("layouts[{i}]: duplicate layout name {:?}", layout.name);
            }
            for object in &layout.objects {
                object
                    .check()
                    .map_err(|e| anyhow::anyhow!("layouts[{i}] ({}): {e}", layout.name))?;
            }
        }
        for (name, v) in [
            ("forward", self.operator_frame.forward),
            ("left", self.operator_frame.left),
            ("up", self.operator_frame.up),
        ] {
            let v = Vector::from(v);
            if !v.is_finite() || v.normalized().is_none() {
                bail!("operator_frame.{name}: must be a non-zero finite vector");
            }
        }
        Ok(())
    }

    /// The layout `name`, or an error naming the ones there are.
    pub fn layout(&self, name: &str) -> Result<&Layout> {
        self.layouts
            .iter()
            .find(|l| l.name == name)
            .with_context(|| {
                let names: Vec<&str> = self.layouts.iter().map(|l| l.name.as_str()).collect();
                format!(
                    "scene {:?} has no layout {name:?} (it has: {})",
                    self.name,
                    names.join(", ")
                )
            })
    }

    /// The start as a vector.
    pub fn start(&self) -> Vector {
        Vector::from(self.start)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_scene_is_found_from_anywhere_and_other_missing_scenes_are_named() {
        let elsewhere = Path::new("/nonexistent/deploy/scenes/paper.toml");
        let built_in = Scene::load(elsewhere).unwrap();
        let on_disk = Scene::load(Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../deploy/scenes/paper.toml"
        )))
        .unwrap();
        assert_eq!(built_in, on_disk);
        let e = Scene::load(Path::new("/nonexistent/kitchen.toml"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("kitchen.toml not found") && e.contains("paper.toml"),
            "{e}"
        );
    }

    #[test]
    fn the_shipped_scene_parses_and_unknown_keys_are_rejected() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../deploy/scenes/paper.toml"
        );
        let scene = Scene::load(Path::new(path)).unwrap();
        assert_eq!(scene.layouts.len(), 4);
        assert!(scene.layout("near").is_ok());
        // The grasp layout: both tasks end with a grasp, at the can and the handle.
        let grasp = scene.layout("grasp").unwrap();
        let points: Vec<_> = grasp.tasks.iter().map(|t| t.grasp_point()).collect();
        assert_eq!(
            points,
            [
                Some(Vector::new3(0.75, 0.35, 0.10)),
                Some(Vector::new3(0.80, -0.35, 0.15))
            ]
        );
        // Every layout has its objects; the soup can may be grasped, the cabinet not.
        for layout in &scene.layouts {
            let can = layout.objects.iter().find(|o| o.name == "soup_can");
            assert!(can.is_some_and(|c| c.graspable), "{}", layout.name);
        }
        assert!(
            grasp
                .objects
                .iter()
                .any(|o| o.name == "cabinet" && !o.graspable)
        );
        assert!(
            scene
                .layout("nowhere")
                .unwrap_err()
                .to_string()
                .contains("far")
        );
        let text = std::fs::read_to_string(path).unwrap();
        let flat = text.replacen("radius = 0.035", "radius = 0.0", 1);
        assert!(
            Scene::parse(&flat)
                .unwrap_err()
                .to_string()
                .contains("soup_can")
        );
        assert!(
            Scene::parse(&text.replacen("name = \"paper\"", "name = \"paper\"\ncolour = 1", 1))
                .is_err()
        );
        assert!(Scene::parse(&text.replacen("goal = [", "goal = [9, ", 1)).is_err());
    }
}
