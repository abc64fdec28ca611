//! The fuzzers' allocator: the system allocator, but any single allocation over
//! [`MAX_ALLOCATION_BYTES`] aborts the process with a message. libFuzzer's own
//! `-malloc_limit_mb` needs a sanitizer's malloc hooks, and the fuzz build runs without a
//! sanitizer (`-s none`: burn's kernels are large and safe Rust needs no ASan to find panics),
//! so the targets and the stable replay test install this instead. A decoder that sizes a
//! buffer from a header field must check the field against the input first; this is how a
//! missing check shows.
use std::alloc::{GlobalAlloc, Layout, System};

/// No input of any target may make one allocation larger than this (1 GiB).
pub const MAX_ALLOCATION_BYTES: usize = 1 << 30;

pub struct LimitedAllocator;

fn check(size: usize) {
    if size > MAX_ALLOCATION_BYTES {
        // No formatting: it could allocate. stderr is unbuffered.
        use std::io::Write;
        let _ = std::io::stderr().write_all(
            b"==giraf-fuzz== an allocation over 1 GiB (MAX_ALLOCATION_BYTES): a size taken from the input is unchecked\n",
        );
        std::process::abort();
    }
}

// SAFETY: every call is forwarded to `System` with its arguments unchanged; `check` only reads
// the size and never returns a pointer.
unsafe impl GlobalAlloc for LimitedAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        check(layout.size());
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        check(layout.size());
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        check(new_size);
        unsafe { System.realloc(ptr, layout, new_size) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}
