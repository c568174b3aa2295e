//! The seeder's candidate corridors (issue 21): a scene with two ways
//! round an obstacle of known lengths, and answers that do not depend on
//! the number of threads.

use ocp::{Guess, OptionValue, Solver};

/// A point that moves at up to 1 m/s from (0, 0) to (10, 0) past a disc of
/// radius `R` centred `YC` above the straight line: minimum time is the
/// shortest path, a tangent, an arc and a tangent round either side.
const R: f64 = 2.0;
const YC: f64 = 0.5;

fn scene(rng: u64, candidates: usize) -> String {
    format!(
        "problem two_ways \"a point past a disc, two ways round\";
time t in [0, tf];
variables {{ tf: s in [1, 40]; }}
states {{ x: m in [-1, 11]; y: m in [-4, 4]; }}
controls {{ ux: m/s in [-1, 1]; uy: m/s in [-1, 1]; }}
dynamics {{ der(x) = ux; der(y) = uy; }}
path {{
    speed: ux^2 + uy^2 <= 1;
    clear: (x - 5)^2 + (y - {YC})^2 >= {R}^2;
}}
initial {{ x = 0; y = 0; }}
final {{ x = 10; y = 0; }}
minimize tf;
seed pso {{ plane = (x, y); speed = 1; rng = {rng}; candidates = {candidates}; }}
solver {{ nodes = 40; }}
"
    )
}

/// The length of the shortest path from (0, 0) to (10, 0) round the disc,
/// below it (`below`) or above it: two tangents of length sqrt(d^2 - R^2)
/// and the arc between their points of contact.
fn way_round(below: bool) -> f64 {
    let d = (25.0 + YC * YC).sqrt();
    let tangent = (d * d - R * R).sqrt();
    let contact = (R / d).acos();
    // the angle at the centre between the directions to the two ends,
    // on the side of the line (below) or the far side (above)
    let near = 2.0 * (5.0 / YC).atan();
    let side = if below {
        near
    } else {
        2.0 * std::f64::consts::PI - near
    };
    2.0 * tangent + R * (side - 2.0 * contact)
}

fn solve(rng: u64, candidates: usize, threads: Option<usize>) -> ocp::Solution {
    let model = ocp::compile_str("two_ways.ocp", &scene(rng, candidates)).unwrap();
    let mut solver = Solver::for_model(&model);
    if let Some(n) = threads {
        solver
            .settings
            .set("threads", &OptionValue::Number(n as f64))
            .unwrap();
    }
    solver.solve(&model, &Guess::Auto).unwrap()
}

#[test]
fn the_shorter_way_round_is_found_from_every_rng() {
    let (short, long) = (way_round(true), way_round(false));
    assert!(long > 1.05 * short, "{short} {long}");
    for rng in 1..=5 {
        let sol = solve(rng, 4, None);
        assert!(sol.is_success(), "rng {rng}: {}", sol.status());
        let tf = sol.objective();
        // the disc is met at the nodes only, so the answer may cut it a
        // little between them: within 0.5% of the short way, far from the long
        assert!(
            (tf - short).abs() <= 5e-3 * short,
            "rng {rng}: tf = {tf}, short way {short}, long way {long}"
        );
        let (t0, t1) = sol.horizon();
        let y = sol.state("y", 0.5 * (t0 + t1)).unwrap();
        assert!(y < 0.0, "rng {rng}: y halfway = {y}");
        // the swarm's path, the straight line and the cubic, and another
        // corridor's path where the swarms found one
        assert!((3..=4).contains(&sol.candidates.len()), "rng {rng}");
        let chosen = &sol.candidates[sol.chosen.unwrap()];
        assert_eq!(chosen.objective, tf);
    }
}

#[test]
fn candidates_give_the_same_answer_on_one_thread_and_on_two() {
    let one = solve(3, 4, Some(1));
    let two = solve(3, 4, Some(2));
    assert_eq!(one.chosen, two.chosen);
    assert_eq!(one.objective().to_bits(), two.objective().to_bits());
    let (a, b) = (&one.candidates, &two.candidates);
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(b) {
        assert_eq!(
            (&x.seed, &x.class, x.iterations),
            (&y.seed, &y.class, y.iterations)
        );
        assert_eq!(x.objective.to_bits(), y.objective.to_bits());
    }
}

#[test]
fn one_candidate_is_the_pso_seed_alone() {
    let sol = solve(1, 1, None);
    assert!(sol.candidates.is_empty() && sol.chosen.is_none());
    assert!(sol.is_success());
}
