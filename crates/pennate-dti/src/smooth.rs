//! Neighbourhood averaging of fibre directions, sign-free: the average of the
//! dyadics `v vᵀ` over a neighbourhood, and its principal eigenvector. Because
//! `v vᵀ = (−v)(−v)ᵀ`, no sign heuristic is needed before averaging.

use crate::eig3::eig_sym3;

/// Which neighbours are averaged.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Neighbourhood {
    /// `(2r+1)³` voxels (r = 1: the 3 × 3 × 3 cube).
    Cube(usize),
    /// Voxels whose centres lie within this distance (mm).
    Radius(f64),
}

impl Neighbourhood {
    /// Refuses a neighbourhood wider than the image (it would add nothing
    /// but work: `cube:100000` tried to list 8·10¹⁵ offsets and aborted) or a
    /// radius that is not a positive number (issue 16 §3).
    pub fn check(&self, dims: [usize; 3], voxel_size: [f64; 3]) -> crate::error::Result<()> {
        let widest = *dims.iter().max().unwrap_or(&1);
        let half: Vec<f64> = match *self {
            Neighbourhood::Cube(r) => vec![r as f64; 3],
            Neighbourhood::Radius(d) if d.is_finite() && d > 0.0 => {
                voxel_size.iter().map(|v| (d / v).floor()).collect()
            }
            Neighbourhood::Radius(d) => {
                return Err(crate::error::DtiError::Input(format!(
                    "--average radius:{d}: expected a positive radius in mm"
                )));
            }
        };
        if half.iter().any(|&h| !(h <= widest as f64)) {
            return Err(crate::error::DtiError::Input(format!(
                "--average {}: wider than the image ({}×{}×{} voxels); a neighbourhood of at \
                 most cube:{widest} already covers it",
                self.describe(),
                dims[0],
                dims[1],
                dims[2]
            )));
        }
        Ok(())
    }

    /// The neighbourhood in words (`3x3x3 voxels`, `radius 3 mm`).
    pub fn describe(&self) -> String {
        match self {
            Neighbourhood::Cube(r) => format!("{0}x{0}x{0} voxels", 2 * r + 1),
            Neighbourhood::Radius(d) => format!("radius {d} mm"),
        }
    }
}

/// Averages `directions` (one per voxel of a `dims` grid, `None` outside the
/// selection) over the neighbourhood; returns, for each selected voxel, the
/// principal eigenvector of the mean dyadic of the selected neighbours.
pub fn average_dyadic(
    directions: &[Option<[f64; 3]>],
    dims: [usize; 3],
    voxel_size: [f64; 3],
    nb: Neighbourhood,
) -> Vec<Option<[f64; 3]>> {
    let [nx, ny, nz] = dims;
    let offsets: Vec<(isize, isize, isize)> = match nb {
        Neighbourhood::Cube(r) => {
            let r = r as isize;
            let mut o = Vec::new();
            for dz in -r..=r {
                for dy in -r..=r {
                    for dx in -r..=r {
                        o.push((dx, dy, dz));
                    }
                }
            }
            o
        }
        Neighbourhood::Radius(d) => {
            let rx = (d / voxel_size[0]).floor() as isize;
            let ry = (d / voxel_size[1]).floor() as isize;
            let rz = (d / voxel_size[2]).floor() as isize;
            let mut o = Vec::new();
            for dz in -rz..=rz {
                for dy in -ry..=ry {
                    for dx in -rx..=rx {
                        let dist2 = (dx as f64 * voxel_size[0]).powi(2)
                            + (dy as f64 * voxel_size[1]).powi(2)
                            + (dz as f64 * voxel_size[2]).powi(2);
                        if dist2 <= d * d * (1.0 + 1e-12) {
                            o.push((dx, dy, dz));
                        }
                    }
                }
            }
            o
        }
    };
    let mut out = vec![None; directions.len()];
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                let v = i + nx * (j + ny * k);
                if directions[v].is_none() {
                    continue;
                }
                let mut t = [0.0; 6];
                for &(dx, dy, dz) in &offsets {
                    let (ii, jj, kk) = (i as isize + dx, j as isize + dy, k as isize + dz);
                    if ii < 0
                        || jj < 0
                        || kk < 0
                        || ii >= nx as isize
                        || jj >= ny as isize
                        || kk >= nz as isize
                    {
                        continue;
                    }
                    if let Some(d) = directions[ii as usize + nx * (jj as usize + ny * kk as usize)]
                    {
                        t[0] += d[0] * d[0];
                        t[1] += d[0] * d[1];
                        t[2] += d[1] * d[1];
                        t[3] += d[0] * d[2];
                        t[4] += d[1] * d[2];
                        t[5] += d[2] * d[2];
                    }
                }
                out[v] = Some(eig_sym3(&t).vectors[0]);
            }
        }
    }
    out
}
