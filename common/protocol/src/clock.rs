//! The wall clock as the wire stamps it, and a stamp's age.

/// Nanoseconds since the Unix epoch on this host's clock.
pub fn now_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0)
}

/// Age of a stamp in seconds (negative if it is from the future: clock skew).
pub fn age_s(stamp_ns: u64, now_ns: u64) -> f64 {
    (now_ns as i128 - stamp_ns as i128) as f64 * 1e-9
}
