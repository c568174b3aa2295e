//! The interior-point iterations on one QP: Mehrotra's predictor-corrector
//! on the inequality sides of rows and variables, with the Newton matrix
//! of the cached pattern.

use super::*;

/// Largest step in (0, 1] keeping `x + a dx >= 0`.
fn max_step(x: &[f64], dx: &[f64]) -> f64 {
    let mut a: f64 = 1.0;
    for (xi, di) in x.iter().zip(dx) {
        if *di < 0.0 {
            a = a.min(-xi / di);
        }
    }
    a
}

/// One inequality side: `sign * (value - b) >= 0`, of a row (`var` false)
/// or a variable.
#[derive(Clone, Copy)]
struct SideOf {
    idx: usize,
    var: bool,
    sign: f64,
    b: f64,
}

/// A Newton direction: the step, the slacks', the side multipliers' and
/// the equality multipliers'.
struct Direction {
    dd: Vec<f64>,
    ds: Vec<f64>,
    dz: Vec<f64>,
    dy: Vec<f64>,
}

/// What the iterations work on: the QP, its rows' kinds, the inequality
/// sides (of rows and variables), where the equalities and the fixed
/// variables sit in K, and the sizes the stopping tests scale by.
struct Sides<'q> {
    qp: &'q QpData<'q>,
    kinds: Vec<Kind>,
    sides: Vec<SideOf>,
    /// K's second block: the kept rows and the fixed variables.
    neq: usize,
    /// (row, index in K's second block) of the equality rows.
    eq_rows: Vec<(usize, usize)>,
    /// (variable, index in K's second block) of the fixed variables.
    fixed_rows: Vec<(usize, usize)>,
    /// Infinity norms of q and of the sides' and equalities' values.
    qn: f64,
    bn: f64,
}

/// The residuals and measures of an iterate.
struct Residuals {
    /// Stationarity `P d + q - A'w - (bound sides)`.
    rd: Vec<f64>,
    /// Side values minus slacks.
    rp: Vec<f64>,
    /// Equality and fixed-variable residuals.
    re: Vec<f64>,
    mu: f64,
    pres: f64,
    dres: f64,
    /// The largest multiplier.
    zn: f64,
    /// Distance to the tolerances: <= 1 when solved.
    merit: f64,
}

/// The merit up to which a stalled solve whose best iterate meets the
/// constraints (to 1e3 times the tolerance) is returned `Inaccurate`: its
/// optimality residuals within a tenth, relative. Such stalls come from
/// a nearly degenerate feasible set (a launch from the ground, an
/// altitude row linearized at the pad), where Clarabel also ends
/// `Inaccurate`, at a far greater cost, and the SQP's line search judges
/// the step either way.
const LOOSE: f64 = 1e8;
/// Regularization of K's equality block and of its primal diagonal.
const EPS_EQ: f64 = 1e-8;
const EPS_PRIMAL: f64 = 1e-11;
/// Larger primal regularizations tried, in turn, when the factorization
/// of the Newton matrix fails (a nearly singular late iterate of an LP-like
/// QP, such as the elastic QP at a large penalty); the refinement against
/// the exact matrix takes the difference out of the directions.
const EPS_RETRY: [f64; 2] = [1e-8, 1e-6];

impl<'q> Sides<'q> {
    fn new(pat: &Pattern, qp: &'q QpData<'q>) -> Sides<'q> {
        let (n, m) = (qp.n(), qp.m());
        let kinds = pat.kinds.clone();
        let is_fixed = {
            let mut v = vec![false; n];
            pat.fixed.iter().for_each(|&j| v[j] = true);
            v
        };
        let mut sides: Vec<SideOf> = Vec::new();
        for i in 0..m {
            if kinds[i] == Kind::Ineq {
                for (sign, b) in [(1.0, qp.l[i]), (-1.0, qp.u[i])] {
                    if b.is_finite() {
                        sides.push(SideOf {
                            idx: i,
                            var: false,
                            sign,
                            b,
                        });
                    }
                }
            }
        }
        for j in 0..n {
            if !is_fixed[j] {
                for (sign, b) in [(1.0, qp.lb[j]), (-1.0, qp.ub[j])] {
                    sides.push(SideOf {
                        idx: j,
                        var: true,
                        sign,
                        b,
                    });
                }
            }
        }
        let bn = sides
            .iter()
            .map(|s| s.b.abs())
            .chain(
                (0..m)
                    .filter(|&i| kinds[i] == Kind::Eq)
                    .map(|i| qp.l[i].abs()),
            )
            .fold(0.0, f64::max);
        let eq_rows = (0..m)
            .filter(|&i| kinds[i] == Kind::Eq)
            .map(|i| (i, pat.krow[i] - n))
            .collect();
        let fixed_rows = pat
            .fixed
            .iter()
            .enumerate()
            .map(|(f, &j)| (j, pat.dim - n - pat.fixed.len() + f))
            .collect();
        Sides {
            qp,
            kinds,
            sides,
            neq: pat.dim - n,
            eq_rows,
            fixed_rows,
            qn: norm_inf(qp.q),
            bn,
        }
    }

    fn value(&self, d: &[f64]) -> Vec<f64> {
        let mut v = vec![0.0; self.qp.m()];
        self.qp.a.mul_add(d, &mut v);
        v
    }

    fn gap(s: &SideOf, d: &[f64], v: &[f64]) -> f64 {
        s.sign * (if s.var { d[s.idx] } else { v[s.idx] } - s.b)
    }

    /// The starting point: d inside the bounds, slacks at least 1,
    /// multipliers 1 and 0.
    #[allow(clippy::type_complexity)]
    fn start(&self) -> (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>) {
        let qp = self.qp;
        let d: Vec<f64> = (0..qp.n())
            .map(|j| {
                let (a, b) = (qp.lb[j], qp.ub[j]);
                if a < 0.0 && 0.0 < b {
                    0.0
                } else {
                    0.5 * (a + b)
                }
            })
            .collect();
        let v0 = self.value(&d);
        let s = self
            .sides
            .iter()
            .map(|sd| Self::gap(sd, &d, &v0).max(1.0))
            .collect();
        let ns = self.sides.len();
        (d, s, vec![1.0; ns], vec![0.0; self.neq])
    }

    /// The residuals at `(d, s, z, y)` and their distance to `tol`.
    fn residuals(&self, (d, s, z, y): (&[f64], &[f64], &[f64], &[f64]), tol: f64) -> Residuals {
        let qp = self.qp;
        let (n, m, ns) = (qp.n(), qp.m(), self.sides.len());
        let v = self.value(d);
        // w: the rows' multipliers (equalities: y; inequalities: sum sign z)
        let mut w = vec![0.0; m];
        let mut zb = vec![0.0; n];
        for (k, sd) in self.sides.iter().enumerate() {
            if sd.var {
                zb[sd.idx] += sd.sign * z[k];
            } else {
                w[sd.idx] += sd.sign * z[k];
            }
        }
        for &(i, e) in &self.eq_rows {
            w[i] = y[e];
        }
        for &(j, e) in &self.fixed_rows {
            zb[j] += y[e];
        }
        let mut pdv = vec![0.0; n];
        qp.p.sym_upper_mul_add(d, &mut pdv);
        let mut atw = vec![0.0; n];
        qp.a.tr_mul_add(&w, &mut atw);
        let rd: Vec<f64> = (0..n).map(|j| pdv[j] + qp.q[j] - atw[j] - zb[j]).collect();
        let dscale = 1.0
            + norm_inf(&pdv)
                .max(self.qn)
                .max(norm_inf(&atw))
                .max(norm_inf(&zb));
        let rp: Vec<f64> = self
            .sides
            .iter()
            .enumerate()
            .map(|(k, sd)| Self::gap(sd, d, &v) - s[k])
            .collect();
        let mut re = vec![0.0; self.neq];
        for &(i, e) in &self.eq_rows {
            re[e] = v[i] - qp.l[i];
        }
        for &(j, e) in &self.fixed_rows {
            re[e] = d[j] - qp.lb[j];
        }
        let sz: f64 = s.iter().zip(z).map(|(a, b)| a * b).sum();
        let mu = if ns > 0 { sz / ns as f64 } else { 0.0 };
        let f = 0.5 * pdv.iter().zip(d).map(|(a, b)| a * b).sum::<f64>()
            + qp.q.iter().zip(d).map(|(a, b)| a * b).sum::<f64>();
        let pres = norm_inf(&rp).max(norm_inf(&re));
        let dres = norm_inf(&rd);
        let zn = norm_inf(z).max(norm_inf(y));
        let merit = (pres / (tol * (1.0 + self.bn)))
            .max(dres / (tol * dscale))
            .max(sz / (tol * (1.0 + f.abs())));
        Residuals {
            rd,
            rp,
            re,
            mu,
            pres,
            dres,
            zn,
            merit,
        }
    }

    /// Fills and factors the Newton matrix at `(s, z)` (regularized by
    /// `eps_primal` on the variables and `EPS_EQ` on the equalities; the
    /// exact one into `k_exact` for refinement); the rows' `z/s` sums, or
    /// `None` when the factorization fails.
    fn newton_matrix(
        &self,
        pat: &mut Pattern,
        (s, z): (&[f64], &[f64]),
        eps_primal: f64,
        k_reg: &mut Csc,
        k_exact: &mut Csc,
    ) -> Option<Vec<f64>> {
        let qp = self.qp;
        let (n, m) = (qp.n(), qp.m());
        let mut dx = vec![0.0; n];
        let mut wr = vec![0.0; m];
        for (k, sd) in self.sides.iter().enumerate() {
            if sd.var {
                dx[sd.idx] += z[k] / s[k];
            } else {
                wr[sd.idx] += z[k] / s[k];
            }
        }
        let mut dr = vec![0.0; self.neq];
        for i in 0..m {
            match self.kinds[i] {
                Kind::Ineq => dr[pat.krow[i] - n] = -1.0 / wr[i],
                Kind::Eq => dr[pat.krow[i] - n] = 0.0,
                Kind::Free => {}
            }
        }
        let dx_reg: Vec<f64> = dx.iter().map(|v| v + eps_primal).collect();
        let dr_reg: Vec<f64> = dr.iter().map(|v| v - EPS_EQ).collect();
        pat.fill(qp, &dx_reg, &dr_reg, k_reg);
        // refinement against the matrix without the regularization
        pat.fill(qp, &dx, &dr, k_exact);
        pat.factor(&k_reg.nzval).then_some(wr)
    }

    /// The Newton direction for complementarity targets `rc` (`s z -
    /// target`) with the factored matrix.
    #[allow(clippy::too_many_arguments)]
    fn direction(
        &self,
        pat: &mut Pattern,
        k_exact: &Csc,
        wr: &[f64],
        r: &Residuals,
        (s, z): (&[f64], &[f64]),
        rc: &[f64],
    ) -> Option<Direction> {
        let qp = self.qp;
        let (n, m, ns) = (qp.n(), qp.m(), self.sides.len());
        let (rd, rp, re) = (&r.rd, &r.rp, &r.re);
        // h: sum over sides of sign (-rc - z rp)/s
        let mut hb = vec![0.0; n];
        let mut hr = vec![0.0; m];
        for (k, sd) in self.sides.iter().enumerate() {
            let h = sd.sign * (-rc[k] - z[k] * rp[k]) / s[k];
            if sd.var {
                hb[sd.idx] += h;
            } else {
                hr[sd.idx] += h;
            }
        }
        let mut b = vec![0.0; pat.dim];
        for j in 0..n {
            b[j] = -rd[j] + hb[j];
        }
        for i in 0..m {
            if self.kinds[i] == Kind::Ineq {
                b[pat.krow[i]] = hr[i] / wr[i];
            }
        }
        for &(_, e) in self.eq_rows.iter().chain(&self.fixed_rows) {
            b[n + e] = -re[e];
        }
        let x = pat.solve(k_exact, &b);
        if x.iter().any(|v| !v.is_finite()) {
            return None;
        }
        let dd = x[..n].to_vec();
        let dv = self.value(&dd);
        let mut ds = vec![0.0; ns];
        let mut dz = vec![0.0; ns];
        for (k, sd) in self.sides.iter().enumerate() {
            let dval = if sd.var { dd[sd.idx] } else { dv[sd.idx] };
            ds[k] = sd.sign * dval + rp[k];
            dz[k] = (-rc[k] - z[k] * ds[k]) / s[k];
        }
        // the rows' multiplier steps as the solve gives them (-lambda):
        // recomputed from dd they would carry its error times z/s, which
        // is large on the active rows near the solution
        let mut sum = vec![0.0; m];
        for (k, sd) in self.sides.iter().enumerate() {
            if !sd.var {
                sum[sd.idx] += sd.sign * dz[k];
            }
        }
        for (k, sd) in self.sides.iter().enumerate() {
            if !sd.var {
                let i = sd.idx;
                let gap = -x[pat.krow[i]] - sum[i];
                dz[k] += sd.sign * gap * (z[k] / s[k]) / wr[i];
            }
        }
        // equality multipliers: K's unknowns are -y
        let dy: Vec<f64> = x[n..].iter().map(|v| -v).collect();
        Some(Direction { dd, ds, dz, dy })
    }

    /// The answer with multipliers in the QpData convention
    /// (`P d + q + A'y + z = 0`).
    fn solution(
        &self,
        status: QpStatus,
        d: Vec<f64>,
        z: &[f64],
        y: &[f64],
        it: usize,
    ) -> QpSolution {
        let (n, m) = (self.qp.n(), self.qp.m());
        let mut yo = vec![0.0; m];
        let mut zo = vec![0.0; n];
        for (k, sd) in self.sides.iter().enumerate() {
            if sd.var {
                zo[sd.idx] -= sd.sign * z[k];
            } else {
                yo[sd.idx] -= sd.sign * z[k];
            }
        }
        for &(i, e) in &self.eq_rows {
            yo[i] = -y[e];
        }
        for &(j, e) in &self.fixed_rows {
            zo[j] -= y[e];
        }
        if d.iter().chain(&yo).chain(&zo).any(|v| !v.is_finite()) {
            return QpSolution::failed(n, m, QpStatus::Failed);
        }
        QpSolution {
            status,
            d,
            y: yo,
            z: zo,
            iterations: it,
        }
    }
}

/// The interior-point iterations (Mehrotra's predictor-corrector).
pub(super) fn run(pat: &mut Pattern, qp: &QpData, tol: f64, max_iter: usize) -> QpSolution {
    let sd = Sides::new(pat, qp);
    let (ns, qn, bn) = (sd.sides.len(), sd.qn, sd.bn);
    let (mut d, mut s, mut z, mut y) = sd.start();
    let mut status = QpStatus::MaxIterations;
    let mut iterations = 0;
    let mut best_pres = f64::INFINITY;
    let mut stall = 0;
    // a primal residual up to which the constraints count as met
    let near_feasible = 1e3 * tol * (1.0 + bn);
    // the best iterate by `merit`: (merit, d, z, y, primal residual)
    let mut best = (
        f64::INFINITY,
        d.clone(),
        z.clone(),
        y.clone(),
        f64::INFINITY,
    );
    let mut since_best = 0;
    // the Newton matrix, regularized (factored) and exact (for refinement)
    let (mut k_reg, mut k_exact) = (pat.k.clone(), pat.k.clone());
    let mut prev = (f64::INFINITY, f64::INFINITY, f64::INFINITY);
    for it in 0..=max_iter {
        iterations = it;
        let r = sd.residuals((&d, &s, &z, &y), tol);
        let (pres, dres, mu, merit) = (r.pres, r.dres, r.mu, r.merit);
        // progress: the merit down by a tenth, or a residual or mu halved
        let progress =
            merit < 0.9 * best.0 || pres < 0.5 * prev.0 || dres < 0.5 * prev.1 || mu < 0.5 * prev.2;
        prev = (pres, dres, mu);
        if progress {
            since_best = 0;
        } else {
            since_best += 1;
        }
        if merit < best.0 {
            best = (merit, d.clone(), z.clone(), y.clone(), pres);
        }
        if merit <= 1.0 {
            status = QpStatus::Solved;
            break;
        }
        // infeasible: the multipliers run away while the primal residual stalls
        if pres < 0.9 * best_pres {
            best_pres = pres;
            stall = 0;
        } else {
            stall += 1;
        }
        if pres > near_feasible && r.zn > 1e10 * (1.0 + qn) && stall >= 5 {
            status = QpStatus::Infeasible;
            break;
        }
        // no progress for a while (the iterates' conditioning limits the
        // accuracy of the directions), or out of iterations: the best iterate
        if it == max_iter || since_best >= 8 {
            status = if best.0 <= 1.0 {
                QpStatus::Solved
            } else if best.0 <= 1e3 || (best.4 <= near_feasible && best.0 <= LOOSE) {
                QpStatus::Inaccurate
            } else if pres > near_feasible {
                // stalled far from feasibility, as infeasible QPs do; on a
                // feasible QP the verdict costs an elastic QP, not the answer
                QpStatus::Infeasible
            } else {
                QpStatus::MaxIterations
            };
            d = best.1.clone();
            z = best.2.clone();
            y = best.3.clone();
            break;
        }
        let mut wr = sd.newton_matrix(pat, (&s, &z), EPS_PRIMAL, &mut k_reg, &mut k_exact);
        for eps in EPS_RETRY {
            if wr.is_some() {
                break;
            }
            wr = sd.newton_matrix(pat, (&s, &z), eps, &mut k_reg, &mut k_exact);
        }
        let Some(wr) = wr else {
            status = QpStatus::Failed;
            break;
        };
        // predictor
        let rc_aff: Vec<f64> = s.iter().zip(&z).map(|(a, b)| a * b).collect();
        let Some(Direction {
            ds: ds_a, dz: dz_a, ..
        }) = sd.direction(pat, &k_exact, &wr, &r, (&s, &z), &rc_aff)
        else {
            status = QpStatus::Failed;
            break;
        };
        let (ap, ad) = (max_step(&s, &ds_a), max_step(&z, &dz_a));
        let mu_aff = if ns > 0 {
            (0..ns)
                .map(|k| (s[k] + ap * ds_a[k]) * (z[k] + ad * dz_a[k]))
                .sum::<f64>()
                / ns as f64
        } else {
            0.0
        };
        let sigma = if mu > 0.0 {
            (mu_aff / mu).clamp(0.0, 1.0).powi(3)
        } else {
            0.0
        };
        // corrector
        let rc: Vec<f64> = (0..ns)
            .map(|k| s[k] * z[k] + ds_a[k] * dz_a[k] - sigma * mu)
            .collect();
        let Some(Direction { dd, ds, dz, dy }) =
            sd.direction(pat, &k_exact, &wr, &r, (&s, &z), &rc)
        else {
            status = QpStatus::Failed;
            break;
        };
        let alpha = (0.995 * max_step(&s, &ds).min(max_step(&z, &dz))).min(1.0);
        for j in 0..d.len() {
            d[j] += alpha * dd[j];
        }
        for k in 0..ns {
            s[k] = (s[k] + alpha * ds[k]).max(1e-300);
            z[k] = (z[k] + alpha * dz[k]).max(1e-300);
        }
        for (e, v) in dy.iter().enumerate() {
            y[e] += alpha * v;
        }
    }
    sd.solution(status, d, &z, &y, iterations)
}
