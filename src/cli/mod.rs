//! The command line: thin wrappers over the crates.

mod args;
mod batch;
mod bench;
mod check;
mod fields;
mod log;
mod solve;
mod verify;

use args::Args;

/// Runs the command line; returns the process exit code.
pub fn run(argv: Vec<String>) -> i32 {
    let mut args = Args::new(argv);
    let cmd = args.next_positional();
    let r = match cmd.as_deref() {
        Some("check") => check::run(&mut args),
        Some("solve") => solve::run(&mut args),
        Some("bench") => bench::run(&mut args),
        Some("verify") => verify::run(&mut args),
        Some("merge") => batch::merge(&mut args),
        Some("fields") => fields::run(&mut args),
        Some("help") | Some("--help") | Some("-h") | None => {
            print!("{USAGE}");
            Ok(0)
        }
        Some("--version") | Some("-V") => {
            println!("ocp {}", env!("CARGO_PKG_VERSION"));
            Ok(0)
        }
        Some(other) => Err(anyhow::anyhow!("unknown command '{other}'\n\n{USAGE}")),
    };
    match r {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            2
        }
    }
}

pub const USAGE: &str = "\
usage: ocp <command> [options]

commands:
  check FILE [--set name=value]... [--deny-warnings]
        parse and check a model file; print a summary, or the diagnostics
  solve FILE [--guess pso|linear|spline|SOLUTION.json] [--rng N] [--nodes N]
             [--set name=value]... [--solver key=value]... [--json] [--quiet]
        solve the problem (the default guess: the model's seed block, else
        linear; --rng overrides the seed's rng; --solver sets any solver
        option, e.g. mesh=hp, control_penalty=0.05); exit 0 when solved, 3
        when the solver stopped without a solution, 1 for an invalid model,
        2 for a bad command line
  solve ... --out DIR   also write summary.json, solution.json, solution.csv and SVG plots
  solve A.ocp B.ocp ... [--sweep name=v1,v2,...]... [--cases FILE.csv] [--jobs N]
             [--shard I/N] [--table FILE.csv]
        a batch: every file with every parameter set (the sweeps' cross
        product, or the rows of a CSV whose header names parameters), solved
        N at a time; one CSV row per case, in case order; --shard I/N solves
        the cases numbered I, I+N, ...
  merge A.csv B.csv ... [--table FILE.csv]
        join the tables of a batch's shards
  fields --out DIR [--count N] [--seed S] [--model FILE]
        write N obstacle fields (3 to 8 circles and rounded rectangles,
        clear of the start, the goal and each other): copies of the model
        (default models/auv.ocp) with its table obs replaced
  verify SOLUTION.json MODEL [--samples N] [--json]
        re-run the checks between nodes (dense path constraints, re-simulation,
        ODE error per interval) on a saved solution
  bench FILE [--repeat R] [--nodes N] [--solver key=value]... [--replan SCENE.ocp]...
  bench DIR [--solver key=value]...   (every model of DIR against its '# reference:')
        solve with each guess (linear, spline, pso) R times; print the table of medians;
        with --replan, each SCENE (FILE with other data) re-solved R times from FILE's answer
";
