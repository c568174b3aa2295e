//! Solves a model file as `ocp solve FILE` does, with the model's own
//! solver block and guess, and prints the status, the statics and the
//! smallest margin between the nodes.
//!
//! `cargo run --release --example solve_file -- models/auv.ocp`
use ocp::{Guess, Solver};

fn main() -> Result<(), ocp::Error> {
    let path = std::env::args().nth(1).unwrap_or("models/auv.ocp".into());
    let model = ocp::compile_file(&path)?;
    let solution = Solver::for_model(&model).solve(&model, &Guess::Auto)?;
    println!("{path}: {}", solution.status());
    println!("objective {:.10}", solution.objective());
    for (name, value) in solution.statics() {
        println!("  {name} = {value:.10}");
    }
    if let Some(w) = solution
        .verification
        .as_ref()
        .and_then(|v| v.worst_path.as_ref())
    {
        println!(
            "smallest path margin {:+.3e} ({} at t = {:.4})",
            w.margin, w.name, w.t
        );
    }
    Ok(())
}
