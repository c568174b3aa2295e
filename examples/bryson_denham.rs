//! The Bryson-Denham problem written in Rust: a double integrator from
//! (0, 1) to (0, -1) in unit time with x <= 1/9, minimizing the control
//! energy. Its optimum is J = 4 (Bryson and Ho, 1975).
//!
//! `cargo run --release --example bryson_denham`
use ocp::{Guess, MeshMode, ModelBuilder, Settings, Solver};

fn main() -> Result<(), ocp::Error> {
    let model = ModelBuilder::new("bryson_denham")
        .time(0.0, 1.0)
        .state("x", f64::NEG_INFINITY, 1.0 / 9.0)
        .state("v", f64::NEG_INFINITY, f64::INFINITY)
        .control("u", f64::NEG_INFINITY, f64::INFINITY)
        .initial("x", 0.0)
        .initial("v", 1.0)
        .last("x", 0.0)
        .last("v", -1.0)
        .dynamics(|p| vec![p["v"], p["u"]])
        .running_cost(|p| p["u"] * p["u"] * 0.5)
        .build()?;
    // the junctions at t = 1/3 and 2/3 need a refined mesh for 1e-6
    let settings = Settings {
        mesh: MeshMode::Hp,
        ..Settings::default()
    };
    let solution = Solver::new(settings).solve(&model, &Guess::Linear)?;
    println!(
        "{}: J = {:.8} (analytic 4), x(0.5) = {:.6}",
        solution.status(),
        solution.objective(),
        solution.state("x", 0.5).unwrap_or(f64::NAN)
    );
    Ok(())
}
