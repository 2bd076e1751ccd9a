//! The DEM stress field (paper eq A.9) coarse-grained on the comparison grid: one
//! coarse-grainer for every particle backend, so a stress difference between two particle
//! codes (or between DEM and a continuum model) never comes from two formulas.
//!
//! Sign convention: tension positive, as the continuum backends (`analysis::stress`), so a
//! bed under its weight has σ_zz < 0 and the pressure P = −tr σ / 3 > 0.
//!
//! * Contact part (the virial): a pair contact adds (x_j − x_i) ⊗ F_ij = −r_ij ⊗ F_ij (F_ij
//!   the force on i, r_ij = x_i − x_j), a wall contact (x_c − x_p) ⊗ F with x_c the contact
//!   point on the wall and F the force on p.
//! * Binning rule: a contact's tensor is shared among the bins its branch vector crosses (the
//!   centre–centre segment of a pair, the centre–contact-point segment of a wall contact),
//!   in proportion to the segment's length inside each bin. This makes the stress of any
//!   layer exact in the sense of force balance: the mean σ_zz of a full-cross-section layer
//!   of a bed at rest equals minus the weight above per unit area averaged over the layer
//!   (`tests/dem_stress.rs`).
//! * Kinetic (streaming) part: m v' ⊗ v' with v' the velocity about the bin's mean
//!   (mass-weighted, same frame), in the bin of the particle's centre, like its mass in
//!   `fields`. The bin stress of a frame is σ = (Σ_c sym T_c w_c,bin − Σ_p m v' ⊗ v') / V_bin.
//!
//! Units: the caller's (reduced: m g / d² for m, g, d = 1).

use super::{ParticleFrame, V3};
use crate::analysis::fields::SlabGrid;

/// One contact as a backend reports it: partner indices into the frame, the vectors from
/// each partner's centre to the contact point, and the force on `i` (the force on `j`, if a
/// particle, is its negative).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact {
    pub i: u32,
    /// The second particle; None for a wall contact.
    pub j: Option<u32>,
    /// x_c − x_i.
    pub branch_i: V3,
    /// x_c − x_j (unused for a wall).
    pub branch_j: V3,
    /// Force on particle i.
    pub force_on_i: V3,
}

/// The number of contacts of each of `n` particles (walls count).
pub fn coordination_numbers(n: usize, contacts: &[Contact]) -> Vec<u32> {
    let mut z = vec![0u32; n];
    for c in contacts {
        z[c.i as usize] += 1;
        if let Some(j) = c.j {
            z[j as usize] += 1;
        }
    }
    z
}

/// Symmetric tensor components in the continuum backends' order: xx, yy, zz, xy, xz, yz.
pub type Sym6 = [f64; 6];

fn sym(w: &[f64; 9]) -> Sym6 {
    [
        w[0],
        w[4],
        w[8],
        0.5 * (w[1] + w[3]),
        0.5 * (w[2] + w[6]),
        0.5 * (w[5] + w[7]),
    ]
}

/// One frame's stress on a grid: per bin, σ (`Sym6`), Θ (translational fluctuation
/// energy per unit mass / 3), the mean coordination number and the particle count (NaN
/// stress and Θ where a bin holds no particle centre).
#[derive(Clone, Debug, PartialEq)]
pub struct StressFrame {
    pub sigma: Vec<Sym6>,
    pub theta: Vec<f64>,
    pub coordination: Vec<f64>,
    pub particles: Vec<usize>,
}

/// The branch of a contact (from the centre of `i` to the centre of `j`, or to the wall's
/// contact point) and its symmetrised virial tensor branch ⊗ F_i (`Sym6`, m g d).
pub fn contact_tensor(c: &Contact) -> (V3, Sym6) {
    let branch = match c.j {
        Some(_) => c.branch_i - c.branch_j,
        None => c.branch_i,
    };
    let mut t = [0.0; 9];
    for r in 0..3 {
        for q in 0..3 {
            t[3 * r + q] = branch[r] * c.force_on_i[q];
        }
    }
    (branch, sym(&t))
}

/// The streaming tensor m v' ⊗ v' of a particle with fluctuating velocity v' (`Sym6`).
pub fn kinetic_tensor(m: f64, v: &V3) -> Sym6 {
    [
        m * v.x * v.x,
        m * v.y * v.y,
        m * v.z * v.z,
        m * v.x * v.y,
        m * v.x * v.z,
        m * v.y * v.z,
    ]
}

/// The stress of a whole periodic box of volume `volume` (the homogeneous-shear scene):
/// σ = (Σ_c branch ⊗ F − Σ_p m v' ⊗ v') / V with v' = v − `streaming`(x), every contact
/// counted whole (no binning: the box is its own image); also Θ = Σ m |v'|² / (3 Σ m) and the
/// mean coordination number.
pub fn box_stress(
    frame: &ParticleFrame,
    contacts: &[Contact],
    volume: f64,
    streaming: impl Fn(&V3) -> V3,
) -> (Sym6, f64, f64) {
    let mut sigma = [0.0; 6];
    for c in contacts {
        let (_, t) = contact_tensor(c);
        for k in 0..6 {
            sigma[k] += t[k];
        }
    }
    let (mut fluct, mut mass) = (0.0, 0.0);
    for p in 0..frame.len() {
        let v = frame.vel[p] - streaming(&frame.pos[p]);
        let kin = kinetic_tensor(frame.mass[p], &v);
        for k in 0..6 {
            sigma[k] -= kin[k];
        }
        fluct += frame.mass[p] * v.norm_squared();
        mass += frame.mass[p];
    }
    let z = coordination_numbers(frame.len(), contacts)
        .iter()
        .map(|&z| z as f64)
        .sum::<f64>()
        / frame.len().max(1) as f64;
    (sigma.map(|v| v / volume), fluct / (3.0 * mass), z)
}

/// The fractions of the segment from `a` to `b` inside each bin of `grid` it crosses, as
/// (bin, fraction of the segment's length); parts outside the grid are dropped.
pub fn segment_bins(grid: &SlabGrid, a: &V3, b: &V3, out: &mut Vec<(usize, f64)>) {
    out.clear();
    let d = b - a;
    let mut ts = vec![0.0, 1.0];
    let mut cut = |origin: f64, step: f64, count: usize, lo: f64, delta: f64| {
        if delta == 0.0 {
            return;
        }
        for i in 0..=count {
            let t = (origin + step * i as f64 - lo) / delta;
            if t > 0.0 && t < 1.0 {
                ts.push(t);
            }
        }
    };
    cut(grid.x0, grid.dx, grid.nx, a.x, d.x);
    cut(grid.z0, grid.dz, grid.nz, a.z, d.z);
    cut(grid.y_lo, grid.y_hi - grid.y_lo, 1, a.y, d.y);
    ts.sort_by(f64::total_cmp);
    for w in ts.windows(2) {
        let (t0, t1) = (w[0], w[1]);
        if t1 <= t0 {
            continue;
        }
        let m = a + d * (0.5 * (t0 + t1));
        if let Some(bin) = grid.bin_of(m.x, m.y, m.z) {
            out.push((bin, t1 - t0));
        }
    }
}

/// The frame's stress per bin of `grid` (see the module docs) from its particles and
/// `contacts`.
pub fn bin_stress(grid: SlabGrid, frame: &ParticleFrame, contacts: &[Contact]) -> StressFrame {
    let nb = grid.nx * grid.nz;
    let bins: Vec<Option<usize>> = frame
        .pos
        .iter()
        .map(|x| grid.bin_of(x.x, x.y, x.z))
        .collect();
    let coordination_of = coordination_numbers(frame.len(), contacts);
    // mass-weighted mean velocity per bin
    let mut mass = vec![0.0; nb];
    let mut mom = vec![V3::zeros(); nb];
    for (p, b) in bins.iter().enumerate() {
        if let Some(b) = *b {
            mass[b] += frame.mass[p];
            mom[b] += frame.vel[p] * frame.mass[p];
        }
    }
    let vol = grid.dx * grid.dz * (grid.y_hi - grid.y_lo);
    let mut w_sum = vec![[0.0; 6]; nb];
    let mut k_sum = vec![[0.0; 6]; nb];
    let mut fluct = vec![0.0; nb];
    let mut z_sum = vec![0u64; nb];
    let mut count = vec![0usize; nb];
    let mut parts = Vec::new();
    for c in contacts {
        let xi = frame.pos[c.i as usize];
        let (branch, t) = contact_tensor(c);
        let end = xi + branch;
        segment_bins(&grid, &xi, &end, &mut parts);
        for &(b, frac) in &parts {
            for k in 0..6 {
                w_sum[b][k] += frac * t[k];
            }
        }
    }
    for (p, b) in bins.iter().enumerate() {
        let Some(b) = *b else { continue };
        let v = frame.vel[p] - mom[b] / mass[b];
        let m = frame.mass[p];
        let kin = kinetic_tensor(m, &v);
        for k in 0..6 {
            k_sum[b][k] += kin[k];
        }
        fluct[b] += m * v.norm_squared();
        z_sum[b] += coordination_of[p] as u64;
        count[b] += 1;
    }
    let sigma = (0..nb)
        .map(|b| {
            if count[b] == 0 {
                return [f64::NAN; 6];
            }
            std::array::from_fn(|k| (w_sum[b][k] - k_sum[b][k]) / vol)
        })
        .collect();
    let theta = (0..nb)
        .map(|b| {
            if count[b] == 0 {
                f64::NAN
            } else {
                fluct[b] / (3.0 * mass[b])
            }
        })
        .collect();
    let coordination = (0..nb)
        .map(|b| {
            if count[b] == 0 {
                f64::NAN
            } else {
                z_sum[b] as f64 / count[b] as f64
            }
        })
        .collect();
    StressFrame {
        sigma,
        theta,
        coordination,
        particles: count,
    }
}

/// The time average of frames' stress per bin, with a batch-means standard error of each σ
/// component over `blocks` consecutive batches of frames (NaN with fewer than 2 batches or
/// where a bin was empty in every frame of a batch).
#[derive(Clone, Debug, PartialEq)]
pub struct StressAverage {
    pub sigma: Vec<Sym6>,
    pub sigma_stderr: Vec<Sym6>,
    pub theta: Vec<f64>,
    pub coordination: Vec<f64>,
}

pub fn average_stress(frames: &[&StressFrame], nb: usize, blocks: usize) -> StressAverage {
    let mean_of = |sel: &[&StressFrame], get: &dyn Fn(&StressFrame, usize) -> f64, b: usize| {
        let v: Vec<f64> = sel
            .iter()
            .map(|f| get(f, b))
            .filter(|x| x.is_finite())
            .collect();
        if v.is_empty() {
            f64::NAN
        } else {
            v.iter().sum::<f64>() / v.len() as f64
        }
    };
    let sigma_k = |k: usize| move |f: &StressFrame, b: usize| f.sigma[b][k];
    let sigma = (0..nb)
        .map(|b| std::array::from_fn(|k| mean_of(frames, &sigma_k(k), b)))
        .collect();
    let batches = super::consecutive_batches(frames.len(), blocks.min(frames.len()));
    let sigma_stderr = (0..nb)
        .map(|b| {
            std::array::from_fn(|k| {
                let Some(batches) = &batches else {
                    return f64::NAN;
                };
                let means: Vec<f64> = batches
                    .iter()
                    .map(|r| mean_of(&frames[r.clone()], &sigma_k(k), b))
                    .collect();
                if means.iter().any(|m| !m.is_finite()) {
                    return f64::NAN;
                }
                super::batch_mean_stderr(&means).1
            })
        })
        .collect();
    StressAverage {
        sigma,
        sigma_stderr,
        theta: (0..nb)
            .map(|b| mean_of(frames, &|f, b| f.theta[b], b))
            .collect(),
        coordination: (0..nb)
            .map(|b| mean_of(frames, &|f, b| f.coordination[b], b))
            .collect(),
    }
}

/// P = −tr σ / 3.
pub fn pressure(s: &Sym6) -> f64 {
    -(s[0] + s[1] + s[2]) / 3.0
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(pos: Vec<V3>, vel: Vec<V3>) -> ParticleFrame {
        let n = pos.len();
        ParticleFrame {
            time: 0.0,
            id: (0..n as u32).collect(),
            pos,
            vel,
            omega: vec![V3::zeros(); n],
            radius: vec![0.5; n],
            mass: vec![1.0; n],
            contacts: None,
        }
    }

    #[test]
    fn a_pair_contact_adds_minus_r_outer_f_split_by_the_radii() {
        // i at x = 0, j at x = 0.9 (overlap 0.1), repulsive force f on i along −x
        let f = 2.0;
        let r_ij = V3::new(-0.9, 0.0, 0.0);
        let c = Contact {
            i: 0,
            j: Some(1),
            branch_i: -r_ij * 0.5,
            branch_j: r_ij * 0.5,
            force_on_i: V3::new(-f, 0.0, 0.0),
        };
        assert_eq!(coordination_numbers(2, &[c]), vec![1, 1]);
        let fr = frame(
            vec![V3::zeros(), V3::new(0.9, 0.0, 0.0)],
            vec![V3::zeros(); 2],
        );
        // two 1 x 2 x 2 bins meeting at the contact point x = 0.45: each partner's half of
        // the branch, (x_c − x_p)_x F_x = (0.45)(−2) = −0.9, in its own bin of volume 4
        let halves = SlabGrid::covering((-0.55, 1.45), 1.0, (-1.0, 1.0), 2.0, (-1.0, 1.0));
        let s = bin_stress(halves, &fr, &[c]);
        for b in 0..2 {
            assert!((s.sigma[b][0] + 0.9 / 4.0).abs() < 1e-12, "{:?}", s.sigma);
        }
        // in one 2 x 2 x 2 bin: σ_xx = −r f / V = −0.9 · 2 / 8
        let g = SlabGrid::covering((-1.0, 1.0), 2.0, (-1.0, 1.0), 2.0, (-1.0, 1.0));
        let s = bin_stress(g, &fr, &[c]);
        assert!(
            (s.sigma[0][0] + 0.9 * 2.0 / 8.0).abs() < 1e-12,
            "{:?}",
            s.sigma
        );
        assert!(s.sigma[0][1].abs() < 1e-15 && s.sigma[0][2].abs() < 1e-15);
        assert_eq!(s.coordination[0], 1.0);
    }
}
