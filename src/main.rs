//! The `ocp` command line. All logic lives in the crates; see `ocp help`.
fn main() {
    let code = ocp::cli::run(std::env::args().collect());
    std::process::exit(code);
}
