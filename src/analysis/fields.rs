//! Coarse-grained fields on a regular x-z grid within a slab in y (the paper's midplane
//! slice of thickness 2 d, binned at 2 d × 2 d; eq 28 uses the same grid).
//!
//! Binning rule: a particle contributes its whole mass and momentum to the bin that holds
//! its centre; velocity is mass-weighted, `v = Σ m v / Σ m`, over all accumulated frames.
//! Its volume is shared by volume overlap: solid fraction is `Σ V(sphere ∩ bin) / (V_bin ×
//! frames)` ([`sphere_box_overlap`], exact to about 1e-12 of the sphere's volume), so a
//! bin's ν does not jump as centres cross its faces (the 2 d bins of the paper hold a few
//! particle diameters: centre binning made ν uncertain to several 10⁻², issue 12).

use super::ParticleFrame;

/// A regular grid of `nx × nz` bins over `[x0, x0 + nx dx] × [z0, z0 + nz dz]`, for
/// particles with `y_lo ≤ y < y_hi`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct SlabGrid {
    pub x0: f64,
    pub dx: f64,
    pub nx: usize,
    pub z0: f64,
    pub dz: f64,
    pub nz: usize,
    pub y_lo: f64,
    pub y_hi: f64,
}

impl SlabGrid {
    /// Bins covering `x = [x0, x1]`, `z = [z0, z1]` at spacing about `dx`, `dz` (whole
    /// bins), for particles with `y` in `[y_lo, y_hi)`.
    pub fn covering(
        (x0, x1): (f64, f64),
        dx: f64,
        (z0, z1): (f64, f64),
        dz: f64,
        (y_lo, y_hi): (f64, f64),
    ) -> Self {
        let nx = ((x1 - x0) / dx).round().max(1.0) as usize;
        let nz = ((z1 - z0) / dz).round().max(1.0) as usize;
        SlabGrid {
            x0,
            dx: (x1 - x0) / nx as f64,
            nx,
            z0,
            dz: (z1 - z0) / nz as f64,
            nz,
            y_lo,
            y_hi,
        }
    }
    pub fn x_centres(&self) -> Vec<f64> {
        (0..self.nx)
            .map(|i| self.x0 + (i as f64 + 0.5) * self.dx)
            .collect()
    }
    pub fn z_centres(&self) -> Vec<f64> {
        (0..self.nz)
            .map(|k| self.z0 + (k as f64 + 0.5) * self.dz)
            .collect()
    }
    /// The bin holding the point (x, y, z), row-major (`k nx + i`), if any.
    pub fn bin_of(&self, x: f64, y: f64, z: f64) -> Option<usize> {
        self.bin(x, y, z)
    }
    fn bin(&self, x: f64, y: f64, z: f64) -> Option<usize> {
        if y < self.y_lo || y >= self.y_hi {
            return None;
        }
        let i = ((x - self.x0) / self.dx).floor();
        let k = ((z - self.z0) / self.dz).floor();
        (i >= 0.0 && k >= 0.0 && (i as usize) < self.nx && (k as usize) < self.nz)
            .then(|| k as usize * self.nx + i as usize)
    }
    fn bin_volume(&self) -> f64 {
        self.dx * self.dz * (self.y_hi - self.y_lo)
    }

    /// Adds the volume of the sphere (centre `c`, radius `r`) inside each bin to `volume`.
    fn add_sphere_volume(&self, c: [f64; 3], r: f64, volume: &mut [f64]) {
        if c[1] + r <= self.y_lo || c[1] - r >= self.y_hi {
            return;
        }
        let index = |v: f64, v0: f64, h: f64, n: usize| -> Option<usize> {
            let i = ((v - v0) / h).floor();
            (i >= 0.0).then_some((i as usize).min(n - 1))
        };
        let lo_i = index((c[0] - r).max(self.x0), self.x0, self.dx, self.nx);
        let hi_i = index(c[0] + r, self.x0, self.dx, self.nx);
        let lo_k = index((c[2] - r).max(self.z0), self.z0, self.dz, self.nz);
        let hi_k = index(c[2] + r, self.z0, self.dz, self.nz);
        let (Some(i0), Some(i1), Some(k0), Some(k1)) = (lo_i, hi_i, lo_k, hi_k) else {
            return;
        };
        for k in k0..=k1 {
            for i in i0..=i1 {
                let lo = [
                    self.x0 + i as f64 * self.dx,
                    self.y_lo,
                    self.z0 + k as f64 * self.dz,
                ];
                let hi = [lo[0] + self.dx, self.y_hi, lo[2] + self.dz];
                volume[k * self.nx + i] += sphere_box_overlap(c, r, lo, hi);
            }
        }
    }
}

/// Gauss-Legendre nodes and weights on [−1, 1], 12 points.
const GAUSS_12: [(f64, f64); 6] = [
    (0.125_233_408_511_468_9, 0.249_147_045_813_402_8),
    (0.367_831_498_998_180_2, 0.233_492_536_538_354_8),
    (0.587_317_954_286_617_4, 0.203_167_426_723_065_9),
    (0.769_902_674_194_304_7, 0.160_078_328_543_346_2),
    (0.904_117_256_370_474_9, 0.106_939_325_995_318_4),
    (0.981_560_634_246_719_3, 0.047_175_336_386_511_8),
];

/// Volume of the sphere (centre `c`, radius `r`) inside the box `[lo, hi]`: the exact
/// disc-rectangle area of each slice ([`disc_rectangle_area`]) integrated over z with
/// z = c_z + r sin θ (no square-root end singularity) and 12-point Gauss-Legendre on each
/// interval between the slice radii where the disc meets an edge or a corner of the box,
/// through a map that removes the (θ − θ_cut)^{3/2} behaviour at the cuts: about 1e-12
/// relative (the tests bound it at 1e-11).
pub fn sphere_box_overlap(c: [f64; 3], r: f64, lo: [f64; 3], hi: [f64; 3]) -> f64 {
    let full = 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    if (0..3).any(|a| c[a] + r <= lo[a] || c[a] - r >= hi[a]) || r <= 0.0 {
        return 0.0;
    }
    if (0..3).all(|a| c[a] - r >= lo[a] && c[a] + r <= hi[a]) {
        return full;
    }
    let (x0, x1, y0, y1) = (lo[0] - c[0], hi[0] - c[0], lo[1] - c[1], hi[1] - c[1]);
    let s = |z: f64| (z / r).clamp(-1.0, 1.0).asin();
    let (ta, tb) = (s(lo[2] - c[2]), s(hi[2] - c[2]));
    // slice radii ρ = r cos θ where the disc meets an edge line or a corner
    let mut cuts = vec![ta, tb];
    let edges = [x0, x1, y0, y1];
    let mut dists: Vec<f64> = edges.iter().map(|e| e.abs()).collect();
    for &ex in &[x0, x1] {
        for &ey in &[y0, y1] {
            dists.push(ex.hypot(ey));
        }
    }
    for d in dists {
        if d < r {
            let t = (d / r).acos();
            for t in [t, -t] {
                if t > ta && t < tb {
                    cuts.push(t);
                }
            }
        }
    }
    cuts.sort_by(f64::total_cmp);
    // Each interval is split at its middle and each half mapped by t = end ∓ h u², u ∈
    // [0, 1], towards its outer end: the slice area behaves like (t − t_cut)^{3/2} next to a
    // cut, which the map makes a polynomial in u (a plain rule on t is off by 6e-7).
    let slice = |t: f64| r * t.cos() * disc_rectangle_area(r * t.cos(), x0, x1, y0, y1);
    let mut v = 0.0;
    for w in cuts.windows(2) {
        let (a, b) = (w[0], w[1]);
        let h = 0.5 * (b - a);
        for &(x, wt) in &GAUSS_12 {
            for u in [0.5 - 0.5 * x, 0.5 + 0.5 * x] {
                let jac = 0.5 * wt * h * 2.0 * u;
                v += jac * (slice(a + h * u * u) + slice(b - h * u * u));
            }
        }
    }
    v.clamp(0.0, full)
}

/// Area of the disc x² + y² ≤ ρ² inside the rectangle [x0, x1] × [y0, y1], exact: the
/// chord length min(√(ρ²−x²), y1) − max(−√(ρ²−x²), y0) integrated in closed form between
/// the x where the circle crosses y = y0 or y = y1.
pub fn disc_rectangle_area(rho: f64, x0: f64, x1: f64, y0: f64, y1: f64) -> f64 {
    let (a, b) = (x0.max(-rho), x1.min(rho));
    if a >= b || rho <= 0.0 {
        return 0.0;
    }
    let mut pts = vec![a, b];
    for y in [y0, y1] {
        if y.abs() < rho {
            let w = (rho * rho - y * y).sqrt();
            for x in [-w, w] {
                if x > a && x < b {
                    pts.push(x);
                }
            }
        }
    }
    pts.sort_by(f64::total_cmp);
    // ∫ √(ρ² − x²) dx
    let arc = |x: f64| {
        let x = x.clamp(-rho, rho);
        0.5 * (x * (rho * rho - x * x).max(0.0).sqrt() + rho * rho * (x / rho).asin())
    };
    let mut area = 0.0;
    for w in pts.windows(2) {
        let (p, q) = (w[0], w[1]);
        let m = 0.5 * (p + q);
        let sm = (rho * rho - m * m).max(0.0).sqrt();
        if sm.min(y1) - (-sm).max(y0) <= 0.0 {
            continue;
        }
        let upper = if sm < y1 {
            arc(q) - arc(p)
        } else {
            y1 * (q - p)
        };
        let lower = if -sm > y0 {
            -(arc(q) - arc(p))
        } else {
            y0 * (q - p)
        };
        area += upper - lower;
    }
    area.max(0.0)
}

/// Running sums of one grid over many frames.
#[derive(Clone, Debug, PartialEq)]
pub struct SlabSums {
    pub grid: SlabGrid,
    pub mass: Vec<f64>,
    pub momentum: Vec<[f64; 3]>,
    pub volume: Vec<f64>,
    pub frames: usize,
}

impl SlabSums {
    pub fn new(grid: SlabGrid) -> Self {
        let n = grid.nx * grid.nz;
        SlabSums {
            grid,
            mass: vec![0.0; n],
            momentum: vec![[0.0; 3]; n],
            volume: vec![0.0; n],
            frames: 0,
        }
    }

    /// Adds one frame.
    pub fn accumulate(&mut self, frame: &ParticleFrame) {
        for p in 0..frame.len() {
            let x = frame.pos[p];
            if let Some(b) = self.grid.bin(x.x, x.y, x.z) {
                let m = frame.mass[p];
                self.mass[b] += m;
                for ax in 0..3 {
                    self.momentum[b][ax] += m * frame.vel[p][ax];
                }
            }
            self.grid
                .add_sphere_volume([x.x, x.y, x.z], frame.radius[p], &mut self.volume);
        }
        self.frames += 1;
    }

    /// Averages: velocity (sqrt(g d)) and solid fraction per bin, row-major (z, then x).
    pub fn field(&self) -> SlabField {
        let n = self.mass.len();
        let mut vel = vec![[f64::NAN; 3]; n];
        let mut solid_fraction = vec![0.0; n];
        let denom = self.grid.bin_volume() * self.frames.max(1) as f64;
        for b in 0..n {
            if self.mass[b] > 0.0 {
                vel[b] = self.momentum[b].map(|p| p / self.mass[b]);
            }
            solid_fraction[b] = self.volume[b] / denom;
        }
        SlabField {
            grid: self.grid,
            frames: self.frames,
            vel,
            solid_fraction,
        }
    }
}

/// Batch-means standard error of the mass-weighted mean v_z of every bin over `frames`
/// (consecutive frames of the rate window): the frames are cut into `blocks` consecutive
/// batches, v_z = Σ m v_z / Σ m per bin and batch, and the error is that of the batch
/// means ([`super::batch_mean_stderr`], the rate's estimate), sqrt(g d). NaN in a bin empty
/// in some batch, and everywhere with fewer than two batches of at least one frame.
pub fn batch_stderr_of_vz(frames: &[&SlabSums], blocks: usize) -> Vec<f64> {
    let n = frames.first().map_or(0, |f| f.mass.len());
    let Some(batches) = super::consecutive_batches(frames.len(), blocks.min(frames.len())) else {
        return vec![f64::NAN; n];
    };
    let batch_vz = |batch: &[&SlabSums]| -> Vec<f64> {
        (0..n)
            .map(|b| {
                let m: f64 = batch.iter().map(|f| f.mass[b]).sum();
                let p: f64 = batch.iter().map(|f| f.momentum[b][2]).sum();
                if m > 0.0 { p / m } else { f64::NAN }
            })
            .collect()
    };
    let means: Vec<Vec<f64>> = batches.into_iter().map(|r| batch_vz(&frames[r])).collect();
    (0..n)
        .map(|b| {
            let m: Vec<f64> = means.iter().map(|v| v[b]).collect();
            if m.iter().all(|x| x.is_finite()) {
                super::batch_mean_stderr(&m).1
            } else {
                f64::NAN
            }
        })
        .collect()
}

/// Time-averaged field on a slab grid; `vel` is NaN in bins no particle visited.
#[derive(Clone, Debug, serde::Serialize)]
pub struct SlabField {
    pub grid: SlabGrid,
    pub frames: usize,
    pub vel: Vec<[f64; 3]>,
    pub solid_fraction: Vec<f64>,
}

impl SlabField {
    pub fn speed(&self) -> Vec<f64> {
        self.vel
            .iter()
            .map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt())
            .collect()
    }

    /// The fastest bin holding solids (ν > `nu_min`) whose mean speed exceeds `factor`
    /// times the free-fall speed √(2 h) over the drop `drop_d` (lengths in d, speeds in
    /// √(g d)): (bin, speed, √(2 h)). Gravity alone cannot make a dissipative bed move
    /// faster than free fall from its top to the bottom of the domain; a bin that does
    /// marks energy put in by the numerics (a runaway), not physics.
    pub fn faster_than_free_fall(
        &self,
        drop_d: f64,
        factor: f64,
        nu_min: f64,
    ) -> Option<(usize, f64, f64)> {
        let v_ff = (2.0 * drop_d.max(0.0)).sqrt();
        self.speed()
            .into_iter()
            .enumerate()
            .filter(|&(i, v)| self.solid_fraction[i] > nu_min && v > factor * v_ff)
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(i, v)| (i, v, v_ff))
    }
}

/// One finite-volume cell of a continuum field, in reduced units (lengths d, velocity
/// sqrt(g d)): its box, solid fraction and velocity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CellSample {
    pub lo: [f64; 3],
    pub hi: [f64; 3],
    pub solid_fraction: f64,
    pub vel: [f64; 3],
}

fn overlap(a0: f64, a1: f64, b0: f64, b1: f64) -> f64 {
    (a1.min(b1) - a0.max(b0)).max(0.0)
}

impl SlabGrid {
    /// Overlap volumes (bin, volume) of a box with the bins.
    fn overlaps(&self, lo: [f64; 3], hi: [f64; 3]) -> Vec<(usize, f64)> {
        let oy = overlap(lo[1], hi[1], self.y_lo, self.y_hi);
        let mut out = Vec::new();
        if oy <= 0.0 {
            return out;
        }
        for k in 0..self.nz {
            let z0 = self.z0 + k as f64 * self.dz;
            let oz = overlap(lo[2], hi[2], z0, z0 + self.dz);
            if oz <= 0.0 {
                continue;
            }
            for i in 0..self.nx {
                let x0 = self.x0 + i as f64 * self.dx;
                let ox = overlap(lo[0], hi[0], x0, x0 + self.dx);
                if ox > 0.0 {
                    out.push((k * self.nx + i, ox * oy * oz));
                }
            }
        }
        out
    }
}

/// Continuum cells onto the slab grid by volume overlap (the one sampler every continuum
/// backend uses): solid fraction = Σ ν V_overlap / V_bin, velocity mass-weighted.
pub fn sample_cells(grid: SlabGrid, cells: &[CellSample]) -> SlabSums {
    let mut s = SlabSums::new(grid);
    for c in cells {
        for (b, v) in grid.overlaps(c.lo, c.hi) {
            let m = c.solid_fraction * v;
            s.mass[b] += m;
            s.volume[b] += m;
            for ax in 0..3 {
                s.momentum[b][ax] += m * c.vel[ax];
            }
        }
    }
    s.frames = 1;
    s
}

/// Volume-overlap average of a cell scalar over the occupied volume (ν V) of each bin.
pub fn sample_cell_scalar(grid: SlabGrid, cells: &[CellSample], values: &[f64]) -> Vec<f64> {
    let n = grid.nx * grid.nz;
    let (mut sum, mut w) = (vec![0.0; n], vec![0.0; n]);
    for (c, &val) in cells.iter().zip(values) {
        for (b, v) in grid.overlaps(c.lo, c.hi) {
            let m = c.solid_fraction * v;
            sum[b] += m * val;
            w[b] += m;
        }
    }
    (0..n)
        .map(|b| if w[b] > 0.0 { sum[b] / w[b] } else { f64::NAN })
        .collect()
}

/// Solid fraction of particles whose centres lie in an axis-aligned box (a "core" region
/// away from walls and the free surface), `Σ V_p / V_box`.
pub fn box_solid_fraction(frame: &ParticleFrame, lo: [f64; 3], hi: [f64; 3]) -> f64 {
    let vol_box = (hi[0] - lo[0]) * (hi[1] - lo[1]) * (hi[2] - lo[2]);
    let v: f64 = (0..frame.len())
        .filter(|&p| (0..3).all(|ax| frame.pos[p][ax] >= lo[ax] && frame.pos[p][ax] < hi[ax]))
        .map(|p| std::f64::consts::PI / 6.0 * (2.0 * frame.radius[p]).powi(3))
        .sum();
    v / vol_box
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One bin's sums with mass m and v_z = v in every frame.
    fn frame_with_vz(grid: SlabGrid, m: f64, v: f64) -> SlabSums {
        let mut s = SlabSums::new(grid);
        s.mass[0] = m;
        s.momentum[0][2] = m * v;
        s.frames = 1;
        s
    }

    #[test]
    fn the_profile_error_is_the_batch_means_error_of_mass_weighted_vz() {
        let grid = SlabGrid::covering((0.0, 2.0), 1.0, (0.0, 2.0), 2.0, (0.0, 2.0));
        // four frames, two batches: batch 1 v_z = (1·1 + 3·2)/(1 + 3) = 1.75, batch 2
        // v_z = (2·3 + 2·5)/4 = 4; mean 2.875, s² = (1.125² · 2)/1, error sqrt(s²/2) = 1.125
        let frames = [
            frame_with_vz(grid, 1.0, 1.0),
            frame_with_vz(grid, 3.0, 2.0),
            frame_with_vz(grid, 2.0, 3.0),
            frame_with_vz(grid, 2.0, 5.0),
        ];
        let refs: Vec<&SlabSums> = frames.iter().collect();
        let e = batch_stderr_of_vz(&refs, 2);
        assert_eq!(e.len(), 2);
        assert!((e[0] - 1.125).abs() < 1e-12, "{}", e[0]);
        assert!(e[1].is_nan(), "a bin empty in every batch has no error");
        // fewer than two batches: no error anywhere
        assert!(batch_stderr_of_vz(&refs[..1], 8)[0].is_nan());
        // constant v_z: zero error
        let still = [frame_with_vz(grid, 1.0, 2.0), frame_with_vz(grid, 4.0, 2.0)];
        let refs: Vec<&SlabSums> = still.iter().collect();
        assert_eq!(batch_stderr_of_vz(&refs, 2)[0], 0.0);
    }
    use crate::analysis::V3;

    #[test]
    fn sphere_box_overlap_matches_exact_volumes() {
        use std::f64::consts::PI;
        let r: f64 = 0.5;
        let full = 4.0 / 3.0 * PI * r.powi(3);
        let rel = |v: f64, e: f64| ((v - e) / e).abs();
        let big = 10.0;
        // inside, outside
        assert_eq!(sphere_box_overlap([0.0; 3], r, [-1.0; 3], [1.0; 3]), full);
        assert_eq!(
            sphere_box_overlap([3.0, 0.0, 0.0], r, [-1.0; 3], [1.0; 3]),
            0.0
        );
        // half spaces through the centre along each axis, and an octant
        for a in 0..3 {
            let mut hi = [big; 3];
            hi[a] = 0.0;
            assert!(rel(sphere_box_overlap([0.0; 3], r, [-big; 3], hi), full / 2.0) < 1e-12);
        }
        assert!(
            rel(
                sphere_box_overlap([0.0; 3], r, [0.0; 3], [big; 3]),
                full / 8.0
            ) < 1e-12
        );
        // a cap beyond a plane at distance h from the centre: π (r − h)² (2r + h) / 3
        for h in [0.1, 0.3, 0.45] {
            let cap = PI * (r - h).powi(2) * (2.0 * r + h) / 3.0;
            for a in 0..3 {
                let mut lo = [-big; 3];
                lo[a] = h;
                assert!(
                    rel(sphere_box_overlap([0.0; 3], r, lo, [big; 3]), cap) < 1e-11,
                    "h {h} axis {a}"
                );
            }
        }
        // a lens cut by two perpendicular planes: the quarter of a sphere
        let q = sphere_box_overlap([0.0; 3], r, [-big, 0.0, 0.0], [big, big, big]);
        assert!(rel(q, full / 4.0) < 1e-12);
        // a partition of space into 0.4-wide boxes shares the whole volume, any position
        for c in [[0.13, 0.71, 0.37], [0.2, 0.2, 0.2], [0.0, 0.4, 0.8]] {
            let mut sum = 0.0;
            for i in -3..4 {
                for j in -3..4 {
                    for k in -3..4 {
                        let lo = [i as f64 * 0.4, j as f64 * 0.4, k as f64 * 0.4];
                        let hi = [lo[0] + 0.4, lo[1] + 0.4, lo[2] + 0.4];
                        sum += sphere_box_overlap(c, r, lo, hi);
                    }
                }
            }
            assert!(rel(sum, full) < 1e-11, "{c:?}: {sum} vs {full}");
        }
    }

    #[test]
    fn solid_fraction_shares_a_particle_between_the_bins_it_overlaps() {
        // one sphere of diameter 1 on the face between two 2 d bins, inside the slab in y:
        // half its volume in each (by centre binning all of it was in one)
        let grid = SlabGrid::covering((0.0, 4.0), 2.0, (0.0, 2.0), 2.0, (-1.0, 1.0));
        let mut s = SlabSums::new(grid);
        let f = ParticleFrame {
            time: 0.0,
            id: vec![0],
            pos: vec![V3::new(2.0, 0.0, 1.0)],
            vel: vec![V3::new(1.0, 0.0, 0.0)],
            omega: vec![V3::zeros()],
            radius: vec![0.5],
            mass: vec![1.0],
            contacts: None,
        };
        s.accumulate(&f);
        let fld = s.field();
        let vp = std::f64::consts::PI / 6.0;
        for b in 0..2 {
            assert!((fld.solid_fraction[b] - 0.5 * vp / 8.0).abs() < 1e-12);
        }
    }

    #[test]
    fn a_bin_faster_than_free_fall_is_found_and_a_dilute_one_is_not() {
        let grid = SlabGrid::covering((0.0, 6.0), 2.0, (0.0, 2.0), 2.0, (0.0, 2.0));
        // drop 8 d: free fall √16 = 4 √(g d); factor 2 → 8
        let field = SlabField {
            grid,
            frames: 1,
            vel: vec![[0.0, 0.0, -7.9], [6.0, 0.0, -6.0], [0.0, 0.0, -20.0]],
            solid_fraction: vec![0.55, 0.5, 0.05],
        };
        let (bin, v, v_ff) = field.faster_than_free_fall(8.0, 2.0, 0.1).unwrap();
        assert_eq!((bin, v_ff), (1, 4.0));
        assert!((v - 72f64.sqrt()).abs() < 1e-12);
        assert!(field.faster_than_free_fall(8.0, 2.2, 0.1).is_none());
    }

    #[test]
    fn mass_weighted_velocity_and_fraction() {
        let grid = SlabGrid::covering((0.0, 4.0), 2.0, (0.0, 2.0), 2.0, (0.0, 2.0));
        let mut s = SlabSums::new(grid);
        let f = ParticleFrame {
            time: 0.0,
            id: vec![0, 1, 2],
            pos: vec![
                V3::new(0.5, 1.0, 1.0),
                V3::new(1.5, 1.0, 1.0),
                V3::new(3.0, 5.0, 1.0),
            ],
            vel: vec![
                V3::new(0.0, 0.0, -1.0),
                V3::new(0.0, 0.0, -3.0),
                V3::zeros(),
            ],
            omega: vec![V3::zeros(); 3],
            radius: vec![0.5; 3],
            mass: vec![1.0, 3.0, 1.0],
            contacts: None,
        };
        s.accumulate(&f);
        let fld = s.field();
        assert!((fld.vel[0][2] - (-10.0 / 4.0)).abs() < 1e-12);
        assert!(fld.vel[1][2].is_nan()); // third particle is outside the slab
        let vp = std::f64::consts::PI / 6.0;
        assert!((fld.solid_fraction[0] - 2.0 * vp / 8.0).abs() < 1e-12);
    }
}
