//! The mesh: the time span split into intervals, each with its own number
//! of Legendre-Gauss points. Interval ends are fractions of the horizon.

use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MeshInterval {
    /// Start and end as fractions of the horizon, `0 <= start < end <= 1`.
    pub start: f64,
    pub end: f64,
    /// Number of Legendre-Gauss points (the polynomial degree of the state).
    pub points: usize,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Mesh {
    pub intervals: Vec<MeshInterval>,
}

/// A mesh that does not tile [0, 1] with increasing breaks and >= 1 point each.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("invalid mesh: {0}")]
pub struct MeshError(pub String);

impl Mesh {
    /// One interval with `points` LG points: the method of the paper.
    pub fn single(points: usize) -> Mesh {
        Mesh::uniform(1, points)
    }

    /// `k` equal intervals with `points` LG points each.
    pub fn uniform(k: usize, points: usize) -> Mesh {
        let k = k.max(1);
        Mesh {
            intervals: (0..k)
                .map(|i| MeshInterval {
                    start: i as f64 / k as f64,
                    end: if i + 1 == k {
                        1.0
                    } else {
                        (i + 1) as f64 / k as f64
                    },
                    points,
                })
                .collect(),
        }
    }

    /// A mesh from its breaks `0 = b_0 < ... < b_K = 1` and points per interval.
    pub fn try_new(breaks: &[f64], points: &[usize]) -> Result<Mesh, MeshError> {
        if breaks.len() != points.len() + 1 || points.is_empty() {
            return Err(MeshError(format!(
                "{} breaks for {} intervals",
                breaks.len(),
                points.len()
            )));
        }
        if breaks[0] != 0.0 || breaks[breaks.len() - 1] != 1.0 {
            return Err(MeshError("breaks must run from 0 to 1".into()));
        }
        if !breaks.windows(2).all(|w| w[0] < w[1]) {
            return Err(MeshError("breaks must increase".into()));
        }
        if points.contains(&0) {
            return Err(MeshError("every interval needs at least one point".into()));
        }
        Ok(Mesh {
            intervals: points
                .iter()
                .enumerate()
                .map(|(i, &p)| MeshInterval {
                    start: breaks[i],
                    end: breaks[i + 1],
                    points: p,
                })
                .collect(),
        })
    }

    pub fn validate(&self) -> Result<(), MeshError> {
        let mut breaks = vec![0.0];
        for (i, iv) in self.intervals.iter().enumerate() {
            if (iv.start - breaks[i]).abs() > 1e-15 {
                return Err(MeshError(format!(
                    "interval {i} does not start where the previous ends"
                )));
            }
            breaks.push(iv.end);
        }
        let points: Vec<usize> = self.intervals.iter().map(|iv| iv.points).collect();
        Mesh::try_new(&breaks, &points).map(|_| ())
    }

    /// Total number of collocation points.
    pub fn total_points(&self) -> usize {
        self.intervals.iter().map(|i| i.points).sum()
    }
}
