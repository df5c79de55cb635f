//! `update` never touches the heap: a counting global allocator around many
//! control steps of every variant, in f32 and f64, with faults and a latch
//! of the supervisor included.
//!
//! The allocator needs `unsafe`, so it lives here, outside hydro-core (which
//! forbids `unsafe`).

use hydro::core::{na::Vector2, paper, Controller, Measurement, Real, Reference, Variant};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

// SAFETY: forwards every call to the system allocator unchanged; the only
// addition is a thread-local counter, so each test thread counts its own.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.with(|a| a.set(a.get() + 1));
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.with(|a| a.set(a.get() + 1));
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> usize {
    ALLOCATIONS.with(Cell::get)
}

fn run<T: Real>(variant: Variant) -> usize {
    let ctrl = paper::controller_config::<T>()
        .with_variant(variant)
        .build(paper::nominal_arm())
        .unwrap();
    let mut state = ctrl.init_state();
    let c = |x: f64| -> T { hydro::core::real::c(x) };
    let before = allocations();
    let mut latched = false;
    for k in 0..12_000 {
        let t = c(k as f64 * 1e-4);
        let s = (k as f64 * 1e-4).sin();
        let mut m = Measurement {
            q: Vector2::new(c(1.0 + 0.01 * s), c(0.2)),
            dq: Vector2::new(c(0.4 * s), c(-0.1)),
            p1: Vector2::new(c(4e6), c(6e6)),
            p2: Vector2::new(c(2e6), c(5e6)),
        };
        if k % 1000 == 7 || (5000..8000).contains(&k) {
            m.p1[0] = c(f64::NAN); // the fault path; held for 0.3 s, it latches
        }
        if k % 1000 == 9 {
            m.q[1] = c(3.0); // outside the envelope
        }
        let r = Reference::constant(Vector2::new(c(1.0), c(0.2)));
        let cmd = ctrl.update(&mut state, &m, &r, t, c(1e-4));
        latched |= cmd.telemetry.flags.latched.is_some();
        std::hint::black_box(cmd);
    }
    assert!(
        latched,
        "{}: the supervisor's path was not reached",
        variant.name()
    );
    allocations() - before
}

#[test]
fn update_never_allocates() {
    // The counter works: a Vec allocates.
    let before = allocations();
    std::hint::black_box(vec![1u8; 16]);
    assert!(
        allocations() > before,
        "the counting allocator does not count"
    );

    for v in Variant::ALL {
        assert_eq!(run::<f64>(v), 0, "{} f64 allocated", v.name());
        assert_eq!(run::<f32>(v), 0, "{} f32 allocated", v.name());
    }
}

/// The closed loop allocates only in setup and for the (pre-reserved)
/// record: the count does not grow with the number of steps.
#[test]
fn simulate_allocates_independently_of_the_run_length() {
    use hydro::sim::run::Method;
    use hydro::sim::scenario::Scenario;
    let count = |duration: f64| {
        let mut s = Scenario::paper();
        s.sim_mut().duration_s = duration;
        s.sim_mut().record_every = 1_000_000; // record only the first sample
        let before = allocations();
        let r = hydro::sim::study::run_scenario(&s, Variant::PpfRiseNn, Method::Rk4, None).unwrap();
        let n = allocations() - before;
        drop(r);
        n
    };
    let (short, long) = (count(0.1), count(1.0));
    assert_eq!(short, long, "0.1 s: {short} allocations, 1 s: {long}");
}
