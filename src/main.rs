//! The `hydro` command-line program.

fn main() {
    eprintln!(
        "hydro: the simulator and the `paper` command are not built yet (see the hydro-sim issue)"
    );
    std::process::exit(2);
}
