//! The process allocator, counting the allocations of the cycle thread once it is real-time.
//!
//! The house rule "the cycle allocates nothing" is checked in every run, not only in tests:
//! the cycle thread marks itself after warm-up, every allocation it makes from then on is
//! counted, and the count is published in the status (`cycle_allocations`). The end-to-end
//! test asserts it stays 0 with joint states, obstacles, task changes and status publishing
//! going on.
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use hik_daemon::sync::Counter;

thread_local! {
    static COUNTED: Cell<bool> = const { Cell::new(false) };
}

static CYCLE_ALLOCATIONS: Counter = Counter::new();

/// The system allocator with the cycle thread's counter.
pub struct Counting;

fn note() {
    // `try_with`: during thread teardown the slot may be gone; nothing is counted then.
    if COUNTED.try_with(Cell::get).unwrap_or(false) {
        CYCLE_ALLOCATIONS.add(1);
    }
}

// SAFETY: every call forwards to `System` unchanged with the caller's arguments; the only
// addition is a const-initialised thread-local flag without destructor and an atomic counter,
// neither of which allocates.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note();
        // SAFETY: forwarded with the caller's layout.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note();
        // SAFETY: forwarded with the caller's layout.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note();
        // SAFETY: forwarded with the caller's pointer, layout and size.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded with the caller's pointer and layout.
        unsafe { System.dealloc(ptr, layout) }
    }
}

/// Count the calling thread's allocations from now on (the cycle thread, after warm-up).
pub fn count_this_thread() {
    COUNTED.with(|c| c.set(true));
}

/// Allocations of the counted thread so far.
pub fn cycle_allocations() -> u64 {
    CYCLE_ALLOCATIONS.get()
}
