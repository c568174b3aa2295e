//! `CompiledModel`: the tapes of a resolved `.ocp` file behind ocp-core's
//! [`OcpModel`] trait. Jacobians come from forward passes with
//! `DualSVec64<B>` over chunks of the inputs that matter, Hessians of the
//! weighted outputs from `HyperDualSVec64<B, B>` over blocks of the inputs
//! that enter nonlinearly: exact to rounding, and only where the structure
//! says an entry can be nonzero.

use crate::compile::{compile, Tape};
use crate::eval::Scalar;
use crate::ir::Input;
use crate::resolve::Resolved;
use num_dual::{Dual2SVec64, DualSVec64, HyperDualSVec64};
use ocp_core::problem::{GuessValues, OcpModel, ProblemInfo, SparsityPattern};
use std::cell::RefCell;

/// One function family: its tape and derivative structure.
#[derive(Clone, Debug)]
pub(crate) struct Family {
    pub(crate) tape: Tape,
    jac: SparsityPattern,
    hess: SparsityPattern,
    /// Inputs the outputs depend on, and the chunk width used for them.
    jac_inputs: Vec<usize>,
    /// Inputs that appear in a nonzero second derivative.
    hess_inputs: Vec<usize>,
    /// Position of each input in `hess_inputs`.
    hess_pos: Vec<usize>,
}

impl Family {
    fn new(tape: Tape) -> Family {
        let n_out = tape.outputs.len();
        let mut entries = Vec::new();
        for (k, deps) in tape.jac_deps.iter().enumerate() {
            for &j in deps {
                entries.push((k, j));
            }
        }
        let mut jac_inputs: Vec<usize> = entries.iter().map(|&(_, j)| j).collect();
        jac_inputs.sort_unstable();
        jac_inputs.dedup();
        let mut pairs: Vec<(usize, usize)> = tape.hess_pairs.iter().flatten().copied().collect();
        pairs.sort_unstable();
        pairs.dedup();
        let mut hess_inputs: Vec<usize> = pairs.iter().flat_map(|&(i, j)| [i, j]).collect();
        hess_inputs.sort_unstable();
        hess_inputs.dedup();
        let n = tape.n_inputs;
        let mut hess_pos = vec![usize::MAX; n];
        for (p, &i) in hess_inputs.iter().enumerate() {
            hess_pos[i] = p;
        }
        Family {
            hess_pos,
            jac: SparsityPattern::new(n_out, n, entries),
            hess: SparsityPattern::new(n, n, pairs),
            jac_inputs,
            hess_inputs,
            tape,
        }
    }

    pub(crate) fn eval(&self, z: &[f64], out: &mut [f64]) {
        SCRATCH.with(|s| self.tape.eval_f64(z, &mut s.borrow_mut().f, out));
    }

    pub(crate) fn jacobian(&self, z: &[f64], values: &mut [f64]) {
        // functions of nothing (every derivative a constant): no entry,
        // and no chunk of width 0 to take
        if self.jac_inputs.is_empty() {
            values.iter_mut().for_each(|v| *v = 0.0);
            return;
        }
        // the chunk width is the number of inputs that matter (up to 16),
        // so that no lane is wasted
        macro_rules! widths {
            ($($n:literal)*) => {
                match self.jac_inputs.len() {
                    $($n => self.jacobian_b::<$n>(z, values),)*
                    _ => self.jacobian_b::<16>(z, values),
                }
            };
        }
        widths!(1 2 3 4 5 6 7 8 9 10 11 12 13 14 15)
    }

    fn jacobian_b<const B: usize>(&self, z: &[f64], values: &mut [f64]) {
        let mut regs: Vec<DualSVec64<B>> = Vec::new();
        let mut inputs: Vec<DualSVec64<B>> = z.iter().map(|&v| DualSVec64::from_re(v)).collect();
        // position of each input in jac_inputs
        let mut lane_of = vec![usize::MAX; z.len()];
        for (p, &i) in self.jac_inputs.iter().enumerate() {
            lane_of[i] = p;
        }
        for (chunk, cols) in self.jac_inputs.chunks(B).enumerate() {
            for (l, &i) in cols.iter().enumerate() {
                inputs[i] = DualSVec64::from_re(z[i]).derivative(l);
            }
            self.tape.eval(&inputs, &mut regs);
            for (e, &(k, j)) in self.jac.entries.iter().enumerate() {
                let p = lane_of[j];
                if p / B == chunk {
                    let out = &regs[self.tape.outputs[k] as usize];
                    values[e] = out.eps.0.as_ref().map(|m| m[p % B]).unwrap_or(0.0);
                }
            }
            for &i in cols {
                inputs[i] = DualSVec64::from_re(z[i]);
            }
        }
    }

    pub(crate) fn hessian(&self, z: &[f64], w: &[f64], values: &mut [f64]) {
        values.iter_mut().for_each(|v| *v = 0.0);
        if self.hess_inputs.is_empty() {
            return;
        }
        macro_rules! widths {
            ($($n:literal)*) => {
                match self.hess_inputs.len() {
                    $($n => self.hessian_dual2::<$n>(z, w, values),)*
                    _ => self.hessian_b::<8>(z, w, values),
                }
            };
        }
        widths!(1 2 3 4 5 6 7 8)
    }

    fn active_outputs(&self, w: &[f64]) -> Vec<usize> {
        (0..self.tape.outputs.len())
            .filter(|&k| w[k] != 0.0 && !self.tape.hess_pairs[k].is_empty())
            .collect()
    }

    /// All second derivatives in one pass with `Dual2SVec64<N>`, `N` the
    /// number of inputs that enter nonlinearly.
    fn hessian_dual2<const N: usize>(&self, z: &[f64], w: &[f64], values: &mut [f64]) {
        let active = self.active_outputs(w);
        if active.is_empty() {
            return;
        }
        let mut inputs: Vec<Dual2SVec64<N>> = z.iter().map(|&v| Dual2SVec64::from_re(v)).collect();
        for (p, &i) in self.hess_inputs.iter().enumerate() {
            inputs[i] = Dual2SVec64::from_re(z[i]).derivative(p);
        }
        let mut regs: Vec<Dual2SVec64<N>> = Vec::new();
        self.tape.eval(&inputs, &mut regs);
        let mut s = Dual2SVec64::<N>::from_re(0.0);
        for &k in &active {
            s += regs[self.tape.outputs[k] as usize] * w[k];
        }
        let Some(m) = s.v2.0.as_ref() else { return };
        for (e, &(i, j)) in self.hess.entries.iter().enumerate() {
            values[e] = m[(self.hess_pos[i], self.hess_pos[j])];
        }
    }

    fn hessian_b<const B: usize>(&self, z: &[f64], w: &[f64], values: &mut [f64]) {
        type H<const B: usize> = HyperDualSVec64<B, B>;
        let mut regs: Vec<H<B>> = Vec::new();
        let mut pos = vec![usize::MAX; z.len()];
        for (p, &i) in self.hess_inputs.iter().enumerate() {
            pos[i] = p;
        }
        let nb = self.hess_inputs.len().div_ceil(B);
        let active = self.active_outputs(w);
        if active.is_empty() {
            return;
        }
        for bi in 0..nb {
            for bj in 0..=bi {
                let inputs: Vec<H<B>> = z
                    .iter()
                    .enumerate()
                    .map(|(i, &v)| {
                        let mut x = H::<B>::from_re(v);
                        let p = pos[i];
                        if p != usize::MAX {
                            if p / B == bi {
                                x = x.derivative1(p % B);
                            }
                            if p / B == bj {
                                x = x.derivative2(p % B);
                            }
                        }
                        x
                    })
                    .collect();
                self.tape.eval(&inputs, &mut regs);
                let mut s = H::<B>::from_re(0.0);
                for &k in &active {
                    s += regs[self.tape.outputs[k] as usize] * w[k];
                }
                let Some(m) = s.eps1eps2.0.as_ref() else {
                    continue;
                };
                for (e, &(i, j)) in self.hess.entries.iter().enumerate() {
                    let (pi, pj) = (pos[i], pos[j]);
                    if pi / B == bi && pj / B == bj {
                        values[e] = m[(pi % B, pj % B)];
                    }
                }
            }
        }
    }
}

#[derive(Default)]
struct Scratch {
    f: Vec<f64>,
}

thread_local! {
    static SCRATCH: RefCell<Scratch> = RefCell::new(Scratch::default());
}

/// A model compiled from a `.ocp` file.
#[derive(Clone, Debug)]
pub struct CompiledModel {
    info: ProblemInfo,
    pub(crate) point: Family,
    pub(crate) endpoint: Family,
    /// The path constraints alone (values only: the seeder's fitness).
    path: Tape,
    guess: Tape,
    /// For each output of the guess tape: (is_state, index).
    guess_targets: Vec<(bool, usize)>,
    static_guess: Vec<Option<f64>>,
}

/// The size of one compiled tape, for judging what a model costs to
/// evaluate.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TapeSize {
    /// Inputs the tape reads.
    pub inputs: usize,
    /// Values it writes.
    pub outputs: usize,
    /// Operations, after common subexpressions are merged.
    pub ops: usize,
    /// Registers its evaluation needs.
    pub registers: usize,
}

impl CompiledModel {
    /// The sizes of the point tape (dynamics, path, integrands) and of the
    /// endpoint tape (boundary conditions, objective).
    pub fn tape_sizes(&self) -> [(&'static str, TapeSize); 2] {
        let size = |f: &Family| TapeSize {
            inputs: f.tape.n_inputs,
            outputs: f.tape.outputs.len(),
            ops: f.tape.ops.len(),
            registers: f.tape.n_regs,
        };
        [
            ("point", size(&self.point)),
            ("endpoint", size(&self.endpoint)),
        ]
    }

    pub(crate) fn new(r: Resolved) -> CompiledModel {
        let d = r.info.dims();
        let (nx, nu, ns) = (d.nx, d.nu, d.ns);
        let point_roots: Vec<_> = r
            .dynamics
            .iter()
            .chain(&r.path)
            .chain(&r.integrands)
            .cloned()
            .collect();
        let point = compile(&point_roots, d.point_inputs(), move |i| match i {
            Input::State(k) => k,
            Input::Control(k) => nx + k,
            Input::Static(k) => nx + nu + k,
            Input::Time => nx + nu + ns,
            other => unreachable!("{other:?} in the point family"),
        });
        let path = compile(&r.path, d.point_inputs(), move |i| match i {
            Input::State(k) => k,
            Input::Control(k) => nx + k,
            Input::Static(k) => nx + nu + k,
            Input::Time => nx + nu + ns,
            other => unreachable!("{other:?} in a path constraint"),
        });
        let endpoint_roots: Vec<_> = std::iter::once(r.objective.clone())
            .chain(r.boundary.iter().cloned())
            .collect();
        let endpoint = compile(&endpoint_roots, d.endpoint_inputs(), move |i| match i {
            Input::State0(k) => k,
            Input::StateF(k) => nx + k,
            Input::Static(k) => 2 * nx + k,
            Input::Integral(k) => 2 * nx + ns + k,
            other => unreachable!("{other:?} in the endpoint family"),
        });
        let mut guess_roots = Vec::new();
        let mut guess_targets = Vec::new();
        for (i, g) in r.state_guess.iter().enumerate() {
            if let Some(g) = g {
                guess_roots.push(g.clone());
                guess_targets.push((true, i));
            }
        }
        for (i, g) in r.control_guess.iter().enumerate() {
            if let Some(g) = g {
                guess_roots.push(g.clone());
                guess_targets.push((false, i));
            }
        }
        let guess = compile(&guess_roots, 2, |i| match i {
            Input::Time => 0,
            Input::Tau => 1,
            other => unreachable!("{other:?} in a guess"),
        });
        CompiledModel {
            info: r.info,
            point: Family::new(point),
            endpoint: Family::new(endpoint),
            path,
            guess,
            guess_targets,
            static_guess: r.static_guess,
        }
    }
}

impl OcpModel for CompiledModel {
    fn info(&self) -> &ProblemInfo {
        &self.info
    }
    fn point(&self, z: &[f64], out: &mut [f64]) {
        self.point.eval(z, out)
    }
    fn path(&self, z: &[f64], out: &mut [f64]) {
        SCRATCH.with(|s| self.path.eval_f64(z, &mut s.borrow_mut().f, out));
    }
    fn path_batch(&self, zs: &[f64], out: &mut [f64]) {
        let npts = zs.len() / self.path.n_inputs.max(1);
        SCRATCH.with(|s| {
            self.path
                .eval_batch_f64(zs, npts, &mut s.borrow_mut().f, out)
        });
    }
    fn point_jacobian_pattern(&self) -> &SparsityPattern {
        &self.point.jac
    }
    fn point_jacobian(&self, z: &[f64], values: &mut [f64]) {
        self.point.jacobian(z, values)
    }
    fn point_hessian_pattern(&self) -> &SparsityPattern {
        &self.point.hess
    }
    fn point_hessian(&self, z: &[f64], weights: &[f64], values: &mut [f64]) {
        self.point.hessian(z, weights, values)
    }
    fn endpoint(&self, e: &[f64], out: &mut [f64]) {
        self.endpoint.eval(e, out)
    }
    fn endpoint_jacobian_pattern(&self) -> &SparsityPattern {
        &self.endpoint.jac
    }
    fn endpoint_jacobian(&self, e: &[f64], values: &mut [f64]) {
        self.endpoint.jacobian(e, values)
    }
    fn endpoint_hessian_pattern(&self) -> &SparsityPattern {
        &self.endpoint.hess
    }
    fn endpoint_hessian(&self, e: &[f64], weights: &[f64], values: &mut [f64]) {
        self.endpoint.hessian(e, weights, values)
    }
    fn static_guess(&self) -> Vec<Option<f64>> {
        self.static_guess.clone()
    }
    fn guess_at(&self, _s: &[f64], t: f64, tau01: f64) -> GuessValues {
        let mut g = GuessValues {
            states: vec![None; self.info.states.len()],
            controls: vec![None; self.info.controls.len()],
        };
        if self.guess_targets.is_empty() {
            return g;
        }
        let mut out = vec![0.0; self.guess_targets.len()];
        let mut regs = Vec::new();
        self.guess.eval_f64(&[t, tau01], &mut regs, &mut out);
        for (&(is_state, i), v) in self.guess_targets.iter().zip(out) {
            if is_state {
                g.states[i] = Some(v);
            } else {
                g.controls[i] = Some(v);
            }
        }
        g
    }
}

// The evaluator is generic; make sure the types used here satisfy it.
const _: fn() = || {
    fn is_scalar<T: Scalar>() {}
    is_scalar::<f64>();
    is_scalar::<DualSVec64<8>>();
    is_scalar::<HyperDualSVec64<8, 8>>();
    is_scalar::<Dual2SVec64<8>>();
};
