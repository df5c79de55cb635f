//! Edits of the paper scenario shared by tests/scenarios.rs and
//! tests/validation.rs: its typed tables, and a refused edit by TOML path.

use hydro::sim::scenario::{Config, Scenario};

/// The tables of a two-joint scenario.
pub fn c2(s: &mut Scenario) -> &mut Config<2> {
    s.config_mut::<2>().expect("a two-joint scenario")
}

/// The schema's error for setting the paper scenario's `path` to `value`
/// (what the types cannot express: a per-joint array of the wrong length,
/// a key removed, a value of the wrong type); the scenario is unchanged and
/// the message names the field and the rule. (A macro: `Scenario::set`
/// takes any `serde::Serialize`, a bound this package cannot name without
/// a serde dependency.)
macro_rules! set_err {
    ($path:expr, $value:expr) => {{
        let mut s = hydro::sim::scenario::Scenario::paper();
        let e = s.set($path, $value).expect_err("the schema accepted it");
        assert_eq!(
            s,
            hydro::sim::scenario::Scenario::paper(),
            "{}: a refused set changed the scenario",
            $path
        );
        let text = e.to_string();
        assert!(
            text.contains(&e.field) && !e.reason.is_empty(),
            "`{text}` must name the field and the rule"
        );
        e
    }};
}
