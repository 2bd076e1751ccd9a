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
    /// The bottom face of the domain: `Outflow` (silo), `Wall` (closed column) or `Top`
    /// (free slip, no flow: the plane Couette rung's floor).
    pub bottom: FaceKind,
    /// Periodic axes among x and y (z never is): the faces at index 0 and n of such an
    /// axis are one face, stored at index 0, so its face arrays hold n faces, not n + 1.
    pub periodic: [bool; 2],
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
    /// Whether `axis` is periodic.
    pub fn is_periodic(&self, axis: usize) -> bool {
        axis < 2 && self.periodic[axis]
    }
    /// Dimensions of the face array of `axis` (n + 1 along it; n if it is periodic).
    pub fn face_dims(&self, axis: usize) -> [usize; 3] {
        let mut d = self.n;
        if !self.is_periodic(axis) {
            d[axis] += 1;
        }
        d
    }
    /// Index `idx ± 1` along `axis` in an array `len` long (cells: n; faces: `face_dims`),
    /// wrapped on a periodic axis; None past a non-periodic end.
    fn step_index(&self, axis: usize, idx: usize, len: usize, side: i32) -> Option<usize> {
        if side < 0 {
            if idx > 0 {
                Some(idx - 1)
            } else {
                self.is_periodic(axis).then(|| len - 1)
            }
        } else if idx + 1 < len {
            Some(idx + 1)
        } else {
            self.is_periodic(axis).then_some(0)
        }
    }
    /// The cell next to cell `ijk` along `axis` on `side` (−1 or +1), wrapped on a
    /// periodic axis; None outside the domain.
    pub fn cell_neighbour(&self, ijk: [usize; 3], axis: usize, side: i32) -> Option<[usize; 3]> {
        let mut q = ijk;
        q[axis] = self.step_index(axis, ijk[axis], self.n[axis], side)?;
        Some(q)
    }
    /// The face of component `a` next to face `ijk` along `b` on `side`, wrapped on a
    /// periodic axis; None outside the face array.
    pub fn face_neighbour(
        &self,
        a: usize,
        ijk: [usize; 3],
        b: usize,
        side: i32,
    ) -> Option<[usize; 3]> {
        let mut q = ijk;
        q[b] = self.step_index(b, ijk[b], self.face_dims(a)[b], side)?;
        Some(q)
    }
    /// The cell on the low side of face `ijk` normal to `axis` (the cell behind face 0 of a
    /// periodic axis is the last one); None outside the domain.
    pub fn face_lo_cell(&self, axis: usize, ijk: [usize; 3]) -> Option<[usize; 3]> {
        self.cell_neighbour(ijk, axis, -1)
    }
    /// The cell on the high side of face `ijk` normal to `axis`; None outside the domain.
    pub fn face_hi_cell(&self, axis: usize, ijk: [usize; 3]) -> Option<[usize; 3]> {
        (ijk[axis] < self.n[axis]).then_some(ijk)
    }
    /// The face normal to `axis` on the high side of cell `ijk` (wrapped on a periodic
    /// axis); the low face has the cell's own index.
    pub fn cell_hi_face(&self, axis: usize, ijk: [usize; 3]) -> [usize; 3] {
        let mut q = ijk;
        q[axis] += 1;
        if self.is_periodic(axis) && q[axis] == self.n[axis] {
            q[axis] = 0;
        }
        q
    }
    /// Distance from the centre of cell `lo` to that of cell `hi` along `axis` going up
    /// (across the periodic boundary where `hi` < `lo`), m.
    pub fn centre_span(&self, axis: usize, lo: usize, hi: usize) -> f64 {
        let d = self.centre(axis, hi) - self.centre(axis, lo);
        if hi < lo {
            d + self.n[axis] as f64 * self.size(axis, 0)
        } else {
            d
        }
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
            0 | 1 if self.is_periodic(axis) => FaceKind::Interior,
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

    /// Whether the edge that [`Grid::edge`] gives for these arguments is the plate's (the
    /// plate closed in the columns on both sides of the face).
    pub fn plate_edge(&self, a: usize, ijk: [usize; 3], b: usize, side: i32) -> bool {
        let idx = ijk[b];
        if b != 2 || a == 2 {
            return false;
        }
        let Some(p) = self.plate else {
            return false;
        };
        if !((side < 0 && idx == p) || (side > 0 && idx + 1 == p)) || ijk[a] == 0 {
            return false;
        }
        let mut lo = ijk;
        lo[a] -= 1;
        self.plate_closed(lo[0], lo[1]) && self.plate_closed(ijk[0], ijk[1])
    }

    /// The edge of face (axis `a`, `ijk`) on its `side` (−1 or +1) along direction `b ≠ a`.
    pub fn edge(&self, a: usize, ijk: [usize; 3], b: usize, side: i32) -> EdgeKind {
        let idx = ijk[b];
        let at_boundary = if side < 0 {
            idx == 0
        } else {
            idx + 1 == self.n[b]
        };
        if at_boundary && self.is_periodic(b) {
            let q = self
                .face_neighbour(a, ijk, b, side)
                .expect("a periodic axis has a neighbour");
            return EdgeKind::Interior(self.face(a, q));
        }
        if at_boundary {
            return match (b, side) {
                (2, -1) if self.bottom == FaceKind::Wall => EdgeKind::Wall,
                (2, _) => EdgeKind::Free, // outflow or top
                _ => EdgeKind::Wall,
            };
        }
        // the edge at z = plate between layers p−1 and p
        if self.plate_edge(a, ijk, b, side) {
            return EdgeKind::Wall;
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
            periodic: [false; 2],
        }
    }
}

/// A closed box (the ladder's rungs): `width` × `width` × `height`, cells `dx` across and
/// `dz` high, walls on the sides and the bottom, the free-slip no-flow top; no plate.
/// `couette`: plane Couette instead: x periodic, walls only at y = 0 and y = W (they move,
/// `solver::MovingWalls`), the bottom free slip and no flow like the top.
pub struct BoxGeometry {
    pub width: [f64; 2],
    pub height: f64,
    pub dx: f64,
    pub dz: f64,
    pub couette: bool,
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
            bottom: if self.couette {
                FaceKind::Top
            } else {
                FaceKind::Wall
            },
            periodic: [self.couette, false],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn couette_grid() -> Grid {
        BoxGeometry {
            width: [4.0, 3.0],
            height: 1.0,
            dx: 1.0,
            dz: 1.0,
            couette: true,
        }
        .grid()
    }

    /// x wraps (one face array entry per cell, face 0 between the last and the first cell,
    /// the centre distance across the boundary one cell); y keeps its walls.
    #[test]
    fn a_periodic_axis_wraps_cells_faces_and_distances() {
        let g = couette_grid();
        assert_eq!(g.face_dims(0), [4, 3, 1]);
        assert_eq!(g.face_dims(1), [4, 4, 1]);
        assert_eq!(g.face_lo_cell(0, [0, 1, 0]), Some([3, 1, 0]));
        assert_eq!(g.face_hi_cell(0, [0, 1, 0]), Some([0, 1, 0]));
        assert_eq!(g.cell_hi_face(0, [3, 1, 0]), [0, 1, 0]);
        assert_eq!(g.cell_neighbour([3, 1, 0], 0, 1), Some([0, 1, 0]));
        assert_eq!(g.cell_neighbour([0, 1, 0], 0, -1), Some([3, 1, 0]));
        assert_eq!(g.cell_neighbour([0, 0, 0], 1, -1), None);
        assert_eq!(g.face_lo_cell(1, [0, 0, 0]), None);
        assert_eq!(g.face_kind(0, [0, 2, 0]), FaceKind::Interior);
        assert_eq!(g.face_kind(1, [0, 0, 0]), FaceKind::Wall);
        assert_eq!(g.face_kind(1, [0, 3, 0]), FaceKind::Wall);
        // the floor is free slip like the top: neither is a wall
        assert_eq!(g.face_kind(2, [0, 0, 0]), FaceKind::Top);
        assert!((g.centre_span(0, 3, 0) - 1.0).abs() < 1e-15);
        assert!((g.centre_span(0, 3, 1) - 2.0).abs() < 1e-15);
        assert_eq!(g.centre_span(0, 1, 2), g.centre(0, 2) - g.centre(0, 1));
        // u-faces: the edge across x = 0 couples face 3 to face 0; y ends at the walls
        assert_eq!(
            g.edge(1, [3, 2, 0], 0, 1),
            EdgeKind::Interior(g.face(1, [0, 2, 0]))
        );
        assert_eq!(g.edge(0, [0, 0, 0], 1, -1), EdgeKind::Wall);
        assert_eq!(g.edge(0, [1, 0, 0], 2, -1), EdgeKind::Free);
    }

    /// The plate's edges: the tangential faces just above and just below the plate in
    /// closed columns are on it (a wall edge along z); in the orifice's columns and for
    /// the vertical faces they are not.
    #[test]
    fn plate_edges_are_the_closed_plate_under_and_over_tangential_faces() {
        let g = SiloGeometry {
            width: [6.0, 6.0],
            height: 4.0,
            headspace: 0.0,
            orifice: 2.0,
            below: 2.0,
            dx: 1.0,
            dz_silo: 1.0,
            dz_below: 1.0,
        }
        .grid();
        let p = g.plate.unwrap();
        assert_eq!(p, 2);
        // an x-face in a closed column, in the layer above the plate: its lower edge
        assert!(g.plate_edge(0, [1, 0, p], 2, -1));
        assert_eq!(g.edge(0, [1, 0, p], 2, -1), EdgeKind::Wall);
        // and in the layer below the plate: its upper edge
        assert!(g.plate_edge(0, [1, 0, p - 1], 2, 1));
        // an x-face between the orifice's two columns is not on the plate
        assert!(!g.plate_edge(0, [3, 2, p], 2, -1));
        assert!(matches!(g.edge(0, [3, 2, p], 2, -1), EdgeKind::Interior(_)));
        // a side-wall edge is a wall but not the plate; z-faces have no plate edge along z
        assert!(!g.plate_edge(0, [1, 0, p + 1], 1, -1));
        assert!(!g.plate_edge(2, [1, 1, p], 2, -1));
    }

    /// Without a periodic axis nothing wraps (the silo and the closed boxes).
    #[test]
    fn a_closed_axis_does_not_wrap() {
        let g = BoxGeometry {
            width: [4.0, 3.0],
            height: 2.0,
            dx: 1.0,
            dz: 1.0,
            couette: false,
        }
        .grid();
        assert_eq!(g.face_dims(0), [5, 3, 2]);
        assert_eq!(g.face_lo_cell(0, [0, 1, 0]), None);
        assert_eq!(g.cell_neighbour([3, 1, 0], 0, 1), None);
        assert_eq!(g.cell_hi_face(0, [3, 1, 0]), [4, 1, 0]);
        assert_eq!(g.face_kind(0, [0, 1, 0]), FaceKind::Wall);
        assert_eq!(g.edge(0, [1, 0, 0], 2, -1), EdgeKind::Wall);
    }
}
