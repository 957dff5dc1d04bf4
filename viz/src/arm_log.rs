//! The UR10 in the 3-D view: each link's pose from the URDF chain for the current
//! joints (`Transform3D`), and its geometry once, from the URDF's visual shapes.

use crate::entities;
use crate::scope::Scope;
use convey_arm::{ArmModel, Chain, DOF, Joints};
use nalgebra::{Isometry3, Translation3, UnitQuaternion};

enum Shape {
    Cylinder { radius: f32, length: f32 },
    Box { half: [f32; 3] },
    Sphere { radius: f32 },
}

struct Visual {
    link: usize,
    origin: Isometry3<f64>,
    shape: Shape,
}

pub struct ArmViz {
    chain: Chain,
    /// The base link, then the child link of every joint, then the flange.
    links: Vec<String>,
    visuals: Vec<Visual>,
}

impl ArmViz {
    pub fn new(model: ArmModel) -> Result<ArmViz, String> {
        let chain = model.chain().map_err(|e| e.to_string())?;
        let robot = urdf_rs::read_from_string(model.urdf()).map_err(|e| e.to_string())?;
        let base = robot
            .joints
            .iter()
            .find(|j| j.child.link == chain.link_names[0])
            .map(|j| j.parent.link.clone())
            .unwrap_or_else(|| "base_link".into());
        let mut links = vec![base];
        links.extend(chain.link_names.iter().cloned());
        let mut visuals = Vec::new();
        for (index, name) in links.iter().enumerate() {
            let Some(link) = robot.links.iter().find(|l| &l.name == name) else {
                continue;
            };
            for v in &link.visual {
                let shape = match &v.geometry {
                    urdf_rs::Geometry::Cylinder { radius, length } => Shape::Cylinder {
                        radius: *radius as f32,
                        length: *length as f32,
                    },
                    urdf_rs::Geometry::Box { size } => Shape::Box {
                        half: size.0.map(|s| (s / 2.0) as f32),
                    },
                    urdf_rs::Geometry::Sphere { radius } => Shape::Sphere {
                        radius: *radius as f32,
                    },
                    // Meshes and capsules are not drawn; the frames still are.
                    _ => continue,
                };
                let [x, y, z] = v.origin.xyz.0;
                let [r, p, yaw] = v.origin.rpy.0;
                visuals.push(Visual {
                    link: index,
                    origin: Isometry3::from_parts(
                        Translation3::new(x, y, z),
                        UnitQuaternion::from_euler_angles(r, p, yaw),
                    ),
                    shape,
                });
            }
        }
        Ok(ArmViz {
            chain,
            links,
            visuals,
        })
    }

    pub fn log_geometry(&self, scope: &Scope<'_>) -> Result<(), rerun::RecordingStreamError> {
        scope.log_static(
            entities::arm_link(&self.links[0]).as_str(),
            &rerun::Transform3D::IDENTITY,
        )?;
        let grey = rerun::Color::from_rgb(170, 175, 185);
        let mut count = vec![0usize; self.links.len()];
        for v in &self.visuals {
            let path = entities::arm_visual(&self.links[v.link], count[v.link]);
            count[v.link] += 1;
            scope.log_static(path.as_str(), &transform(&v.origin))?;
            match v.shape {
                Shape::Cylinder { radius, length } => scope.log_static(
                    path.as_str(),
                    &rerun::Cylinders3D::from_lengths_and_radii([length], [radius])
                        .with_colors([grey])
                        .with_fill_mode(rerun::FillMode::Solid),
                )?,
                Shape::Box { half } => scope.log_static(
                    path.as_str(),
                    &rerun::Boxes3D::from_half_sizes([half])
                        .with_colors([grey])
                        .with_fill_mode(rerun::FillMode::Solid),
                )?,
                Shape::Sphere { radius } => scope.log_static(
                    path.as_str(),
                    &rerun::Ellipsoids3D::from_radii([radius])
                        .with_colors([grey])
                        .with_fill_mode(rerun::FillMode::Solid),
                )?,
            }
        }
        Ok(())
    }

    pub fn log_pose(
        &self,
        scope: &Scope<'_>,
        q: &Joints,
    ) -> Result<(), rerun::RecordingStreamError> {
        if !q.iter().all(|v| v.is_finite()) {
            return Ok(());
        }
        let frames = self.chain.forward(q);
        for i in 0..DOF {
            scope.log(
                entities::arm_link(&self.links[i + 1]).as_str(),
                &transform(&frames.joint[i]),
            )?;
        }
        scope.log(
            entities::arm_link(&self.links[DOF + 1]).as_str(),
            &transform(&frames.tip),
        )
    }
}

fn transform(pose: &Isometry3<f64>) -> rerun::Transform3D {
    let t = pose.translation.vector;
    let q = pose.rotation.coords;
    rerun::Transform3D::from_translation_rotation(
        [t.x as f32, t.y as f32, t.z as f32],
        rerun::Quaternion::from_xyzw([q.x as f32, q.y as f32, q.z as f32, q.w as f32]),
    )
}
