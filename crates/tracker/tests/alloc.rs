//! No allocation per frame after warm-up: counted with a global allocator.

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use common::{DIM, embed, path, toy_index};
use tracker::{Tracker, TrackerConfig};

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.realloc(ptr, layout, new) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn steps_after_warm_up_do_not_allocate() {
    let index = toy_index();
    let mut tracker = Tracker::new(TrackerConfig::default()).unwrap();
    let frames: Vec<[f32; DIM]> = path(120, 80)
        .iter()
        .map(|&(u, v)| {
            let mut f = [0f32; DIM];
            embed(u, v, &mut f);
            f
        })
        .collect();
    // Warm-up: both searches run at least once and the scratch buffers reach their size.
    for f in frames.iter().take(20) {
        tracker.step(&index, f, None).unwrap();
    }
    tracker.reset();
    for f in frames.iter().take(20) {
        tracker.step(&index, f, None).unwrap();
    }
    let before = ALLOCS.load(Ordering::SeqCst);
    for f in &frames {
        std::hint::black_box(tracker.step(&index, f, None).unwrap());
    }
    let after = ALLOCS.load(Ordering::SeqCst);
    assert_eq!(after - before, 0, "allocations during tracking");
}
