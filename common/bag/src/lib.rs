//! Runs as MCAP bags, in the format `ros2 bag` writes by default: one channel per
//! topic with its ROS 2 message schema (`ros2msg`) and CDR payloads, chunked and
//! indexed. [`BagRecorder`] writes from a thread of its own behind a bounded queue (a
//! node never waits for the disk; what the queue cannot take is counted) and closes a
//! chunk every second, so a node killed mid-run loses at most its last second.
//! [`read`] reads a bag back in log-time order, and a bag cut short up to its last
//! whole record, saying so.

mod reader;
mod recorder;

pub use reader::{BagMessage, Contents, read};
pub use recorder::{BagArgs, BagRecorder, Channel};

/// What can go wrong with a bag.
#[derive(Debug, thiserror::Error)]
pub enum BagError {
    /// The file could not be created, opened or written (the cause follows in the
    /// error's chain, once).
    #[error("bag {path}")]
    Io {
        /// The bag.
        path: String,
        /// Why.
        source: std::io::Error,
    },
    /// The MCAP library refused the file or a record.
    #[error("bag {path}")]
    Mcap {
        /// The bag.
        path: String,
        /// Why.
        source: mcap::McapError,
    },
    /// A file of that name exists: a bag is never written over (as `ros2 bag record`
    /// refuses an existing output).
    #[error(
        "bag {path} exists already: give another path (a bag is never written over), or remove it"
    )]
    Exists {
        /// The bag.
        path: String,
    },
    /// A file stands where the bag's folder should be made.
    #[error("bag {path}: cannot make its folder {folder}, a file of that name is in the way")]
    FileInTheWay {
        /// The bag.
        path: String,
        /// The folder it would go in.
        folder: String,
    },
    /// The file is not an MCAP file at all (it lacks MCAP's opening magic bytes).
    #[error("{path} is not an MCAP bag (it does not start with MCAP's magic bytes)")]
    NotMcap {
        /// The file.
        path: String,
    },
    /// The recorder's thread is gone.
    #[error("the bag recorder stopped")]
    Stopped,
}
