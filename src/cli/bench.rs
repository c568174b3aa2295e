use super::args::{parse_sets, Args};
use super::solve::{make_guess, options, solve_options};
use anyhow::{Context, Result};
use ocp_core::qp;
use ocp_core::solve::solve;
use ocp_core::OcpModel;
use std::time::Instant;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    if n == 0 {
        f64::NAN
    } else if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// `ocp bench FILE [--repeat R]`: the paper's comparison of initial guesses.
pub fn run(args: &mut Args) -> Result<i32> {
    let sets = parse_sets(&args.values("--set")?)?;
    let solver_kv = args.values("--solver")?;
    let repeat: usize = args
        .value("--repeat")?
        .map(|s| s.parse().context("--repeat takes an integer"))
        .transpose()?
        .unwrap_or(3);
    let nodes = args
        .value("--nodes")?
        .map(|s| s.parse::<usize>().context("--nodes takes an integer"))
        .transpose()?;
    let file = args.next_positional().context("bench needs a model file")?;
    std::mem::replace(args, Args::new(vec![])).finish()?;
    let compiled = match ocp_dsl::compile_file(std::path::Path::new(&file), &sets) {
        Ok(c) => c,
        Err(ocp_dsl::DslError::Invalid { rendered, .. }) => {
            eprint!("{rendered}");
            return Ok(1);
        }
        Err(e) => return Err(e.into()),
    };
    let model = &compiled.model;
    let opts = options(model, &solver_kv, nodes, true)?;
    let mut guesses = vec!["linear", "spline"];
    if model.info().seed.is_some() {
        guesses.push("pso");
    }
    println!(
        "{}: {} LG points, {} QP, median of {repeat} run(s)",
        model.info().name,
        opts.nodes,
        opts.qp
    );
    println!(
        "{:<8} {:>12} {:>18} {:>6} {:>9} {:>9} {:>9}",
        "guess", "objective", "status", "iter", "seed s", "solve s", "total s"
    );
    let mut totals = Vec::new();
    for g in &guesses {
        let (mut obj, mut it, mut seed, mut sol_t, mut tot) =
            (vec![], vec![], vec![], vec![], vec![]);
        let mut status = String::new();
        for _ in 0..repeat.max(1) {
            let t0 = Instant::now();
            let guess = make_guess(model, g, None, true)?;
            let ts = t0.elapsed().as_secs_f64();
            let mut backend = qp::backend(&opts.qp)
                .with_context(|| format!("QP backend '{}' is not built in", opts.qp))?;
            let s = solve(model, &guess, &solve_options(&opts), backend.as_mut())?;
            obj.push(s.objective);
            it.push(s.iterations as f64);
            seed.push(ts);
            sol_t.push(s.seconds);
            tot.push(t0.elapsed().as_secs_f64());
            status = s.status.to_string();
        }
        let total = median(tot);
        totals.push(total);
        println!(
            "{:<8} {:>12.5} {:>18} {:>6.0} {:>9.3} {:>9.3} {:>9.3}",
            g,
            median(obj),
            status,
            median(it),
            median(seed),
            median(sol_t),
            total
        );
    }
    if totals.len() == 3 {
        let red = |other: f64| 100.0 * (1.0 - totals[2] / other);
        println!(
            "pso against linear: {:+.1}% compute time; against spline: {:+.1}% (positive: pso is cheaper)",
            red(totals[0]),
            red(totals[1])
        );
    }
    Ok(0)
}
