//! The TOML scenario loader on arbitrary text: parse, validate and, for a
//! valid 2-DOF scenario, build the controller and run a few updates. Checked:
//! no panic anywhere on the way (errors are fine: they are the point).
#![no_main]

use hydro_core::Controller;
use hydro_sim::scenario::Scenario;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(s) = Scenario::from_toml_str(text) else {
        return;
    };
    let _ = s.to_toml();
    if s.validate().is_err() {
        return;
    }
    let _ = hydro_sim::gains::check_scenario(&s, &hydro_sim::gains::CheckOptions::default());
    if let Ok(setup) = s.build::<2>() {
        let ctrl = setup.controller.build(setup.nominal).unwrap();
        let mut state = ctrl.init_state();
        let plant = setup.plant;
        let y = hydro_sim::plant::Plant::output(&plant, 0.0, &setup.x0);
        for k in 0..10 {
            let t = k as f64 * setup.sim.ts_s;
            let cmd = ctrl.update(&mut state, &y, &setup.trajectory.reference(t), t, setup.sim.ts_s);
            assert!(cmd.u.iter().all(|u| u.is_finite()));
        }
    }
});
