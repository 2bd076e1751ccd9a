//! Walls: one-sided planes and the silo's flat bottom plate with an orifice.
//!
//! A wall reports, for a sphere of radius `a` at `p`, the overlap and the contact normal
//! (unit vector from the wall into the particle), or nothing when they do not touch.

use super::V3;

/// Shape of the orifice cut into a horizontal plate.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum OrificeShape {
    /// Circular hole; `size` is its diameter.
    Circle,
    /// Square hole; `size` is its side (= its hydraulic diameter).
    Square,
}

/// An orifice centred at (`cx`, `cy`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Orifice {
    pub shape: OrificeShape,
    /// Diameter (circle) or side (square), d.
    pub size: f64,
    pub cx: f64,
    pub cy: f64,
}

impl Orifice {
    /// Open area, d².
    pub fn area(&self) -> f64 {
        match self.shape {
            OrificeShape::Circle => std::f64::consts::PI * 0.25 * self.size * self.size,
            OrificeShape::Square => self.size * self.size,
        }
    }

    fn contains(&self, x: f64, y: f64) -> bool {
        let (dx, dy) = (x - self.cx, y - self.cy);
        let h = 0.5 * self.size;
        match self.shape {
            OrificeShape::Circle => dx * dx + dy * dy < h * h,
            OrificeShape::Square => dx.abs() < h && dy.abs() < h,
        }
    }

    /// Nearest point of the hole's rim to (x, y), for a point inside the hole.
    fn nearest_rim_point(&self, x: f64, y: f64) -> (f64, f64) {
        let (dx, dy) = (x - self.cx, y - self.cy);
        let h = 0.5 * self.size;
        match self.shape {
            OrificeShape::Circle => {
                let r = (dx * dx + dy * dy).sqrt();
                if r == 0.0 {
                    (self.cx + h, self.cy)
                } else {
                    (self.cx + dx * h / r, self.cy + dy * h / r)
                }
            }
            OrificeShape::Square => {
                if h - dx.abs() < h - dy.abs() {
                    (self.cx + h.copysign(dx), y)
                } else {
                    (x, self.cy + h.copysign(dy))
                }
            }
        }
    }
}

/// Geometry of a wall.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum WallShape {
    /// Infinite one-sided plane through `point` with unit `normal` pointing into the domain.
    Plane { point: V3, normal: V3 },
    /// Horizontal plate of zero thickness at height `z`, both sides solid, with an optional
    /// orifice (closed when `None`). Contacts with the rim of the hole are edge contacts.
    Plate { z: f64, orifice: Option<Orifice> },
}

/// A wall with its own friction; its restitution enters through the contact model it is
/// given (`System::wall_models`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Wall {
    pub shape: WallShape,
    /// Particle-wall friction coefficient μ_w.
    pub friction: f64,
    /// Index into the system's wall contact models.
    pub model: usize,
}

/// A particle-wall contact: overlap (d), unit normal into the particle, and the vector
/// from the contact point on the wall to the particle centre (d).
#[derive(Clone, Copy, Debug)]
pub struct WallContact {
    pub delta: f64,
    pub n: V3,
    pub r: V3,
}

impl WallShape {
    /// Contact of a sphere of radius `a` at `p` with this wall, if any.
    #[inline(always)]
    pub fn contact(&self, p: &V3, a: f64) -> Option<WallContact> {
        match *self {
            WallShape::Plane { point, normal } => {
                let s = (p - point).dot(&normal);
                (s < a).then(|| WallContact {
                    delta: a - s,
                    n: normal,
                    r: normal * s,
                })
            }
            WallShape::Plate { z, orifice } => {
                let dz = p.z - z;
                if dz.abs() >= a {
                    return None;
                }
                let q = match orifice {
                    Some(o) if o.contains(p.x, p.y) => {
                        let (qx, qy) = o.nearest_rim_point(p.x, p.y);
                        V3::new(qx, qy, z)
                    }
                    _ => V3::new(p.x, p.y, z),
                };
                let r = p - q;
                let dist = r.norm();
                (dist < a && dist > 0.0).then(|| WallContact {
                    delta: a - dist,
                    n: r / dist,
                    r,
                })
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plate_contact_outside_and_at_rim() {
        let o = Orifice {
            shape: OrificeShape::Circle,
            size: 6.0,
            cx: 9.0,
            cy: 9.0,
        };
        let plate = WallShape::Plate {
            z: 0.0,
            orifice: Some(o),
        };
        // Resting on the solid part of the plate.
        let c = plate.contact(&V3::new(1.0, 1.0, 0.4), 0.5).unwrap();
        assert!((c.delta - 0.1).abs() < 1e-12 && (c.n.z - 1.0).abs() < 1e-12);
        // Above the hole's centre: no contact.
        assert!(plate.contact(&V3::new(9.0, 9.0, 0.0), 0.5).is_none());
        // Straddling the rim: edge contact with a tilted normal.
        let c = plate.contact(&V3::new(9.0 + 2.8, 9.0, 0.3), 0.5).unwrap();
        let expect = (0.2f64 * 0.2 + 0.3 * 0.3).sqrt();
        assert!((c.delta - (0.5 - expect)).abs() < 1e-12);
        assert!(c.n.x < 0.0 && c.n.z > 0.0);
    }

    #[test]
    fn square_orifice_rim() {
        let o = Orifice {
            shape: OrificeShape::Square,
            size: 6.0,
            cx: 0.0,
            cy: 0.0,
        };
        assert_eq!(o.nearest_rim_point(2.5, 0.5), (3.0, 0.5));
        assert_eq!(o.nearest_rim_point(0.5, -2.9), (0.5, -3.0));
        assert!((o.area() - 36.0).abs() < 1e-12);
    }
}
