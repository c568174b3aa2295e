//! The default QP backend: a primal-dual interior-point method (Mehrotra's
//! predictor-corrector) built for the SQP's QPs.
//!
//! Every inequality side (`a_i'd >= l_i`, `a_i'd <= u_i`, `d_j >= lb_j`,
//! `d_j <= ub_j`) gets a slack `s > 0` and a multiplier `z > 0`; the Newton
//! system of each iteration is the quasidefinite matrix
//!
//! ```text
//! [ P + D_b    A'      ]      D_b: bound sides' z/s (diagonal)
//! [ A        -W^-1, -eps ]    W:  rows' z/s; -eps on equality rows
//! ```
//!
//! of fixed sparsity: its symbolic analysis (AMD ordering, supernodes) is
//! done once per sparsity pattern and kept between calls, and each
//! iteration refactorizes it numerically (faer's supernodal LDL', which
//! runs dense kernels on the dense blocks a single-interval Gauss
//! transcription makes) and solves twice with iterative refinement.
//! Variables with `lb = ub` become equality rows; the QP is equilibrated
//! (Ruiz) before it is solved. When the iterations stall (the conditioning
//! of the late iterates limits the accuracy of the directions) the best
//! iterate is returned, as `Inaccurate` if it is close to the tolerances
//! (or meets the constraints and is near optimal to a tenth).
//! A QP it finds infeasible (the multipliers run away while the primal
//! residual stalls) is reported so; one it does not settle otherwise
//! (stalled far from a solution, or a failed factorization) goes to
//! Clarabel, which decides it.

mod iteration;

use super::kkt::{Kind, Pattern};
use super::scaling::Scaling;
use super::{ClarabelQp, QpData, QpSolution, QpSolver, QpStats, QpStatus};
use crate::sparse::{norm_inf, Csc};
use iteration::run;

/// The interior-point QP solver with its cached symbolic factorizations.
pub struct IpmQp {
    /// Relative tolerance on the residuals and the complementarity.
    pub tol: f64,
    /// Most iterations of one solve.
    pub max_iter: usize,
    cache: Vec<Pattern>,
    /// Solves the QPs this method does not.
    pub fallback: ClarabelQp,
    stats: QpStats,
}

impl Default for IpmQp {
    fn default() -> Self {
        IpmQp {
            tol: 1e-9,
            max_iter: 100,
            cache: Vec::new(),
            fallback: ClarabelQp::default(),
            stats: QpStats::default(),
        }
    }
}

impl Clone for IpmQp {
    /// A copy with the same settings and an empty cache.
    fn clone(&self) -> Self {
        IpmQp {
            tol: self.tol,
            max_iter: self.max_iter,
            cache: Vec::new(),
            fallback: self.fallback.clone(),
            stats: QpStats::default(),
        }
    }
}

impl std::fmt::Debug for IpmQp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("IpmQp")
            .field("tol", &self.tol)
            .field("max_iter", &self.max_iter)
            .field("cached_patterns", &self.cache.len())
            .finish()
    }
}

/// How many sparsity patterns are kept (the SQP uses two: its QP, which
/// the second-order correction shares, and the elastic QP).
const CACHE: usize = 3;

impl QpSolver for IpmQp {
    fn name(&self) -> &'static str {
        "ipm"
    }

    fn stats(&self) -> QpStats {
        self.stats
    }

    fn solve(&mut self, qp: &QpData) -> QpSolution {
        let own = self.solve_own(qp);
        // its own infeasibility verdict is taken: confirming it costs the
        // fallback a full solve, and a wrong verdict costs the SQP only an
        // elastic QP, which has the same answer when the QP is feasible
        if own.status.usable() || own.status == QpStatus::Infeasible {
            return own;
        }
        let mut other = self.fallback.solve(qp);
        other.iterations += own.iterations;
        other
    }
}

impl IpmQp {
    /// This method alone, without the fallback.
    pub fn solve_own(&mut self, qp: &QpData) -> QpSolution {
        let (n, m) = (qp.n(), qp.m());
        if let Some(status) = qp.invalid() {
            return QpSolution::failed(n, m, status);
        }
        let kinds = Kind::of(qp);
        let fixed: Vec<usize> = (0..n).filter(|&j| qp.lb[j] == qp.ub[j]).collect();
        let slot = match self
            .cache
            .iter()
            .position(|p| p.matches(qp, &kinds, &fixed))
        {
            Some(k) => k,
            None => {
                let Some(p) = Pattern::new(qp, &kinds, &fixed) else {
                    return QpSolution::failed(n, m, QpStatus::Failed);
                };
                if self.cache.len() >= CACHE {
                    self.cache.remove(0);
                }
                self.cache.push(p);
                self.cache.len() - 1
            }
        };
        let (tol, max_iter) = (self.tol, self.max_iter);
        // solve the equilibrated QP, return the original one's solution
        let sc = Scaling::ruiz(qp);
        let scaled = sc.apply(qp);
        let mut sol = run(&mut self.cache[slot], &scaled.data(), tol, max_iter);
        sc.unscale(&mut sol);
        // each iteration factors the Newton matrix once
        self.stats.solves += 1;
        self.stats.factorizations += sol.iterations;
        sol
    }
}
