//! The transcription with a model written directly in Rust (no language):
//! `x' = a x + u` with fixed or free final time. Checks the defects at the
//! exact solution, and the NLP derivatives against finite differences.

use ocp_core::nlp::{dense_hessian, element_storage, Nlp};
use ocp_core::problem::*;
use ocp_core::transcription::{Gpm, GpmSettings, Mesh};

/// `x' = a*x + u`, path `x*u <= 10`, objective `tf^2 * x(tf)^2 + q`
/// with `q = integral(u^2 + t x)`.
struct Linear {
    info: ProblemInfo,
    a: f64,
    jp: SparsityPattern,
    hp: SparsityPattern,
    je: SparsityPattern,
    he: SparsityPattern,
}

impl Linear {
    fn new(a: f64, free_tf: bool) -> Linear {
        let statics = if free_tf {
            vec![VariableInfo::new("tf", 0.5, 3.0)]
        } else {
            vec![]
        };
        let ns = statics.len();
        let info = ProblemInfo {
            name: "linear".into(),
            description: None,
            time: TimeInfo {
                name: "t".into(),
                unit: None,
                start: TimeEnd::Fixed(0.0),
                end: if free_tf {
                    TimeEnd::Static(0)
                } else {
                    TimeEnd::Fixed(1.0)
                },
            },
            states: vec![VariableInfo::new("x", -10.0, 10.0)],
            controls: vec![VariableInfo::new("u", -5.0, 5.0)],
            statics,
            path: vec![ConstraintInfo::new("xu", f64::NEG_INFINITY, 10.0)],
            boundary: vec![],
            integrals: vec!["integral(u^2 + t*x)".into()],
            sense: Sense::Minimize,
            objective: "tf^2*x(tf)^2 + integral".into(),
            initial_fixed: vec![Some(1.0)],
            final_fixed: vec![None],
            seed: None,
            solver: Default::default(),
            phases: Vec::new(),
        };
        // z = [x, u, (tf), t]
        let t = 2 + ns;
        let jp = SparsityPattern::new(
            3,
            3 + ns,
            vec![(0, 0), (0, 1), (1, 0), (1, 1), (2, 0), (2, 1), (2, t)],
        );
        let hp = SparsityPattern::new(3 + ns, 3 + ns, vec![(1, 0), (1, 1), (t, 0)]);
        // e = [x0, xf, (tf), q]
        let q = 2 + ns;
        let mut je = vec![(0, 1), (0, q)];
        let mut he = vec![(1, 1)];
        if free_tf {
            je.push((0, 2));
            he.push((2, 1));
            he.push((2, 2));
        }
        je.sort();
        he.sort();
        Linear {
            info,
            a,
            jp,
            hp,
            je: SparsityPattern::new(1, 3 + ns, je),
            he: SparsityPattern::new(3 + ns, 3 + ns, he),
        }
    }
    fn ns(&self) -> usize {
        self.info.statics.len()
    }
    fn tf(&self, e: &[f64]) -> f64 {
        if self.ns() == 1 {
            e[2]
        } else {
            1.0
        }
    }
}

impl OcpModel for Linear {
    fn info(&self) -> &ProblemInfo {
        &self.info
    }
    fn point(&self, z: &[f64], out: &mut [f64]) {
        let (x, u, t) = (z[0], z[1], z[z.len() - 1]);
        out[0] = self.a * x + u;
        out[1] = x * u;
        out[2] = u * u + t * x;
    }
    fn point_jacobian_pattern(&self) -> &SparsityPattern {
        &self.jp
    }
    fn point_jacobian(&self, z: &[f64], v: &mut [f64]) {
        let (x, u, t) = (z[0], z[1], z[z.len() - 1]);
        v.copy_from_slice(&[self.a, 1.0, u, x, t, 2.0 * u, x]);
    }
    fn point_hessian_pattern(&self) -> &SparsityPattern {
        &self.hp
    }
    fn point_hessian(&self, _z: &[f64], w: &[f64], v: &mut [f64]) {
        // d2(x u)/dx du = 1; d2(u^2)/du2 = 2; d2(t x)/dt dx = 1
        v.copy_from_slice(&[w[1], 2.0 * w[2], w[2]]);
    }
    fn endpoint(&self, e: &[f64], out: &mut [f64]) {
        let tf = self.tf(e);
        out[0] = tf * tf * e[1] * e[1] + e[e.len() - 1];
    }
    fn endpoint_jacobian_pattern(&self) -> &SparsityPattern {
        &self.je
    }
    fn endpoint_jacobian(&self, e: &[f64], v: &mut [f64]) {
        let tf = self.tf(e);
        let xf = e[1];
        for (k, &(_, c)) in self.je.entries.iter().enumerate() {
            v[k] = match c {
                1 => 2.0 * tf * tf * xf,
                2 if self.ns() == 1 => 2.0 * tf * xf * xf,
                _ => 1.0,
            };
        }
    }
    fn endpoint_hessian_pattern(&self) -> &SparsityPattern {
        &self.he
    }
    fn endpoint_hessian(&self, e: &[f64], w: &[f64], v: &mut [f64]) {
        let tf = self.tf(e);
        let xf = e[1];
        for (k, &(r, c)) in self.he.entries.iter().enumerate() {
            v[k] = w[0]
                * match (r, c) {
                    (1, 1) => 2.0 * tf * tf,
                    (2, 1) => 4.0 * tf * xf,
                    _ => 2.0 * xf * xf,
                };
        }
    }
}

#[test]
fn defects_vanish_spectrally_at_the_exact_solution() {
    // x' = x, x(0) = 1 on [0, 1]: x = e^t, u = 0
    let m = Linear::new(1.0, false);
    let mut last = f64::INFINITY;
    for n in [3, 6, 9, 12] {
        let gpm = Gpm::try_new(&m, Mesh::single(n), &GpmSettings::default()).unwrap();
        let l = &gpm.layout;
        let mut x = vec![0.0; l.n];
        x[l.state(0, 0, 0)] = 1.0;
        for (i, f) in gpm.node_fractions().iter().enumerate() {
            x[l.state(0, i + 1, 0)] = f.exp();
        }
        x[l.final_state] = 1f64.exp();
        let mut c = vec![0.0; l.m];
        gpm.constraints_unscaled(&x, &mut c).unwrap();
        let defect = (1..=n)
            .map(|i| c[l.defect_row(0, i, 0)].abs())
            .fold(0.0, f64::max);
        let quad = c[l.quadrature_row(0, 0)].abs();
        assert!(
            defect < last / 10.0 || defect < 1e-13,
            "n = {n}: {defect} vs {last}"
        );
        last = defect;
        // Gauss quadrature of e^t is exact to order 2n
        assert!(
            quad < 10f64.powi(-(n as i32)),
            "n = {n}: quadrature residual {quad}"
        );
    }
    assert!(last < 1e-11, "12 points: defect {last}");
    // on several intervals too
    let gpm = Gpm::try_new(&m, Mesh::uniform(4, 6), &GpmSettings::default()).unwrap();
    let l = &gpm.layout;
    let mut x = vec![0.0; l.n];
    for (k, iv) in gpm.mesh.intervals.iter().enumerate() {
        x[l.state(k, 0, 0)] = iv.start.exp();
    }
    let fr = gpm.node_fractions();
    let mut idx = 0;
    for k in 0..4 {
        for i in 1..=6 {
            x[l.state(k, i, 0)] = fr[idx].exp();
            idx += 1;
        }
    }
    x[l.final_state] = 1f64.exp();
    let mut c = vec![0.0; l.m];
    gpm.constraints_unscaled(&x, &mut c).unwrap();
    let worst = (0..l.quadrature_rows)
        .map(|r| c[r].abs())
        .fold(0.0, f64::max);
    assert!(worst < 1e-8, "4 x 6 mesh: defect {worst}");
    for k in 0..4 {
        assert!(c[l.quadrature_row(k, 0)].abs() < 1e-9);
    }
}

pub fn fd_check(nlp: &dyn Nlp, x: &[f64], tol: f64) {
    let (n, m) = (nlp.n(), nlp.m());
    let mut jv = vec![0.0; nlp.jacobian_structure().len()];
    nlp.jacobian(x, &mut jv).unwrap();
    let mut jd = vec![vec![0.0; n]; m];
    for (&(r, c), v) in nlp.jacobian_structure().iter().zip(&jv) {
        jd[r][c] += v;
    }
    let close = |a: f64, b: f64| (a - b).abs() <= tol * (1.0 + a.abs().max(b.abs()));
    for j in 0..n {
        let h = 1e-6 * (1.0 + x[j].abs());
        let (mut xp, mut xm) = (x.to_vec(), x.to_vec());
        xp[j] += h;
        xm[j] -= h;
        let (mut cp, mut cm) = (vec![0.0; m], vec![0.0; m]);
        nlp.constraints(&xp, &mut cp).unwrap();
        nlp.constraints(&xm, &mut cm).unwrap();
        for r in 0..m {
            let fd = (cp[r] - cm[r]) / (2.0 * h);
            assert!(
                close(jd[r][j], fd),
                "J[{r}][{j}] ({} / {}) = {} vs fd {fd}",
                nlp.constraint_name(r),
                nlp.variable_name(j),
                jd[r][j]
            );
        }
        let fd = (nlp.objective(&xp).unwrap() - nlp.objective(&xm).unwrap()) / (2.0 * h);
        let mut g = vec![0.0; n];
        nlp.gradient(x, &mut g).unwrap();
        assert!(close(g[j], fd), "grad[{j}] = {} vs fd {fd}", g[j]);
    }
    // Hessian of the Lagrangian against differences of its gradient
    let lambda: Vec<f64> = (0..m)
        .map(|i| ((i * 7919) % 13) as f64 / 6.5 - 1.0)
        .collect();
    let sigma = 0.7;
    let mut ev = element_storage(nlp);
    nlp.hessian(x, sigma, &lambda, &mut ev).unwrap();
    let hd = dense_hessian(nlp, &ev);
    let grad_l = |xx: &[f64]| -> Vec<f64> {
        let mut g = vec![0.0; n];
        nlp.gradient(xx, &mut g).unwrap();
        g.iter_mut().for_each(|v| *v *= sigma);
        let mut jj = vec![0.0; nlp.jacobian_structure().len()];
        nlp.jacobian(xx, &mut jj).unwrap();
        for (&(r, c), v) in nlp.jacobian_structure().iter().zip(&jj) {
            g[c] += lambda[r] * v;
        }
        g
    };
    for j in 0..n {
        let h = 1e-5 * (1.0 + x[j].abs());
        let (mut xp, mut xm) = (x.to_vec(), x.to_vec());
        xp[j] += h;
        xm[j] -= h;
        let (gp, gm) = (grad_l(&xp), grad_l(&xm));
        for i in 0..n {
            let fd = (gp[i] - gm[i]) / (2.0 * h);
            assert!(
                close(hd[i][j], fd),
                "H[{i}][{j}] ({} / {}) = {} vs fd {fd}",
                nlp.variable_name(i),
                nlp.variable_name(j),
                hd[i][j]
            );
        }
    }
}

#[test]
fn nlp_derivatives_match_finite_differences() {
    for free in [false, true] {
        let m = Linear::new(-0.5, free);
        for mesh in [
            Mesh::single(5),
            Mesh::try_new(&[0.0, 0.4, 1.0], &[3, 4]).unwrap(),
        ] {
            let mut gpm = Gpm::try_new(&m, mesh, &GpmSettings::default()).unwrap();
            let n = gpm.n();
            let x: Vec<f64> = (0..n).map(|j| 0.3 + 0.1 * ((j * 37) % 11) as f64).collect();
            gpm.scale_rows_at(&x);
            fd_check(&gpm, &x, 1e-6);
        }
    }
}

#[test]
fn interpolation_reproduces_the_polynomial_solution() {
    use ocp_core::transcription::Trajectory;
    // x = 1 + t + t^2 (degree 2), u = 1 + 2t - a x with a = 0: polynomials
    let m = Linear::new(0.0, false);
    let gpm = Gpm::try_new(
        &m,
        Mesh::try_new(&[0.0, 0.5, 1.0], &[3, 3]).unwrap(),
        &GpmSettings::default(),
    )
    .unwrap();
    let l = &gpm.layout;
    let xf = |t: f64| 1.0 + t + t * t;
    let mut x = vec![0.0; l.n];
    let fr = gpm.node_fractions();
    let mut idx = 0;
    for (k, iv) in gpm.mesh.intervals.iter().enumerate() {
        x[l.state(k, 0, 0)] = xf(iv.start);
        for i in 1..=3 {
            x[l.state(k, i, 0)] = xf(fr[idx]);
            x[l.control(k, i, 0)] = 1.0 + 2.0 * fr[idx];
            idx += 1;
        }
    }
    x[l.final_state] = xf(1.0);
    let traj = Trajectory::from_nlp(&gpm, &gpm.scale_point(&x));
    for t in [0.0, 0.13, 0.5, 0.77, 1.0] {
        assert!((traj.state_at(t)[0] - xf(t)).abs() < 1e-12);
        assert!((traj.control_at(t)[0] - (1.0 + 2.0 * t)).abs() < 1e-12);
    }
    // and the defects vanish there: x' = u exactly
    let mut c = vec![0.0; l.m];
    gpm.constraints_unscaled(&x, &mut c).unwrap();
    assert!((0..l.quadrature_rows)
        .step_by(2)
        .all(|r| c[r].abs() < 1e-12));
}
