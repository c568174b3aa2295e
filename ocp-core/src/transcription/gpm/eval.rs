//! Values and exact derivatives of the transcribed NLP, unscaled: the
//! constraints, the objective, the gradient, the sparse Jacobian and the
//! Hessian elements of the Lagrangian, one per node and one for the endpoints.

use super::*;

impl Gpm<'_> {
    pub(super) fn fill_z(&self, x: &[f64], nd: &Node, z: &mut Vec<f64>) {
        let l = &self.layout;
        z.clear();
        z.extend((0..l.nx).map(|c| x[l.state(nd.k, nd.i, c)]));
        z.extend((0..l.nu).map(|c| x[l.control(nd.k, nd.i, c)]));
        z.extend((0..l.ns).map(|m| x[l.static_var(m)]));
        let (t0, tf) = self.ends(x);
        z.push(t0 + (tf - t0) * nd.frac);
    }

    pub(super) fn fill_e(&self, x: &[f64], e: &mut Vec<f64>) {
        e.clear();
        e.extend(endpoint_indices(&self.layout).iter().map(|&j| x[j]));
    }

    /// `d t / d static` at a node.
    pub(super) fn t_deriv(&self, nd: &Node) -> Vec<(usize, f64)> {
        let mut v = Vec::new();
        if let Some(m) = self.time.tf_static {
            v.push((m, nd.frac));
        }
        if let Some(m) = self.time.t0_static {
            v.push((m, 1.0 - nd.frac));
        }
        v
    }

    pub(super) fn eval_point(&self, x: &[f64], nd: &Node, w: &mut Work) -> Result<(), EvalError> {
        let mut z = std::mem::take(&mut w.z);
        self.fill_z(x, nd, &mut z);
        w.out.resize(self.model.info().dims().point_outputs(), 0.0);
        self.model.point(&z, &mut w.out);
        let t = *z.last().unwrap();
        w.z = z;
        crate::nlp::check_finite(&w.out, |o| self.point_name(o, nd, t))
    }

    pub(super) fn eval_endpoint(&self, x: &[f64], w: &mut Work) -> Result<(), EvalError> {
        let mut e = std::mem::take(&mut w.e);
        self.fill_e(x, &mut e);
        w.eout.resize(1 + self.layout.n_boundary, 0.0);
        self.model.endpoint(&e, &mut w.eout);
        w.e = e;
        let info = self.model.info();
        crate::nlp::check_finite(&w.eout, |o| {
            if o == 0 {
                ("objective".to_string(), String::new())
            } else {
                (
                    format!("boundary constraint {}", info.boundary[o - 1].name),
                    String::new(),
                )
            }
        })
    }

    /// Unscaled constraint values at unscaled `x`.
    pub fn constraints_unscaled(&self, x: &[f64], c: &mut [f64]) -> Result<(), EvalError> {
        let l = &self.layout;
        let (t0, tf) = self.ends(x);
        let alpha = 0.5 * (tf - t0);
        let mut w = self.work.borrow_mut();
        for r in l.quadrature_rows..l.m {
            c[r] = 0.0;
        }
        for nd in &self.nodes {
            self.eval_point(x, nd, &mut w)?;
            let iv = &self.intervals[nd.k];
            let drow = &iv.d[nd.i - 1];
            for s in 0..l.nx {
                let dx: f64 = (0..=iv.tau.len())
                    .map(|j| drow[j] * x[l.state(nd.k, j, s)])
                    .sum();
                c[l.defect_row(nd.k, nd.i, s)] = dx - alpha * iv.rho * w.out[s];
                c[l.quadrature_row(nd.k, s)] -= alpha * nd.wq * w.out[s];
            }
            for p in 0..l.n_path {
                c[l.path_row(nd.k, nd.i, p)] = w.out[l.nx + p];
            }
            for j in 0..l.nq {
                c[l.integral_row(j)] -= alpha * nd.wq * w.out[l.nx + l.n_path + j];
            }
        }
        for k in 0..l.intervals() {
            for s in 0..l.nx {
                c[l.quadrature_row(k, s)] +=
                    x[l.state(k, l.points[k] + 1, s)] - x[l.state(k, 0, s)];
            }
        }
        for j in 0..l.nq {
            c[l.integral_row(j)] += x[l.integral(j)];
        }
        if l.n_boundary > 0 {
            self.eval_endpoint(x, &mut w)?;
            for b in 0..l.n_boundary {
                c[l.boundary_row(b)] = w.eout[1 + b];
            }
        }
        Ok(())
    }

    /// The NLP's objective: the model's plus the control penalty.
    pub fn objective_unscaled(&self, x: &[f64]) -> Result<f64, EvalError> {
        Ok(self.model_objective_unscaled(x)? + self.penalty_unscaled(x))
    }

    /// The model's own objective (as minimized: negated for `maximize`).
    pub fn model_objective_unscaled(&self, x: &[f64]) -> Result<f64, EvalError> {
        let mut w = self.work.borrow_mut();
        self.eval_endpoint(x, &mut w)?;
        Ok(w.eout[0])
    }

    pub fn gradient_unscaled(&self, x: &[f64], g: &mut [f64]) -> Result<(), EvalError> {
        g.iter_mut().for_each(|v| *v = 0.0);
        let mut w = self.work.borrow_mut();
        self.eval_endpoint(x, &mut w)?;
        let pat = self.model.endpoint_jacobian_pattern();
        w.ejac.resize(pat.nnz(), 0.0);
        let mut ej = std::mem::take(&mut w.ejac);
        self.model.endpoint_jacobian(&w.e, &mut ej);
        let idx = endpoint_indices(&self.layout);
        for (&(r, c), v) in pat.entries.iter().zip(&ej) {
            if r == 0 {
                g[idx[c]] += v;
            }
        }
        w.ejac = ej;
        self.for_each_penalized(|eps, nd, j, m, inv| {
            g[j] += eps * nd.wq * (x[j] - m) * inv * inv;
        });
        crate::nlp::check_finite(g, |j| {
            (
                "objective gradient".into(),
                format!("w.r.t. {}", self.variable_name(j)),
            )
        })
    }

    /// Emits d(coef * [alpha] * out_o)/d(node variables) for one output.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn emit_output(
        &self,
        emit: &mut dyn FnMut(usize, usize, f64),
        nd: &Node,
        row: usize,
        o: usize,
        coef: f64,
        alpha: Option<f64>,
        jv: &[f64],
        out: &[f64],
        tder: &[(usize, f64)],
    ) {
        let l = &self.layout;
        let (nx, nu, ns) = (l.nx, l.nu, l.ns);
        let a = alpha.unwrap_or(1.0);
        for &(e, zc) in &self.pj_by_out[o] {
            let v = coef * a * jv[e];
            if zc < nx {
                emit(row, l.state(nd.k, nd.i, zc), v);
            } else if zc < nx + nu {
                emit(row, l.control(nd.k, nd.i, zc - nx), v);
            } else if zc < nx + nu + ns {
                emit(row, l.static_var(zc - nx - nu), v);
            } else {
                for &(m, dt) in tder {
                    emit(row, l.static_var(m), v * dt);
                }
            }
        }
        if alpha.is_some() {
            for &(m, da) in &self.time.alpha {
                emit(row, l.static_var(m), coef * da * out[o]);
            }
        }
    }

    /// Emits every Jacobian entry `(row, col, value)` of the unscaled
    /// constraints at unscaled `x`, always in the same order (duplicates
    /// are summed by the caller).
    pub(super) fn jac_triplets(&self, x: &[f64], emit: &mut dyn FnMut(usize, usize, f64)) {
        let l = &self.layout;
        let (t0, tf) = self.ends(x);
        let alpha = 0.5 * (tf - t0);
        let pj = self.model.point_jacobian_pattern();
        let nx = l.nx;
        let (mut out, mut jv) = {
            let mut w = self.work.borrow_mut();
            (std::mem::take(&mut w.out), std::mem::take(&mut w.jac))
        };
        for nd in &self.nodes {
            {
                let mut w = self.work.borrow_mut();
                std::mem::swap(&mut w.out, &mut out);
                // a non-finite value is reported by the constraint evaluation
                let _ = self.eval_point(x, nd, &mut w);
                std::mem::swap(&mut w.out, &mut out);
                jv.resize(pj.nnz(), 0.0);
                self.model.point_jacobian(&w.z, &mut jv);
            }
            let iv = &self.intervals[nd.k];
            let tder = self.t_deriv(nd);
            let drow = &iv.d[nd.i - 1];
            for s in 0..nx {
                let row = l.defect_row(nd.k, nd.i, s);
                for (j, dj) in drow.iter().enumerate() {
                    emit(row, l.state(nd.k, j, s), *dj);
                }
                self.emit_output(emit, nd, row, s, -iv.rho, Some(alpha), &jv, &out, &tder);
            }
            for p in 0..l.n_path {
                let row = l.path_row(nd.k, nd.i, p);
                self.emit_output(emit, nd, row, nx + p, 1.0, None, &jv, &out, &tder);
            }
            for s in 0..nx {
                let row = l.quadrature_row(nd.k, s);
                self.emit_output(emit, nd, row, s, -nd.wq, Some(alpha), &jv, &out, &tder);
            }
            for j in 0..l.nq {
                let row = l.integral_row(j);
                self.emit_output(
                    emit,
                    nd,
                    row,
                    nx + l.n_path + j,
                    -nd.wq,
                    Some(alpha),
                    &jv,
                    &out,
                    &tder,
                );
            }
        }
        {
            let mut w = self.work.borrow_mut();
            w.out = out;
            w.jac = jv;
        }
        for k in 0..l.intervals() {
            for s in 0..nx {
                let row = l.quadrature_row(k, s);
                emit(row, l.state(k, 0, s), -1.0);
                emit(row, l.state(k, l.points[k] + 1, s), 1.0);
            }
        }
        for j in 0..l.nq {
            emit(l.integral_row(j), l.integral(j), 1.0);
        }
        if l.n_boundary > 0 {
            let mut w = self.work.borrow_mut();
            let _ = self.eval_endpoint(x, &mut w);
            let pat = self.model.endpoint_jacobian_pattern();
            w.ejac.resize(pat.nnz(), 0.0);
            let mut ej = std::mem::take(&mut w.ejac);
            self.model.endpoint_jacobian(&w.e, &mut ej);
            let idx = endpoint_indices(l);
            for (&(r, c), v) in pat.entries.iter().zip(&ej) {
                if r > 0 {
                    emit(l.boundary_row(r - 1), idx[c], *v);
                }
            }
            w.ejac = ej;
        }
    }

    /// Unscaled Jacobian values (in the order of `jacobian_structure`).
    pub fn jacobian_unscaled(&self, x: &[f64], values: &mut [f64]) {
        values.iter_mut().for_each(|v| *v = 0.0);
        let mut t = 0;
        let slots = &self.jac_slot;
        self.jac_triplets(x, &mut |_, _, v| {
            values[slots[t]] += v;
            t += 1;
        });
    }

    /// Unscaled Hessian elements of `sigma J + lambda' c` at unscaled `x`.
    pub fn hessian_unscaled(
        &self,
        x: &[f64],
        sigma: f64,
        lambda: &[f64],
        values: &mut [Vec<f64>],
    ) -> Result<(), EvalError> {
        let l = &self.layout;
        let (nx, nu, ns, np, nq) = (l.nx, l.nu, l.ns, l.n_path, l.nq);
        let nv = nx + nu + ns;
        let (t0, tf) = self.ends(x);
        let alpha = 0.5 * (tf - t0);
        let mut w = self.work.borrow_mut();
        let ph = self.model.point_hessian_pattern();
        let pj = self.model.point_jacobian_pattern();
        let n_out = nx + np + nq;
        // alpha as a function of the node variables
        let mut alpha_v = vec![0.0; nv];
        for &(m, da) in &self.time.alpha {
            alpha_v[nx + nu + m] += da;
        }
        let mut omega = vec![0.0; n_out];
        let mut hz = std::mem::take(&mut w.hz);
        let mut weights = std::mem::take(&mut w.weights);
        let mut jv = std::mem::take(&mut w.jac);
        for (el, nd) in self.nodes.iter().enumerate() {
            self.eval_point(x, nd, &mut w)?;
            let iv = &self.intervals[nd.k];
            // weights of the alpha-scaled outputs (omega) and of the path outputs
            weights.clear();
            weights.resize(n_out, 0.0);
            for s in 0..nx {
                omega[s] = -iv.rho * lambda[l.defect_row(nd.k, nd.i, s)]
                    - nd.wq * lambda[l.quadrature_row(nd.k, s)];
                weights[s] = alpha * omega[s];
            }
            for p in 0..np {
                omega[nx + p] = 0.0;
                weights[nx + p] = lambda[l.path_row(nd.k, nd.i, p)];
            }
            for j in 0..nq {
                omega[nx + np + j] = -nd.wq * lambda[l.integral_row(j)];
                weights[nx + np + j] = alpha * omega[nx + np + j];
            }
            hz.resize(ph.nnz(), 0.0);
            self.model.point_hessian(&w.z, &weights, &mut hz);
            let hv = &mut values[el];
            hv.clear();
            hv.resize(nv * nv, 0.0);
            if let Some(p) = &self.penalty {
                for &(c, _, inv) in &p.controls {
                    hv[(nx + c) * nv + nx + c] += sigma * p.eps * nd.wq * inv * inv;
                }
            }
            let tder = self.t_deriv(nd);
            // z index -> up to two (v index, coefficient): t depends on t0 and tf
            let map = |i: usize| -> ([(usize, f64); 2], usize) {
                if i < nv {
                    ([(i, 1.0), (0, 0.0)], 1)
                } else {
                    let mut a = [(0, 0.0); 2];
                    for (slot, &(m, d)) in a.iter_mut().zip(&tder) {
                        *slot = (nx + nu + m, d);
                    }
                    (a, tder.len())
                }
            };
            for (&(i, j), &h) in ph.entries.iter().zip(hz.iter()) {
                let (mi, ni) = map(i);
                let (mj, nj) = map(j);
                for &(a, ca) in &mi[..ni] {
                    for &(b, cb) in &mj[..nj] {
                        let v = ca * cb * h;
                        hv[a * nv + b] += v;
                        if i != j {
                            hv[b * nv + a] += v;
                        }
                    }
                }
            }
            if !self.time.alpha.is_empty() {
                // gradient of sum omega_o out_o in v (through A)
                jv.resize(pj.nnz(), 0.0);
                self.model.point_jacobian(&w.z, &mut jv);
                let mut g = vec![0.0; nv];
                for (&(r, c), v) in pj.entries.iter().zip(jv.iter()) {
                    if omega[r] != 0.0 {
                        let (mc, nc) = map(c);
                        for &(a, ca) in &mc[..nc] {
                            g[a] += omega[r] * ca * v;
                        }
                    }
                }
                for a in 0..nv {
                    for b in 0..nv {
                        hv[a * nv + b] += alpha_v[a] * g[b] + g[a] * alpha_v[b];
                    }
                }
            }
        }
        w.hz = hz;
        w.weights = weights;
        w.jac = jv;
        // the endpoint element
        self.eval_endpoint(x, &mut w)?;
        let eh = self.model.endpoint_hessian_pattern();
        let ne = 2 * nx + ns + nq;
        let mut ew = vec![sigma];
        ew.extend((0..l.n_boundary).map(|b| lambda[l.boundary_row(b)]));
        w.ehess.resize(eh.nnz(), 0.0);
        let mut ehv = std::mem::take(&mut w.ehess);
        self.model.endpoint_hessian(&w.e, &ew, &mut ehv);
        let last = values.len() - 1;
        let hv = &mut values[last];
        hv.clear();
        hv.resize(ne * ne, 0.0);
        for (&(i, j), &h) in eh.entries.iter().zip(ehv.iter()) {
            hv[i * ne + j] += h;
            if i != j {
                hv[j * ne + i] += h;
            }
        }
        w.ehess = ehv;
        for (e, v) in values.iter().enumerate() {
            crate::nlp::check_finite(v, |_| {
                if e == last {
                    ("Hessian of the endpoint functions".into(), String::new())
                } else {
                    let nd = &self.nodes[e];
                    (
                        "Hessian of the point functions".into(),
                        format!("at interval {} point {}", nd.k + 1, nd.i),
                    )
                }
            })?;
        }
        Ok(())
    }
}
