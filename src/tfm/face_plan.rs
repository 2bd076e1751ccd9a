//! The fixed geometry of the momentum systems, listed once per run.
//!
//! Assembling a velocity component's system each step needs, for every face, its cells,
//! lengths and areas, which of its edges are walls, the faces its upwind convection and
//! its viscous couplings reach, and for every cell the two faces its normal viscous
//! coupling joins. All of it follows from the grid alone, which does not change during a
//! run, yet the index arithmetic behind it (divisions for a face's (i, j, k), the
//! boundary and plate tests of every edge) cost more than the physics it served: a quarter
//! of the paper Schaeffer silo's time went to assembling the momentum systems (2026-12-24,
//! `reference/speed-history/continuum.md`, seventh pass). [`MomentumPlan`] lists it once; the solver's
//! assembly then reads it in the order it used to compute it, so every sum keeps its
//! operands and order (the same results to the last bit).

use super::grid::{EdgeKind, FaceKind, Grid};

/// A face's upwind neighbour along one direction for one sign of the transporting
/// velocity: the neighbouring face of the same component and the distance to it, m.
#[derive(Clone, Copy, Debug)]
pub struct Upwind {
    pub face: usize,
    pub dist: f64,
}

/// One face of a velocity component whose value can be solved for (an interior face with
/// a cell on both sides).
#[derive(Clone, Copy, Debug)]
pub struct InteriorFace {
    /// Cells on the low and high side along the component's axis.
    pub l: usize,
    pub r: usize,
    /// The momentum cell's length along the axis, m (centre distance for z faces).
    pub ha: f64,
    /// The face's extent along the two other axes (`others(a)` order), m.
    pub ext: [f64; 2],
    /// Walls on the face's edges that take wall friction, in the order (b1, −), (b1, +),
    /// (b2, −), (b2, +): a wall edge, less the plate's where the plate is frictionless.
    pub friction_wall: [bool; 4],
    /// For each axis b ≠ a: the four faces of component b averaged to this face (low
    /// cell's low and high face, high cell's low and high face); unused for b = a.
    pub average: [[usize; 4]; 3],
    /// For each axis b: the upwind face for a positive and for a negative u_b.
    pub upwind: [[Option<Upwind>; 2]; 3],
}

/// A tangential viscous coupling of face `f` to face `gf` through their shared interior
/// edge along axis `b`, with what its coefficient and cross term need.
#[derive(Clone, Copy, Debug)]
pub struct EdgeCoupling {
    pub f: usize,
    pub gf: usize,
    pub b: usize,
    /// Edge area (ha × the third axis's extent), m², the distance between the two faces,
    /// m, and ha, m.
    pub edge_area: f64,
    pub dist: f64,
    pub ha: f64,
    /// The four cells around the edge: low, high, and each one across the edge.
    pub cells: [usize; 4],
    /// The faces of component b whose difference is ∂u_b/∂x_a at the edge (high cell's,
    /// low cell's high face along b).
    pub cross_r: usize,
    pub cross_l: usize,
}

/// A normal viscous coupling between the two faces of one cell along the axis.
#[derive(Clone, Copy, Debug)]
pub struct NormalCoupling {
    pub cell: usize,
    pub f0: usize,
    pub f1: usize,
    /// Face area, m², and the cell's length along the axis, m.
    pub area: f64,
    pub size: f64,
}

/// Everything the momentum assembly of one component reads from the grid.
#[derive(Clone, Debug)]
pub struct MomentumPlan {
    /// Each face's kind and (i, j, k).
    pub kind: Vec<FaceKind>,
    pub ijk: Vec<[usize; 3]>,
    /// Each face's geometry if it is interior with a cell on both sides, or an outflow face
    /// solved as MFIX's pressure outflow (its ghost cell below a copy of the cell above:
    /// `l == r`); else None: the face's value is always set, never solved.
    pub interior: Vec<Option<InteriorFace>>,
    /// In the order the assembly adds them: by cell, and by face then b1, b2.
    pub normal: Vec<NormalCoupling>,
    pub edges: Vec<EdgeCoupling>,
}

/// The two axes other than `a`, in increasing order.
pub fn others(a: usize) -> [usize; 2] {
    match a {
        0 => [1, 2],
        1 => [0, 2],
        _ => [0, 1],
    }
}

impl MomentumPlan {
    /// The plan of component `a` on grid `g`; `frictionless_plate`: the plate's edges take
    /// no wall friction (`walls.plate = "frictionless"`); `solved_outflow`: the bottom
    /// outflow faces of w are unknowns whose ghost cell copies the cell above
    /// (`model.outflow = "mfix-pressure"`, `tfm::solver::Outflow`).
    pub fn new(g: &Grid, a: usize, frictionless_plate: bool, solved_outflow: bool) -> Self {
        let nf = g.faces(a);
        let ijk: Vec<[usize; 3]> = (0..nf).map(|f| g.face_ijk(a, f)).collect();
        let kind = ijk.iter().map(|&q| g.face_kind(a, q)).collect();
        let interior = ijk
            .iter()
            .map(|&q| interior_face(g, a, q, frictionless_plate, solved_outflow))
            .collect();
        let normal = (0..g.cells())
            .map(|c| {
                let q = g.cell_ijk(c);
                NormalCoupling {
                    cell: c,
                    f0: g.face(a, q),
                    f1: g.face(a, g.cell_hi_face(a, q)),
                    area: g.face_area(a, q[2]),
                    size: g.size(a, q[a]),
                }
            })
            .collect();
        let edges = ijk
            .iter()
            .enumerate()
            .flat_map(|(f, &q)| edge_couplings(g, a, f, q, solved_outflow))
            .collect();
        MomentumPlan {
            kind,
            ijk,
            interior,
            normal,
            edges,
        }
    }
}

/// The extent of the face of component a at (i, j, k) along axis b ≠ a, m.
fn extent(g: &Grid, ijk: [usize; 3], b: usize) -> f64 {
    if b == 2 {
        g.dz[ijk[2].min(g.n[2] - 1)]
    } else {
        g.size(b, 0)
    }
}

/// The momentum cell's length along its own axis a, m (at the bottom outflow face: the
/// bottom cell's height, the ghost cell below it being as high, as in MFIX).
fn momentum_length(g: &Grid, a: usize, ijk: [usize; 3]) -> f64 {
    if a == 2 && ijk[2] == 0 {
        g.dz[0]
    } else if a == 2 {
        g.centre_distance(2, ijk[2])
    } else {
        g.size(a, 0)
    }
}

/// Whether face (a, `ijk`) is a bottom outflow face solved with a ghost cell below it.
fn is_solved_outflow(g: &Grid, a: usize, ijk: [usize; 3], solved_outflow: bool) -> bool {
    solved_outflow && a == 2 && ijk[2] == 0 && g.face_kind(a, ijk) == FaceKind::Outflow
}

fn interior_face(
    g: &Grid,
    a: usize,
    ijk: [usize; 3],
    frictionless_plate: bool,
    solved_outflow: bool,
) -> Option<InteriorFace> {
    let ghost = is_solved_outflow(g, a, ijk, solved_outflow);
    if g.face_kind(a, ijk) != FaceKind::Interior && !ghost {
        return None;
    }
    // below a solved outflow face: the ghost cell, a copy of the cell above it
    let lo = if ghost { ijk } else { g.face_lo_cell(a, ijk)? };
    let [b1, b2] = others(a);
    let mut friction_wall = [false; 4];
    for (k, (b, side)) in [(b1, -1), (b1, 1), (b2, -1), (b2, 1)]
        .into_iter()
        .enumerate()
    {
        friction_wall[k] = g.edge(a, ijk, b, side) == EdgeKind::Wall
            && !(frictionless_plate && g.plate_edge(a, ijk, b, side));
    }
    let mut average = [[0; 4]; 3];
    let mut upwind = [[None; 2]; 3];
    for b in 0..3 {
        if b != a {
            average[b] = [
                g.face(b, lo),
                g.face(b, g.cell_hi_face(b, lo)),
                g.face(b, ijk),
                g.face(b, g.cell_hi_face(b, ijk)),
            ];
        }
        for (s, side) in [-1, 1].into_iter().enumerate() {
            // the upwind face lies against the flow: below it for u_b > 0
            upwind[b][s] = g.face_neighbour(a, ijk, b, side).map(|q| {
                let dist = if b == 2 {
                    let (k0, k1) = (ijk[2].min(q[2]), ijk[2].max(q[2]));
                    if a == 2 {
                        g.dz[k0.min(g.n[2] - 1)]
                    } else {
                        g.centre_distance(2, k1)
                    }
                } else {
                    g.size(b, 0)
                };
                Upwind {
                    face: g.face(a, q),
                    dist,
                }
            });
        }
    }
    Some(InteriorFace {
        l: g.cell(lo),
        r: g.cell(ijk),
        ha: momentum_length(g, a, ijk),
        ext: [extent(g, ijk, b1), extent(g, ijk, b2)],
        friction_wall,
        average,
        upwind,
    })
}

/// The tangential couplings of face (a, `ijk`) through its interior edges on the high side
/// of b1 and b2 (boundary faces of a non-periodic axis have none, but for solved outflow
/// faces: their ghost cells copy the cells above, so the low cells are the face's own).
fn edge_couplings(
    g: &Grid,
    a: usize,
    f: usize,
    ijk: [usize; 3],
    solved_outflow: bool,
) -> Vec<EdgeCoupling> {
    let mut out = Vec::new();
    let ghost = is_solved_outflow(g, a, ijk, solved_outflow);
    if !g.is_periodic(a) && (ijk[a] == 0 || ijk[a] == g.n[a]) && !ghost {
        return out;
    }
    let [b1, b2] = others(a);
    for b in [b1, b2] {
        let EdgeKind::Interior(gf) = g.edge(a, ijk, b, 1) else {
            continue;
        };
        let c3 = if b == b1 { b2 } else { b1 };
        let ha = momentum_length(g, a, ijk);
        let dist = if b == 2 {
            g.centre_distance(2, ijk[2] + 1)
        } else {
            g.size(b, 0)
        };
        let l = if ghost {
            ijk
        } else {
            g.face_lo_cell(a, ijk).expect("not a boundary face")
        };
        let r = ijk;
        let across = |q: [usize; 3]| {
            g.cell_neighbour(q, b, 1)
                .expect("an interior edge has cells beyond it")
        };
        out.push(EdgeCoupling {
            f,
            gf,
            b,
            edge_area: ha * extent(g, ijk, c3),
            dist,
            ha,
            cells: [l, r, across(l), across(r)].map(|q| g.cell(q)),
            cross_r: g.face(b, g.cell_hi_face(b, r)),
            cross_l: g.face(b, g.cell_hi_face(b, l)),
        });
    }
    out
}

/// A centred (or, at a wall, one-sided) difference of a cell-centred quantity along one
/// axis: (φ[hi] − φ[lo]) / span, with `lo` or `hi` the cell itself at a wall.
#[derive(Clone, Copy, Debug)]
pub struct CellDifference {
    pub lo: usize,
    pub hi: usize,
    /// Distance between the two centres, m.
    pub span: f64,
}

/// What the strain rate of one cell reads from the grid: its low and high face along each
/// axis, its size along each, and for each pair of axes a ≠ b the difference of the
/// cell-centred u_a along b (None where the cell has no neighbour either side).
#[derive(Clone, Copy, Debug)]
pub struct CellPlan {
    pub lo_face: [usize; 3],
    pub hi_face: [usize; 3],
    pub size: [f64; 3],
    /// By b (the direction of the difference); None also for b = a's own slot.
    pub difference: [Option<CellDifference>; 3],
}

impl CellPlan {
    /// Every cell's plan on grid `g`.
    pub fn all(g: &Grid) -> Vec<CellPlan> {
        (0..g.cells())
            .map(|c| {
                let ijk = g.cell_ijk(c);
                let face = |a: usize| g.face(a, ijk);
                let hi_face = |a: usize| g.face(a, g.cell_hi_face(a, ijk));
                let difference = |b: usize| {
                    // central inside, one-sided at a wall, wrapped across a periodic axis
                    let (lo, hi) = (g.cell_neighbour(ijk, b, -1), g.cell_neighbour(ijk, b, 1));
                    let (lo, hi) = match (lo, hi) {
                        (None, None) => return None,
                        (lo, hi) => (lo.unwrap_or(ijk), hi.unwrap_or(ijk)),
                    };
                    Some(CellDifference {
                        lo: g.cell(lo),
                        hi: g.cell(hi),
                        span: g.centre_span(b, lo[b], hi[b]),
                    })
                };
                CellPlan {
                    lo_face: [0, 1, 2].map(face),
                    hi_face: [0, 1, 2].map(hi_face),
                    size: [0, 1, 2].map(|a| g.size(a, ijk[a])),
                    difference: [0, 1, 2].map(difference),
                }
            })
            .collect()
    }
}
