//! Legendre-Gauss nodes and weights on [-1, 1]: Golub-Welsch (eigenvalues of
//! the symmetric Jacobi matrix, nalgebra's symmetric eigen-solver) polished
//! by Newton steps on the three-term recurrence; accurate to about 1e-15
//! for any N up to several hundred.

use nalgebra::{DMatrix, SymmetricEigen};

/// `P_n(x)` and `P_n'(x)` by the three-term recurrence.
pub fn legendre(n: usize, x: f64) -> (f64, f64) {
    if n == 0 {
        return (1.0, 0.0);
    }
    let (mut p0, mut p1) = (1.0, x);
    for k in 2..=n {
        let k = k as f64;
        let p2 = ((2.0 * k - 1.0) * x * p1 - (k - 1.0) * p0) / k;
        p0 = p1;
        p1 = p2;
    }
    // P_n' = n (x P_n - P_{n-1}) / (x^2 - 1), valid inside (-1, 1)
    let dp = n as f64 * (x * p1 - p0) / (x * x - 1.0);
    (p1, dp)
}

/// The `n` Legendre-Gauss points (increasing) and their quadrature weights.
pub fn lg_nodes_weights(n: usize) -> (Vec<f64>, Vec<f64>) {
    assert!(n >= 1, "at least one Legendre-Gauss point");
    let mut j = DMatrix::<f64>::zeros(n, n);
    for k in 1..n {
        let kf = k as f64;
        let b = kf / (4.0 * kf * kf - 1.0).sqrt();
        j[(k, k - 1)] = b;
        j[(k - 1, k)] = b;
    }
    let eig = SymmetricEigen::new(j);
    let mut x: Vec<f64> = eig.eigenvalues.iter().copied().collect();
    x.sort_by(|a, b| a.total_cmp(b));
    // symmetrize and polish
    for i in 0..n / 2 {
        let m = 0.5 * (x[n - 1 - i] - x[i]);
        x[i] = -m;
        x[n - 1 - i] = m;
    }
    if n % 2 == 1 {
        x[n / 2] = 0.0;
    }
    let mut w = vec![0.0; n];
    for i in 0..n {
        for _ in 0..3 {
            let (p, dp) = legendre(n, x[i]);
            let dx = p / dp;
            x[i] -= dx;
            if dx.abs() < 1e-16 {
                break;
            }
        }
        let (_, dp) = legendre(n, x[i]);
        w[i] = 2.0 / ((1.0 - x[i] * x[i]) * dp * dp);
    }
    (x, w)
}

/// Barycentric weights of the points, as (sign, log|w|) to avoid overflow.
fn barycentric_log(points: &[f64]) -> Vec<(f64, f64)> {
    points
        .iter()
        .enumerate()
        .map(|(j, &pj)| {
            let mut sign = 1.0;
            let mut log = 0.0;
            for (k, &pk) in points.iter().enumerate() {
                if k != j {
                    let d = pj - pk;
                    if d < 0.0 {
                        sign = -sign;
                    }
                    log -= d.abs().ln();
                }
            }
            (sign, log)
        })
        .collect()
}

/// Barycentric weights scaled to a maximum magnitude of 1.
pub fn barycentric_weights(points: &[f64]) -> Vec<f64> {
    let bl = barycentric_log(points);
    let max = bl.iter().map(|b| b.1).fold(f64::NEG_INFINITY, f64::max);
    bl.iter().map(|(s, l)| s * (l - max).exp()).collect()
}

/// The Gauss pseudospectral differentiation matrix: `n` rows (the LG points
/// `tau_1..tau_n`), `n + 1` columns (`tau_0 = -1` and the LG points), so that
/// `(D X)_i` is the derivative at `tau_i` of the degree-n polynomial through
/// the `n + 1` values. Row-major.
pub fn differentiation_matrix(lg: &[f64]) -> Vec<Vec<f64>> {
    let mut p = Vec::with_capacity(lg.len() + 1);
    p.push(-1.0);
    p.extend_from_slice(lg);
    let bl = barycentric_log(&p);
    let n = lg.len();
    let mut d = vec![vec![0.0; n + 1]; n];
    for i in 1..=n {
        let mut diag = 0.0;
        for j in 0..=n {
            if j != i {
                let ratio = bl[j].0 * bl[i].0 * (bl[j].1 - bl[i].1).exp();
                let v = ratio / (p[i] - p[j]);
                d[i - 1][j] = v;
                diag -= v;
            }
        }
        d[i - 1][i] = diag;
    }
    d
}

/// Evaluates at `x` the polynomial through `(points[k], values[k])`
/// (barycentric formula of the second kind, `bw` from [`barycentric_weights`]).
pub fn interpolate(points: &[f64], bw: &[f64], values: &[f64], x: f64) -> f64 {
    let mut num = 0.0;
    let mut den = 0.0;
    for k in 0..points.len() {
        let d = x - points[k];
        if d == 0.0 {
            return values[k];
        }
        let c = bw[k] / d;
        num += c * values[k];
        den += c;
    }
    num / den
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tabulated_five_points() {
        let (x, w) = lg_nodes_weights(5);
        let xt = [
            -0.906_179_845_938_664,
            -0.538_469_310_105_683_1,
            0.0,
            0.538_469_310_105_683_1,
            0.906_179_845_938_664,
        ];
        let wt = [
            0.236_926_885_056_189_1,
            0.478_628_670_499_366_5,
            0.568_888_888_888_888_9,
            0.478_628_670_499_366_5,
            0.236_926_885_056_189_1,
        ];
        for i in 0..5 {
            assert!((x[i] - xt[i]).abs() < 1e-15, "{} vs {}", x[i], xt[i]);
            assert!((w[i] - wt[i]).abs() < 1e-15, "{} vs {}", w[i], wt[i]);
        }
    }

    #[test]
    fn weights_sum_to_two_and_nodes_are_roots_up_to_300() {
        for n in [1, 2, 7, 50, 99, 200, 300] {
            let (x, w) = lg_nodes_weights(n);
            let s: f64 = w.iter().sum();
            assert!((s - 2.0).abs() < 1e-13, "n = {n}: sum {s}");
            for &xi in &x {
                let (p, dp) = legendre(n, xi);
                assert!((p / dp).abs() < 1e-14, "n = {n}: P_n({xi}) = {p}");
            }
            assert!(x.windows(2).all(|a| a[0] < a[1]));
        }
    }

    #[test]
    fn quadrature_exact_on_random_polynomials_of_degree_2n_minus_1() {
        let mut seed = 12345u64;
        let mut rnd = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed % 2001) as f64 / 1000.0 - 1.0
        };
        for n in [1, 3, 8, 20, 40] {
            let (x, w) = lg_nodes_weights(n);
            let deg = 2 * n - 1;
            let c: Vec<f64> = (0..=deg).map(|_| rnd()).collect();
            // exact integral over [-1, 1] of sum c_k x^k
            let exact: f64 = c
                .iter()
                .enumerate()
                .map(|(k, ck)| {
                    if k % 2 == 0 {
                        2.0 * ck / (k as f64 + 1.0)
                    } else {
                        0.0
                    }
                })
                .sum();
            let quad: f64 = x
                .iter()
                .zip(&w)
                .map(|(&xi, &wi)| wi * c.iter().rev().fold(0.0, |acc, ck| acc * xi + ck))
                .sum();
            assert!(
                (quad - exact).abs() < 1e-13 * (1.0 + exact.abs()),
                "n = {n}: {quad} vs {exact}"
            );
        }
    }

    #[test]
    fn differentiation_exact_on_polynomials_of_degree_n() {
        for n in [1, 2, 5, 12, 30] {
            let (x, _) = lg_nodes_weights(n);
            let d = differentiation_matrix(&x);
            let mut pts = vec![-1.0];
            pts.extend_from_slice(&x);
            for deg in 0..=n {
                let f = |t: f64| t.powi(deg as i32) + 0.5 * t;
                let df = |t: f64| {
                    if deg == 0 {
                        0.5
                    } else {
                        deg as f64 * t.powi(deg as i32 - 1) + 0.5
                    }
                };
                for i in 0..n {
                    let v: f64 = (0..=n).map(|j| d[i][j] * f(pts[j])).sum();
                    assert!(
                        (v - df(x[i])).abs() < 1e-10 * (1.0 + df(x[i]).abs()) * n as f64,
                        "n = {n}, deg {deg}: {v} vs {}",
                        df(x[i])
                    );
                }
            }
        }
    }

    #[test]
    fn interpolation_reproduces_polynomials() {
        let (x, _) = lg_nodes_weights(6);
        let bw = barycentric_weights(&x);
        let vals: Vec<f64> = x.iter().map(|t| 3.0 * t.powi(5) - t + 1.0).collect();
        for &t in &[-1.0, -0.3, 0.77, 1.0] {
            let v = interpolate(&x, &bw, &vals, t);
            assert!((v - (3.0 * t.powi(5) - t + 1.0)).abs() < 1e-12);
        }
    }
}
