//! The live control tick's allocation guard. With the `alloc-guard` feature (on by
//! default) a counting allocator is installed and every tick is measured on the
//! control thread: an allocation inside it is counted in `robot/status`
//! (`tick_allocations`) and logged by the status publisher — outside the tick. The
//! tick's own log lines (on changes only) are permitted: formatting one may allocate.
//! Without the feature the tick runs unmeasured and the count stays 0.

/// Runs `tick`; the allocations it made on this thread.
#[cfg(feature = "alloc-guard")]
pub fn measured(tick: impl FnOnce()) -> u64 {
    allocation_counter::measure(tick).count_total
}

/// Runs `tick` unmeasured (the `alloc-guard` feature is off): 0.
#[cfg(not(feature = "alloc-guard"))]
pub fn measured(tick: impl FnOnce()) -> u64 {
    tick();
    0
}

/// Runs `f` uncounted: a log line from inside the tick.
#[cfg(feature = "alloc-guard")]
pub fn permit(f: impl FnOnce()) {
    allocation_counter::opt_out(f);
}

/// Runs `f` (the `alloc-guard` feature is off: nothing is counted).
#[cfg(not(feature = "alloc-guard"))]
pub fn permit(f: impl FnOnce()) {
    f();
}

/// A `tracing` event from inside the tick, its formatting not counted:
/// `tick_log!(warn!("…", x))`.
macro_rules! tick_log {
    ($level:ident ! ( $($arg:tt)* )) => {
        $crate::alloc_guard::permit(|| tracing::$level!($($arg)*))
    };
}
pub(crate) use tick_log;
