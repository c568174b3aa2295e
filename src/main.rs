//! The `ocp` command line. All logic lives in the crates; see `ocp help`.

mod cli;

fn main() {
    let code = cli::run(std::env::args().collect());
    std::process::exit(code);
}
