use super::args::{parse_sets, Args};
use super::solve::print_verification;
use anyhow::{Context, Result};
use ocp_core::transcription::Trajectory;
use ocp_core::OcpModel;

/// `ocp verify SOLUTION.json MODEL`: the checks between nodes of a saved solution.
pub fn run(args: &mut Args) -> Result<i32> {
    let sets = parse_sets(&args.values("--set")?)?;
    let samples: usize = args
        .value("--samples")?
        .map(|s| s.parse().context("--samples takes an integer"))
        .transpose()?
        .unwrap_or(100);
    let json = args.flag("--json");
    let sol_path = args
        .next_positional()
        .context("verify needs a solution.json file and a model file")?;
    let model_path = args
        .next_positional()
        .context("verify needs the model file after the solution")?;
    std::mem::replace(args, Args::new(vec![])).finish()?;
    let compiled = match ocp_dsl::compile_file(std::path::Path::new(&model_path), &sets) {
        Ok(c) => c,
        Err(ocp_dsl::DslError::Invalid { rendered, .. }) => {
            eprint!("{rendered}");
            return Ok(1);
        }
        Err(e) => return Err(e.into()),
    };
    let text =
        std::fs::read_to_string(&sol_path).with_context(|| format!("cannot read '{sol_path}'"))?;
    let j: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("'{sol_path}' is not valid JSON"))?;
    let mut traj: Trajectory =
        serde_json::from_value(j["trajectory"].clone()).with_context(|| {
            format!("'{sol_path}' has no valid \"trajectory\" (write it with ocp solve --out)")
        })?;
    let d = compiled.model.info().dims();
    if let Err(why) = traj.validate(d.nx, d.nu, d.ns) {
        anyhow::bail!("'{sol_path}' does not match the model '{model_path}': {why}");
    }
    traj.prepare();
    let mut r = ocp_core::verify::verify(&compiled.model, &traj, samples);
    // the Hamiltonian needs the multipliers: from the file's costates
    let c = &j["costates"];
    if let (Some(h), Some(autonomous)) = (c["hamiltonian"].as_array(), c["autonomous"].as_bool()) {
        let h: Vec<f64> = h.iter().filter_map(|v| v.as_f64()).collect();
        if !h.is_empty() {
            let c = ocp_core::transcription::Costates {
                t: vec![],
                lambda: vec![],
                lambda_final: vec![],
                hamiltonian: h,
                autonomous,
            };
            r.attach_costates_of(&c, &compiled.model, &traj);
        }
    }
    if json {
        println!("{}", serde_json::to_string(&r)?);
    } else {
        print_verification(&compiled.model, &r);
    }
    Ok(0)
}
