//! Reading a bag back: every message with its topic and schema, in log-time order. A
//! bag cut short (its node killed) is read up to its last whole record.

use crate::BagError;
use std::path::Path;

/// One recorded message.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BagMessage {
    /// Its topic.
    pub topic: String,
    /// Its schema's name (`package/msg/Name`).
    pub schema: String,
    /// When it was logged (ns since the epoch).
    pub log_time: u64,
    /// Its CDR payload.
    pub data: Vec<u8>,
}

/// What a bag holds.
#[derive(Clone, Debug, Default)]
pub struct Contents {
    /// The messages, by log time.
    pub messages: Vec<BagMessage>,
    /// Why reading stopped early, for a bag cut short.
    pub cut_short: Option<String>,
}

/// Reads the bag at `path`.
pub fn read(path: &Path) -> Result<Contents, BagError> {
    let bytes = std::fs::read(path).map_err(|source| BagError::Io {
        path: path.display().to_string(),
        source,
    })?;
    if !bytes.starts_with(mcap::MAGIC) {
        return Err(BagError::NotMcap {
            path: path.display().to_string(),
        });
    }
    // Read record by record (not through the summary, which a killed writer never
    // wrote), so a bag ending mid-chunk still gives its earlier chunks.
    let stream =
        mcap::MessageStream::new_with_options(&bytes, mcap::read::Options::IgnoreEndMagic.into())
            .map_err(|source| BagError::Mcap {
            path: path.display().to_string(),
            source,
        })?;
    let mut contents = Contents::default();
    for message in stream {
        match message {
            Ok(m) => contents.messages.push(BagMessage {
                topic: m.channel.topic.clone(),
                schema: m
                    .channel
                    .schema
                    .as_ref()
                    .map(|s| s.name.clone())
                    .unwrap_or_default(),
                log_time: m.log_time,
                data: m.data.into_owned(),
            }),
            Err(source) if contents.messages.is_empty() => {
                return Err(BagError::Mcap {
                    path: path.display().to_string(),
                    source,
                });
            }
            Err(e) => {
                contents.cut_short = Some(format!(
                    "{}: the bag ends early ({e}) — read {} messages before that",
                    path.display(),
                    contents.messages.len()
                ));
                break;
            }
        }
    }
    contents.messages.sort_by_key(|m| m.log_time);
    Ok(contents)
}

#[cfg(test)]
mod tests {
    use crate::BagRecorder;
    use convey_ros2::Message;
    use convey_ros2::msg::StringMessage;

    fn text(i: usize) -> StringMessage {
        StringMessage {
            data: format!("message {i} {}", "x".repeat(400)),
        }
    }

    #[test]
    fn a_bag_reads_back_and_a_bag_cut_mid_chunk_reads_up_to_the_cut() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.mcap");
        let bag = BagRecorder::create(&path).unwrap();
        let channel = bag.channel::<StringMessage>("/convey/config");
        // Fewer than the recorder's queue holds: none is dropped however late its
        // writer thread runs (on a loaded machine 5000 lost some, by design).
        const N: usize = crate::recorder::QUEUE - 96;
        for i in 0..N {
            channel.write(&text(i), 1_000 + i as u64, 1_000 + i as u64);
        }
        assert_eq!(bag.finish().unwrap(), N as u64);
        let contents = super::read(&path).unwrap();
        assert!(contents.cut_short.is_none());
        assert_eq!(contents.messages.len(), N);
        let last = &contents.messages[N - 1];
        assert_eq!(last.topic, "/convey/config");
        assert_eq!(last.schema, "std_msgs/msg/String");
        assert_eq!(StringMessage::decode(&last.data).unwrap(), text(N - 1));

        // Cut in the middle of the data: an error that says so, the messages before.
        let bytes = std::fs::read(&path).unwrap();
        let cut = dir.path().join("cut.mcap");
        std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
        let contents = super::read(&cut).unwrap();
        let why = contents.cut_short.expect("cut short");
        assert!(why.contains("ends early"), "{why}");
        let read = contents.messages.len();
        assert!(read > 0 && read < N, "{read} messages before the cut");
        // Garbage is an error, not a panic.
        std::fs::write(&cut, b"not an mcap file").unwrap();
        assert!(super::read(&cut).is_err());
    }
}
