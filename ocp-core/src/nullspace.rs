//! A basis of the null space of a few dense equality rows, shared by the
//! condensed QP and the Newton steps of the SQP's local phase.
//!
//! With `A` the rows (`na x nf`, full row rank), the LU of `A'` with row
//! pivoting, `P A' = [L1; L2] U`, picks `na` basic columns `B` of `A`; the
//! others, `N`, parametrize the null space: `x_B = -L1^-T L2' x_N` solves
//! `A x = 0`, so `Z = [-L1^-T L2'; I]` (rows in `B`, `N` order). Solves with
//! `A_B = U' L1'` and its transpose cost two triangular solves each.

use faer::linalg::triangular_solve as tri;
use faer::{Mat, Par};

/// The factored rows.
pub struct NullSpace {
    /// `L` below its unit diagonal and `U` on and above it, `nf x na`.
    lu: Mat<f64>,
    /// The columns of `A` in the order `B`, then `N`.
    order: Vec<usize>,
}

impl NullSpace {
    /// Factors `at` (`A'`, `nf x na`); `None` when the rows are
    /// numerically dependent (a pivot below `1e-10` of the largest entry)
    /// or more than the columns.
    pub fn new(mut at: Mat<f64>) -> Option<NullSpace> {
        use faer::dyn_stack::{MemBuffer, MemStack};
        use faer::linalg::lu::partial_pivoting::factor;
        let (nf, na) = (at.nrows(), at.ncols());
        if na > nf {
            return None;
        }
        let biggest = (0..na)
            .flat_map(|c| (0..nf).map(move |r| (r, c)))
            .fold(0.0f64, |a, (r, c)| a.max(at[(r, c)].abs()));
        let mut order = vec![0usize; nf];
        let mut inverse = vec![0usize; nf];
        let req = factor::lu_in_place_scratch::<usize, f64>(nf, na, Par::Seq, Default::default());
        let mut mem = MemBuffer::new(req);
        let stack = MemStack::new(&mut mem);
        factor::lu_in_place(
            at.as_mut(),
            &mut order,
            &mut inverse,
            Par::Seq,
            stack,
            Default::default(),
        );
        let smallest = (0..na)
            .map(|i| at[(i, i)].abs())
            .fold(f64::INFINITY, f64::min);
        if na > 0 && (smallest.is_nan() || smallest <= 1e-10 * biggest) {
            return None;
        }
        Some(NullSpace { lu: at, order })
    }

    /// The rows' count.
    pub fn rows(&self) -> usize {
        self.lu.ncols()
    }

    /// The basic columns (positions in `A`'s columns).
    pub fn basic(&self) -> &[usize] {
        &self.order[..self.rows()]
    }

    /// The non-basic columns, the null space's coordinates.
    pub fn nonbasic(&self) -> &[usize] {
        &self.order[self.rows()..]
    }

    /// `-L1^-T L2'`: the basic variables per unit of each non-basic one
    /// (`na x k`).
    pub fn basic_of_nonbasic(&self) -> Mat<f64> {
        let na = self.rows();
        let k = self.order.len() - na;
        let mut z = Mat::<f64>::from_fn(na, k, |r, c| -self.lu[(na + c, r)]);
        let l1 = self.lu.as_ref().subrows(0, na);
        tri::solve_unit_upper_triangular_in_place(l1.transpose(), z.as_mut(), Par::Seq);
        z
    }

    /// `Z`, row-major `nf x k` with its rows in `A`'s column order: the
    /// basic columns' rows from [`NullSpace::basic_of_nonbasic`], a unit
    /// row for each non-basic column.
    pub fn basis(&self) -> Vec<f64> {
        let na = self.rows();
        let k = self.order.len() - na;
        let zb = self.basic_of_nonbasic();
        let mut t = vec![0.0; self.order.len() * k];
        for (b, &j) in self.basic().iter().enumerate() {
            for c in 0..k {
                t[j * k + c] = zb[(b, c)];
            }
        }
        for (c, &j) in self.nonbasic().iter().enumerate() {
            t[j * k + c] = 1.0;
        }
        t
    }

    /// `x_B` with `A_B x_B = e`.
    pub fn solve_basic(&self, e: &[f64]) -> Vec<f64> {
        let na = self.rows();
        let mut y = Mat::<f64>::from_fn(na, 1, |i, _| e[i]);
        let l1 = self.lu.as_ref().subrows(0, na);
        tri::solve_lower_triangular_in_place(l1.transpose(), y.as_mut(), Par::Seq);
        tri::solve_unit_upper_triangular_in_place(l1.transpose(), y.as_mut(), Par::Seq);
        (0..na).map(|i| y[(i, 0)]).collect()
    }

    /// `y` with `A_B' y = r`.
    pub fn solve_basic_transposed(&self, r: &[f64]) -> Vec<f64> {
        let na = self.rows();
        let mut x = Mat::<f64>::from_fn(na, 1, |i, _| r[i]);
        let l1 = self.lu.as_ref().subrows(0, na);
        tri::solve_unit_lower_triangular_in_place(l1, x.as_mut(), Par::Seq);
        tri::solve_upper_triangular_in_place(l1, x.as_mut(), Par::Seq);
        (0..na).map(|i| x[(i, 0)]).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn basis_solves_and_spans_the_null_space() {
        // A = [1 2 0 1; 0 1 1 3]
        let a = [[1.0, 2.0, 0.0, 1.0], [0.0, 1.0, 1.0, 3.0]];
        let at = Mat::<f64>::from_fn(4, 2, |r, c| a[c][r]);
        let ns = NullSpace::new(at).unwrap();
        let (b, nb) = (ns.basic().to_vec(), ns.nonbasic().to_vec());
        let z = ns.basic_of_nonbasic();
        // each null-space direction satisfies A x = 0
        for c in 0..nb.len() {
            let mut x = [0.0; 4];
            x[nb[c]] = 1.0;
            for i in 0..2 {
                x[b[i]] = z[(i, c)];
            }
            for row in &a {
                let v: f64 = row.iter().zip(&x).map(|(p, q)| p * q).sum();
                assert!(v.abs() < 1e-14, "{v}");
            }
        }
        // A_B x_B = e and A_B' y = r
        let xb = ns.solve_basic(&[3.0, -1.0]);
        for (i, row) in a.iter().enumerate() {
            let v: f64 = (0..2).map(|p| row[b[p]] * xb[p]).sum();
            assert!((v - [3.0, -1.0][i]).abs() < 1e-14);
        }
        let y = ns.solve_basic_transposed(&[0.5, 2.0]);
        for p in 0..2 {
            let v: f64 = (0..2).map(|i| a[i][b[p]] * y[i]).sum();
            assert!((v - [0.5, 2.0][p]).abs() < 1e-14);
        }
    }

    #[test]
    fn dependent_rows_are_refused() {
        let a = [[1.0, 2.0, 3.0], [2.0, 4.0, 6.0]];
        let at = Mat::<f64>::from_fn(3, 2, |r, c| a[c][r]);
        assert!(NullSpace::new(at).is_none());
    }
}
