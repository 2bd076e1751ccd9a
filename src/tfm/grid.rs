//! The staggered (MAC) grid of the two-fluid solver: volume fraction, granular temperature
//! and pressure at cell centres, each velocity component on the faces normal to it.
//!
//! Coordinates match the DEM scene: x, y across the silo from its corner, z up with the
//! bottom plate at z = 0; the region below the orifice occupies z < 0. Cell sizes are
//! uniform in x and y; in z each layer has its own height (the paper's 2 d cells in the
//! silo sit on 1 d cells in the 5 d region below it).

/// Kind of a face as a boundary of the velocity component normal to it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FaceKind {
    /// An unknown of the momentum equation.
    Interior,
    /// A side wall or the plate: no flow through it, Johnson-Jackson along it.
    Wall,
    /// The top of the domain: no flow through it, free slip along it (open top of a dry
    /// silo: nothing is above the bed, so nothing crosses it).
    Top,
    /// The bottom of the region below the orifice: zero-gradient outflow.
    Outflow,
}

/// Kind of the edge of a face control volume along a tangential direction.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EdgeKind {
    /// Coupled to the neighbouring face of the same component.
    Interior(usize),
    /// On a wall (side wall or either side of the plate): Johnson-Jackson shear.
    Wall,
    /// No shear (top of the domain, outflow).
    Free,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Grid {
    /// Cells along x, y, z.
    pub n: [usize; 3],
    /// Cell size in x and y, m.
    pub dx: f64,
    pub dy: f64,
    /// Height of each layer, m.
    pub dz: Vec<f64>,
    /// z of each z-face (n_z + 1), m; the plate is at z = 0.
    pub zf: Vec<f64>,
    /// Index of the z-face that is the plate, if any.
    pub plate: Option<usize>,
    /// Per (i, j) column: the plate face is open (the orifice).
    pub orifice: Vec<bool>,
    /// The bottom face of the domain: `Outflow` (silo) or `Wall` (closed column).
    pub bottom: FaceKind,
}

impl Grid {
    pub fn cells(&self) -> usize {
        self.n[0] * self.n[1] * self.n[2]
    }
    pub fn cell(&self, ijk: [usize; 3]) -> usize {
        ijk[0] + self.n[0] * (ijk[1] + self.n[1] * ijk[2])
    }
    /// Index steps between neighbouring cells along x, y and z.
    pub fn cell_strides(&self) -> [usize; 3] {
        [1, self.n[0], self.n[0] * self.n[1]]
    }
    /// Index steps between neighbouring faces normal to `axis` along x, y and z.
    pub fn face_strides(&self, axis: usize) -> [usize; 3] {
        let d = self.face_dims(axis);
        [1, d[0], d[0] * d[1]]
    }
    pub fn cell_ijk(&self, c: usize) -> [usize; 3] {
        let i = c % self.n[0];
        let j = (c / self.n[0]) % self.n[1];
        [i, j, c / (self.n[0] * self.n[1])]
    }
    /// Cell size along `axis` at index `idx`, m.
    pub fn size(&self, axis: usize, idx: usize) -> f64 {
        match axis {
            0 => self.dx,
            1 => self.dy,
            _ => self.dz[idx],
        }
    }
    pub fn volume(&self, ijk: [usize; 3]) -> f64 {
        self.dx * self.dy * self.dz[ijk[2]]
    }
    /// Cell-centre coordinate along `axis`, m.
    pub fn centre(&self, axis: usize, idx: usize) -> f64 {
        match axis {
            0 => (idx as f64 + 0.5) * self.dx,
            1 => (idx as f64 + 0.5) * self.dy,
            _ => 0.5 * (self.zf[idx] + self.zf[idx + 1]),
        }
    }
    /// Face coordinate along `axis` of face index `idx`, m.
    pub fn face_pos(&self, axis: usize, idx: usize) -> f64 {
        match axis {
            0 => idx as f64 * self.dx,
            1 => idx as f64 * self.dy,
            _ => self.zf[idx],
        }
    }
    /// Distance between the centres of cells idx−1 and idx along `axis`, m.
    pub fn centre_distance(&self, axis: usize, idx: usize) -> f64 {
        0.5 * (self.size(axis, idx - 1) + self.size(axis, idx))
    }
    /// Dimensions of the face array of `axis`.
    pub fn face_dims(&self, axis: usize) -> [usize; 3] {
        let mut d = self.n;
        d[axis] += 1;
        d
    }
    pub fn faces(&self, axis: usize) -> usize {
        let d = self.face_dims(axis);
        d[0] * d[1] * d[2]
    }
    pub fn face(&self, axis: usize, ijk: [usize; 3]) -> usize {
        let d = self.face_dims(axis);
        ijk[0] + d[0] * (ijk[1] + d[1] * ijk[2])
    }
    pub fn face_ijk(&self, axis: usize, f: usize) -> [usize; 3] {
        let d = self.face_dims(axis);
        [f % d[0], (f / d[0]) % d[1], f / (d[0] * d[1])]
    }
    /// Area of a face normal to `axis` at layer `k` (z-faces: any k), m².
    pub fn face_area(&self, axis: usize, k: usize) -> f64 {
        match axis {
            0 => self.dy * self.dz[k],
            1 => self.dx * self.dz[k],
            _ => self.dx * self.dy,
        }
    }
    /// Whether the plate face of column (i, j) is closed.
    pub fn plate_closed(&self, i: usize, j: usize) -> bool {
        self.plate.is_some() && !self.orifice[i + self.n[0] * j]
    }

    pub fn face_kind(&self, axis: usize, ijk: [usize; 3]) -> FaceKind {
        let idx = ijk[axis];
        match axis {
            0 | 1 => {
                if idx == 0 || idx == self.n[axis] {
                    FaceKind::Wall
                } else {
                    FaceKind::Interior
                }
            }
            _ => {
                if idx == self.n[2] {
                    FaceKind::Top
                } else if idx == 0 {
                    self.bottom
                } else if Some(idx) == self.plate && self.plate_closed(ijk[0], ijk[1]) {
                    FaceKind::Wall
                } else {
                    FaceKind::Interior
                }
            }
        }
    }

    /// The edge of face (axis `a`, `ijk`) on its `side` (−1 or +1) along direction `b ≠ a`.
    pub fn edge(&self, a: usize, ijk: [usize; 3], b: usize, side: i32) -> EdgeKind {
        let idx = ijk[b];
        let at_boundary = if side < 0 {
            idx == 0
        } else {
            idx + 1 == self.n[b]
        };
        if at_boundary {
            return match (b, side) {
                (2, -1) if self.bottom == FaceKind::Wall => EdgeKind::Wall,
                (2, _) => EdgeKind::Free, // outflow or top
                _ => EdgeKind::Wall,
            };
        }
        // the edge at z = plate between layers p−1 and p
        if b == 2
            && a != 2
            && let Some(p) = self.plate
            && ((side < 0 && idx == p) || (side > 0 && idx + 1 == p))
        {
            let mut lo = ijk;
            lo[a] -= 1;
            if self.plate_closed(lo[0], lo[1]) && self.plate_closed(ijk[0], ijk[1]) {
                return EdgeKind::Wall;
            }
        }
        let mut g = ijk;
        if side < 0 {
            g[b] -= 1;
        } else {
            g[b] += 1;
        }
        EdgeKind::Interior(self.face(a, g))
    }
}

/// The paper's silo: `width` × `width` × `height` above the plate, a centred square orifice
/// of side `orifice`, `below` of free-fall region under the plate, `headspace` of empty
/// cells above the fill. Cells `dx` across, `dz_silo` high above the plate, `dz_below`
/// below it. Every length must be a whole number of cells (checked by the case loader).
pub struct SiloGeometry {
    pub width: [f64; 2],
    pub height: f64,
    pub headspace: f64,
    pub orifice: f64,
    pub below: f64,
    pub dx: f64,
    pub dz_silo: f64,
    pub dz_below: f64,
}

impl SiloGeometry {
    pub fn grid(&self) -> Grid {
        let nx = (self.width[0] / self.dx).round() as usize;
        let ny = (self.width[1] / self.dx).round() as usize;
        let nb = (self.below / self.dz_below).round() as usize;
        let ns = ((self.height + self.headspace) / self.dz_silo).round() as usize;
        let mut dz = vec![self.dz_below; nb];
        dz.extend(std::iter::repeat_n(self.dz_silo, ns));
        let mut zf = vec![-(nb as f64) * self.dz_below];
        for h in &dz {
            zf.push(zf.last().unwrap() + h);
        }
        zf[nb] = 0.0;
        let mut orifice = vec![false; nx * ny];
        let (x0, x1) = (
            (0.5 * (self.width[0] - self.orifice)),
            0.5 * (self.width[0] + self.orifice),
        );
        let (y0, y1) = (
            (0.5 * (self.width[1] - self.orifice)),
            0.5 * (self.width[1] + self.orifice),
        );
        for j in 0..ny {
            for i in 0..nx {
                let (x, y) = ((i as f64 + 0.5) * self.dx, (j as f64 + 0.5) * self.dx);
                orifice[i + nx * j] = x > x0 && x < x1 && y > y0 && y < y1;
            }
        }
        Grid {
            n: [nx, ny, nb + ns],
            dx: self.dx,
            dy: self.dx,
            dz,
            zf,
            plate: if nb > 0 { Some(nb) } else { None },
            orifice,
            bottom: FaceKind::Outflow,
        }
    }
}

/// A closed box (the ladder's rungs): `width` × `width` × `height`, cells `dx` across and
/// `dz` high, walls on the sides and the bottom, the free-slip no-flow top; no plate.
pub struct BoxGeometry {
    pub width: [f64; 2],
    pub height: f64,
    pub dx: f64,
    pub dz: f64,
}

impl BoxGeometry {
    pub fn grid(&self) -> Grid {
        let n = [
            (self.width[0] / self.dx).round() as usize,
            (self.width[1] / self.dx).round() as usize,
            (self.height / self.dz).round() as usize,
        ];
        let dz = vec![self.dz; n[2]];
        let zf = (0..=n[2]).map(|k| k as f64 * self.dz).collect();
        Grid {
            n,
            dx: self.dx,
            dy: self.dx,
            dz,
            zf,
            plate: None,
            orifice: vec![false; n[0] * n[1]],
            bottom: FaceKind::Wall,
        }
    }
}
