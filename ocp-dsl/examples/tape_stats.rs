//! Prints the size of each compiled tape of a model: `cargo run --example tape_stats -- FILE`.
use ocp_core::OcpModel;
fn main() {
    let path = std::env::args().nth(1).expect("model file");
    let c =
        ocp_dsl::compile_file(std::path::Path::new(&path), &[]).unwrap_or_else(|e| panic!("{e}"));
    let m = &c.model;
    for (name, f) in [("point", &m.point), ("endpoint", &m.endpoint)] {
        println!(
            "{name}: {} inputs, {} outputs, {} ops, {} registers",
            f.tape.n_inputs,
            f.tape.outputs.len(),
            f.tape.ops.len(),
            f.tape.n_regs
        );
    }
    println!(
        "point jacobian nnz {}, hessian nnz {}",
        m.point_jacobian_pattern().nnz(),
        m.point_hessian_pattern().nnz()
    );
}
