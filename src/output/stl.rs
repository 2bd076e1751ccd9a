//! ASCII STL meshes for the reference codes: the silo's bottom plate with its orifice.
//!
//! A circular orifice becomes a regular polygon with the circle's area (circumradius
//! `r sqrt(2π / (N sin(2π/N)))`), so the open area, which sets the discharge rate, is
//! exact; a square orifice is exact.

use crate::dem::walls::{Orifice, OrificeShape};
use std::fmt::Write;

/// Vertices of the hole's boundary, counter-clockwise, as (x, y).
pub fn orifice_polygon(o: &Orifice, segments: usize) -> Vec<(f64, f64)> {
    match o.shape {
        OrificeShape::Circle => {
            let n = segments.max(8);
            let r = 0.5 * o.size;
            let phi = 2.0 * std::f64::consts::PI / n as f64;
            let rc = r * (2.0 * std::f64::consts::PI / (n as f64 * phi.sin())).sqrt();
            (0..n)
                .map(|k| {
                    (
                        o.cx + rc * (k as f64 * phi).cos(),
                        o.cy + rc * (k as f64 * phi).sin(),
                    )
                })
                .collect()
        }
        OrificeShape::Square => {
            let h = 0.5 * o.size;
            vec![
                (o.cx + h, o.cy + h),
                (o.cx - h, o.cy + h),
                (o.cx - h, o.cy - h),
                (o.cx + h, o.cy - h),
            ]
        }
    }
}

fn angle(cx: f64, cy: f64, p: (f64, f64)) -> f64 {
    (p.1 - cy)
        .atan2(p.0 - cx)
        .rem_euclid(2.0 * std::f64::consts::PI)
}

/// Where the ray from (cx, cy) at angle `a` leaves the rectangle [0, wx] × [0, wy].
fn ray_to_box(cx: f64, cy: f64, a: f64, wx: f64, wy: f64) -> (f64, f64) {
    let (dx, dy) = (a.cos(), a.sin());
    let mut t = f64::INFINITY;
    if dx > 1e-15 {
        t = t.min((wx - cx) / dx);
    }
    if dx < -1e-15 {
        t = t.min(-cx / dx);
    }
    if dy > 1e-15 {
        t = t.min((wy - cy) / dy);
    }
    if dy < -1e-15 {
        t = t.min(-cy / dy);
    }
    (cx + t * dx, cy + t * dy)
}

/// Triangles of the plate [0, wx] × [0, wy] at height z minus the orifice (or the whole
/// plate when `orifice` is None), each counter-clockwise seen from above.
pub fn plate_triangles(
    wx: f64,
    wy: f64,
    orifice: Option<&Orifice>,
    segments: usize,
) -> Vec<[(f64, f64); 3]> {
    let Some(o) = orifice else {
        return vec![
            [(0.0, 0.0), (wx, 0.0), (wx, wy)],
            [(0.0, 0.0), (wx, wy), (0.0, wy)],
        ];
    };
    let inner = orifice_polygon(o, segments);
    let corners = [(wx, wy), (0.0, wy), (0.0, 0.0), (wx, 0.0)];
    let n = inner.len();
    let mut tris = Vec::new();
    for k in 0..n {
        let (p0, p1) = (inner[k], inner[(k + 1) % n]);
        let (a0, mut a1) = (angle(o.cx, o.cy, p0), angle(o.cx, o.cy, p1));
        if a1 <= a0 {
            a1 += 2.0 * std::f64::consts::PI;
        }
        // outer polyline of this sector: ray point, corners strictly inside, ray point
        let mut outer = vec![ray_to_box(o.cx, o.cy, a0, wx, wy)];
        let mut inside: Vec<(f64, (f64, f64))> = corners
            .iter()
            .map(|&c| {
                let mut a = angle(o.cx, o.cy, c);
                if a < a0 {
                    a += 2.0 * std::f64::consts::PI;
                }
                (a, c)
            })
            .filter(|(a, _)| *a > a0 + 1e-12 && *a < a1 - 1e-12)
            .collect();
        inside.sort_by(|x, y| x.0.total_cmp(&y.0));
        outer.extend(inside.into_iter().map(|(_, c)| c));
        outer.push(ray_to_box(o.cx, o.cy, a1, wx, wy));
        for w in outer.windows(2) {
            tris.push([p0, w[0], w[1]]);
        }
        tris.push([p0, *outer.last().unwrap(), p1]);
    }
    // orient every triangle counter-clockwise (normal +z) and drop degenerate ones
    tris.into_iter()
        .filter_map(|[a, b, c]| {
            let cross = (b.0 - a.0) * (c.1 - a.1) - (b.1 - a.1) * (c.0 - a.0);
            if cross.abs() < 1e-14 {
                None
            } else if cross > 0.0 {
                Some([a, b, c])
            } else {
                Some([a, c, b])
            }
        })
        .collect()
}

/// ASCII STL of the plate at height `z`.
pub fn plate_stl(
    name: &str,
    wx: f64,
    wy: f64,
    z: f64,
    orifice: Option<&Orifice>,
    segments: usize,
) -> String {
    let mut s = format!("solid {name}\n");
    for t in plate_triangles(wx, wy, orifice, segments) {
        s.push_str("  facet normal 0 0 1\n    outer loop\n");
        for (x, y) in t {
            let _ = writeln!(s, "      vertex {x:.10e} {y:.10e} {z:.10e}");
        }
        s.push_str("    endloop\n  endfacet\n");
    }
    let _ = writeln!(s, "endsolid {name}");
    s
}

/// ASCII STL of the planar quadrilateral `corners` (in order around it) as two triangles.
pub fn quad_stl(name: &str, corners: [[f64; 3]; 4]) -> String {
    let mut s = format!("solid {name}\n");
    let [a, b, c, d] = corners;
    for t in [[a, b, c], [a, c, d]] {
        s.push_str("  facet normal 0 0 0\n    outer loop\n");
        for [x, y, z] in t {
            let _ = writeln!(s, "      vertex {x:.10e} {y:.10e} {z:.10e}");
        }
        s.push_str("    endloop\n  endfacet\n");
    }
    let _ = writeln!(s, "endsolid {name}");
    s
}

/// The silo's walls as polygons for `walls.vtp`, lengths in d: the four side walls
/// (0 to 3: x = 0, x = W_x, y = 0, y = W_y, up to `height`) and the plate (4) as the
/// triangles of [`plate_triangles`] around the orifice.
pub fn silo_wall_polygons(
    width: [f64; 2],
    height: f64,
    orifice: Option<&Orifice>,
) -> Vec<(usize, Vec<[f64; 3]>)> {
    let [wx, wy] = width;
    let h = height;
    let mut out = vec![
        (
            0,
            vec![[0.0, 0.0, 0.0], [0.0, wy, 0.0], [0.0, wy, h], [0.0, 0.0, h]],
        ),
        (
            1,
            vec![[wx, 0.0, 0.0], [wx, wy, 0.0], [wx, wy, h], [wx, 0.0, h]],
        ),
        (
            2,
            vec![[0.0, 0.0, 0.0], [wx, 0.0, 0.0], [wx, 0.0, h], [0.0, 0.0, h]],
        ),
        (
            3,
            vec![[0.0, wy, 0.0], [wx, wy, 0.0], [wx, wy, h], [0.0, wy, h]],
        ),
    ];
    for t in plate_triangles(wx, wy, orifice, 96) {
        out.push((4, t.iter().map(|&(x, y)| [x, y, 0.0]).collect()));
    }
    out
}

/// Names of the walls of [`silo_wall_polygons`], by index.
pub const SILO_WALL_NAMES: [&str; 5] = ["x_lo", "x_hi", "y_lo", "y_hi", "plate"];

#[cfg(test)]
mod tests {
    use super::*;

    fn area(tris: &[[(f64, f64); 3]]) -> f64 {
        tris.iter()
            .map(|[a, b, c]| 0.5 * ((b.0 - a.0) * (c.1 - a.1) - (b.1 - a.1) * (c.0 - a.0)))
            .sum()
    }

    #[test]
    fn plate_area_is_box_minus_orifice_area() {
        for shape in [OrificeShape::Circle, OrificeShape::Square] {
            let o = Orifice {
                shape,
                size: 6.0,
                cx: 9.0,
                cy: 9.0,
            };
            let t = plate_triangles(18.0, 18.0, Some(&o), 64);
            let expect = 18.0 * 18.0 - o.area();
            assert!(
                (area(&t) - expect).abs() < 1e-9,
                "{shape:?}: {} vs {expect}",
                area(&t)
            );
            assert!(
                t.iter()
                    .all(|[a, b, c]| (b.0 - a.0) * (c.1 - a.1) - (b.1 - a.1) * (c.0 - a.0) > 0.0)
            );
        }
    }

    #[test]
    fn off_centre_orifice_in_a_rectangle() {
        let o = Orifice {
            shape: OrificeShape::Circle,
            size: 4.0,
            cx: 7.0,
            cy: 5.0,
        };
        let t = plate_triangles(20.0, 10.0, Some(&o), 48);
        assert!((area(&t) - (200.0 - o.area())).abs() < 1e-9);
    }
}
