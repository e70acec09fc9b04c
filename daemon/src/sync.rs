//! The workspace's one place for atomics: `clippy.toml` disallows the raw `std::sync::atomic`
//! types everywhere else. Each type here says what it is for and carries the memory ordering
//! that use needs, so that no call site chooses one:
//!
//! | type | for | ordering |
//! |---|---|---|
//! | [`Flag`] | a request one thread raises and others poll (stop, brake, a trace switch) | relaxed: it orders no other data |
//! | [`Counter`] | a count of events read for statistics (refused requests, allocations) | relaxed |
//! | [`Published`] | a value published with everything written before it (the cycle's heartbeat) | release / acquire |
//! | [`SignalFlag`] | SIGTERM / SIGINT received | relaxed (set by the signal handler) |
//!
//! All of them are lock-free and allocation-free, for the control cycle.
#![allow(clippy::disallowed_types)]

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

/// A request one thread raises and others poll. Relaxed: it publishes no other data (what
/// goes with a request travels through its own channel).
#[derive(Debug, Default)]
pub struct Flag(AtomicBool);

impl Flag {
    /// A lowered flag.
    pub const fn new() -> Self {
        Self(AtomicBool::new(false))
    }

    /// Raise it.
    pub fn raise(&self) {
        self.set(true);
    }

    /// Raise (true) or lower it.
    pub fn set(&self, on: bool) {
        self.0.store(on, Ordering::Relaxed);
    }

    /// Whether it is raised.
    pub fn is_raised(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }
}

/// A count of events, read for statistics only. Relaxed; wraps at `u64::MAX`.
#[derive(Debug, Default)]
pub struct Counter(AtomicU64);

impl Counter {
    /// A count of 0.
    pub const fn new() -> Self {
        Self(AtomicU64::new(0))
    }

    /// Add `n`; returns the count before.
    pub fn add(&self, n: u64) -> u64 {
        self.0.fetch_add(n, Ordering::Relaxed)
    }

    /// The count.
    pub fn get(&self) -> u64 {
        self.0.load(Ordering::Relaxed)
    }
}

/// A value one thread publishes for another, with everything the publisher wrote before it
/// (release on [`Published::publish`], acquire on [`Published::latest`]).
#[derive(Debug, Default)]
pub struct Published(AtomicU64);

impl Published {
    /// Publishes 0.
    pub const fn new() -> Self {
        Self(AtomicU64::new(0))
    }

    /// Publish `v`.
    pub fn publish(&self, v: u64) {
        self.0.store(v, Ordering::Release);
    }

    /// The latest value published.
    pub fn latest(&self) -> u64 {
        self.0.load(Ordering::Acquire)
    }
}

/// Raised by the process's handler of the signals it was made for (nothing else runs in the
/// handler).
#[derive(Debug, Clone)]
pub struct SignalFlag(Arc<AtomicBool>);

impl SignalFlag {
    /// A flag that each of `signals` raises.
    ///
    /// # Errors
    /// If a handler cannot be installed.
    pub fn on(signals: &[std::ffi::c_int]) -> std::io::Result<Self> {
        let flag = Arc::new(AtomicBool::new(false));
        for &sig in signals {
            signal_hook::flag::register(sig, Arc::clone(&flag))?;
        }
        Ok(Self(flag))
    }

    /// Whether one of its signals arrived.
    pub fn is_raised(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_type_keeps_what_it_was_given() {
        let f = Flag::new();
        assert!(!f.is_raised());
        f.raise();
        assert!(f.is_raised());
        f.set(false);
        assert!(!f.is_raised());
        let c = Counter::new();
        assert_eq!(c.add(2), 0);
        assert_eq!(c.add(3), 2);
        assert_eq!(c.get(), 5);
        let p = Published::new();
        p.publish(7);
        assert_eq!(p.latest(), 7);
    }

    #[test]
    fn a_signal_raises_its_flag() {
        // SIGUSR2 only: the test harness does not use it.
        let s = SignalFlag::on(&[signal_hook::consts::SIGUSR2]).expect("handler");
        assert!(!s.is_raised());
        signal_hook::low_level::raise(signal_hook::consts::SIGUSR2).expect("raise");
        assert!(s.is_raised());
    }
}
