//! Why the arm does not follow a fresh command: the stage of the control tick that
//! held the motion back (a joint limit, a singularity, the collision guard, the
//! workspace box, the orientation hold) or the executor's own state (homing, the
//! controller's speed slider, a refusal). The control loop stores the latest one in
//! an atomic; `robot/status.not_following` says it in words.

use convey_arm::collision::UR_CAPSULES;

/// A part of the arm the collision guard keeps clear: one of the links' capsules, or
/// the tool on the flange.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Part {
    /// `UR_CAPSULES[i]`.
    Link(u8),
    /// The tool.
    Tool,
}

impl Part {
    const TOOL_CODE: u8 = 255;

    fn code(self) -> u8 {
        match self {
            Part::Link(i) => i,
            Part::Tool => Self::TOOL_CODE,
        }
    }

    fn from_code(code: u8) -> Option<Part> {
        match code {
            Self::TOOL_CODE => Some(Part::Tool),
            i if usize::from(i) < UR_CAPSULES.len() => Some(Part::Link(i)),
            _ => None,
        }
    }

    fn name(self) -> &'static str {
        match self {
            Part::Link(i) => UR_CAPSULES[usize::from(i)].name,
            Part::Tool => "tool",
        }
    }
}

/// What held a fresh command back.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Holdback {
    /// Joint `joint` (0 = shoulder pan … 5 = wrist 3) is at a position limit in the
    /// commanded direction.
    #[allow(missing_docs)]
    JointLimit { joint: u8, upper: bool },
    /// Motion toward a singularity is slowed or stopped.
    Singularity,
    /// The collision guard keeps `part` above the table.
    #[allow(missing_docs)]
    Table { part: Part },
    /// The collision guard keeps two parts of the arm apart.
    #[allow(missing_docs)]
    Parts { a: Part, b: Part },
    /// The collision guard keeps `part` clear of the workspace's object `object`
    /// (its index in the robot config's `[[obstacles]]`).
    #[allow(missing_docs)]
    Object { part: Part, object: u8 },
    /// The flange is at a face of the workspace box (`axis` 0 = x, 1 = y, 2 = z).
    #[allow(missing_docs)]
    Workspace { axis: u8, upper: bool },
    /// The tool cannot turn as commanded here (a joint limit or a singularity in the
    /// way of the turn): the held orientation waits for it.
    TurnHeld,
    /// The arm travels home; commands wait until it is there.
    Homing,
    /// The controller's own speed slider slows the arm below half of what is commanded.
    SpeedSlider,
    /// The controller refuses motion (`robot/status.motion_refused` says why).
    Refused,
    /// The arm is held at rest (`robot/hold`; `robot/status.held` says why).
    Held,
}

const JOINT_NAMES: [&str; 6] = [
    "shoulder pan",
    "shoulder lift",
    "elbow",
    "wrist 1",
    "wrist 2",
    "wrist 3",
];

impl Holdback {
    /// Packs it into a nonzero u64 for an atomic (0 means none).
    pub fn code(self) -> u64 {
        let (kind, a, b): (u8, u8, u8) = match self {
            Holdback::JointLimit { joint, upper } => (1, joint, upper as u8),
            Holdback::Singularity => (2, 0, 0),
            Holdback::Table { part } => (3, part.code(), 0),
            Holdback::Parts { a, b } => (4, a.code(), b.code()),
            Holdback::Object { part, object } => (5, part.code(), object),
            Holdback::Workspace { axis, upper } => (6, axis, upper as u8),
            Holdback::TurnHeld => (7, 0, 0),
            Holdback::Homing => (8, 0, 0),
            Holdback::SpeedSlider => (9, 0, 0),
            Holdback::Refused => (10, 0, 0),
            Holdback::Held => (11, 0, 0),
        };
        u64::from(kind) | u64::from(a) << 8 | u64::from(b) << 16
    }

    /// The holdback of a [`Holdback::code`]; `None` for 0 or a code no holdback has.
    pub fn from_code(code: u64) -> Option<Holdback> {
        let [kind, a, b, ..] = code.to_le_bytes();
        Some(match kind {
            1 if usize::from(a) < JOINT_NAMES.len() && b <= 1 => Holdback::JointLimit {
                joint: a,
                upper: b == 1,
            },
            2 => Holdback::Singularity,
            3 => Holdback::Table {
                part: Part::from_code(a)?,
            },
            4 => Holdback::Parts {
                a: Part::from_code(a)?,
                b: Part::from_code(b)?,
            },
            5 => Holdback::Object {
                part: Part::from_code(a)?,
                object: b,
            },
            6 if a < 3 && b <= 1 => Holdback::Workspace {
                axis: a,
                upper: b == 1,
            },
            7 => Holdback::TurnHeld,
            8 => Holdback::Homing,
            9 => Holdback::SpeedSlider,
            10 => Holdback::Refused,
            11 => Holdback::Held,
            _ => return None,
        })
    }

    /// In words, for `robot/status.not_following`; `objects` are the workspace
    /// objects' names (the config's `[[obstacles]]`, in order).
    pub fn describe(self, objects: &[String]) -> String {
        match self {
            Holdback::JointLimit { joint, upper } => format!(
                "joint limit: {} is at its {} limit",
                JOINT_NAMES[usize::from(joint)],
                if upper { "upper" } else { "lower" }
            ),
            Holdback::Singularity => {
                "singularity: motion toward it is slowed or stopped (move another way)".into()
            }
            Holdback::Table { part } => {
                format!("collision guard: the {} is at the table", part.name())
            }
            Holdback::Parts { a, b } => format!(
                "collision guard: the {} and the {} are too close",
                a.name(),
                b.name()
            ),
            Holdback::Object { part, object } => format!(
                "collision guard: the {} is at the {}",
                part.name(),
                objects
                    .get(usize::from(object))
                    .map_or("object", String::as_str)
            ),
            Holdback::Workspace { axis, upper } => format!(
                "workspace box: the flange is at its {} {} face",
                ["x", "y", "z"][usize::from(axis)],
                if upper { "upper" } else { "lower" }
            ),
            Holdback::TurnHeld => {
                "orientation: the tool cannot turn further this way here (a joint limit or a \
                 singularity)"
                    .into()
            }
            Holdback::Homing => "homing: commands wait until the arm is home".into(),
            Holdback::SpeedSlider => {
                "the controller's speed slider slows the arm below half of the command".into()
            }
            Holdback::Refused => "the controller refuses motion (see motion_refused)".into(),
            Holdback::Held => {
                "held at rest (robot/hold; see held): convey-robot release lets it move".into()
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_round_trip_and_garbage_is_none() {
        let all = [
            Holdback::JointLimit {
                joint: 4,
                upper: true,
            },
            Holdback::Singularity,
            Holdback::Table { part: Part::Tool },
            Holdback::Parts {
                a: Part::Link(2),
                b: Part::Link(5),
            },
            Holdback::Object {
                part: Part::Link(3),
                object: 1,
            },
            Holdback::Workspace {
                axis: 2,
                upper: false,
            },
            Holdback::TurnHeld,
            Holdback::Homing,
            Holdback::SpeedSlider,
            Holdback::Refused,
            Holdback::Held,
        ];
        for h in all {
            assert_ne!(h.code(), 0);
            assert_eq!(Holdback::from_code(h.code()), Some(h));
            assert!(!h.describe(&["can".into(), "cabinet".into()]).is_empty());
        }
        assert_eq!(Holdback::from_code(0), None);
        assert_eq!(Holdback::from_code(1 | 9 << 8), None);
        assert_eq!(Holdback::from_code(3 | 77 << 8), None);
        assert_eq!(Holdback::from_code(200), None);
        let object = Holdback::Object {
            part: Part::Link(2),
            object: 1,
        };
        assert_eq!(
            object.describe(&["can".into(), "cabinet".into()]),
            "collision guard: the forearm is at the cabinet"
        );
    }
}
