//! One MCAP bag per reach, `STUDY_DIR/<participant>/reach-NNN.mcap`, of what the
//! session heard while the reach lasted, in the format `ros2 bag` writes:
//!
//! | topic | type | what |
//! |---|---|---|
//! | `/convey/session` | `std_msgs/String` (JSON) | first: the participant, the study set-up's SHA-256, the reach's place in the plan, part, layout and task |
//! | `/convey/study_prompt` | `std_msgs/String` (JSON) | the prompt shown |
//! | `/convey/operator_command` | `convey_msgs/OperatorCommand` | every station's command, as heard |
//! | `/convey/planner_status` | `std_msgs/String` (JSON) | the planner's status, as heard |
//!
//! [`measure`] reads the inputs and the mean belief back from a bag the way the
//! session counts them live: the pushed commands of the station the planner follows,
//! the belief in the task over the planner's statuses after the one the reach started
//! from (the bag's first status, written when it starts). A reach run again after a crash
//! keeps the bag of its first attempt, renamed `reach-NNN.interrupted-K.mcap`.

use super::plan::PlannedReach;
use anyhow::{Context, Result, ensure};
use convey_bag::{BagRecorder, Channel};
use convey_protocol::clock::now_ns;
use convey_protocol::status::PlannerStatus;
use convey_protocol::wire::OperatorCommand;
use convey_ros2::msg::{Message, StringMessage};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The bag's first record.
pub const SESSION: &str = "/convey/session";
/// The prompts.
pub const PROMPT: &str = "/convey/study_prompt";
/// The operator commands.
pub const COMMAND: &str = "/convey/operator_command";
/// The planner's statuses.
pub const STATUS: &str = "/convey/planner_status";

/// What `/convey/session` says.
pub const BAG_KIND: &str = "convey-study reach";

/// Which reach of which study a bag holds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BagHeader {
    /// [`BAG_KIND`].
    pub kind: String,
    /// The participant's ID.
    pub participant: String,
    /// The study set-up's SHA-256.
    pub study_config_sha256: String,
    /// The reach's place in the plan (from 0).
    pub index: usize,
    /// The planned reach.
    pub reach: PlannedReach,
}

/// The bag of reach `index` in a participant's folder.
pub fn path_of(dir: &Path, index: usize) -> PathBuf {
    dir.join(format!("reach-{:03}.mcap", index + 1))
}

/// A reach's bag being written.
pub struct ReachBag {
    recorder: BagRecorder,
    prompts: Channel<StringMessage>,
    commands: Channel<OperatorCommand>,
    statuses: Channel<StringMessage>,
}

impl ReachBag {
    /// Starts the bag of `header`'s reach in `dir`; the bag of an earlier attempt at it
    /// is kept under another name.
    pub fn create(dir: &Path, header: &BagHeader) -> Result<ReachBag> {
        let path = path_of(dir, header.index);
        if path.exists() {
            let kept = (1..)
                .map(|k| path.with_extension(format!("interrupted-{k}.mcap")))
                .find(|p| !p.exists())
                .context("no free name for an earlier attempt's bag")?;
            std::fs::rename(&path, &kept)
                .with_context(|| format!("keeping {} as {}", path.display(), kept.display()))?;
        }
        let recorder = BagRecorder::create(&path)
            .with_context(|| format!("starting the reach's bag {}", path.display()))?;
        let session: Channel<StringMessage> = recorder.channel(SESSION);
        let now = now_ns();
        session.write(
            &StringMessage {
                data: serde_json::to_string(header)?,
            },
            now,
            now,
        );
        Ok(ReachBag {
            prompts: recorder.channel(PROMPT),
            commands: recorder.channel(COMMAND),
            statuses: recorder.channel(STATUS),
            recorder,
        })
    }

    /// Records a prompt (its JSON).
    pub fn prompt(&self, json: &str) {
        let now = now_ns();
        self.prompts
            .write(&StringMessage { data: json.into() }, now, now);
    }

    /// Records an operator command.
    pub fn command(&self, command: &OperatorCommand) {
        self.commands
            .write(command, now_ns(), command.header.stamp_ns);
    }

    /// Records a planner status (its JSON).
    pub fn status(&self, json: &[u8], stamp_ns: u64) {
        let text = StringMessage {
            data: String::from_utf8_lossy(json).into_owned(),
        };
        self.statuses.write(&text, now_ns(), stamp_ns);
    }

    /// Writes the rest and closes the bag.
    pub fn finish(&self) -> Result<()> {
        self.recorder
            .finish()
            .with_context(|| format!("closing {}", self.recorder.path().display()))?;
        Ok(())
    }
}

/// Whether a command is a push: the deadman held and the stick off centre.
pub fn pushed(c: &OperatorCommand) -> bool {
    c.deadman && c.linear.iter().chain(&c.angular).any(|x| x.abs() > 1e-9)
}

/// The stream id a status says the planner follows, as the wire writes it.
pub fn followed_stream(status: &PlannerStatus) -> Option<u32> {
    u32::from_str_radix(status.following_operator.as_deref()?, 16).ok()
}

/// What a reach's bag says.
#[derive(Clone, Debug, PartialEq)]
pub struct BagMeasures {
    /// Its first record.
    pub header: BagHeader,
    /// Pushed commands of the followed station.
    pub inputs: u64,
    /// Mean belief in the task over the statuses, if any.
    pub mean_belief: Option<f64>,
    /// Why reading stopped early, for a bag cut short.
    pub cut_short: Option<String>,
}

/// Reads a reach's bag back (see the module); refuses a bag that is not a reach's.
pub fn measure(path: &Path) -> Result<BagMeasures> {
    let contents = convey_bag::read(path)?;
    let first = contents.messages.first();
    let header = first
        .filter(|m| m.topic == SESSION)
        .and_then(|m| StringMessage::decode(&m.data).ok())
        .and_then(|s| serde_json::from_str::<BagHeader>(&s.data).ok())
        .filter(|h| h.kind == BAG_KIND);
    let Some(header) = header else {
        anyhow::bail!(
            "{} is not a convey-study reach's bag (its first record is not a {SESSION} of kind {BAG_KIND:?})",
            path.display()
        );
    };
    let (mut following, mut last_seq) = (None, None);
    let (mut inputs, mut beliefs, mut belief_sum) = (0u64, 0u32, 0.0);
    for m in &contents.messages {
        match m.topic.as_str() {
            STATUS => {
                let text = StringMessage::decode(&m.data)
                    .with_context(|| format!("{}: a planner status", path.display()))?;
                let Ok(status) = PlannerStatus::decode(text.data.as_bytes()) else {
                    continue;
                };
                following = followed_stream(&status);
                // The first is the one the reach started from (the session wrote it
                // to say whom the planner follows); the belief is over those after.
                if last_seq.is_none() {
                    last_seq = Some(status.seq);
                } else if Some(status.seq) != last_seq {
                    last_seq = Some(status.seq);
                    belief_sum += status
                        .belief
                        .get(&header.reach.task)
                        .copied()
                        .unwrap_or(0.0);
                    beliefs += 1;
                }
            }
            COMMAND => {
                // The bag's CDR, not the wire's format (the inherent `decode`).
                let c = <OperatorCommand as Message>::decode(&m.data)
                    .with_context(|| format!("{}: an operator command", path.display()))?;
                if Some(c.header.stream_id) == following && pushed(&c) {
                    inputs += 1;
                }
            }
            _ => {}
        }
    }
    ensure!(
        beliefs > 0 || inputs == 0,
        "{}: pushes but no planner status",
        path.display()
    );
    Ok(BagMeasures {
        header,
        inputs,
        mean_belief: (beliefs > 0).then(|| belief_sum / f64::from(beliefs)),
        cut_short: contents.cut_short,
    })
}
