use super::args::{parse_sets, Args};
use super::log::StderrLog;
use super::solve::{options, seed_and_solve, write_output_file};
use anyhow::{Context, Result};
use ocp::Guess;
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

/// `ocp bench FILE [--repeat R] [--replan SCENE]...`: the paper's
/// comparison of initial guesses, then each scene re-solved from FILE's
/// answer.
pub fn run(args: &mut Args) -> Result<i32> {
    let sets = parse_sets(&args.values("--set")?)?;
    let solver_kv = args.values("--solver")?;
    let scenes = args.values("--replan")?;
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
    if std::path::Path::new(&file).is_dir() {
        return table(std::path::Path::new(&file), &solver_kv);
    }
    let compiled = match ocp_dsl::compile_file(std::path::Path::new(&file), &sets) {
        Ok(c) => c,
        Err(ocp_dsl::DslError::Invalid { rendered, .. }) => {
            eprint!("{rendered}");
            return Ok(1);
        }
        Err(e) => return Err(e.into()),
    };
    let model = &compiled.model;
    let mut opts = options(model, &solver_kv, nodes)?;
    // the guesses are compared one start each: the PSO row is the swarm's
    // path alone unless `--solver candidates=K` asks for more
    opts.candidates.get_or_insert(1);
    let quiet = StderrLog {
        quiet: true,
        verbose: false,
    };
    let mut guesses = vec![("linear", Guess::Linear), ("spline", Guess::Spline)];
    if model.info().seed.is_some() {
        guesses.push(("pso", Guess::Pso { rng: None }));
    }
    println!(
        "{}: {} LG points, {} QP, median of {repeat} run(s)",
        model.info().name,
        opts.nodes,
        opts.qp.name()
    );
    println!(
        "{:<8} {:>12} {:>18} {:>6} {:>9} {:>9} {:>9} {:>6} {:>6} {:>6} {:>7} {:>8}",
        "guess",
        "objective",
        "status",
        "iter",
        "seed s",
        "solve s",
        "total s",
        "QPs",
        "fact",
        "schur",
        "handed",
        "ms/iter"
    );
    let mut totals = Vec::new();
    for (name, g) in &guesses {
        let (mut obj, mut it, mut seed, mut sol_t, mut tot) =
            (vec![], vec![], vec![], vec![], vec![]);
        let mut status = String::new();
        let mut stats = ocp_core::qp::QpStats::default();
        for _ in 0..repeat.max(1) {
            let t0 = Instant::now();
            let solution = seed_and_solve(model, &opts, g, &quiet, false)?;
            let (r, ts) = (&solution.run, solution.seed_seconds);
            let s = &r.solution;
            obj.push(s.objective);
            it.push(r.total_iterations() as f64);
            seed.push(ts);
            sol_t.push(solution.solve_seconds);
            tot.push(t0.elapsed().as_secs_f64());
            status = s.status.to_string();
            // the counts depend on the model and settings, not on the run
            stats = solution.qp_stats;
        }
        let total = median(tot);
        totals.push(total);
        let (iters, solve) = (median(it), median(sol_t));
        println!(
            "{:<8} {:>12.5} {:>18} {:>6.0} {:>9.3} {:>9.3} {:>9.3} {:>6} {:>6} {:>6} {:>7} {:>8.1}",
            name,
            median(obj),
            status,
            iters,
            median(seed),
            solve,
            total,
            stats.solves,
            stats.factorizations,
            stats.schur_updates,
            stats.fallbacks,
            1e3 * solve / iters.max(1.0)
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
    if !scenes.is_empty() {
        replan(model, &scenes, (&sets, &solver_kv, nodes), repeat, &quiet)?;
    }
    Ok(0)
}

/// The re-plans: `model` solved as `ocp solve` does (its default guess and
/// candidates), its answer
/// written as a `solution.json`, and each scene (a model file: the same
/// problem with other data) solved from it, `repeat` times, as
/// `ocp solve SCENE --guess solution.json` does.
fn replan(
    model: &dyn OcpModel,
    scenes: &[String],
    (sets, solver_kv, nodes): (&[(String, f64)], &[String], Option<usize>),
    repeat: usize,
    quiet: &StderrLog,
) -> Result<()> {
    // a re-plan starts from the answer a plain `ocp solve` gives, with the
    // model's own candidates, not from the guess rows' single start
    let base_opts = options(model, solver_kv, nodes)?;
    let base = seed_and_solve(model, &base_opts, &Guess::Auto, quiet, false)?;
    let file = std::env::temp_dir().join(format!("ocp-bench-replan-{}.json", std::process::id()));
    let path = file.to_string_lossy().to_string();
    write_output_file(model, &base.run.solution, &path)?;
    println!(
        "re-plans from the {} answer (objective {:.10}), median of {repeat} run(s)",
        base.guess.name(),
        base.run.solution.objective
    );
    println!(
        "{:<28} {:>16} {:>18} {:>6} {:>9} {:>9} {:>8}",
        "scene", "objective", "status", "iter", "sqp s", "solve s", "ms/iter"
    );
    let guess = Guess::File(file.clone());
    let result = (|| -> Result<()> {
        for scene in scenes {
            let compiled = match ocp_dsl::compile_file(std::path::Path::new(scene), sets) {
                Ok(c) => c,
                Err(ocp_dsl::DslError::Invalid { rendered, .. }) => {
                    anyhow::bail!("re-plan scene {scene} is not a valid model:\n{rendered}")
                }
                Err(e) => anyhow::bail!("re-plan scene {scene}: {e}"),
            };
            let mut sopts = options(&compiled.model, solver_kv, nodes)?;
            sopts.candidates = Some(1);
            let (mut sqp, mut solve, mut it) = (vec![], vec![], vec![]);
            let (mut obj, mut status) = (f64::NAN, String::new());
            for _ in 0..repeat.max(1) {
                let s = seed_and_solve(&compiled.model, &sopts, &guess, quiet, false)?;
                let sol = &s.run.solution;
                sqp.push(sol.seconds);
                solve.push(s.solve_seconds);
                it.push(s.run.total_iterations() as f64);
                (obj, status) = (sol.objective, sol.status.to_string());
            }
            let name = std::path::Path::new(scene)
                .file_name()
                .map_or(scene.clone(), |n| n.to_string_lossy().to_string());
            let (iters, sqp) = (median(it), median(sqp));
            println!(
                "{:<28} {:>16.10} {:>18} {:>6.0} {:>9.3} {:>9.3} {:>8.1}",
                name,
                obj,
                status,
                iters,
                sqp,
                median(solve),
                1e3 * sqp / iters.max(1.0)
            );
        }
        Ok(())
    })();
    let _ = std::fs::remove_file(&file);
    result
}

/// The value of a `# reference: VALUE` line in a model file's header.
pub fn reference_of(text: &str) -> Option<f64> {
    text.lines()
        .take_while(|l| l.starts_with('#') || l.trim().is_empty())
        .find_map(|l| l.trim_start_matches('#').trim().strip_prefix("reference:"))
        .and_then(|v| v.split_whitespace().next()?.parse().ok())
}

/// `ocp bench DIR`: solves every model of a directory with its default
/// guess and prints a Markdown table against the `# reference:` values of
/// the files' headers.
fn table(dir: &std::path::Path, solver_kv: &[String]) -> Result<i32> {
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .with_context(|| format!("cannot read {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "ocp"))
        .collect();
    files.sort();
    println!(
        "| model | reference | ours | relative error | nodes | intervals | switches | iterations | time (s) | verified | status |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    let mut failed = 0;
    for f in &files {
        let name = f
            .file_stem()
            .unwrap_or_default()
            .to_string_lossy()
            .into_owned();
        let text =
            std::fs::read_to_string(f).with_context(|| format!("cannot read {}", f.display()))?;
        let reference = reference_of(&text);
        let compiled = match ocp_dsl::compile_file(f, &[]) {
            Ok(c) => c,
            Err(e) => {
                println!("| {name} | | | | | | | | | | invalid model: {e} |");
                failed += 1;
                continue;
            }
        };
        let model = &compiled.model;
        let opts = options(model, solver_kv, None)?;
        let t0 = Instant::now();
        let quiet = StderrLog {
            quiet: true,
            verbose: false,
        };
        let solution = seed_and_solve(model, &opts, &Guess::Auto, &quiet, true)?;
        let r = &solution.run;
        let s = &r.solution;
        let secs = t0.elapsed().as_secs_f64();
        let (rs, es) = match reference {
            Some(r) => (
                format!("{r}"),
                format!("{:.1e}", (s.objective - r).abs() / r.abs().max(1e-300)),
            ),
            None => ("-".into(), "-".into()),
        };
        if !s.status.is_success() {
            failed += 1;
        }
        let verified = match &solution.verification {
            Some(v) if v.verified => "yes",
            Some(_) => "no",
            None => "-",
        };
        println!(
            "| {name} | {rs} | {:.10} | {es} | {} | {} | {} | {} | {secs:.2} | {verified} | {} |",
            s.objective,
            s.mesh.total_points(),
            s.mesh.intervals.len(),
            s.mesh.switch_times().len(),
            r.total_iterations(),
            s.status
        );
    }
    Ok(if failed == 0 { 0 } else { 3 })
}
