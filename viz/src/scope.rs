//! Where one robot's entities go in a recording: at the root for a node's own
//! recording, under `robots/<robot id>/` on a dashboard that shows several robots.
//! The conversions log through a [`Scope`], so one conversion serves both.

use rerun::{AsComponents, RecordingStream, RecordingStreamError};

/// A recording and the entity path prefix of one robot in it.
pub struct Scope<'a> {
    rec: &'a RecordingStream,
    prefix: String,
}

/// The parent of every robot's entities on a fleet dashboard.
pub const ROBOTS: &str = "robots";

impl<'a> Scope<'a> {
    /// A node's own recording: paths as they are.
    pub fn root(rec: &'a RecordingStream) -> Self {
        Scope {
            rec,
            prefix: String::new(),
        }
    }

    /// One robot of a fleet: paths under `robots/<robot id>/`.
    pub fn robot(rec: &'a RecordingStream, robot_id: &str) -> Self {
        Scope {
            rec,
            prefix: robot_prefix(robot_id),
        }
    }

    /// `path` in this scope.
    pub fn path(&self, path: &str) -> String {
        if self.prefix.is_empty() {
            path.to_string()
        } else {
            format!("{}/{path}", self.prefix)
        }
    }

    /// Logs at the current time.
    pub fn log<A: ?Sized + AsComponents>(
        &self,
        path: impl AsRef<str>,
        data: &A,
    ) -> Result<(), RecordingStreamError> {
        self.rec.log(self.path(path.as_ref()), data)
    }

    /// Logs for all times.
    pub fn log_static<A: ?Sized + AsComponents>(
        &self,
        path: impl AsRef<str>,
        data: &A,
    ) -> Result<(), RecordingStreamError> {
        self.rec.log_static(self.path(path.as_ref()), data)
    }
}

/// `robots/<robot id>` (the id escaped as entity names are).
pub fn robot_prefix(robot_id: &str) -> String {
    format!("{ROBOTS}/{}", crate::entities::escape(robot_id))
}
