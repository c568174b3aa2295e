use super::args::{parse_sets, Args};
use anyhow::{Context, Result};
use ocp_core::problem::{ProblemInfo, Sense, TimeEnd, VariableInfo};
use ocp_core::OcpModel;

pub fn run(args: &mut Args) -> Result<i32> {
    let sets = parse_sets(&args.values("--set")?)?;
    let deny = args.flag("--deny-warnings");
    let file = args.next_positional().context("check needs a model file")?;
    std::mem::replace(args, Args::new(vec![])).finish()?;
    match ocp_dsl::compile_file(std::path::Path::new(&file), &sets) {
        Ok(c) => {
            if !c.warnings.is_empty() {
                eprint!("{}", c.render_warnings());
                eprintln!();
            }
            print!("{}", summary(c.model.info()));
            if deny && !c.warnings.is_empty() {
                eprintln!("error: {} warning(s) and --deny-warnings", c.warnings.len());
                return Ok(1);
            }
            Ok(0)
        }
        Err(ocp_dsl::DslError::Invalid {
            rendered,
            diagnostics,
        }) => {
            eprint!("{rendered}");
            let n = diagnostics.iter().filter(|d| d.is_error()).count();
            eprintln!("\nerror: {file}: {n} error(s)");
            Ok(1)
        }
        Err(e) => Err(e.into()),
    }
}

fn var_list(v: &[VariableInfo]) -> String {
    v.iter()
        .map(|x| match &x.unit {
            Some(u) => format!("{} [{u}]", x.name),
            None => x.name.clone(),
        })
        .collect::<Vec<_>>()
        .join(", ")
}

fn end(info: &ProblemInfo, e: TimeEnd) -> String {
    match e {
        TimeEnd::Fixed(v) => format!("{v}"),
        TimeEnd::Static(i) => info.statics[i].name.clone(),
    }
}

fn names(items: Vec<&str>) -> String {
    if items.is_empty() {
        "none".into()
    } else if items.len() <= 8 {
        items.join(", ")
    } else {
        format!(
            "{}, ..., {}",
            items[..4].join(", "),
            items[items.len() - 2..].join(", ")
        )
    }
}

/// The summary printed by `ocp check`.
pub fn summary(info: &ProblemInfo) -> String {
    let mut s = String::new();
    let desc = info
        .description
        .as_deref()
        .map(|d| format!(": {d}"))
        .unwrap_or_default();
    s.push_str(&format!("problem {}{desc}\n", info.name));
    s.push_str(&format!(
        "  states ({}): {}\n",
        info.states.len(),
        var_list(&info.states)
    ));
    s.push_str(&format!(
        "  controls ({}): {}\n",
        info.controls.len(),
        var_list(&info.controls)
    ));
    s.push_str(&format!(
        "  statics ({}): {}\n",
        info.statics.len(),
        var_list(&info.statics)
    ));
    s.push_str(&format!(
        "  time: {} in [{}, {}]\n",
        info.time.name,
        end(info, info.time.start),
        end(info, info.time.end)
    ));
    s.push_str(&format!(
        "  path constraints ({}): {}\n",
        info.path.len(),
        names(info.path.iter().map(|c| c.name.as_str()).collect())
    ));
    let fixed = info
        .initial_fixed
        .iter()
        .chain(&info.final_fixed)
        .filter(|f| f.is_some())
        .count();
    s.push_str(&format!(
        "  boundary constraints ({}): {}; fixed end values: {fixed}\n",
        info.boundary.len(),
        names(info.boundary.iter().map(|c| c.name.as_str()).collect())
    ));
    s.push_str(&format!(
        "  integral terms ({}): {}\n",
        info.integrals.len(),
        names(info.integrals.iter().map(|c| c.as_str()).collect())
    ));
    let sense = if info.sense == Sense::Maximize {
        "maximize"
    } else {
        "minimize"
    };
    s.push_str(&format!("  objective: {sense} {}\n", info.objective));
    if let Some(seed) = &info.seed {
        let plane: Vec<&str> = seed
            .plane
            .iter()
            .map(|&i| info.states[i].name.as_str())
            .collect();
        s.push_str(&format!("  seed: pso on ({})\n", plane.join(", ")));
    }
    s
}
