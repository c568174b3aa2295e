//! The command line's rendering of a solve's progress on stderr.

use ocp_core::observe::{Event, Observer};
use std::io::Write;

/// Prints the SQP log, the mesh lines and the seeder's line on stderr;
/// nothing when quiet, and the QP detail only when verbose.
pub struct StderrLog {
    pub quiet: bool,
    pub verbose: bool,
}

impl Observer for StderrLog {
    fn observe(&self, event: &Event) {
        if self.quiet {
            return;
        }
        let line = match event {
            Event::SqpStart => {
                " iter     objective      inf_pr    inf_du    ||d||     alpha   qp   time(s)".into()
            }
            Event::SqpIteration(i) => format!(
                "{:5}  {:>14.8e}  {:8.2e}  {:8.2e}  {:8.2e}  {:7.1e}  {:4}  {:7.3}{}",
                i.iteration,
                i.objective,
                i.primal_infeasibility,
                i.dual_infeasibility,
                i.step,
                i.alpha,
                i.qp_iterations,
                i.seconds,
                i.flags
            ),
            Event::SqpNote(s) | Event::MeshNote(s) => s.to_string(),
            Event::QpSolved {
                status,
                iterations,
                elastic_penalty,
            } if self.verbose => match elastic_penalty {
                None => format!("  qp: {status:?} after {iterations} iterations"),
                Some(nu) => format!(
                    "  elastic qp: {status:?} after {iterations} iterations (penalty {nu:.1e})"
                ),
            },
            Event::Mesh(m) => {
                let e = m.entry;
                let backed = if m.backed_off > 0 {
                    format!(" ({} backed off)", m.backed_off)
                } else {
                    String::new()
                };
                let again = if e.again { " again" } else { "" };
                format!(
                    "mesh {:>2}{again}: {:>3} intervals{backed} {:>4} points  {} (tol {:.0e})  J = {:.10}  {:>3} it  ode error {:.2e}  margin {:+.2e}  {:.2} s",
                    m.number,
                    e.intervals,
                    e.points,
                    e.status,
                    e.tol,
                    e.objective,
                    e.iterations,
                    e.max_ode_error,
                    e.min_margin,
                    m.seconds
                )
            }
            Event::Pso(p) => {
                let mut s = String::new();
                if p.timed_out {
                    s.push_str(&format!(
                        "pso: stopped at the time limit ({:.1} s) with the best paths so far\n",
                        p.seconds
                    ));
                }
                if p.seconds > 0.5 {
                    s.push_str(&format!(
                        "pso: {} swarms in {:.2} s, best fitness {:.4}\n",
                        p.swarms, p.seconds, p.fitness
                    ));
                }
                s.push_str(&format!(
                    "pso: path length {:.3}, violation {:.2e}, fitness {:.4}",
                    p.length, p.violation, p.fitness
                ));
                s
            }
            _ => return,
        };
        let mut e = std::io::stderr().lock();
        let _ = writeln!(e, "{line}");
    }
}
