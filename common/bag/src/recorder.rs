//! The recorder: channels are declared from the node's threads, messages are encoded
//! there and handed to the writer thread through a bounded queue.

use crate::BagError;
use convey_ros2::Message;
use std::collections::BTreeMap;
use std::io::BufWriter;
use std::marker::PhantomData;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU16, AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// `--record PATH.mcap`: the node records what it sends and receives.
#[derive(Clone, Debug, Default, clap::Args)]
pub struct BagArgs {
    /// Record this node's messages to an MCAP bag (ROS 2 schemas, CDR), readable by
    /// `ros2 bag`, the `mcap` tools and `rerun mcap convert`.
    #[arg(long, value_name = "PATH.mcap")]
    pub record: Option<PathBuf>,
}

/// Messages waiting for the disk (at a few hundred per second, several seconds).
pub(crate) const QUEUE: usize = 4096;
/// Payload buffers kept for reuse: a node's writes allocate nothing once they are in
/// circulation.
const SPARE_BUFFERS: usize = 256;

/// Buffers the writer thread has written, handed back to the writers.
type Spare = Arc<Mutex<Vec<Vec<u8>>>>;

/// A chunk is closed at least this often.
const FLUSH_EVERY: Duration = Duration::from_secs(1);

enum Record {
    Channel {
        id: u16,
        topic: String,
        schema: &'static str,
        definition: &'static str,
    },
    Message {
        channel: u16,
        log_time: u64,
        publish_time: u64,
        data: Vec<u8>,
    },
}

/// A bag being written; cloned handles share it. The bag is finished (summary and
/// indexes written) when [`BagRecorder::finish`] is called or every handle is dropped.
#[derive(Clone)]
pub struct BagRecorder {
    inner: Arc<Inner>,
}

struct Inner {
    tx: Mutex<Option<SyncSender<Record>>>,
    spare: Spare,
    next_channel: AtomicU16,
    dropped: AtomicU64,
    path: PathBuf,
    thread: Mutex<Option<std::thread::JoinHandle<Result<u64, BagError>>>>,
}

/// One topic of the bag, for messages of type `M`.
pub struct Channel<M> {
    id: u16,
    recorder: BagRecorder,
    _message: PhantomData<fn(M)>,
}

impl<M> Clone for Channel<M> {
    fn clone(&self) -> Self {
        Channel {
            id: self.id,
            recorder: self.recorder.clone(),
            _message: PhantomData,
        }
    }
}

impl BagRecorder {
    /// Creates the bag at `path` (and its directory, if missing) and starts its
    /// writer.
    pub fn create(path: &Path) -> Result<BagRecorder, BagError> {
        let io_err = |source| BagError::Io {
            path: path.display().to_string(),
            source,
        };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            if let Some(file) = dir.ancestors().find(|a| a.is_file()) {
                return Err(BagError::FileInTheWay {
                    path: path.display().to_string(),
                    folder: file.display().to_string(),
                });
            }
            std::fs::create_dir_all(dir).map_err(io_err)?;
        }
        let file = std::fs::File::create_new(path).map_err(|source| {
            if source.kind() == std::io::ErrorKind::AlreadyExists {
                BagError::Exists {
                    path: path.display().to_string(),
                }
            } else {
                io_err(source)
            }
        })?;
        let mcap_err = |source| BagError::Mcap {
            path: path.display().to_string(),
            source,
        };
        let writer = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("convey-bag ", env!("CARGO_PKG_VERSION")))
            .compression(Some(mcap::Compression::Zstd))
            .create(BufWriter::new(file))
            .map_err(mcap_err)?;
        let (tx, rx) = std::sync::mpsc::sync_channel(QUEUE);
        let shown = path.display().to_string();
        let spare = Spare::default();
        let returned = spare.clone();
        let thread = std::thread::Builder::new()
            .name("bag".into())
            .spawn(move || write_all(writer, rx, &returned, &shown))
            .map_err(|source| BagError::Io {
                path: path.display().to_string(),
                source,
            })?;
        Ok(BagRecorder {
            inner: Arc::new(Inner {
                tx: Mutex::new(Some(tx)),
                spare,
                next_channel: AtomicU16::new(1),
                dropped: AtomicU64::new(0),
                path: path.to_path_buf(),
                thread: Mutex::new(Some(thread)),
            }),
        })
    }

    /// The bag's path.
    pub fn path(&self) -> &Path {
        &self.inner.path
    }

    /// Declares `topic` for messages of type `M`.
    pub fn channel<M: Message>(&self, topic: &str) -> Channel<M> {
        let id = self.inner.next_channel.fetch_add(1, Ordering::Relaxed);
        // Declarations wait for room: they are few, and a message must not arrive
        // before its channel.
        if let Some(tx) = self.sender() {
            let _ = tx.send(Record::Channel {
                id,
                topic: topic.to_string(),
                schema: M::NAME,
                definition: M::definition(),
            });
        }
        Channel {
            id,
            recorder: self.clone(),
            _message: PhantomData,
        }
    }

    fn sender(&self) -> Option<SyncSender<Record>> {
        self.inner.tx.lock().ok()?.clone()
    }

    /// Messages the queue could not take so far.
    pub fn dropped(&self) -> u64 {
        self.inner.dropped.load(Ordering::Relaxed)
    }

    /// [`BagRecorder::finish`], and says in the log what the bag holds.
    pub fn close(&self) {
        let path = self.path().display();
        match self.finish() {
            Ok(written) => match self.dropped() {
                0 => tracing::info!("bag {path}: {written} messages"),
                n => tracing::warn!(
                    "bag {path}: {written} messages, {n} dropped (the disk fell behind)"
                ),
            },
            Err(e) => tracing::warn!("bag {path} not finished: {e}"),
        }
    }

    /// Stops taking messages, writes what is queued, the summary and the indexes;
    /// returns the messages written.
    pub fn finish(&self) -> Result<u64, BagError> {
        if let Ok(mut tx) = self.inner.tx.lock() {
            tx.take();
        }
        let thread = self.inner.thread.lock().ok().and_then(|mut t| t.take());
        match thread {
            Some(t) => t.join().map_err(|_| BagError::Stopped)?,
            None => Err(BagError::Stopped),
        }
    }
}

impl Drop for Inner {
    fn drop(&mut self) {
        if let Ok(mut tx) = self.tx.lock() {
            tx.take();
        }
        if let Some(thread) = self.thread.lock().ok().and_then(|mut t| t.take()) {
            match thread.join() {
                Ok(Ok(_)) => {}
                Ok(Err(e)) => tracing::warn!("bag not finished: {e}"),
                Err(_) => tracing::warn!("bag writer panicked"),
            }
        }
    }
}

impl<M: Message> Channel<M> {
    /// Queues `message`, logged at `log_time` and published at `publish_time` (ns
    /// since the epoch). Never blocks: a full queue drops it (counted). Encodes into a
    /// buffer the writer has handed back, so it allocates nothing in steady state.
    pub fn write(&self, message: &M, log_time: u64, publish_time: u64) {
        let Some(tx) = self.recorder.sender() else {
            return;
        };
        let mut data = self
            .recorder
            .inner
            .spare
            .lock()
            .ok()
            .and_then(|mut spare| spare.pop())
            .unwrap_or_default();
        message.encode_into(&mut data);
        let record = Record::Message {
            channel: self.id,
            log_time,
            publish_time,
            data,
        };
        if let Err(TrySendError::Full(_)) = tx.try_send(record) {
            self.recorder.inner.dropped.fetch_add(1, Ordering::Relaxed);
        }
    }
}

/// The writer thread: channels and messages in arrival order, a chunk closed every
/// [`FLUSH_EVERY`], the summary at the end.
fn write_all(
    mut writer: mcap::Writer<BufWriter<std::fs::File>>,
    rx: Receiver<Record>,
    spare: &Spare,
    path: &str,
) -> Result<u64, BagError> {
    let mcap_err = |source| BagError::Mcap {
        path: path.to_string(),
        source,
    };
    let mut channels: BTreeMap<u16, u32> = BTreeMap::new();
    let mut written = 0u64;
    let mut last_flush = Instant::now();
    let mut unflushed = false;
    loop {
        let wait = FLUSH_EVERY.saturating_sub(last_flush.elapsed());
        match rx.recv_timeout(wait) {
            Ok(Record::Channel {
                id,
                topic,
                schema,
                definition,
            }) => {
                let schema_id = writer
                    .add_schema(schema, "ros2msg", definition.as_bytes())
                    .map_err(mcap_err)?;
                writer
                    .add_channel_with_id(id, schema_id, &topic, "cdr", &BTreeMap::new())
                    .map_err(mcap_err)?;
                channels.insert(id, 0);
            }
            Ok(Record::Message {
                channel,
                log_time,
                publish_time,
                data,
            }) => {
                let Some(sequence) = channels.get_mut(&channel) else {
                    continue;
                };
                *sequence = sequence.wrapping_add(1);
                let header = mcap::records::MessageHeader {
                    channel_id: channel,
                    sequence: *sequence,
                    log_time,
                    publish_time,
                };
                writer
                    .write_to_known_channel(&header, &data)
                    .map_err(mcap_err)?;
                if let Ok(mut spare) = spare.lock()
                    && spare.len() < SPARE_BUFFERS
                {
                    spare.push(data);
                }
                written += 1;
                unflushed = true;
            }
            Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => break,
        }
        if last_flush.elapsed() >= FLUSH_EVERY {
            if unflushed {
                writer.flush().map_err(mcap_err)?;
                unflushed = false;
            }
            last_flush = Instant::now();
        }
    }
    writer.finish().map_err(mcap_err)?;
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;
    use convey_ros2::msg::StringMessage;

    /// `--record runs/{robot}.mcap` with no `runs/` yet: the directory is made. A bag
    /// that cannot be made names its cause once, and a file that is no bag says so.
    #[test]
    fn a_missing_directory_is_made_and_errors_say_their_cause_once() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("runs/today/ur10.mcap");
        let bag = BagRecorder::create(&path).unwrap();
        bag.channel::<StringMessage>("/t")
            .write(&StringMessage { data: "x".into() }, 1, 1);
        assert_eq!(bag.finish().unwrap(), 1);
        assert_eq!(crate::read(&path).unwrap().messages.len(), 1);

        let file = dir.path().join("plain");
        std::fs::write(&file, "not a bag\n").unwrap();
        let Err(e) = BagRecorder::create(&file.join("x.mcap")) else {
            panic!("a bag under a file was made");
        };
        assert!(matches!(e, BagError::FileInTheWay { .. }), "{e}");
        assert!(error_chain(&e).contains("a file of that name is in the way"));
        // An existing file is never written over.
        let Err(e) = BagRecorder::create(&file) else {
            panic!("a bag was written over an existing file");
        };
        assert!(matches!(e, BagError::Exists { .. }), "{e}");
        assert_eq!(std::fs::read_to_string(&file).unwrap(), "not a bag\n");
        let e = crate::read(&file).unwrap_err();
        assert!(matches!(e, BagError::NotMcap { .. }), "{e}");
        assert!(error_chain(&e).contains("is not an MCAP bag"));
    }

    /// The error and its causes as `anyhow`'s `{:#}` prints them.
    fn error_chain(e: &dyn std::error::Error) -> String {
        let mut out = e.to_string();
        let mut cause = e.source();
        while let Some(c) = cause {
            out.push_str(": ");
            out.push_str(&c.to_string());
            cause = c.source();
        }
        out
    }

    #[test]
    fn written_buffers_come_back_for_reuse() {
        let dir = tempfile::tempdir().unwrap();
        let bag = BagRecorder::create(&dir.path().join("reuse.mcap")).unwrap();
        let channel = bag.channel::<StringMessage>("/t");
        let message = StringMessage {
            data: "x".repeat(100),
        };
        for i in 0..10 {
            channel.write(&message, i, i);
        }
        let returned = bag.inner.spare.clone();
        assert_eq!(bag.finish().unwrap(), 10);
        let spare = returned.lock().unwrap();
        assert!(!spare.is_empty(), "no buffer came back");
        assert!(spare.iter().all(|b| b.capacity() >= 100));
    }
}
