//! Reading a lay description of the robot's convention, as the paper's Written
//! participants did: "users were given written, crowd-sourced descriptions of the
//! robot's conventions. These descriptions were obtained from 15 Amazon Mechanical
//! Turk workers … one description told participants to point their joystick 'left and
//! down' to indicate the notepad."
//!
//! A description is free text without numbers. The reader finds what it says about a
//! task (the sentence naming it; a sentence naming two tasks is split at its commas
//! and "and"s, a piece naming none going with the next piece that names one, else the
//! one before), and maps the words to a motion through the participant's own sense of
//! them ([`WordSense`]: how far "a bit", plain and "hard" left are, how wide a "small"
//! and a "big" wiggle are — drawn per participant, wide ranges, never calibrated to
//! the robot or to their own stick). So "push a bit to the left" is 10° for one
//! reader and 30° for another, and a wiggle read as "small" is a fraction of full tilt
//! whatever their stick speed.
//!
//! Directions are read in one of two frames: relative to the line to the object when
//! the words say so ("left *of* the can", "*its* left", "*from* the left"), else in the
//! stick's own frame ("push left": 90° left of forward; "forward and a bit left";
//! "left and down": back-left). A description that names no side but asks for an
//! exaggeration ("overdo it", "swing wide") leaves the reader to guess the side; one
//! that says nothing readable about a task leaves them on their own convention.

use crate::styles::{StyleSpace, signed_angle};
use crate::{SimRng, styles::rotate};
use convey_math::Vector;
use rand::Rng;
use rand_distr::StandardNormal;
use serde::Serialize;

/// What a participant takes the description's words to mean (drawn per participant).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct WordSense {
    /// "slightly", "a bit", "a little" left of a line (degrees) ~ U(5, 30).
    pub slight_deg: f64,
    /// Plain "left of" a line (degrees) ~ U(20, 60).
    pub plain_deg: f64,
    /// "far", "hard", "well", "a lot" left of a line (degrees) ~ U(45, 90).
    pub far_deg: f64,
    /// A "small", "gentle", "little" wiggle, of full tilt ~ U(0.05, 0.25).
    pub small_wiggle: f64,
    /// A plain wiggle, of full tilt ~ U(0.15, 0.45).
    pub plain_wiggle: f64,
    /// A "big", "wide", "a lot" wiggle, of full tilt ~ U(0.35, 0.8).
    pub wide_wiggle: f64,
}

impl WordSense {
    /// One participant's sense of the words.
    pub fn draw(rng: &mut SimRng) -> Self {
        WordSense {
            slight_deg: rng.random_range(5.0..30.0),
            plain_deg: rng.random_range(20.0..60.0),
            far_deg: rng.random_range(45.0..90.0),
            small_wiggle: rng.random_range(0.05..0.25),
            plain_wiggle: rng.random_range(0.15..0.45),
            wide_wiggle: rng.random_range(0.35..0.8),
        }
    }
}

/// What a description's words say about one task, before a reader's sense of them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Said {
    /// A direction: `side` +1 left, −1 right (0: none named), its size, and whether
    /// it is meant relative to the line to the object (else in the stick's frame,
    /// with `forward` +1 / 0 / −1 for "forward", nothing, "down"/"back").
    #[allow(missing_docs)] // named above
    Direction {
        side: i8,
        size: Size,
        relative: bool,
        forward: i8,
    },
    /// Exaggerate, side not said: the reader guesses it.
    Exaggerate,
    /// A left-right wiggle of this size (`None`: "straight", "don't wiggle").
    #[allow(missing_docs)] // named above
    Wiggle { size: Option<Size> },
    /// Nothing readable.
    Nothing,
}

/// How much the words ask for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[allow(missing_docs)] // the three sizes of the words
pub enum Size {
    Slight,
    Plain,
    Far,
}

const SLIGHT: &[&str] = &[
    "slightly", "bit", "little", "touch", "tiny", "gentle", "gently", "small", "subtle", "barely",
    "just",
];
const FAR: &[&str] = &[
    "far",
    "hard",
    "well",
    "lot",
    "wide",
    "wider",
    "widely",
    "big",
    "large",
    "broad",
    "sharply",
    "really",
    "exaggerate",
    "exaggerated",
];
const EXAGGERATE: &[&str] = &[
    "exaggerate",
    "exaggerated",
    "overdo",
    "wide",
    "curve",
    "outside",
    "arc",
    "swing",
];
const WIGGLE: &[&str] = &[
    "wiggle", "wiggles", "shake", "shakes", "zigzag", "sway", "swings", "side", "forth",
];
const NO_WIGGLE: &[&str] = &["straight", "steady", "don't", "without", "no"];
const RELATIVE: &[&str] = &["of", "its", "from"];
const FORWARD: &[&str] = &["forward", "up", "ahead"];
const BACK: &[&str] = &["down", "back", "backward"];

fn words(text: &str) -> Vec<String> {
    text.to_lowercase()
        .split(|c: char| !(c.is_alphabetic() || c == '\''))
        .filter(|w| !w.is_empty())
        .map(str::to_string)
        .collect()
}

fn any(words: &[String], list: &[&str]) -> bool {
    words.iter().any(|w| list.contains(&w.as_str()))
}

/// The names a description may call a task by: "soup_can" → "soup can", "can".
fn names(task_name: &str) -> Vec<String> {
    let spoken = task_name.replace(['_', '-'], " ").to_lowercase();
    let mut names = vec![spoken.clone()];
    if let Some(last) = spoken.split(' ').next_back()
        && last != spoken
    {
        names.push(last.to_string());
    }
    names
}

fn mentions(piece: &str, names: &[String]) -> bool {
    let padded = format!(" {} ", words(piece).join(" "));
    names.iter().any(|n| padded.contains(&format!(" {n} ")))
}

/// The text a description gives about `task` among `tasks` (names as in the scene),
/// and whether it was about that task rather than said of all of them.
fn passage(description: &str, task: &str, tasks: &[&str]) -> (String, bool) {
    let all: Vec<Vec<String>> = tasks.iter().map(|t| names(t)).collect();
    let own = names(task);
    let mut about = String::new();
    let mut general = String::new();
    for sentence in description.split(['.', ';', '!']) {
        let named: Vec<usize> = (0..all.len())
            .filter(|k| mentions(sentence, &all[*k]))
            .collect();
        match named.len() {
            0 => general.push_str(&format!(" {sentence}")),
            1 => {
                if mentions(sentence, &own) {
                    about.push_str(&format!(" {sentence}"));
                }
            }
            _ => {
                let pieces: Vec<String> = sentence
                    .split(',')
                    .flat_map(|p| p.split(" and "))
                    .map(str::to_string)
                    .collect();
                let owner: Vec<Option<usize>> = pieces
                    .iter()
                    .map(|p| (0..all.len()).find(|k| mentions(p, &all[*k])))
                    .collect();
                for (i, piece) in pieces.iter().enumerate() {
                    let whose = owner[i]
                        .or_else(|| owner[i..].iter().flatten().next().copied())
                        .or_else(|| owner[..i].iter().rev().flatten().next().copied());
                    if whose.is_some_and(|k| all[k] == own) {
                        about.push_str(&format!(" {piece}"));
                    }
                }
            }
        }
    }
    if about.trim().is_empty() {
        (general, false)
    } else {
        (about, true)
    }
}

fn size_of(words: &[String]) -> Size {
    if any(words, SLIGHT) {
        Size::Slight
    } else if any(words, FAR) {
        Size::Far
    } else {
        Size::Plain
    }
}

/// What `description` says about `task` (among `tasks`), for a convention read from
/// directions (`wiggle` false) or from a wiggle's size.
pub fn what_it_says(description: &str, task: &str, tasks: &[&str], wiggle: bool) -> Said {
    let (text, about_task) = passage(description, task, tasks);
    let w = words(&text);
    if wiggle {
        if any(&w, NO_WIGGLE) && !any(&w, WIGGLE) {
            return Said::Wiggle { size: None };
        }
        if any(&w, WIGGLE) || (about_task && (any(&w, SLIGHT) || any(&w, FAR))) {
            return Said::Wiggle {
                size: Some(size_of(&w)),
            };
        }
        return Said::Nothing;
    }
    let left = w.iter().any(|x| x == "left");
    let right = w.iter().any(|x| x == "right");
    let side = match (left, right) {
        (true, false) => 1,
        (false, true) => -1,
        _ => 0,
    };
    if side == 0 {
        return if any(&w, EXAGGERATE) {
            Said::Exaggerate
        } else {
            Said::Nothing
        };
    }
    Said::Direction {
        side,
        size: size_of(&w),
        relative: any(&w, RELATIVE),
        forward: if any(&w, FORWARD) {
            1
        } else if any(&w, BACK) {
            -1
        } else {
            0
        },
    }
}

/// The style a participant understands from `description` for `task` (among
/// `tasks`), whose goal lies along the planar unit `toward` seen from the start
/// (the stick's forward being `forward`): the words through their `sense`,
/// then reading noise N(0, `noise_deg`) on a direction (a wiggle's size off by a
/// factor exp(N(0, noise_deg/60°))). Their own convention when it says nothing
/// readable about the task.
#[allow(clippy::too_many_arguments)] // the reader, the text, the geometry
pub fn understood(
    styles: &StyleSpace,
    description: &str,
    task: &str,
    tasks: &[&str],
    toward: Option<Vector>,
    forward: &Vector,
    sense: &WordSense,
    noise_deg: f64,
    rng: &mut SimRng,
) -> usize {
    let own = styles.own_style();
    let wiggle = matches!(styles, StyleSpace::Wiggle { .. });
    let z: f64 = rng.sample(StandardNormal);
    let noise = z * noise_deg.max(0.0);
    let degrees = |size: Size| match size {
        Size::Slight => sense.slight_deg,
        Size::Plain => sense.plain_deg,
        Size::Far => sense.far_deg,
    };
    match what_it_says(description, task, tasks, wiggle) {
        Said::Nothing => own,
        Said::Wiggle { size } => {
            let amplitude = match size {
                None => 0.0,
                Some(Size::Slight) => sense.small_wiggle,
                Some(Size::Plain) => sense.plain_wiggle,
                Some(Size::Far) => sense.wide_wiggle,
            };
            styles.nearest(amplitude * (noise / 60.0).exp())
        }
        Said::Exaggerate => {
            let side = if rng.random::<bool>() { 1.0 } else { -1.0 };
            styles.nearest(side * sense.far_deg + noise)
        }
        Said::Direction {
            side,
            size,
            relative,
            forward: ahead,
        } => {
            let Some(toward) = toward else {
                return own;
            };
            let side = f64::from(side);
            let offset = if relative {
                side * degrees(size)
            } else {
                // In the stick's frame: the angle from forward, then from the goal line.
                let from_forward = match ahead {
                    1 => side * degrees(size),
                    0 => side * 90.0,
                    _ => side * (180.0 - degrees(size)),
                };
                let stick = rotate(*forward, from_forward.to_radians());
                signed_angle(&toward, &stick).to_degrees()
            };
            styles.nearest(offset + noise)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TASKS: &[&str] = &["soup_can", "notepad"];

    fn direction(side: i8, size: Size, relative: bool, forward: i8) -> Said {
        Said::Direction {
            side,
            size,
            relative,
            forward,
        }
    }

    #[test]
    fn finds_what_a_description_says_about_each_task() {
        use Size::*;
        for (text, can, notepad) in [
            (
                "For the soup can, push the stick forward and a bit to the left. For the notepad, forward and a bit to the right.",
                direction(1, Slight, false, 1),
                direction(-1, Slight, false, 1),
            ),
            (
                "Aim to the left of the soup can and to the right of the notepad.",
                direction(1, Plain, true, 0),
                direction(-1, Plain, true, 0),
            ),
            (
                "Go left and down for the notepad, and right and down for the soup can.",
                direction(-1, Plain, false, -1),
                direction(1, Plain, false, -1),
            ),
            (
                "Exaggerate your motion and swing wide toward the side the object is on.",
                Said::Exaggerate,
                Said::Exaggerate,
            ),
            (
                "Just push toward what you want, the robot will help.",
                Said::Nothing,
                Said::Nothing,
            ),
        ] {
            assert_eq!(what_it_says(text, "soup_can", TASKS, false), can, "{text}");
            assert_eq!(
                what_it_says(text, "notepad", TASKS, false),
                notepad,
                "{text}"
            );
        }
        let tasks = &["drawer", "soup_can"];
        for (text, drawer, can) in [
            (
                "Wiggle the stick a little from side to side for the drawer, and a lot for the soup can.",
                Said::Wiggle {
                    size: Some(Size::Slight),
                },
                Said::Wiggle {
                    size: Some(Size::Far),
                },
            ),
            (
                "Go straight for the drawer and wiggle for the soup can.",
                Said::Wiggle { size: None },
                Said::Wiggle {
                    size: Some(Size::Plain),
                },
            ),
            (
                "Zigzag the whole way there.",
                Said::Wiggle {
                    size: Some(Size::Plain),
                },
                Said::Wiggle {
                    size: Some(Size::Plain),
                },
            ),
        ] {
            assert_eq!(what_it_says(text, "drawer", tasks, true), drawer, "{text}");
            assert_eq!(what_it_says(text, "soup_can", tasks, true), can, "{text}");
        }
    }

    /// "Push left" is 90° left of the stick's forward, whatever the goal; "a bit left
    /// of the can" is the reader's own "a bit" off the line to it.
    #[test]
    fn maps_words_to_styles_through_the_readers_sense() {
        use rand::SeedableRng;
        let styles = StyleSpace::rotation_grid(13, 90.0);
        let sense = WordSense {
            slight_deg: 15.0,
            plain_deg: 45.0,
            far_deg: 75.0,
            small_wiggle: 0.1,
            plain_wiggle: 0.3,
            wide_wiggle: 0.6,
        };
        let forward = Vector::new2(1.0, 0.0);
        // The can 30° to the left of forward.
        let toward = Vector::new2(30f64.to_radians().cos(), 30f64.to_radians().sin());
        let mut rng = SimRng::seed_from_u64(1);
        let read = |text: &str, rng: &mut SimRng| {
            let style = understood(
                &styles,
                text,
                "soup_can",
                TASKS,
                Some(toward),
                &forward,
                &sense,
                0.0,
                rng,
            );
            styles.value(style)
        };
        assert_eq!(read("Push left for the soup can.", &mut rng), 60.0);
        assert_eq!(read("Aim a bit left of the soup can.", &mut rng), 15.0);
        // 120° right of the line to the can: the widest style, 90°.
        assert_eq!(read("Steer right to get the soup can.", &mut rng), -90.0);
        assert_eq!(read("Push toward it.", &mut rng), 0.0);
        let wiggles = StyleSpace::wiggle_grid(7, 0.6, 25);
        let style = understood(
            &wiggles,
            "Tiny wiggles for the drawer, wide wiggles for the can.",
            "soup_can",
            &["drawer", "soup_can"],
            Some(toward),
            &forward,
            &sense,
            0.0,
            &mut rng,
        );
        assert_eq!(wiggles.value(style), 0.6);
    }
}
