use super::args::{parse_sets, Args};
use super::log::StderrLog;
use anyhow::{bail, Context, Result};
use ocp::report;
use ocp::{Guess, OptionValue, Settings, Solution, Solver};
use ocp_core::settings::SettingError;
use ocp_core::solve::{MeshOutcome, OcpSolution, RefinedSolution};
use ocp_core::OcpModel;
use std::time::Instant;

/// The settings of a model file with `--solver key=value` laid on top and
/// `--nodes` last.
pub fn options(
    model: &dyn OcpModel,
    overrides: &[String],
    nodes: Option<usize>,
) -> Result<Settings> {
    let mut settings = model.info().solver.clone();
    for s in overrides {
        let (k, v) = s
            .split_once('=')
            .with_context(|| format!("--solver takes key=value, found '{s}'"))?;
        let k = k.trim();
        // dotted keys are reserved for back-end namespaces
        if k.contains('.') {
            continue;
        }
        match settings.set(k, &OptionValue::parse(v)) {
            Ok(()) => {}
            Err(SettingError::Unknown { .. }) => bail!("unknown solver option '{k}' (in --solver)"),
            Err(e) => bail!("--solver: {e}"),
        }
    }
    if let Some(n) = nodes {
        if n < 2 {
            bail!("--nodes must be at least 2");
        }
        settings.nodes = n;
    }
    Ok(settings)
}

pub fn run(args: &mut Args) -> Result<i32> {
    let t_start = Instant::now();
    let sets = parse_sets(&args.values("--set")?)?;
    let solver_kv = args.values("--solver")?;
    let guess_kind = args.value("--guess")?;
    let rng = args
        .value("--rng")?
        .map(|s| {
            s.parse::<u64>()
                .context("--rng takes a non-negative integer")
        })
        .transpose()?;
    let nodes = args
        .value("--nodes")?
        .map(|s| s.parse::<usize>().context("--nodes takes an integer"))
        .transpose()?;
    let quiet = args.flag("--quiet");
    let verbose = args.flag("--verbose");
    let out_dir = args.value("--out")?;
    let json = args.flag("--json");
    let sweeps = args.values("--sweep")?;
    let cases = args.value("--cases")?;
    let jobs = args.value("--jobs")?;
    let shard = args.value("--shard")?;
    let table = args.value("--table")?;
    let file = args.next_positional().context("solve needs a model file")?;
    let mut files = vec![file.clone()];
    while let Some(f) = args.next_positional() {
        files.push(f);
    }
    std::mem::replace(args, Args::new(vec![])).finish()?;
    let batch = files.len() > 1
        || !sweeps.is_empty()
        || [&cases, &jobs, &shard, &table].iter().any(|o| o.is_some());
    if batch {
        if out_dir.is_some() || json {
            bail!("--out and --json are for one solve; a batch writes one CSV row per case (--table FILE)");
        }
        return super::batch::run(super::batch::Batch {
            files,
            sets,
            solver: solver_kv,
            guess: guess_kind,
            rng,
            nodes,
            sweeps,
            cases,
            jobs,
            shard,
            table,
        });
    }
    if let Some(dir) = &out_dir {
        // fail before the solve, not after it
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create the output folder '{dir}'"))?;
        let probe =
            std::path::Path::new(dir).join(format!(".ocp-write-test-{}", std::process::id()));
        std::fs::write(&probe, b"")
            .with_context(|| format!("cannot write to the output folder '{dir}'"))?;
        let _ = std::fs::remove_file(&probe);
    }
    let compiled = match ocp_dsl::compile_file(std::path::Path::new(&file), &sets) {
        Ok(c) => c,
        Err(ocp_dsl::DslError::Invalid { rendered, .. }) => {
            eprint!("{rendered}");
            return Ok(1);
        }
        Err(e) => return Err(e.into()),
    };
    if !quiet && !compiled.warnings.is_empty() {
        eprint!("{}", compiled.render_warnings());
    }
    let t_parse = t_start.elapsed().as_secs_f64();
    let model = &compiled.model;
    let settings = options(model, &solver_kv, nodes)?;
    if let Some(path) = &settings.output {
        // fail before the solve, not after it
        probe_writable(path, "the solver output")?;
    }
    let guess = match &guess_kind {
        Some(word) => Guess::parse(word, rng)?,
        None => Guess::Auto,
    };
    let guess = match (guess.resolved(model), rng) {
        (Guess::Pso { rng: None }, Some(r)) => Guess::Pso { rng: Some(r) },
        (g, _) => g,
    };
    let log = StderrLog {
        quiet: quiet || json || settings.print_level == 0,
        verbose,
    };
    let solution = seed_and_solve(model, &settings, &guess, &log, true)?;
    let run = &solution.run;
    let sol = &run.solution;
    let kind = match solution.guess_from {
        Some(t) => format!("{} from its t = {t:.4}", solution.guess.name()),
        None => solution.guess.name(),
    };
    let t_seed = solution.seed_seconds;
    let total = t_start.elapsed().as_secs_f64();
    let report = solution
        .verification
        .as_ref()
        .context("the solve's checks between the nodes are missing")?;
    let times = Times {
        parse: t_parse,
        seed: t_seed,
        solve: solution.solve_seconds,
        total,
    };
    let mut summary = summary_json(model, run, &kind, &times);
    summary = add_verification(&summary, report);
    summary = add_candidates(&summary, &solution);
    let notes = notes_of(model, run, &settings);
    if !notes.is_empty() {
        let mut v: serde_json::Value = serde_json::from_str(&summary).unwrap_or_default();
        v["notes"] = serde_json::json!(notes);
        summary = v.to_string();
    }
    if let Some(dir) = &out_dir {
        write_outputs(model, sol, &summary, std::path::Path::new(dir))?;
    }
    if let Some(path) = &settings.output {
        write_output_file(model, sol, path)?;
    }
    if json {
        println!("{summary}");
    } else {
        print_summary(model, run, &kind, &times);
        print_candidates(&solution);
        for n in &notes {
            println!("note      {n}");
        }
        print_verification(model, report);
        // checks failed on a mesh the solve was not allowed to refine: the
        // step that usually mends it is one flag away
        if !report.verified
            && settings.mesh == ocp_core::settings::MeshMode::Fixed
            && sol.status.is_success()
        {
            println!("  hint     --solver mesh=hp (or `mesh = hp;` in the solver block) refines the mesh until these checks pass, or says which still fail");
        }
        if let Some(path) = &settings.output {
            println!("output    {path}");
        }
        if let Some(dir) = &out_dir {
            println!("outputs   {dir}/: summary.json solution.json solution.csv trajectory.svg states.svg controls.svg");
        }
    }
    Ok(if sol.status.is_success() { 0 } else { 3 })
}

/// The summary's notes: suspect scaling, the control-penalty hint, the
/// SQP's restart and a saddle point left.
fn notes_of(model: &dyn OcpModel, run: &RefinedSolution, settings: &Settings) -> Vec<String> {
    let sol = &run.solution;
    let mut notes = scale_notes(model, sol, settings.gpm.scaling);
    if let Some(n) = penalty_hint(model, run, settings) {
        notes.push(n);
    }
    if sol.sqp.elastic_restart {
        use ocp_core::sqp::{ELASTIC_STREAK, RESTART_PENALTY};
        notes.push(format!(
            "the SQP started again from the guess with elastic_penalty = {RESTART_PENALTY:.0e} after {ELASTIC_STREAK} elastic QPs in a row (its first steps had traded feasibility for the objective); if the model needs that, elastic_penalty = {RESTART_PENALTY:.0e} in its solver block saves those iterations (see docs/solver.md)"
        ));
    }
    if let Some(e) = sol.sqp.saddle {
        notes.push(format!(
            "the solution is a saddle point of the NLP (eigenvalue {e:.3e} of the reduced Hessian on the active constraints, and a point beside it along that direction has a lower merit), and the solve from there did not end lower; another guess may"
        ));
    }
    notes
}

/// A hint when the refinement stopped because a finer mesh's SQP ran out
/// of iterations or time and the model has controls with no penalty: on
/// bang-bang and singular arcs the switches then move by about one node
/// per iteration, and a small control penalty lets the refinement settle.
fn penalty_hint(
    model: &dyn OcpModel,
    run: &RefinedSolution,
    settings: &Settings,
) -> Option<String> {
    use ocp_core::sqp::SqpStatus;
    let last = run.history.last()?;
    let stalled = matches!(last.status, SqpStatus::MaxIterations | SqpStatus::TimeLimit);
    (run.outcome == MeshOutcome::SolveFailed
        && run.history.len() > 1
        && stalled
        && settings.gpm.control_penalty == 0.0
        && !model.info().controls.is_empty())
    .then(|| {
        let size = run.solution.objective.abs();
        format!(
            "the SQP on the finer mesh stopped ({}) before it converged; on bang-bang or singular arcs the control switches move about one node per iteration on fine meshes. A small control penalty usually lets the refinement settle: --solver control_penalty={:.0e} (about 1e-3 of the objective; a few times more if the refinement still stops; see docs/solver.md)",
            last.status,
            if size > 0.0 { 1e-3 * size } else { 1e-3 }
        )
    })
}

/// Makes the guess and solves from it through the facade, reporting to `log`.
pub fn seed_and_solve(
    model: &dyn OcpModel,
    settings: &Settings,
    guess: &Guess,
    log: &StderrLog,
    verify: bool,
) -> Result<Solution> {
    let mut solver = Solver::new(settings.clone()).with_observer(log);
    solver.verify = verify;
    Ok(solver.solve(model, guess)?)
}

/// Whether a file can be written at `path`: a probe file beside it.
pub fn probe_writable(path: &str, what: &str) -> Result<()> {
    let p = std::path::Path::new(path);
    let dir = match p.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => std::path::Path::new("."),
    };
    if p.is_dir() {
        bail!("{what} '{path}' is a folder; give a file name (use --out for a folder)");
    }
    let probe = dir.join(format!(".ocp-write-test-{}", std::process::id()));
    std::fs::write(&probe, b"").with_context(|| format!("cannot write {what} '{path}'"))?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

/// The `output` option's file: `solution.json`'s content for a `.json`
/// name, else the solution CSV (400 dense samples), written atomically.
pub fn write_output_file(model: &dyn OcpModel, sol: &OcpSolution, path: &str) -> Result<()> {
    let d = report::dense(sol, 400);
    let bytes = if path.ends_with(".json") {
        serde_json::to_string_pretty(&report::solution_json(model, sol, &d))?.into_bytes()
    } else {
        report::solution_csv(model, sol, &d).into_bytes()
    };
    report::write_atomic(std::path::Path::new(path), &bytes)
        .with_context(|| format!("cannot write the solver output '{path}'"))
}

fn write_outputs(
    model: &dyn OcpModel,
    sol: &OcpSolution,
    summary: &str,
    dir: &std::path::Path,
) -> Result<()> {
    let d = report::dense(sol, 400);
    let w = |name: &str, bytes: &[u8]| {
        report::write_atomic(&dir.join(name), bytes)
            .with_context(|| format!("cannot write {}", dir.join(name).display()))
    };
    w("summary.json", format!("{summary}\n").as_bytes())?;
    let sj = report::solution_json(model, sol, &d);
    w(
        "solution.json",
        serde_json::to_string_pretty(&sj)?.as_bytes(),
    )?;
    w(
        "solution.csv",
        report::solution_csv(model, sol, &d).as_bytes(),
    )?;
    if let Some(svg) = report::trajectory_svg(model, sol, &d) {
        w("trajectory.svg", svg.as_bytes())?;
    }
    w("states.svg", report::states_svg(model, sol, &d).as_bytes())?;
    w(
        "controls.svg",
        report::controls_svg(model, sol, &d).as_bytes(),
    )?;
    Ok(())
}

pub fn add_verification(summary: &str, r: &ocp_core::verify::VerificationReport) -> String {
    let mut v: serde_json::Value = serde_json::from_str(summary).unwrap_or_default();
    v["verification"] = serde_json::to_value(r).unwrap_or_default();
    v.to_string()
}

pub fn print_verification(model: &dyn OcpModel, r: &ocp_core::verify::VerificationReport) {
    let info = model.info();
    // in a problem in phases a margin's time is the phase's own
    let at = |w: &ocp_core::verify::Margin| r.phase_time(&w.name, w.t);
    println!(
        "verify    between the nodes ({} samples per interval):",
        r.samples_per_interval
    );
    if let Some(w) = &r.worst_path {
        println!(
            "  path     smallest margin {:+.3e} ({} at t = {:.4}){}",
            w.margin,
            w.name,
            at(w),
            if w.margin < -1e-6 {
                "  VIOLATED between nodes"
            } else {
                ""
            }
        );
    }
    if let Some(w) = r.worst_control_path.as_ref().filter(|w| w.margin < 0.0) {
        println!(
            "  controls smallest margin {:+.3e} ({} at t = {:.4})  (a constraint of the controls alone: their interpolating polynomials between the nodes; at the nodes it holds)",
            w.margin,
            w.name,
            at(w)
        );
    }
    if let Some(w) = &r.worst_bound {
        // a control's interpolating polynomial overshoots its bound between
        // the nodes next to a switch; at the nodes the bound holds
        let control = info.controls.iter().any(|c| c.name == w.name);
        println!(
            "  bounds   smallest margin {:+.3e} ({} at t = {:.4}){}",
            w.margin,
            w.name,
            at(w),
            if control && w.margin < 0.0 {
                "  (its interpolating polynomial between the nodes; at the nodes it holds)"
            } else {
                ""
            }
        );
    }
    let fe = r.resim_final_error.iter().cloned().fold(0.0, f64::max);
    let worst_state = r
        .resim_final_error
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .map(|(i, _)| info.states[i].name.as_str())
        .unwrap_or("-");
    println!(
        "  resim    max deviation {:.3e} (relative), final-state error {fe:.3e} ({worst_state}){}",
        r.resim_max_deviation,
        if r.resim_completed {
            ""
        } else {
            ", integration stopped early"
        }
    );
    let oe = r.ode_error.iter().cloned().fold(0.0, f64::max);
    println!(
        "  ode      largest relative error per interval {oe:.3e} ({} intervals)",
        r.ode_error.len()
    );
    if let Some(h) = &r.hamiltonian {
        let expect = match (h.autonomous, h.expected) {
            (true, Some(e)) => {
                format!(" (autonomous, free end time: constant at {e:+.6e} expected)")
            }
            (true, None) => " (autonomous: the variation should be about 0)".to_string(),
            (false, _) => " (time appears explicitly: H need not be constant)".to_string(),
        };
        println!(
            "  costate  Hamiltonian mean {:+.6e}, variation {:.3e}{expect}",
            h.mean, h.variation
        );
    }
    print_phase_checks(r);
    if r.verified {
        println!("  verdict  verified (margins, ODE error and re-simulation within tolerance)");
    } else {
        println!("  verdict  NOT verified: {}", r.failed.join("; "));
    }
}

/// One line per phase of a problem in phases: its worst margin (at the
/// phase's own time) and its states' ODE error.
fn print_phase_checks(r: &ocp_core::verify::VerificationReport) {
    let width = r.phases.iter().map(|p| p.name.len()).max().unwrap_or(0);
    for p in &r.phases {
        let worst = match p.worst.as_ref().filter(|w| w.margin.is_finite()) {
            Some(w) => format!(
                "smallest margin {:+.3e} ({} at t = {:.4})",
                w.margin,
                w.name,
                r.phase_time(&w.name, w.t)
            ),
            None => "no state bound or path constraint".to_string(),
        };
        println!(
            "  phase {:<width$}  {worst}, ODE error {:.3e}: {}",
            p.name,
            p.ode_error,
            if p.verified {
                "verified"
            } else {
                "NOT verified"
            }
        );
    }
}

/// Hints on scaling: a state or control that the transcription leaves
/// unscaled (`gpm::variable_scale`: no `scale`, and no finite bounds on
/// both sides to derive one from) but whose values reach beyond 100. The
/// SQP works on the unknowns as they are; at that size its steps and
/// tolerances fit them poorly. And, after a solve that did not succeed, one
/// scaled by its bounds whose values stay below a hundredth of that scale
/// (bounds far wider than what other constraints allow): its scaled values
/// then live in a sliver of their box.
pub fn scale_notes(
    model: &dyn OcpModel,
    sol: &ocp_core::solve::OcpSolution,
    scaling: bool,
) -> Vec<String> {
    use ocp_core::transcription::interpolation::TrajectoryInterval;
    let info = model.info();
    let tr = &sol.trajectory;
    // the largest |value| of component c over every interval's rows
    let largest = |rows: fn(&TrajectoryInterval) -> &[Vec<f64>], c: usize| {
        tr.intervals
            .iter()
            .flat_map(|iv| rows(iv).iter().map(move |r| r[c].abs()))
            .fold(0.0f64, f64::max)
    };
    let states = info.states.iter().enumerate().map(|(c, v)| {
        let big = largest(|iv| &iv.states, c).max(tr.final_state[c].abs());
        (v, big)
    });
    let controls = info.controls.iter().enumerate();
    let controls = controls.map(|(c, v)| (v, largest(|iv| &iv.controls, c)));
    let mut notes = Vec::new();
    for (v, big) in states.chain(controls) {
        let scale = ocp_core::transcription::gpm::variable_scale(v, scaling);
        if scale.is_none() && big > 100.0 {
            notes.push(format!(
                "'{}' reaches {big:.3e} with no bounds or scale to scale it by: give it `scale {:.0e}` or bounds if the solver struggles",
                v.name,
                10f64.powf(big.log10().floor())
            ));
        }
        let from_bounds = scale.filter(|_| v.scale.is_none());
        if let Some(s) = from_bounds.filter(|s| !sol.status.is_success() && big < 1e-2 * s) {
            notes.push(format!(
                "'{}' is scaled by {s:.3e} (its bounds [{}, {}]) but stays within {big:.3e}: bounds that fit the values it can take, or `scale {:.0e}` on it, would scale the problem better",
                v.name,
                v.lower,
                v.upper,
                10f64.powf(big.max(1e-300).log10().ceil())
            ));
        }
    }
    notes
}

/// Wall-clock seconds of a solve's stages.
pub struct Times {
    pub parse: f64,
    pub seed: f64,
    /// From the seed to the answer: every candidate's solve and the mesh refinement.
    pub solve: f64,
    pub total: f64,
}

pub fn summary_json(model: &dyn OcpModel, run: &RefinedSolution, guess: &str, t: &Times) -> String {
    let sol = &run.solution;
    let info = model.info();
    let statics: serde_json::Map<String, serde_json::Value> = info
        .statics
        .iter()
        .zip(&sol.statics)
        .map(|(v, x)| (v.name.clone(), serde_json::json!(x)))
        .collect();
    serde_json::json!({
        "problem": info.name,
        "status": sol.status.to_string(),
        "message": sol.sqp.message.as_ref().filter(|_| !sol.status.is_success()),
        "blocking": sol.sqp.blocking,
        "violated": if sol.status.is_success() {
            vec![]
        } else {
            sol.sqp.worst_constraints.iter().map(|w| w.0.as_str()).collect::<Vec<_>>()
        },
        "objective": sol.objective,
        "control_penalty": sol.penalty,
        "statics": statics,
        "guess": guess,
        "nodes": sol.mesh.total_points(),
        "iterations": run.total_iterations(),
        "qp_iterations": run.history.iter().map(|h| h.qp_iterations).sum::<usize>(),
        "seconds": {"parse": t.parse, "seed": t.seed, "solve": t.solve, "total": t.total},
        "max_violation": sol.max_violation,
        "max_violation_at": sol.max_violation_at,
        "mesh": {
            "outcome": run.outcome,
            "intervals": sol.mesh.intervals.len(),
            "points": sol.mesh.intervals.iter().map(|iv| iv.points).collect::<Vec<_>>(),
            "breaks": sol.mesh.intervals.iter().map(|iv| iv.start).chain([1.0]).collect::<Vec<_>>(),
            "refinements": run.refinements(),
            "free_breaks": sol.mesh.free_breaks(),
            "switches": switch_list(model, sol),
            "singular": sol.singular.iter().map(|&c| &info.controls[c].name).collect::<Vec<_>>(),
            "phases": phase_spans(model, sol)
                .into_iter()
                .map(|(n, a, b)| serde_json::json!({"name": n, "start": a, "end": b}))
                .collect::<Vec<_>>(),
            "history": run.history,
        },
    })
    .to_string()
}

/// `summary` with the PSO candidates' outcomes, when there were several.
pub fn add_candidates(summary: &str, solution: &Solution) -> String {
    if solution.candidates.is_empty() {
        return summary.to_string();
    }
    let mut v: serde_json::Value = serde_json::from_str(summary).unwrap_or_default();
    v["candidates"] = solution
        .candidates
        .iter()
        .enumerate()
        .map(|(i, c)| {
            serde_json::json!({
                "seed": c.seed,
                "class": c.class,
                "status": c.status.to_string(),
                "objective": c.objective,
                "iterations": c.iterations,
                "seconds": c.seconds,
                "verified": c.verified,
                "chosen": solution.chosen == Some(i),
            })
        })
        .collect();
    v["candidates_skipped"] = solution.skipped_candidates.into();
    v["hops"] = (solution.hops.iter())
        .map(|h| serde_json::json!({"from": h.from, "to": h.to, "via_points": h.via}))
        .collect();
    v.to_string()
}

/// One line per PSO candidate, the one kept marked, when there were several.
fn print_candidates(solution: &Solution) {
    if solution.candidates.is_empty() {
        return;
    }
    // a problem in phases has no corridor classes (one plane per phase)
    let classed = solution.candidates.iter().any(|c| !c.class.is_empty());
    println!(
        "seeds     {} candidates solved side by side{}; the answer is from candidate {}",
        solution.candidates.len(),
        if classed {
            " (winding: the answer's corridor)"
        } else {
            ""
        },
        solution.chosen.map_or(0, |c| c + 1)
    );
    if solution.skipped_candidates > 0 {
        println!(
            "          {} more not solved: the first {} ended LocallyInfeasible, which says the constraints cannot be met (--guess linear|spline or --rng N solves another start alone)",
            solution.skipped_candidates,
            ocp::INFEASIBLE_AGREE
        );
    }
    for (i, c) in solution.candidates.iter().enumerate() {
        let class: Vec<String> = c.class.iter().map(|k| format!("{k:+}")).collect();
        let winding = if classed {
            format!("  winding [{}]", class.join(" "))
        } else {
            String::new()
        };
        println!(
            "  {}{:<2} {:<22} {:<18} objective {:>14.8}  {:>3} iterations {:>7.3} s  {}{}",
            if solution.chosen == Some(i) { '*' } else { ' ' },
            i + 1,
            c.seed,
            c.status.to_string(),
            c.objective,
            c.iterations,
            c.seconds,
            match c.verified {
                Some(true) => "verified",
                Some(false) => "not verified",
                None => "",
            },
            winding
        );
    }
    if let Some(first) = solution.hops.first() {
        let steps: Vec<String> = (solution.hops.iter())
            .map(|h| format!("{:.8} (via {} points)", h.to, h.via))
            .collect();
        println!(
            "hops      its answer solved on neighbouring meshes and back: {:.8} -> {}",
            first.from,
            steps.join(" -> ")
        );
    }
}

/// The solved switches as `(control name, time, from, to)`.
fn switches_of(
    model: &dyn OcpModel,
    sol: &OcpSolution,
) -> Vec<(String, f64, &'static str, &'static str)> {
    let info = model.info();
    let (t0, tf) = (sol.trajectory.t0, sol.trajectory.tf);
    let side = |b: i8| if b < 0 { "lower" } else { "upper" };
    sol.mesh
        .switch_times()
        .into_iter()
        .map(|(c, f, a, b)| {
            let tau = t0 + (tf - t0) * f;
            // a phase's control switches at the phase's own time
            let t = info
                .phases
                .iter()
                .find(|p| p.controls.iter().any(|(i, _)| *i == c))
                .map_or(tau, |p| p.time_at(&sol.statics, tau));
            (info.controls[c].name.clone(), t, side(a), side(b))
        })
        .collect()
}

/// Each phase's name and its start and end times at the solution.
fn phase_spans(model: &dyn OcpModel, sol: &OcpSolution) -> Vec<(String, f64, f64)> {
    model
        .info()
        .phases
        .iter()
        .map(|p| {
            (
                p.name.clone(),
                p.time_at(&sol.statics, 0.0),
                p.time_at(&sol.statics, 1.0),
            )
        })
        .collect()
}

fn switch_list(model: &dyn OcpModel, sol: &OcpSolution) -> serde_json::Value {
    switches_of(model, sol)
        .into_iter()
        .map(|(c, t, a, b)| serde_json::json!({"control": c, "t": t, "from": a, "to": b}))
        .collect()
}

fn print_summary(model: &dyn OcpModel, run: &RefinedSolution, guess: &str, t: &Times) {
    let sol = &run.solution;
    let info = model.info();
    let maximize = info.sense == ocp_core::problem::Sense::Maximize;
    println!("problem   {}", info.name);
    println!("status    {} ({})", sol.status, sol.status.describe());
    if let Some(why) = sol
        .sqp
        .message
        .as_ref()
        .filter(|_| !sol.status.is_success())
    {
        println!("why       {why}");
    }
    if sol.status == ocp_core::sqp::SqpStatus::LocallyInfeasible {
        let names: Vec<&str> = sol
            .sqp
            .worst_constraints
            .iter()
            .map(|w| w.0.as_str())
            .collect();
        println!("violated  {}", names.join("; "));
    }
    if !sol.sqp.blocking.is_empty() {
        println!("held by   {}", sol.sqp.blocking.join("; "));
    }
    println!(
        "objective {:.10}  ({} {})",
        sol.objective,
        if maximize { "maximize" } else { "minimize" },
        info.objective
    );
    if sol.penalty > 0.0 {
        let (verb, sign) = if maximize {
            ("maximized", "minus")
        } else {
            ("minimized", "plus")
        };
        let what = if sol.singular.is_empty() {
            "control_penalty".to_string()
        } else {
            let names: Vec<&str> = (sol.singular.iter())
                .map(|&c| info.controls[c].name.as_str())
                .collect();
            format!(
                "the proximal term on the singular arcs of {}",
                names.join(", ")
            )
        };
        println!(
            "penalty   {:.10}  ({what}: the SQP {verb} the objective {sign} this)",
            sol.penalty
        );
    }
    for (v, x) in info.statics.iter().zip(&sol.statics) {
        println!(
            "  {} = {x:.10}{}",
            v.name,
            v.unit
                .as_deref()
                .map(|u| format!(" {u}"))
                .unwrap_or_default()
        );
    }
    let outcome = match run.outcome {
        MeshOutcome::Fixed => String::new(),
        MeshOutcome::Converged => format!(", refined {} time(s), converged", run.refinements()),
        MeshOutcome::MaxMeshIterations => format!(
            ", refined {} time(s), stopped at max_mesh_iter before the tolerance",
            run.refinements()
        ),
        MeshOutcome::TimeLimit => format!(
            ", refined {} time(s), stopped at the time limit before the tolerance; this is the last mesh solved",
            run.refinements()
        ),
        MeshOutcome::TooManyPoints => format!(
            ", refined {} time(s), stopped: the next mesh would be too large",
            run.refinements()
        ),
        MeshOutcome::SolveFailed if run.history.len() <= 1 => format!(
            ", not refined: the solve on the first mesh failed ({})",
            run.history.last().map(|h| h.status.to_string()).unwrap_or_default()
        ),
        MeshOutcome::SolveFailed => format!(
            ", refined {} time(s), stopped: the solve on a finer mesh failed ({}), this is the last mesh solved",
            run.refinements(),
            run.history.last().map(|h| h.status.to_string()).unwrap_or_default()
        ),
    };
    println!(
        "mesh      {} interval(s), {} LG points{outcome}; guess {guess}",
        sol.mesh.intervals.len(),
        sol.mesh.total_points()
    );
    let phases = phase_spans(model, sol);
    if !phases.is_empty() {
        let unit = info
            .time
            .unit
            .as_deref()
            .map(|u| format!(" {u}"))
            .unwrap_or_default();
        let list: Vec<String> = phases
            .iter()
            .map(|(n, a, b)| format!("{n} [{a:.6}, {b:.6}]"))
            .collect();
        println!(
            "phases    {}{unit} (solved together, each on a normalized clock; its variables are {}.NAME and so on)",
            list.join(", "),
            phases[0].0
        );
    }
    let switches = switches_of(model, sol);
    if !switches.is_empty() {
        let mut line = String::new();
        for (i, (c, t, a, b)) in switches.iter().enumerate() {
            let same = i > 0 && switches[i - 1].0 == *c;
            if i > 0 {
                line.push_str(if same { ", " } else { "; " });
            }
            if !same {
                line.push_str(&format!("{c} "));
            }
            line.push_str(&format!("{a} to {b} at {t:.6}"));
        }
        println!("switches  {line} (solved for: free mesh breaks)");
    }
    println!(
        "sqp       {} iterations{}",
        run.total_iterations(),
        if run.history.len() > 1 {
            format!(
                " over {} meshes ({} on the last solve)",
                run.refinements() + 1,
                sol.iterations
            )
        } else {
            format!(", {} QP iterations", sol.qp_iterations)
        }
    );
    println!(
        "violation {:.3e}{}",
        sol.max_violation,
        sol.max_violation_at
            .as_deref()
            .map(|w| format!(" ({w})"))
            .unwrap_or_default()
    );
    println!(
        "time      parse {:.3} s, seed {:.3} s, solve {:.3} s, total {:.3} s",
        t.parse, t.seed, t.solve, t.total
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use ocp_core::sqp::SqpStatus;

    #[test]
    fn the_penalty_hint_comes_only_when_a_finer_mesh_ran_out_of_iterations() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("models/block_move.ocp");
        let compiled = ocp_dsl::compile_file(&path, &[]).unwrap();
        let model = &compiled.model;
        let mut opts = options(model, &[], None).unwrap();
        let log = StderrLog {
            quiet: true,
            verbose: false,
        };
        let mut run = seed_and_solve(model, &opts, &Guess::Linear, &log, false)
            .unwrap()
            .run;
        assert!(
            penalty_hint(model, &run, &opts).is_none(),
            "one mesh, solved"
        );
        // as if a second, finer mesh had stopped at its iteration limit
        let mut finer = run.history[0].clone();
        finer.status = SqpStatus::MaxIterations;
        run.history.push(finer);
        run.outcome = MeshOutcome::SolveFailed;
        let hint = penalty_hint(model, &run, &opts).expect("a hint");
        // J = 12: a weight of 1e-3 of it
        assert!(hint.contains("control_penalty=1e-2"), "{hint}");
        // not with a penalty already set, nor for another failure
        opts.gpm.control_penalty = 0.01;
        assert!(penalty_hint(model, &run, &opts).is_none());
        opts.gpm.control_penalty = 0.0;
        run.history.last_mut().unwrap().status = SqpStatus::LocallyInfeasible;
        assert!(penalty_hint(model, &run, &opts).is_none());
    }
}
