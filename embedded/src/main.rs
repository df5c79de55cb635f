//! Firmware-style example: the paper's 2-DOF f32 PPF-RISE-NN controller in a
//! 10 kHz control loop on a Cortex-M4F, fed with synthetic sensor data.
//!
//! This is what a control interrupt would do: read the sensors, compute the
//! reference, call `update`, write the valve command. Here the "sensors" are
//! a slow sinusoidal perturbation of the reference (`sample`) and the command
//! goes to a volatile sink so that nothing is optimised away.
//!
//! `HYDRO_UPDATES` (build-time, default 1000) sets the number of updates
//! before the program exits through semihosting; the instruction count per
//! update is the difference of two runs with different counts
//! (`scripts/embedded_report.sh`). With the `report` feature the program
//! prints the sizes of the controller and its state and the stack
//! high-water mark of the control loop: how far below `main`'s stack pointer
//! the loop's calls (`sample` and `control_step`, `update` in it) wrote,
//! measured by painting the stack. It is a figure of the `report` build, whose
//! code differs: `report::latch`'s extra `update` calls keep `update` out of
//! line there, so `scripts/embedded_report.sh` checks it against that build's
//! own call-graph bound, not the default build's.

#![no_std]
#![no_main]

use core::hint::black_box;
use cortex_m_rt::entry;
use hydro_core::na::Vector2;
use hydro_core::f32math::sin_cos;
use hydro_core::{paper, Controller, Measurement, Reference, Variant};
use panic_halt as _;

const UPDATES: u32 = match option_env!("HYDRO_UPDATES") {
    Some(s) => parse(s),
    None => 1000,
};

const fn parse(s: &str) -> u32 {
    let b = s.as_bytes();
    let mut i = 0;
    let mut n = 0u32;
    while i < b.len() {
        n = n * 10 + (b[i] - b'0') as u32;
        i += 1;
    }
    n
}

/// The valve outputs (a volatile sink standing in for the DAC registers).
static mut VALVE: [f32; 2] = [0.0; 2];

/// The fake sensor sample and reference at step `k` (kept out of
/// [`control_step`] so that the instruction count of `update` can be told
/// apart from the harness's: `scripts/embedded_report.sh`).
#[inline(never)]
fn sample(k: u32) -> (Measurement<f32, 2>, Reference<f32, 2>, f32) {
    let t = k as f32 * 1e-4;
    // Reference (71) and its derivatives.
    let (s1, c1) = sin_cos(1.2 * t);
    let (s2, c2) = sin_cos(2.0 * t);
    let r = Reference {
        q: Vector2::new(0.4 * s1 + 1.0, 0.2 * s2 + 0.2),
        dq: Vector2::new(0.48 * c1, 0.4 * c2),
        ddq: Vector2::new(-0.576 * s1, -0.8 * s2),
        dddq: Vector2::new(-0.6912 * c1, -1.6 * c2),
    };
    let m = Measurement {
        q: r.q + Vector2::new(0.003 * s2, -0.002),
        dq: r.dq,
        p1: Vector2::new(4.0e6 + 1.0e5 * s1, 6.0e6),
        p2: Vector2::new(2.0e6, 5.0e6 - 1.0e5 * s2),
    };
    (m, r, t)
}

/// One control period: `update` and the sum of the two valve commands.
#[inline(never)]
fn control_step(
    ctrl: &impl Controller<f32, 2, State = hydro_core::ControllerState<f32, 2, { paper::NODES }>>,
    state: &mut hydro_core::ControllerState<f32, 2, { paper::NODES }>,
    m: &Measurement<f32, 2>,
    r: &Reference<f32, 2>,
    t: f32,
) -> f32 {
    let cmd = ctrl.update(state, black_box(m), black_box(r), t, 1e-4);
    cmd.u[0] + cmd.u[1]
}

#[entry]
fn main() -> ! {
    let ctrl = match paper::controller_config::<f32>()
        .with_variant(Variant::PpfRiseNn)
        .build(paper::nominal_arm())
    {
        Ok(c) => c,
        Err(_) => exit(1),
    };
    let mut state = ctrl.init_state();

    #[cfg(feature = "report")]
    report::sizes(&ctrl, &state);
    #[cfg(feature = "report")]
    let painted = report::paint_stack();
    // The loop's stack pointer, read here in `main` (inline `mrs`, no call
    // frame of its own): `sample` and `control_step` are called from it.
    #[cfg(feature = "report")]
    let loop_sp = cortex_m::register::msp::read() as usize;

    let mut acc = 0.0f32;
    for k in 0..UPDATES {
        let (m, r, t) = sample(k);
        acc += control_step(&ctrl, &mut state, &m, &r, t);
        // SAFETY: single-threaded example; a volatile write stands in for the DAC.
        unsafe { core::ptr::write_volatile(core::ptr::addr_of_mut!(VALVE[0]), acc) };
    }

    #[cfg(feature = "report")]
    report::stack_used(painted, loop_sp);
    #[cfg(feature = "report")]
    report::latch(&ctrl, &mut state);
    exit(0)
}

fn exit(code: i32) -> ! {
    use cortex_m_semihosting::debug;
    debug::exit(if code == 0 { debug::EXIT_SUCCESS } else { debug::EXIT_FAILURE });
    loop {
        cortex_m::asm::wfi();
    }
}

#[cfg(feature = "report")]
mod report {
    use cortex_m_semihosting::hprintln;
    use hydro_core::Telemetry;

    const PAINT: u32 = 0xDEAD_BEEF;
    /// How far below the current stack pointer to paint (bytes).
    const DEPTH: usize = 16 * 1024;

    pub fn sizes<C, S>(ctrl: &C, state: &S) {
        hprintln!("size_of controller = {} bytes", core::mem::size_of_val(ctrl));
        hprintln!("size_of state = {} bytes", core::mem::size_of_val(state));
    }

    /// Paints DEPTH bytes below the stack pointer; returns the start address.
    #[inline(never)]
    pub fn paint_stack() -> usize {
        let sp = cortex_m::register::msp::read() as usize;
        let bottom = sp - DEPTH;
        let mut p = bottom;
        while p < sp - 64 {
            // SAFETY: the painted region lies in the unused part of the main
            // stack below the current frame (128 KiB of RAM, far from .bss).
            unsafe { core::ptr::write_volatile(p as *mut u32, PAINT) };
            p += 4;
        }
        bottom
    }

    /// The supervisor on the target: a pressure sensor stuck at an
    /// implausible reading gets 0 V at once and latches the safe stop after
    /// T_f = 0.2 s; the latch holds for good readings until `reset`.
    pub fn latch<C>(ctrl: &C, state: &mut hydro_core::ControllerState<f32, 2, { super::paper::NODES }>)
    where
        C: super::Controller<f32, 2, State = hydro_core::ControllerState<f32, 2, { super::paper::NODES }>>,
    {
        let mut steps = 0u32;
        let mut reason = None;
        while reason.is_none() && steps < 10_000 {
            let (mut m, r, t) = super::sample(super::UPDATES + steps);
            m.p1[0] = 1e30;
            reason = ctrl.update(state, &m, &r, t, 1e-4).telemetry.latched();
            steps += 1;
        }
        let (m, r, t) = super::sample(0);
        let held = ctrl.update(state, &m, &r, t, 1e-4).telemetry.latched().is_some();
        state.reset();
        let cleared = ctrl.update(state, &m, &r, t, 1e-4).telemetry.latched().is_none();
        hprintln!(
            "supervisor: {} after {} faulty steps; held for a good reading: {}; cleared by reset: {}",
            reason.map_or("no latch", |r| r.name()),
            steps,
            held,
            cleared
        );
    }

    /// Reports how much of the painted region the control loop touched: the
    /// distance from `sp`, the stack pointer of `main` at the loop (read by
    /// the caller, so this function's own frame does not shift it), down to
    /// the lowest word the loop's calls overwrote.
    pub fn stack_used(bottom: usize, sp: usize) {
        let mut p = bottom;
        // SAFETY: reads back the region painted above.
        while p < sp && unsafe { core::ptr::read_volatile(p as *const u32) } == PAINT {
            p += 4;
        }
        hprintln!(
            "stack high-water mark of the control loop (sample + control_step) below main's stack pointer = {} bytes",
            sp - p
        );
    }
}
