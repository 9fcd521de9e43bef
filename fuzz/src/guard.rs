//! What turns a bad input into a finding besides a panic: an allocation over
//! [`ALLOCATION_LIMIT`] (a size taken on trust from a header) and a case that runs longer than
//! [`CASE_SECONDS`] (a hang). Both abort the process at once, leaving the input on disk as
//! `<findings>/<target>/current` with a line on stderr, so the finding can be replayed.
//!
//! The binary and the smoke test install [`GuardedAllocator`] as their global allocator.

use std::alloc::{GlobalAlloc, Layout, System};
use std::io::Write;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

pub const ALLOCATION_LIMIT: usize = 1 << 30;
pub const CASE_SECONDS: u64 = 10;

static ARMED: AtomicBool = AtomicBool::new(false);
/// Milliseconds since [`start_watchdog`] when the current case began; 0 = between cases.
static CASE_STARTED: AtomicU64 = AtomicU64::new(0);

pub struct GuardedAllocator;

// SAFETY: every call is forwarded to the system allocator unchanged, or aborts.
unsafe impl GlobalAlloc for GuardedAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        check(layout.size());
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        check(layout.size());
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        check(new_size);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

fn check(size: usize) {
    if size > ALLOCATION_LIMIT && ARMED.load(Ordering::Relaxed) {
        // No formatting here: it would allocate.
        let _ = std::io::stderr()
            .write_all(b"fuzz finding: an allocation over 1 GiB while reading the input saved as <findings>/<target>/current (its file: current.file)\n");
        std::process::abort();
    }
}

/// Arms the allocation limit for the cases between [`case_started`] and [`case_finished`].
pub fn case_started(clock: Instant) {
    ARMED.store(true, Ordering::Relaxed);
    CASE_STARTED.store(clock.elapsed().as_millis() as u64 + 1, Ordering::Relaxed);
}

pub fn case_finished() {
    ARMED.store(false, Ordering::Relaxed);
    CASE_STARTED.store(0, Ordering::Relaxed);
}

/// A thread that aborts the process when one case runs past [`CASE_SECONDS`].
pub fn start_watchdog() -> Instant {
    let clock = Instant::now();
    std::thread::spawn(move || {
        loop {
            std::thread::sleep(Duration::from_millis(500));
            let started = CASE_STARTED.load(Ordering::Relaxed);
            if started > 0 && clock.elapsed().as_millis() as u64 > started + 1000 * CASE_SECONDS {
                eprintln!(
                    "fuzz finding: one input ran over {CASE_SECONDS} s (a hang); it is saved as <findings>/<target>/current (its file: current.file)"
                );
                std::process::abort();
            }
        }
    });
    clock
}
