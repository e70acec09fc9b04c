//! Clock, absolute sleeps and preallocated latency histograms.

use hdrhistogram::Histogram;
use hik_shm_types::TimeStats;
use nix::sys::time::TimeSpec;
use nix::time::{ClockId, ClockNanosleepFlags, clock_gettime, clock_nanosleep};

/// CLOCK_MONOTONIC now \[ns\].
pub fn now_ns() -> u64 {
    // CLOCK_MONOTONIC cannot fail on Linux; 0 would only make one cycle look late.
    clock_gettime(ClockId::CLOCK_MONOTONIC).map_or(0, |t| {
        (t.tv_sec() as u64).saturating_mul(1_000_000_000).saturating_add(t.tv_nsec() as u64)
    })
}

/// Sleep until CLOCK_MONOTONIC reaches `deadline_ns` (absolute; `clock_nanosleep` with
/// TIMER_ABSTIME, restarted after signals). No drift: the next deadline is computed from this
/// one, not from the wake-up.
pub fn sleep_until(deadline_ns: u64) {
    let ts = TimeSpec::from(std::time::Duration::from_nanos(deadline_ns));
    while let Err(nix::errno::Errno::EINTR) =
        clock_nanosleep(ClockId::CLOCK_MONOTONIC, ClockNanosleepFlags::TIMER_ABSTIME, &ts)
    {}
}

/// Highest value a histogram tracks exactly \[ns\] (10 s; larger values are clamped).
const HIGHEST_NS: u64 = 10_000_000_000;

/// A latency histogram, preallocated (2 significant digits: 1 % resolution), that records
/// without allocating.
pub struct Latency {
    h: Histogram<u64>,
}

impl Latency {
    /// An empty histogram.
    pub fn new() -> Self {
        Self { h: Histogram::new_with_bounds(1, HIGHEST_NS, 2).expect("static bounds are valid") }
    }

    /// Record one value \[ns\] (clamped into the tracked range). Allocates nothing.
    pub fn record(&mut self, ns: u64) {
        let _ = self.h.record(ns.clamp(1, HIGHEST_NS));
    }

    /// The recorded values as (value \[ns\], count) pairs, for a histogram plot.
    pub fn buckets(&self) -> Vec<(u64, u64)> {
        self.h.iter_recorded().map(|v| (v.value_iterated_to(), v.count_at_value())).collect()
    }

    /// p50, p90, p99, p99.9 and max. A scan of the counts (a few thousand); no allocation.
    pub fn stats(&self) -> TimeStats {
        if self.h.is_empty() {
            return TimeStats::ZERO;
        }
        TimeStats {
            p50_ns: self.h.value_at_quantile(0.5),
            p90_ns: self.h.value_at_quantile(0.9),
            p99_ns: self.h.value_at_quantile(0.99),
            p999_ns: self.h.value_at_quantile(0.999),
            max_ns: self.h.max(),
        }
    }
}
