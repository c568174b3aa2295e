//! The AUV's dynamics and path-constraint derivatives at 50 nodes: values,
//! all Jacobian blocks and all Hessian blocks of the Lagrangian.
//! Run: `cargo bench -p ocp-dsl --bench derivatives`.

use criterion::{criterion_group, criterion_main, Criterion};
use ocp_core::OcpModel;
use std::hint::black_box;

fn nodes(n: usize) -> Vec<Vec<f64>> {
    (0..n)
        .map(|k| {
            let s = k as f64 / n as f64;
            vec![
                25.0 * s + 0.3,
                25.0 * s * s + 0.1,
                0.7 + 0.2 * s,
                0.5 * (1.0 - s),
                0.05,
                0.01,
                40.0,
                -10.0,
                3.0,
                60.0,
                60.0 * s,
            ]
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../models/auv.ocp");
    let m = ocp_dsl::compile_file(std::path::Path::new(path), &[])
        .unwrap()
        .model;
    let z = nodes(50);
    let n_out = m.info().dims().point_outputs();
    let mut out = vec![0.0; n_out];
    let mut jac = vec![0.0; m.point_jacobian_pattern().nnz()];
    let mut hes = vec![0.0; m.point_hessian_pattern().nnz()];
    let w: Vec<f64> = (0..n_out).map(|k| 0.1 + 0.01 * k as f64).collect();
    c.bench_function("auv values, 50 nodes", |b| {
        b.iter(|| {
            for zk in &z {
                m.point(black_box(zk), &mut out);
            }
        })
    });
    c.bench_function("auv jacobians, 50 nodes", |b| {
        b.iter(|| {
            for zk in &z {
                m.point_jacobian(black_box(zk), &mut jac);
            }
        })
    });
    c.bench_function("auv hessian blocks, 50 nodes", |b| {
        b.iter(|| {
            for zk in &z {
                m.point_hessian(black_box(zk), &w, &mut hes);
            }
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
