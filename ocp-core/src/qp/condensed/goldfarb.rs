//! Goldfarb and Idnani's dual method on a small dense QP,
//!
//! ```text
//! min 1/2 w'Hw + g'w   s.t.   cl <= C w <= cu,   wl <= w <= wu,
//! ```
//!
//! with `H` positive definite. The working set is kept as the product
//! `J = L^-T Q` and the triangle `R` of Goldfarb and Idnani ("A
//! numerically stable dual method for solving strictly convex quadratic
//! programs", 1983), so a constraint joins or leaves by plane rotations in
//! O(k^2) and nothing is refactored. The dual objective rises at every
//! full step, so no working set repeats.
//!
//! Rows may be elastic (`caps`): a row side whose multiplier reaches its
//! cap before the row holds gets a slack variable there and then, with
//! that cap as its cost and a small curvature, so the row costs `cap` per
//! unit of violation (the l1 elastic QP) and the dense QP grows only by
//! the rows that end violated. At that instant the slack at zero is
//! stationary (its cost equals the multiplier), so the dual method goes on
//! from the same state; a slack that later turns negative is a violated
//! bound `v >= 0` like any other.

/// A constraint of the dense QP: a row of `C` or a bound on `w`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub(super) enum Con {
    Row(usize),
    Var(usize),
}

/// The dense QP; `h` is `k x k` column-major (full), `c` is `mc x k`
/// row-major.
pub(super) struct DenseQp<'a> {
    pub k: usize,
    pub h: &'a [f64],
    pub g: &'a [f64],
    pub c: &'a [f64],
    pub cl: &'a [f64],
    pub cu: &'a [f64],
    pub wl: &'a [f64],
    pub wu: &'a [f64],
    /// Per leading row, the largest multiplier it takes before it is
    /// relaxed (empty: every row is hard).
    pub caps: &'a [f64],
    /// The curvature of a slack.
    pub slack_curvature: f64,
}

/// How a run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum End {
    Solved,
    /// A violated constraint that no dual step can satisfy.
    Infeasible,
    /// `H` is not positive definite.
    Indefinite,
    Iterations,
}

/// A run's answer: the point, the working set with its sides (1 upper,
/// -1 lower) and multipliers (non-negative), and the changes made.
pub(super) struct Answer {
    pub end: End,
    pub w: Vec<f64>,
    pub active: Vec<(Con, i8, f64)>,
    pub changes: usize,
}

struct State<'a> {
    qp: &'a DenseQp<'a>,
    /// The variables: the dense QP's, then the slacks added.
    k: usize,
    /// `J`, column-major `k x k`.
    j: Vec<f64>,
    /// `R`, column-major `k x k`, upper triangular in its first `q` columns.
    r: Vec<f64>,
    act: Vec<(Con, i8)>,
    u: Vec<f64>,
    w: Vec<f64>,
    /// The row side each slack (variable `qp.k + t`) relaxes.
    slacks: Vec<(usize, i8)>,
}

impl State<'_> {
    fn k(&self) -> usize {
        self.k
    }

    fn bound(&self, con: Con, side: i8) -> f64 {
        let qp = self.qp;
        match (con, side) {
            (Con::Row(i), 1) => qp.cu[i],
            (Con::Row(i), _) => qp.cl[i],
            // a slack is non-negative
            (Con::Var(j), 1) if j >= qp.k => f64::INFINITY,
            (Con::Var(j), _) if j >= qp.k => 0.0,
            (Con::Var(j), 1) => qp.wu[j],
            (Con::Var(j), _) => qp.wl[j],
        }
    }

    /// Row `i`'s value at `v` as its side `side` sees it: with that side's
    /// slack, added to a lower side and taken from an upper one.
    fn row_value(&self, i: usize, side: i8, v: &[f64]) -> f64 {
        let k0 = self.qp.k;
        let mut s = dot(&self.qp.c[i * k0..(i + 1) * k0], &v[..k0]);
        for (t, &(r, sd)) in self.slacks.iter().enumerate() {
            if r == i && sd == side {
                s -= side as f64 * v[k0 + t];
            }
        }
        s
    }

    /// The constraint's row times `v`.
    fn row_dot(&self, con: Con, side: i8, v: &[f64]) -> f64 {
        match con {
            Con::Row(i) => self.row_value(i, side, v),
            Con::Var(j) => v[j],
        }
    }

    /// The slack `n'w - b` of the constraint in the form `n'w >= b`, with
    /// `n = -side * row`: negative when violated.
    fn slack(&self, con: Con, side: i8) -> f64 {
        -(side as f64) * (self.row_dot(con, side, &self.w) - self.bound(con, side))
    }

    /// `J' n` for the constraint's normal `n`.
    fn jt_normal(&self, con: Con, side: i8) -> Vec<f64> {
        let (k, k0) = (self.k(), self.qp.k);
        let sg = -(side as f64);
        match con {
            Con::Row(i) => {
                let row = &self.qp.c[i * k0..(i + 1) * k0];
                // the slack enters the normal `n = -side * row` with +1
                let mine: Vec<usize> = (self.slacks.iter().enumerate())
                    .filter(|(_, &(r, sd))| r == i && sd == side)
                    .map(|(t, _)| k0 + t)
                    .collect();
                (0..k)
                    .map(|c| {
                        let col = &self.j[c * k..(c + 1) * k];
                        sg * dot(&col[..k0], row) + mine.iter().map(|&v| col[v]).sum::<f64>()
                    })
                    .collect()
            }
            Con::Var(v) => (0..k).map(|c| sg * self.j[c * k + v]).collect(),
        }
    }

    /// The largest multiplier of row side `(con, side)` before it is
    /// relaxed: its cap while it has no slack, else none.
    fn cap(&self, con: Con, side: i8) -> f64 {
        match con {
            Con::Row(i) if i < self.qp.caps.len() && !self.slacks.contains(&(i, side)) => {
                self.qp.caps[i]
            }
            _ => f64::INFINITY,
        }
    }

    /// Adds a slack to row side `(i, side)`: a new variable at zero with
    /// curvature `slack_curvature`, so `J` gains the trailing column
    /// `e / sqrt(curvature)` and `R` keeps its triangle.
    fn add_slack(&mut self, i: usize, side: i8) {
        let (k, k1) = (self.k, self.k + 1);
        let mut j = vec![0.0; k1 * k1];
        let mut r = vec![0.0; k1 * k1];
        for c in 0..k {
            j[c * k1..c * k1 + k].copy_from_slice(&self.j[c * k..(c + 1) * k]);
            r[c * k1..c * k1 + k].copy_from_slice(&self.r[c * k..(c + 1) * k]);
        }
        j[k * k1 + k] = 1.0 / self.qp.slack_curvature.sqrt();
        self.j = j;
        self.r = r;
        self.k = k1;
        self.w.push(0.0);
        self.slacks.push((i, side));
    }

    /// Rotates columns `a` and `b` of `J` by `(c, s)`.
    fn rotate_j(&mut self, a: usize, b: usize, c: f64, s: f64) {
        let k = self.k();
        let (lo, hi) = self.j.split_at_mut(b * k);
        let ja = &mut lo[a * k..(a + 1) * k];
        let jb = &mut hi[..k];
        for (x, y) in ja.iter_mut().zip(jb.iter_mut()) {
            let (p, q) = (*x, *y);
            *x = c * p + s * q;
            *y = -s * p + c * q;
        }
    }

    /// Adds the constraint whose `J' n` is `d`, zeroing `d`'s tail by
    /// rotations of `J`'s trailing columns.
    fn add(&mut self, con: Con, side: i8, mut d: Vec<f64>, mult: f64) {
        let k = self.k();
        let q = self.act.len();
        for i in (q + 1..k).rev() {
            let h = d[i - 1].hypot(d[i]);
            if h == 0.0 {
                continue;
            }
            let (c, s) = (d[i - 1] / h, d[i] / h);
            d[i - 1] = h;
            d[i] = 0.0;
            self.rotate_j(i - 1, i, c, s);
        }
        self.r[q * k..q * k + q + 1].copy_from_slice(&d[..=q]);
        self.act.push((con, side));
        self.u.push(mult);
    }

    /// Drops the working constraint at position `l` and restores `R`'s
    /// triangle by rotations, applied to `J` as well.
    fn drop(&mut self, l: usize) {
        let k = self.k();
        let q = self.act.len();
        for c in l..q - 1 {
            let (dst, src) = self.r.split_at_mut((c + 1) * k);
            dst[c * k..(c + 1) * k].copy_from_slice(&src[..k]);
        }
        for i in l..q - 1 {
            let (a, b) = (self.r[i * k + i], self.r[i * k + i + 1]);
            let h = a.hypot(b);
            if h == 0.0 {
                continue;
            }
            let (c, s) = (a / h, b / h);
            for col in i..q - 1 {
                let (x, y) = (self.r[col * k + i], self.r[col * k + i + 1]);
                self.r[col * k + i] = c * x + s * y;
                self.r[col * k + i + 1] = -s * x + c * y;
            }
            self.rotate_j(i, i + 1, c, s);
        }
        self.act.remove(l);
        self.u.remove(l);
    }

    /// `R^-1 d[..q]`.
    fn r_solve(&self, d: &[f64]) -> Vec<f64> {
        let k = self.k();
        let q = self.act.len();
        let mut x = d[..q].to_vec();
        for i in (0..q).rev() {
            let mut s = x[i];
            for c in i + 1..q {
                s -= self.r[c * k + i] * x[c];
            }
            x[i] = s / self.r[i * k + i];
        }
        x
    }

    /// Brings in the constraints of `set` at once, from the start (`J =
    /// L^-T`, no working constraint): with `J'N = Q [R; 0]` for their
    /// normals `N`, the minimizer on their equalities is `J Q (R^-T b;
    /// -J2'g)` and their multipliers `R^-1 (y1 + J1'g)`. Those with a
    /// negative multiplier leave and the rest is factored again, so the
    /// state stays a pair Goldfarb and Idnani's iterations can go on from.
    /// False, the state untouched, when the normals are dependent or the
    /// set does not settle.
    fn start_from(&mut self, set: &[(Con, i8)]) -> bool {
        let k = self.k();
        let mut set: Vec<(Con, i8)> = set.to_vec();
        for _ in 0..5 {
            let q = set.len();
            if q == 0 || q > k {
                return false;
            }
            let mut nm = faer::Mat::<f64>::zeros(k, q);
            for (i, &(c, side)) in set.iter().enumerate() {
                let sg = -(side as f64);
                match c {
                    Con::Row(r) => {
                        let k0 = self.qp.k;
                        let row = &self.qp.c[r * k0..(r + 1) * k0];
                        row.iter()
                            .enumerate()
                            .for_each(|(p, v)| nm[(p, i)] = sg * v);
                    }
                    Con::Var(v) => nm[(v, i)] = sg,
                }
            }
            let jm = faer::MatRef::from_column_major_slice(&self.j, k, k);
            let m = jm.transpose() * &nm;
            let qr = m.qr();
            let r = qr.thin_R();
            let big = (0..q).map(|i| r[(i, i)].abs()).fold(0.0f64, f64::max);
            if (0..q).any(|i| r[(i, i)].is_nan() || r[(i, i)].abs() <= 1e-10 * big) {
                return false;
            }
            let jq = jm * qr.compute_Q();
            let jtg = jq.transpose() * faer::ColRef::from_slice(self.qp.g);
            // y1 = R^-T b, by forward substitution
            let mut y1 = vec![0.0; q];
            for i in 0..q {
                let (c, side) = set[i];
                let b = -(side as f64) * self.bound(c, side);
                let s: f64 = (0..i).map(|p| r[(p, i)] * y1[p]).sum();
                y1[i] = (b - s) / r[(i, i)];
            }
            // u = R^-1 (y1 + J1'g), by back substitution
            let mut u = vec![0.0; q];
            for i in (0..q).rev() {
                let s: f64 = (i + 1..q).map(|p| r[(i, p)] * u[p]).sum();
                u[i] = (y1[i] + jtg[i] - s) / r[(i, i)];
            }
            let umax = u.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            let negative: Vec<bool> = u.iter().map(|&v| v < -1e-12 * (1.0 + umax)).collect();
            if negative.iter().any(|&x| x) {
                set = (set.iter().zip(&negative))
                    .filter(|(_, &neg)| !neg)
                    .map(|(&c, _)| c)
                    .collect();
                continue;
            }
            let y = faer::Col::<f64>::from_fn(k, |c| if c < q { y1[c] } else { -jtg[c] });
            let w = &jq * &y;
            self.w = (0..k).map(|r| w[r]).collect();
            self.j = (0..k)
                .flat_map(|c| (0..k).map(move |r| (r, c)))
                .map(|(r, c)| jq[(r, c)])
                .collect();
            self.r = vec![0.0; k * k];
            for c in 0..q {
                for i in 0..=c {
                    self.r[c * k + i] = r[(i, c)];
                }
            }
            self.act = set;
            self.u = u.into_iter().map(|v| v.max(0.0)).collect();
            return true;
        }
        false
    }

    /// The most violated constraint outside the working set, those of
    /// `prefer` first; the violation is measured per unit of the row's
    /// norm so that rows of every scale compete alike.
    fn pick(&self, prefer: &[(Con, i8)], norms: &[f64], tol: f64) -> Option<(Con, i8)> {
        let inside = |c: Con| self.act.iter().any(|&(a, _)| a == c);
        for &(c, s) in prefer {
            if !inside(c) && self.slack(c, s) < -tol * self.scale(c, norms) {
                return Some((c, s));
            }
        }
        let qp = self.qp;
        let k = self.k();
        let mut in_set = vec![false; qp.cl.len() + k];
        for &(c, _) in &self.act {
            in_set[self.flat(c)] = true;
        }
        let mut best: Option<(Con, i8, f64)> = None;
        let mut consider = |c: Con, (v_hi, v_lo): (f64, f64), lo: f64, hi: f64, nrm: f64| {
            for (side, viol) in [(1i8, v_hi - hi), (-1i8, lo - v_lo)] {
                let rel = viol / nrm;
                if viol > tol * nrm && best.is_none_or(|b| rel > b.2) {
                    best = Some((c, side, rel));
                }
            }
        };
        let (mc, k0) = (qp.cl.len(), qp.k);
        let cw = faer::MatRef::from_row_major_slice(qp.c, mc, k0)
            * faer::ColRef::from_slice(&self.w[..k0]);
        let mut sides: Vec<(f64, f64)> = (0..mc).map(|i| (cw[i], cw[i])).collect();
        for (t, &(r, side)) in self.slacks.iter().enumerate() {
            if side == 1 {
                sides[r].0 -= self.w[k0 + t];
            } else {
                sides[r].1 += self.w[k0 + t];
            }
        }
        for i in 0..mc {
            if !in_set[i] {
                consider(Con::Row(i), sides[i], qp.cl[i], qp.cu[i], norms[i]);
            }
        }
        for j in 0..k {
            if !in_set[qp.cl.len() + j] {
                let (lo, hi) = (self.bound(Con::Var(j), -1), self.bound(Con::Var(j), 1));
                consider(Con::Var(j), (self.w[j], self.w[j]), lo, hi, 1.0);
            }
        }
        best.map(|(c, s, _)| (c, s))
    }

    fn flat(&self, c: Con) -> usize {
        match c {
            Con::Row(i) => i,
            Con::Var(j) => self.qp.cl.len() + j,
        }
    }

    fn scale(&self, c: Con, norms: &[f64]) -> f64 {
        match c {
            Con::Row(i) => norms[i],
            Con::Var(_) => 1.0,
        }
    }

    /// Raises the multiplier of the violated constraint `(p, side)` until
    /// it holds; `false` when no step can satisfy it.
    fn satisfy(
        &mut self,
        p: Con,
        side: i8,
        changes: &mut usize,
        limit: usize,
    ) -> Result<bool, End> {
        let mut up = 0.0;
        loop {
            *changes += 1;
            if *changes > limit {
                return Err(End::Iterations);
            }
            let k = self.k();
            let q = self.act.len();
            let d = self.jt_normal(p, side);
            let mut z = vec![0.0; k];
            for (i, &di) in d.iter().enumerate().skip(q) {
                if di != 0.0 {
                    axpy(di, &self.j[i * k..(i + 1) * k], &mut z);
                }
            }
            let rv = self.r_solve(&d);
            let dd: f64 = d.iter().map(|x| x * x).sum();
            let zn: f64 = d[q..].iter().map(|x| x * x).sum();
            // a normal in the span of the working set's has no component
            // left in J's trailing columns, up to roundoff
            let dependent = zn <= 1e-18 * dd;
            let t2 = if dependent {
                f64::INFINITY
            } else {
                -self.slack(p, side) / zn
            };
            let mut t1 = f64::INFINITY;
            let mut leave = None;
            for (i, &r) in rv.iter().enumerate() {
                if r > 0.0 {
                    let t = self.u[i] / r;
                    if t < t1 {
                        t1 = t;
                        leave = Some(i);
                    }
                }
            }
            // an elastic row side whose multiplier reaches its cap first:
            // the one being added (t3) or a working one (t4)
            let t3 = (self.cap(p, side) - up).max(0.0);
            let mut t4 = f64::INFINITY;
            let mut capped = None;
            for (i, &r) in rv.iter().enumerate() {
                let (c, sd) = self.act[i];
                let cap = self.cap(c, sd);
                if r < 0.0 && cap.is_finite() {
                    let t = ((cap - self.u[i]) / -r).max(0.0);
                    if t < t4 {
                        t4 = t;
                        capped = Some(i);
                    }
                }
            }
            let t = t1.min(t2).min(t3).min(t4);
            if t.is_infinite() {
                return Ok(false);
            }
            if !dependent {
                axpy(t, &z, &mut self.w);
            }
            for (u, r) in self.u.iter_mut().zip(&rv) {
                *u = (*u - t * r).max(0.0);
            }
            up += t;
            if t3 < t1.min(t2).min(t4) {
                if let Con::Row(i) = p {
                    self.add_slack(i, side);
                }
                continue;
            }
            if let Some(l) = capped.filter(|_| t4 < t1.min(t2)) {
                // the working row takes its slack: out of the working set,
                // the slack added at zero, back in with the same multiplier
                // (it holds with the slack at zero, and the slack's cost
                // equals that multiplier, so the point stays stationary)
                let (c, sd) = self.act[l];
                let mult = self.u[l];
                self.drop(l);
                if let Con::Row(i) = c {
                    self.add_slack(i, sd);
                }
                let dn = self.jt_normal(c, sd);
                self.add(c, sd, dn, mult);
                continue;
            }
            if t2 <= t1 {
                self.add(p, side, d, up);
                return Ok(true);
            }
            if let Some(l) = leave {
                self.drop(l);
            }
        }
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn axpy(a: f64, x: &[f64], y: &mut [f64]) {
    y.iter_mut().zip(x).for_each(|(y, x)| *y += a * x);
}

/// `J = L^-T` for the Cholesky factor `L` of `h` (column-major), or `None`
/// if `h` is not numerically positive definite.
fn inverse_factor(h: &[f64], k: usize) -> Option<Vec<f64>> {
    let hm = faer::Mat::<f64>::from_fn(k, k, |r, c| h[c * k + r]);
    let llt = hm.llt(faer::Side::Lower).ok()?;
    let l = llt.L();
    let scale = (0..k).map(|i| h[i * k + i].abs()).fold(0.0f64, f64::max);
    let smallest = (0..k)
        .map(|i| l[(i, i)] * l[(i, i)])
        .fold(f64::INFINITY, f64::min);
    // a pivot this small makes J's entries as large as roundoff allows
    if smallest.is_nan() || smallest <= 1e-13 * scale {
        return None;
    }
    let mut j = faer::Mat::<f64>::identity(k, k);
    faer::linalg::triangular_solve::solve_upper_triangular_in_place(
        l.transpose(),
        j.as_mut(),
        faer::Par::Seq,
    );
    Some(
        (0..k)
            .flat_map(|c| (0..k).map(move |r| (c, r)))
            .map(|(c, r)| j[(r, c)])
            .collect(),
    )
}

/// Solves the dense QP from its unconstrained minimizer, bringing in the
/// constraints of `prefer` (the last QP's working set) first.
pub(super) fn solve(qp: &DenseQp, prefer: &[(Con, i8)], tol: f64, limit: usize) -> Answer {
    let k = qp.k;
    let fail = |end| Answer {
        end,
        w: vec![0.0; k],
        active: Vec::new(),
        changes: 0,
    };
    let Some(j) = inverse_factor(qp.h, k) else {
        return fail(End::Indefinite);
    };
    // w = -H^-1 g = -J J' g
    let jtg: Vec<f64> = (0..k).map(|c| dot(&j[c * k..(c + 1) * k], qp.g)).collect();
    let mut w = vec![0.0; k];
    for (c, &v) in jtg.iter().enumerate() {
        axpy(-v, &j[c * k..(c + 1) * k], &mut w);
    }
    let norms: Vec<f64> = (0..qp.cl.len())
        .map(|i| {
            qp.c[i * k..(i + 1) * k]
                .iter()
                .map(|x| x * x)
                .sum::<f64>()
                .sqrt()
                .max(1e-300)
        })
        .collect();
    let mut st = State {
        qp,
        k,
        j,
        r: vec![0.0; k * k],
        act: Vec::new(),
        u: Vec::new(),
        w,
        slacks: Vec::new(),
    };
    let mut changes = 0;
    let prefer = if st.start_from(prefer) {
        &[][..]
    } else {
        prefer
    };
    while let Some((p, side)) = st.pick(prefer, &norms, tol) {
        match st.satisfy(p, side, &mut changes, limit) {
            Ok(true) => {}
            Ok(false) => return fail(End::Infeasible),
            Err(end) => return fail(end),
        }
    }
    // the slacks' own bounds are not constraints of the dense QP
    let active = (st.act.iter().zip(&st.u))
        .filter(|(&(c, _), _)| !matches!(c, Con::Var(j) if j >= k))
        .map(|(&(c, s), &u)| (c, s, u))
        .collect();
    st.w.truncate(k);
    Answer {
        end: End::Solved,
        w: st.w,
        active,
        changes,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small QP whose answer is known in closed form: the projection of
    /// (2, 2) onto {w1 + w2 <= 1, w >= 0} is (0.5, 0.5) with multiplier 1.5.
    #[test]
    fn projection_onto_a_simplex() {
        let h = [1.0, 0.0, 0.0, 1.0];
        let g = [-2.0, -2.0];
        let c = [1.0, 1.0];
        let qp = DenseQp {
            k: 2,
            h: &h,
            g: &g,
            c: &c,
            cl: &[f64::NEG_INFINITY],
            cu: &[1.0],
            wl: &[0.0, 0.0],
            wu: &[10.0, 10.0],
            caps: &[],
            slack_curvature: 0.0,
        };
        let a = solve(&qp, &[], 1e-12, 100);
        assert_eq!(a.end, End::Solved);
        assert!((a.w[0] - 0.5).abs() < 1e-12 && (a.w[1] - 0.5).abs() < 1e-12);
        assert_eq!(a.active.len(), 1);
        assert_eq!((a.active[0].0, a.active[0].1), (Con::Row(0), 1));
        assert!((a.active[0].2 - 1.5).abs() < 1e-12);
    }

    /// An elastic row: min w^2/2 + cap max(0, 2 - w) with w <= 1. With cap
    /// 0.5 the penalty's slope balances the objective's at w = 0.5; with
    /// cap 3 the bound holds w at 1, the row's multiplier at its cap and
    /// the bound's at 3 - 1 = 2 (curvature 1e-10 on the slack: both to 1e-8).
    #[test]
    fn an_elastic_row_costs_its_cap_per_unit_of_violation() {
        let h = [1.0];
        for (cap, w, row_mult) in [(0.5, 0.5, None), (3.0, 1.0, Some(3.0))] {
            let qp = DenseQp {
                k: 1,
                h: &h,
                g: &[0.0],
                c: &[1.0],
                cl: &[2.0],
                cu: &[f64::INFINITY],
                wl: &[-10.0],
                wu: &[1.0],
                caps: &[cap],
                slack_curvature: 1e-10,
            };
            let a = solve(&qp, &[], 1e-12, 100);
            assert_eq!(a.end, End::Solved);
            assert!((a.w[0] - w).abs() < 1e-8, "cap {cap}: w = {}", a.w[0]);
            let row = a.active.iter().find(|x| x.0 == Con::Row(0));
            let bound = a.active.iter().find(|x| x.0 == Con::Var(0));
            match row_mult {
                None => assert!(row.is_some_and(|r| (r.2 - cap).abs() < 1e-8)),
                Some(m) => {
                    assert!(
                        row.is_some_and(|r| (r.2 - m).abs() < 1e-8),
                        "{:?}",
                        a.active
                    );
                    assert!(bound.is_some_and(|b| b.1 == 1 && (b.2 - 2.0).abs() < 1e-8));
                }
            }
        }
    }

    #[test]
    fn crossed_constraints_are_infeasible() {
        let h = [1.0];
        let qp = DenseQp {
            k: 1,
            h: &h,
            g: &[0.0],
            c: &[1.0],
            cl: &[2.0],
            cu: &[3.0],
            wl: &[-1.0],
            wu: &[1.0],
            caps: &[],
            slack_curvature: 0.0,
        };
        assert_eq!(solve(&qp, &[], 1e-12, 100).end, End::Infeasible);
    }
}
