//! Many solves from one command: several model files, parameter sweeps or a
//! CSV of parameter sets, solved in parallel, one CSV row per case; a share
//! of the cases for one host of a larger study (`--shard I/N`); and `ocp
//! merge` to join the shards' tables.
//!
//! Each case is solved on its own, single-threaded (unless `--solver
//! threads=N` says otherwise), from the same settings,
//! so its row does not depend on the number of jobs or on the shard that
//! solved it; rows are written in case order.

use super::log::StderrLog;
use super::solve::{options, probe_writable, seed_and_solve};
use anyhow::{bail, Context, Result};
use ocp::Guess;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// What the command line says about a batch.
pub struct Batch {
    pub files: Vec<String>,
    pub sets: Vec<(String, f64)>,
    pub solver: Vec<String>,
    pub guess: Option<String>,
    pub rng: Option<u64>,
    pub nodes: Option<usize>,
    pub sweeps: Vec<String>,
    pub cases: Option<String>,
    pub jobs: Option<String>,
    pub shard: Option<String>,
    pub table: Option<String>,
}

/// One solve: a file and the parameters laid on top of `--set`.
struct Case {
    index: usize,
    file: String,
    params: Vec<(String, f64)>,
}

/// The columns after the case's parameters.
const RESULT_COLUMNS: [&str; 8] = [
    "status",
    "objective",
    "verified",
    "nodes",
    "intervals",
    "iterations",
    "seconds",
    "message",
];

pub fn run(b: Batch) -> Result<i32> {
    let (names, sets) = parameter_sets(&b.sweeps, b.cases.as_deref())?;
    let mut cases = Vec::new();
    for f in &b.files {
        for s in &sets {
            cases.push(Case {
                index: cases.len(),
                file: f.clone(),
                params: names.iter().cloned().zip(s.iter().copied()).collect(),
            });
        }
    }
    let total = cases.len();
    if let Some(sh) = &b.shard {
        let (i, n) = parse_shard(sh)?;
        cases.retain(|c| c.index % n == i - 1);
    }
    let jobs = match &b.jobs {
        Some(j) => j
            .parse::<usize>()
            .ok()
            .filter(|&j| j >= 1)
            .with_context(|| format!("--jobs takes a positive integer, found '{j}'"))?,
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    if let Some(path) = &b.table {
        probe_writable(path, "the table")?;
    }
    let rows: Vec<Mutex<Option<Vec<String>>>> = cases.iter().map(|_| Mutex::new(None)).collect();
    let next = AtomicUsize::new(0);
    std::thread::scope(|s| {
        for _ in 0..jobs.min(cases.len()).max(1) {
            s.spawn(|| loop {
                let k = next.fetch_add(1, Ordering::Relaxed);
                let Some(case) = cases.get(k) else { break };
                let row =
                    std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| solve_case(&b, case)))
                        .unwrap_or_else(|_| failed("internal error", "the solve panicked"));
                eprintln!(
                    "case {}/{total}: {} {}",
                    case.index + 1,
                    case.file,
                    row.first().map_or("", |s| s.as_str())
                );
                if let Ok(mut slot) = rows[k].lock() {
                    *slot = Some(row);
                }
            });
        }
    });
    let mut out = String::new();
    let mut header = vec!["case".to_string(), "file".to_string()];
    header.extend(names.iter().cloned());
    header.extend(RESULT_COLUMNS.iter().map(|s| s.to_string()));
    out.push_str(&csv_line(&header));
    let mut all_solved = true;
    for (case, row) in cases.iter().zip(rows) {
        let row = row
            .into_inner()
            .ok()
            .flatten()
            .unwrap_or_else(|| failed("internal error", "no result"));
        all_solved &= row[0] == "Solved" || row[0] == "SolvedAcceptable";
        let mut line = vec![(case.index + 1).to_string(), case.file.clone()];
        line.extend(case.params.iter().map(|(_, v)| v.to_string()));
        line.extend(row);
        out.push_str(&csv_line(&line));
    }
    emit(&out, b.table.as_deref())?;
    Ok(if all_solved { 0 } else { 3 })
}

/// The result columns of one case (status first).
fn solve_case(b: &Batch, case: &Case) -> Vec<String> {
    let mut sets = b.sets.clone();
    for (n, v) in &case.params {
        sets.retain(|(m, _)| m != n);
        sets.push((n.clone(), *v));
    }
    let compiled = match ocp_dsl::compile_file(std::path::Path::new(&case.file), &sets) {
        Ok(c) => c,
        Err(e) => {
            let first = e
                .diagnostics()
                .iter()
                .find(|d| d.is_error())
                .map(|d| format!("{} {}", d.code, d.message))
                .unwrap_or_else(|| e.to_string());
            return failed("invalid model", &first);
        }
    };
    let model = &compiled.model;
    let attempt = || -> Result<Vec<String>> {
        let mut settings = options(model, &b.solver, b.nodes)?;
        // the cases are the batch's parallel work; a case's own threads
        // (the swarms, the candidates) would only contend with them
        settings.threads.get_or_insert(1);
        let guess = match &b.guess {
            Some(word) => Guess::parse(word, b.rng)?,
            None => Guess::Auto,
        };
        let guess = match (guess.resolved(model), b.rng) {
            (Guess::Pso { rng: None }, Some(r)) => Guess::Pso { rng: Some(r) },
            (g, _) => g,
        };
        let log = StderrLog {
            quiet: true,
            verbose: false,
        };
        let solution = seed_and_solve(model, &settings, &guess, &log, true)?;
        let run = &solution.run;
        let sol = &run.solution;
        let verified =
            solution
                .verification
                .as_ref()
                .map_or("", |v| if v.verified { "yes" } else { "no" });
        let message = if sol.status.is_success() {
            String::new()
        } else {
            sol.sqp.message.clone().unwrap_or_default()
        };
        Ok(vec![
            sol.status.to_string(),
            format!("{:.10}", sol.objective),
            verified.to_string(),
            sol.mesh.total_points().to_string(),
            sol.mesh.intervals.len().to_string(),
            run.total_iterations().to_string(),
            format!("{:.3}", solution.solve_seconds + solution.seed_seconds),
            message,
        ])
    };
    attempt().unwrap_or_else(|e| failed("error", &format!("{e:#}")))
}

fn failed(status: &str, message: &str) -> Vec<String> {
    let mut row = vec![status.to_string()];
    row.extend((1..RESULT_COLUMNS.len() - 1).map(|_| String::new()));
    row.push(message.to_string());
    row
}

/// The parameter names and the sets of values: the cross product of the
/// sweeps (`name=v1,v2,...`), or the rows of a CSV whose header names the
/// parameters; one empty set if neither is given.
fn parameter_sets(sweeps: &[String], cases: Option<&str>) -> Result<(Vec<String>, Vec<Vec<f64>>)> {
    if cases.is_some() && !sweeps.is_empty() {
        bail!("--cases and --sweep cannot be combined; put the sweep's values in the CSV");
    }
    if let Some(path) = cases {
        let text =
            std::fs::read_to_string(path).with_context(|| format!("cannot read '{path}'"))?;
        let mut lines = text
            .lines()
            .enumerate()
            .map(|(i, l)| (i + 1, l.trim()))
            .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
        let (_, head) = lines.next().with_context(|| format!("'{path}' is empty"))?;
        let names: Vec<String> = head.split(',').map(|s| s.trim().to_string()).collect();
        let mut sets = Vec::new();
        for (no, l) in lines {
            let vals: Vec<&str> = l.split(',').map(str::trim).collect();
            if vals.len() != names.len() {
                bail!(
                    "'{path}' line {no} has {} fields, the header {}",
                    vals.len(),
                    names.len()
                );
            }
            let mut row = Vec::with_capacity(vals.len());
            for (v, n) in vals.iter().zip(&names) {
                let x: f64 = v
                    .parse()
                    .ok()
                    .filter(|x: &f64| x.is_finite())
                    .with_context(|| format!("'{path}' line {no}: {n} = '{v}' is not a number"))?;
                row.push(x);
            }
            sets.push(row);
        }
        if sets.is_empty() {
            bail!("'{path}' has a header but no cases");
        }
        return Ok((names, sets));
    }
    let mut names = Vec::new();
    let mut sets: Vec<Vec<f64>> = vec![vec![]];
    for s in sweeps {
        let (n, vs) = s
            .split_once('=')
            .with_context(|| format!("--sweep takes name=v1,v2,..., found '{s}'"))?;
        let mut values = Vec::new();
        for v in vs.split(',') {
            let x: f64 = v
                .trim()
                .parse()
                .ok()
                .filter(|x: &f64| x.is_finite())
                .with_context(|| format!("--sweep {n}: '{v}' is not a number"))?;
            values.push(x);
        }
        names.push(n.trim().to_string());
        sets = sets
            .iter()
            .flat_map(|s| {
                values.iter().map(move |&x| {
                    let mut t = s.clone();
                    t.push(x);
                    t
                })
            })
            .collect();
    }
    Ok((names, sets))
}

/// `I/N` with `1 <= I <= N`.
fn parse_shard(s: &str) -> Result<(usize, usize)> {
    let parsed = s.split_once('/').and_then(|(i, n)| {
        Some((
            i.trim().parse::<usize>().ok()?,
            n.trim().parse::<usize>().ok()?,
        ))
    });
    match parsed {
        Some((i, n)) if n >= 1 && (1..=n).contains(&i) => Ok((i, n)),
        _ => bail!("--shard takes I/N with 1 <= I <= N, found '{s}'"),
    }
}

/// A CSV line; a field with a comma, quote or newline is quoted.
fn csv_line(fields: &[String]) -> String {
    let quoted: Vec<String> = fields
        .iter()
        .map(|f| {
            if f.contains([',', '"', '\n']) {
                format!("\"{}\"", f.replace('"', "\"\"").replace('\n', " "))
            } else {
                f.clone()
            }
        })
        .collect();
    format!("{}\n", quoted.join(","))
}

/// Writes the table to `path` whole (a reader never sees half of it), or
/// to stdout.
fn emit(text: &str, path: Option<&str>) -> Result<()> {
    match path {
        Some(p) => ocp::report::write_atomic(std::path::Path::new(p), text.as_bytes())
            .with_context(|| format!("cannot write '{p}'"))?,
        None => print!("{text}"),
    }
    Ok(())
}

/// `ocp merge A.csv B.csv ... [--table OUT]`: the rows of shard tables with
/// one header, in case order, each case once.
pub fn merge(args: &mut super::args::Args) -> Result<i32> {
    let table = args.value("--table")?;
    let mut files = Vec::new();
    while let Some(f) = args.next_positional() {
        files.push(f);
    }
    std::mem::replace(args, super::args::Args::new(vec![])).finish()?;
    if files.is_empty() {
        bail!("merge needs the tables to join");
    }
    let mut header: Option<String> = None;
    let mut rows: Vec<(usize, String)> = Vec::new();
    for f in &files {
        let text = std::fs::read_to_string(f).with_context(|| format!("cannot read '{f}'"))?;
        let mut lines = text.lines();
        let h = lines.next().with_context(|| format!("'{f}' is empty"))?;
        match &header {
            None => header = Some(h.to_string()),
            Some(prev) if prev != h => {
                bail!("'{f}' has another header than '{}': {h}", files[0])
            }
            _ => {}
        }
        for l in lines.filter(|l| !l.trim().is_empty()) {
            let case = l
                .split(',')
                .next()
                .and_then(|c| c.parse::<usize>().ok())
                .with_context(|| format!("'{f}': a row without a case number: {l}"))?;
            if let Some((_, prev)) = rows.iter().find(|(c, _)| *c == case) {
                if prev != l {
                    bail!("case {case} appears twice with different results");
                }
                continue;
            }
            rows.push((case, l.to_string()));
        }
    }
    rows.sort_by_key(|r| r.0);
    let mut out = format!("{}\n", header.unwrap_or_default());
    for (_, l) in rows {
        out.push_str(&l);
        out.push('\n');
    }
    emit(&out, table.as_deref())?;
    Ok(0)
}
