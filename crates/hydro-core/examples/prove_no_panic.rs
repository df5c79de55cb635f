//! Links `update_paper_f32` with `#[no_panic]` (feature `prove-no-panic`):
//! if this example links in a release build, the optimiser removed every
//! panic path of `update` for the paper's f32 configuration.
use core::hint::black_box;
use hydro_core::{na::Vector2, paper, proof::update_paper_f32, Controller, Measurement, Reference};

fn main() {
    let Ok(ctrl) = paper::controller_config::<f32>().build(paper::nominal_arm()) else {
        return;
    };
    let mut s = ctrl.init_state();
    let m = Measurement {
        q: Vector2::new(1.0, 0.2),
        dq: Vector2::zeros(),
        p1: Vector2::new(5e6, 5e6),
        p2: Vector2::new(4e6, 5e6),
    };
    let r = Reference::constant(Vector2::new(1.0, 0.2));
    let cmd = update_paper_f32(
        black_box(&ctrl),
        black_box(&mut s),
        black_box(&m),
        black_box(&r),
        black_box(0.0),
        black_box(1e-4),
    );
    println!("u = {:?}", black_box(cmd).u);
}
