//! `units = "si"` for explicit scenes: a case (and its particle file) given in SI units,
//! converted on load into the reduced units every solver works in: length d =
//! `particle.diameter` (m), mass m = ρ_s π d³ / 6 (kg, `particle.density` in kg/m³),
//! acceleration g = `physical.g_m_s2` (m/s², default 9.81; the gravity vector itself is
//! `particles.gravity` in m/s²). `silo-verify check` prints the converted values.

use super::{CaseError, invalid};
use serde::Serialize;

/// The SI values of the reduced units of one case.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SiScale {
    /// d, m.
    pub length_m: f64,
    /// m, kg.
    pub mass_kg: f64,
    /// g, m/s².
    pub acceleration_m_s2: f64,
}

impl SiScale {
    /// sqrt(d/g), s.
    pub fn time_s(&self) -> f64 {
        (self.length_m / self.acceleration_m_s2).sqrt()
    }
    /// sqrt(g d), m/s.
    pub fn velocity_m_s(&self) -> f64 {
        (self.length_m * self.acceleration_m_s2).sqrt()
    }
    /// m g / d, N/m (a stiffness).
    pub fn stiffness_n_m(&self) -> f64 {
        self.mass_kg * self.acceleration_m_s2 / self.length_m
    }
    /// m g / d², Pa (a modulus).
    pub fn pressure_pa(&self) -> f64 {
        self.mass_kg * self.acceleration_m_s2 / (self.length_m * self.length_m)
    }
    /// m / d³, kg/m³.
    pub fn density_kg_m3(&self) -> f64 {
        self.mass_kg / self.length_m.powi(3)
    }
}

fn number(t: &toml::Table, table: &str, key: &str) -> Option<f64> {
    let v = t.get(table)?.as_table()?.get(key)?;
    v.as_float().or_else(|| v.as_integer().map(|i| i as f64))
}

/// Divides `table.key` (a number or an array of numbers) by `unit`, when present.
fn scale(t: &mut toml::Table, table: &str, key: &str, unit: f64) {
    let Some(v) = t
        .get_mut(table)
        .and_then(|x| x.as_table_mut())
        .and_then(|x| x.get_mut(key))
    else {
        return;
    };
    scale_value(v, unit);
}

fn scale_value(v: &mut toml::Value, unit: f64) {
    match v {
        toml::Value::Float(f) => *f /= unit,
        toml::Value::Integer(i) => *v = toml::Value::Float(*i as f64 / unit),
        toml::Value::Array(a) => a.iter_mut().for_each(|x| scale_value(x, unit)),
        _ => {}
    }
}

/// Converts an SI case table into reduced units in place and returns its scale; None for
/// a reduced-units case. Only explicit scenes (`scene = "particles"`) take SI input.
pub fn convert(label: &str, t: &mut toml::Table) -> Result<Option<SiScale>, CaseError> {
    let units = match t.remove("units") {
        None => return Ok(None),
        Some(toml::Value::String(s)) => s,
        Some(_) => {
            return Err(invalid(
                label,
                "units",
                "must be a string",
                "write units = \"si\" or units = \"reduced\"",
            ));
        }
    };
    match units.as_str() {
        "reduced" => return Ok(None),
        "si" => {}
        other => {
            return Err(invalid(
                label,
                "units",
                format!("unknown units {other:?}"),
                "write units = \"si\" (explicit scenes) or units = \"reduced\"",
            ));
        }
    }
    if t.get("scene").and_then(|s| s.as_str()) != Some("particles") {
        return Err(invalid(
            label,
            "units",
            "SI input is taken by explicit scenes (scene = \"particles\") only",
            "give this case in reduced units (lengths in d, time in sqrt(d/g))",
        ));
    }
    let need = |key: &str, what: &str| {
        number(t, "particle", key)
            .filter(|v| v.is_finite() && *v > 0.0)
            .ok_or_else(|| {
                invalid(
                    label,
                    &format!("particle.{key}"),
                    format!("with units = \"si\" it is required and positive ({what})"),
                    format!("add `{key} = ...` under [particle]"),
                )
            })
    };
    let d = need("diameter", "the particle diameter in m, the unit of length")?;
    let rho = need("density", "the particle density in kg/m³")?;
    let g = number(t, "physical", "g_m_s2").unwrap_or(9.81);
    let s = SiScale {
        length_m: d,
        mass_kg: rho * std::f64::consts::PI / 6.0 * d.powi(3),
        acceleration_m_s2: g,
    };
    // the particle itself: the reference particle (diameter 1 d, density 6/π m/d³)
    scale(t, "particle", "diameter", s.length_m);
    scale(t, "particle", "density", s.density_kg_m3());
    scale(t, "contact", "kn", s.stiffness_n_m());
    scale(t, "contact", "youngs_modulus", s.pressure_pa());
    scale(t, "contact", "characteristic_velocity", s.velocity_m_s());
    scale(t, "wall", "youngs_modulus", s.pressure_pa());
    scale(t, "time", "dt", s.time_s());
    for key in ["duration", "trajectory_interval"] {
        scale(t, "particles", key, s.time_s());
    }
    for key in ["domain_lo", "domain_hi"] {
        scale(t, "particles", key, s.length_m);
    }
    scale(t, "particles", "gravity", s.acceleration_m_s2);
    if let Some(planes) = t
        .get_mut("particles")
        .and_then(|p| p.as_table_mut())
        .and_then(|p| p.get_mut("planes"))
        .and_then(|p| p.as_array_mut())
    {
        for pl in planes.iter_mut().filter_map(|p| p.as_table_mut()) {
            if let Some(v) = pl.get_mut("point") {
                scale_value(v, s.length_m);
            }
        }
    }
    Ok(Some(s))
}
