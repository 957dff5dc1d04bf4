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
    /// The file could not be created, opened or written.
    #[error("{path}: {source}")]
    Io {
        /// The bag.
        path: String,
        /// Why.
        source: std::io::Error,
    },
    /// The MCAP library refused the file or a record.
    #[error("{path}: {source}")]
    Mcap {
        /// The bag.
        path: String,
        /// Why.
        source: mcap::McapError,
    },
    /// The recorder's thread is gone.
    #[error("the bag recorder stopped")]
    Stopped,
}
