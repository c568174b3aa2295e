//! The AUV transcription at 50 LG points: building the patterns, and one
//! fill of the constraint values, the Jacobian and the Hessian elements.
//! Run: `cargo bench --bench transcription`.

use criterion::{criterion_group, criterion_main, Criterion};
use ocp::core::nlp::{element_storage, Nlp};
use ocp::core::seed::default_guess;
use ocp::core::transcription::{Gpm, GpmSettings, Mesh};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/models/auv.ocp");
    let m = ocp::dsl::compile_file(std::path::Path::new(path), &[])
        .unwrap()
        .model;
    c.bench_function("auv gpm build (patterns), 50 nodes", |b| {
        b.iter(|| Gpm::try_new(&m, Mesh::single(50), &GpmSettings::default()).unwrap())
    });
    let mut gpm = Gpm::try_new(&m, Mesh::single(50), &GpmSettings::default()).unwrap();
    // a point off the straight line (which runs through two obstacle centres)
    let guess = default_guess(&m);
    let mut x = gpm.initial_point(&guess).unwrap();
    for (j, v) in x.iter_mut().enumerate() {
        *v += 0.01 * ((j % 7) as f64 - 3.0);
    }
    gpm.scale_rows_at(&x);
    let mut cv = vec![0.0; gpm.m()];
    let mut jv = vec![0.0; gpm.jacobian_structure().len()];
    let mut hv = element_storage(&gpm);
    let lambda: Vec<f64> = (0..gpm.m()).map(|i| 0.01 * (i % 5) as f64).collect();
    c.bench_function("auv constraints fill, 50 nodes", |b| {
        b.iter(|| gpm.constraints(black_box(&x), &mut cv).unwrap())
    });
    c.bench_function("auv jacobian fill, 50 nodes", |b| {
        b.iter(|| gpm.jacobian(black_box(&x), &mut jv).unwrap())
    });
    c.bench_function("auv hessian fill, 50 nodes", |b| {
        b.iter(|| gpm.hessian(black_box(&x), 1.0, &lambda, &mut hv).unwrap())
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
