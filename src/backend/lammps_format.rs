//! LAMMPS-format text files, shared by the LIGGGHTS and LAMMPS drivers (both read and write
//! the same formats): the data file a run starts from, and the dumps it writes, `dump
//! custom` (per-atom rows) and `dump local` (per-contact rows of `compute pair/gran/local`,
//! `wall/gran/local`). Dump frames are read one at a time, so a long run's dumps never sit
//! in memory whole.
//!
//! A frame is `ITEM: TIMESTEP`, the step, `ITEM: NUMBER OF ATOMS` (or `ENTRIES`), the count,
//! `ITEM: BOX BOUNDS ...` with three lines, `ITEM: ATOMS <columns>` (or `ENTRIES`), and
//! `count` rows of numbers.

use crate::analysis::ParticleFrame;
use crate::analysis::particle_stress::Contact;
use crate::dem::V3;
use anyhow::{Context, Result, anyhow, bail};
use std::collections::HashMap;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};

/// LAMMPS data file (atom_style granular in LIGGGHTS, sphere in LAMMPS: the same columns):
/// box, Atoms and Velocities sections.
pub fn data_file(frame: &ParticleFrame, lo: V3, hi: V3) -> String {
    data_file_tilted(frame, lo, hi, None)
}

/// [`data_file`] of a triclinic box with tilt factors (xy, xz, yz).
pub fn data_file_tilted(frame: &ParticleFrame, lo: V3, hi: V3, tilt: Option<[f64; 3]>) -> String {
    use std::fmt::Write as _;
    let mut s = String::with_capacity(frame.len() * 120);
    let _ = write!(
        s,
        "silo-verify particles\n\n{} atoms\n2 atom types\n{} {} xlo xhi\n{} {} ylo yhi\n{} {} zlo zhi\n",
        frame.len(),
        lo.x,
        hi.x,
        lo.y,
        hi.y,
        lo.z,
        hi.z
    );
    if let Some([xy, xz, yz]) = tilt {
        let _ = writeln!(s, "{xy} {xz} {yz} xy xz yz");
    }
    s.push_str("\nAtoms\n\n");
    for i in 0..frame.len() {
        let d = 2.0 * frame.radius[i];
        let rho = frame.mass[i] / (std::f64::consts::PI / 6.0 * d * d * d);
        let x = frame.pos[i];
        let _ = writeln!(s, "{} 1 {d} {rho} {} {} {}", frame.id[i] + 1, x.x, x.y, x.z);
    }
    s.push_str("\nVelocities\n\n");
    for i in 0..frame.len() {
        let (v, w) = (frame.vel[i], frame.omega[i]);
        let _ = writeln!(
            s,
            "{} {} {} {} {} {} {}",
            frame.id[i] + 1,
            v.x,
            v.y,
            v.z,
            w.x,
            w.y,
            w.z
        );
    }
    s
}

/// One frame of a dump: its step, column names and rows (all numbers as f64).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RawFrame {
    pub step: u64,
    pub columns: Vec<String>,
    pub rows: Vec<Vec<f64>>,
    /// Triclinic tilt factors (xy, xz, yz) when the box line says `xy xz yz`.
    pub tilt: Option<[f64; 3]>,
    /// Box bounds [lo, hi] per axis as written (for a triclinic box, LAMMPS's bounding box).
    pub bounds: [[f64; 2]; 3],
}

impl RawFrame {
    /// The index of column `name`, or an error naming the file.
    pub fn column(&self, name: &str, path: &Path) -> Result<usize> {
        self.columns
            .iter()
            .position(|c| c == name)
            .ok_or_else(|| anyhow!("{}: dump has no column `{name}`", path.display()))
    }
}

/// Frames of a dump file, read lazily.
pub struct DumpReader {
    path: PathBuf,
    lines: std::iter::Enumerate<std::io::Lines<BufReader<std::fs::File>>>,
    /// The index of the last line read.
    last: usize,
}

impl DumpReader {
    pub fn open(path: &Path) -> Result<DumpReader> {
        let file = std::fs::File::open(path)
            .with_context(|| format!("reading dump {}", path.display()))?;
        Ok(DumpReader {
            path: path.to_path_buf(),
            lines: BufReader::new(file).lines().enumerate(),
            last: 0,
        })
    }

    fn bad(&self, n: usize, what: &str) -> anyhow::Error {
        anyhow!("{}: line {}: {what}", self.path.display(), n + 1)
    }

    fn line(&mut self, _after: usize) -> Result<(usize, String)> {
        match self.lines.next() {
            Some((n, Ok(l))) => {
                self.last = n;
                Ok((n, l))
            }
            Some((n, Err(e))) => Err(self.bad(n, &format!("unreadable: {e}"))),
            None => Err(self.bad(
                self.last,
                "the dump ends inside a frame (truncated: was the run interrupted?)",
            )),
        }
    }

    fn number<T: std::str::FromStr>(&self, n: usize, text: &str, what: &str) -> Result<T> {
        text.trim()
            .parse()
            .map_err(|_| self.bad(n, &format!("{what} is not a number: `{}`", text.trim())))
    }

    /// The next frame, None at the end of the file.
    pub fn next_frame(&mut self) -> Result<Option<RawFrame>> {
        let n = loop {
            match self.lines.next() {
                None => return Ok(None),
                Some((n, Ok(l))) if l.starts_with("ITEM: TIMESTEP") => break n,
                Some((_, Ok(_))) => continue,
                Some((n, Err(e))) => return Err(self.bad(n, &format!("unreadable: {e}"))),
            }
        };
        let (n1, step) = self.line(n)?;
        let mut frame = RawFrame {
            step: self.number(n1, &step, "the timestep")?,
            ..Default::default()
        };
        let mut count = None;
        loop {
            let (k, l) = self.line(n1)?;
            if l.starts_with("ITEM: NUMBER OF") {
                let (k2, c) = self.line(k)?;
                count = Some(self.number::<usize>(k2, &c, "the row count")?);
            } else if let Some(rest) = l.strip_prefix("ITEM: BOX BOUNDS") {
                let triclinic = rest.contains("xy");
                let mut tilt = [0.0; 3];
                for (axis, t) in tilt.iter_mut().enumerate() {
                    let (k2, b) = self.line(k)?;
                    let v: Vec<f64> = b
                        .split_whitespace()
                        .map(|x| self.number(k2, x, "a box bound"))
                        .collect::<Result<_>>()?;
                    if v.len() < 2 {
                        return Err(self.bad(k2, "a box line needs lo and hi"));
                    }
                    frame.bounds[axis] = [v[0], v[1]];
                    if triclinic {
                        *t = *v
                            .get(2)
                            .ok_or_else(|| self.bad(k2, "a triclinic box line needs a tilt"))?;
                    }
                }
                frame.tilt = triclinic.then_some(tilt);
            } else if let Some(rest) = l
                .strip_prefix("ITEM: ATOMS")
                .or_else(|| l.strip_prefix("ITEM: ENTRIES"))
            {
                frame.columns = rest.split_whitespace().map(str::to_string).collect();
                break;
            } else {
                return Err(self.bad(k, &format!("unexpected line `{l}` in a frame header")));
            }
        }
        let count = count.ok_or_else(|| self.bad(n, "the frame has no NUMBER OF line"))?;
        frame.rows.reserve(count);
        for _ in 0..count {
            let (k, l) = self.line(n)?;
            let row: Vec<f64> = l
                .split_whitespace()
                .map(|x| self.number(k, x, "a value"))
                .collect::<Result<_>>()?;
            if row.len() != frame.columns.len() {
                return Err(self.bad(
                    k,
                    &format!("{} values for {} columns", row.len(), frame.columns.len()),
                ));
            }
            frame.rows.push(row);
        }
        Ok(Some(frame))
    }
}

/// The per-atom columns every particle dump of the drivers writes.
pub const PARTICLE_COLUMNS: &str = "id type x y z vx vy vz omegax omegay omegaz radius mass";

/// A `dump custom` frame with [`PARTICLE_COLUMNS`] as a [`ParticleFrame`] at time
/// `step × dt`; ids become 0-based.
pub fn particle_frame(raw: &RawFrame, dt: f64, path: &Path) -> Result<ParticleFrame> {
    let idx: Vec<usize> = [
        "id", "x", "y", "z", "vx", "vy", "vz", "omegax", "omegay", "omegaz", "radius", "mass",
    ]
    .iter()
    .map(|c| raw.column(c, path))
    .collect::<Result<_>>()?;
    let mut f = ParticleFrame {
        time: raw.step as f64 * dt,
        ..Default::default()
    };
    for r in &raw.rows {
        let g = |c: usize| r[idx[c]];
        if g(0) < 1.0 {
            bail!(
                "{}: step {}: atom id {} (LAMMPS ids start at 1)",
                path.display(),
                raw.step,
                g(0)
            );
        }
        f.id.push(g(0) as u32 - 1);
        f.pos.push(V3::new(g(1), g(2), g(3)));
        f.vel.push(V3::new(g(4), g(5), g(6)));
        f.omega.push(V3::new(g(7), g(8), g(9)));
        f.radius.push(g(10));
        f.mass.push(g(11));
    }
    Ok(f)
}

/// Every frame of a particle dump (see [`particle_frame`]); an error when there is none.
pub fn parse_dump(path: &Path, dt: f64) -> Result<Vec<ParticleFrame>> {
    let mut r = DumpReader::open(path)?;
    let mut frames = Vec::new();
    while let Some(raw) = r.next_frame()? {
        frames.push(particle_frame(&raw, dt, path)?);
    }
    if frames.is_empty() {
        bail!("{}: no frames in the dump", path.display());
    }
    Ok(frames)
}

/// The `compute pair/gran/local pos id force` columns: x_i (3), x_j (3), id_i, id_j,
/// periodic flag, force on i (3) (LIGGGHTS 3.8 `compute_pair_gran_local.cpp`, `add_pair`:
/// the values are written in that order, the force is the one on the first atom).
pub const PAIR_COLUMNS: usize = 12;
/// The `compute wall/gran/local pos id force` columns: contact point (3), particle centre
/// (3), mesh index, triangle index, atom id, force on the particle (3) (`add_wall_1` and
/// `add_wall_2` in the same file).
pub const WALL_COLUMNS: usize = 12;

/// The contacts of `frame` from the rows of a pair and a wall `dump local` of the same step,
/// with indices into `frame` (matched by atom id): a pair's branch runs from x_i to x_j
/// (its contact point is put on the centre line at the radii's ratio; the stress depends on
/// the end points only), a wall contact's from the centre to the reported contact point.
pub fn gran_local_contacts(
    frame: &ParticleFrame,
    pairs: &RawFrame,
    walls: &RawFrame,
    path: &Path,
) -> Result<Vec<Contact>> {
    let index: HashMap<u32, u32> = frame
        .id
        .iter()
        .enumerate()
        .map(|(k, &id)| (id, k as u32))
        .collect();
    let of = |tag: f64, step: u64| -> Result<u32> {
        let id = tag as i64 - 1;
        u32::try_from(id)
            .ok()
            .and_then(|id| index.get(&id).copied())
            .ok_or_else(|| {
                anyhow!(
                    "{}: step {step}: a contact names atom {tag}, which the particle dump of that step does not hold",
                    path.display()
                )
            })
    };
    let mut out = Vec::with_capacity(pairs.rows.len() + walls.rows.len());
    for (raw, n) in [(pairs, PAIR_COLUMNS), (walls, WALL_COLUMNS)] {
        if !raw.rows.is_empty() && raw.columns.len() != n {
            bail!(
                "{}: step {}: {} contact columns, expected {n} (`pos id force`)",
                path.display(),
                raw.step,
                raw.columns.len()
            );
        }
    }
    for r in &pairs.rows {
        let i = of(r[6], pairs.step)?;
        let j = of(r[7], pairs.step)?;
        let (xi, xj) = (V3::new(r[0], r[1], r[2]), V3::new(r[3], r[4], r[5]));
        let (ri, rj) = (frame.radius[i as usize], frame.radius[j as usize]);
        let xc = xi + (xj - xi) * (ri / (ri + rj));
        out.push(Contact {
            i,
            j: Some(j),
            branch_i: xc - xi,
            branch_j: xc - xj,
            force_on_i: V3::new(r[9], r[10], r[11]),
        });
    }
    for r in &walls.rows {
        let i = of(r[8], walls.step)?;
        let (xc, xp) = (V3::new(r[0], r[1], r[2]), V3::new(r[3], r[4], r[5]));
        out.push(Contact {
            i,
            j: None,
            branch_i: xc - xp,
            branch_j: V3::zeros(),
            force_on_i: V3::new(r[9], r[10], r[11]),
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn reads_particle_and_local_frames_and_names_the_line_of_garbage() {
        let dir = tempfile::tempdir().unwrap();
        let atoms = "ITEM: TIMESTEP\n10\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS ff ff ff\n0 4\n0 4\n0 4\nITEM: ATOMS id type x y z vx vy vz omegax omegay omegaz radius mass\n1 1 1 1 1 0 0 0 0 0 0 0.5 1\n2 1 1.9 1 1 0 0 0 0 0 0 0.5 1\n";
        let p = write(dir.path(), "a.txt", atoms);
        let f = parse_dump(&p, 0.1).unwrap();
        assert_eq!(f.len(), 1);
        assert_eq!(f[0].id, vec![0, 1]);
        assert!((f[0].time - 1.0).abs() < 1e-12);
        let local = "ITEM: TIMESTEP\n10\nITEM: NUMBER OF ENTRIES\n1\nITEM: BOX BOUNDS ff ff ff\n0 4\n0 4\n0 4\nITEM: ENTRIES c1 c2 c3 c4 c5 c6 c7 c8 c9 c10 c11 c12\n1 1 1 1.9 1 1 1 2 0 -3 0 0\n";
        let pl = write(dir.path(), "p.txt", local);
        let walls = "ITEM: TIMESTEP\n10\nITEM: NUMBER OF ENTRIES\n1\nITEM: BOX BOUNDS ff ff ff\n0 4\n0 4\n0 4\nITEM: ENTRIES c1 c2 c3 c4 c5 c6 c7 c8 c9 c10 c11 c12\n1 1 0.55 1 1 1 0 3 2 0 0 7\n";
        let wl = write(dir.path(), "w.txt", walls);
        let pr = DumpReader::open(&pl)
            .unwrap()
            .next_frame()
            .unwrap()
            .unwrap();
        let wr = DumpReader::open(&wl)
            .unwrap()
            .next_frame()
            .unwrap()
            .unwrap();
        let c = gran_local_contacts(&f[0], &pr, &wr, &pl).unwrap();
        assert_eq!(c.len(), 2);
        assert_eq!((c[0].i, c[0].j), (0, Some(1)));
        assert!((c[0].branch_i - c[0].branch_j - V3::new(0.9, 0.0, 0.0)).norm() < 1e-12);
        assert_eq!(c[0].force_on_i, V3::new(-3.0, 0.0, 0.0));
        assert_eq!((c[1].i, c[1].j), (1, None));
        assert!((c[1].branch_i - V3::new(0.0, 0.0, -0.45)).norm() < 1e-12);
        // garbage and truncation name the file and line
        let p = write(dir.path(), "b.txt", &atoms.replace("1.9 1 1", "1.9 x 1"));
        let e = parse_dump(&p, 0.1).unwrap_err().to_string();
        assert!(e.contains("b.txt") && e.contains("line 11"), "{e}");
        let p = write(dir.path(), "c.txt", &atoms[..atoms.len() - 20]);
        let e = parse_dump(&p, 0.1).unwrap_err().to_string();
        assert!(
            e.contains("c.txt: line 11") && e.contains("4 values for 13 columns"),
            "{e}"
        );
        // the last row missing: the last line read is named
        let p = write(dir.path(), "d.txt", &atoms[..atoms.len() - 30]);
        let e = parse_dump(&p, 0.1).unwrap_err().to_string();
        assert!(
            e.contains("d.txt: line 10") && e.contains("truncated"),
            "{e}"
        );
        // a contact with an atom the particle dump lacks
        let wl = write(
            dir.path(),
            "w2.txt",
            &walls.replace(" 3 2 0 0 7", " 3 9 0 0 7"),
        );
        let wr = DumpReader::open(&wl)
            .unwrap()
            .next_frame()
            .unwrap()
            .unwrap();
        let e = gran_local_contacts(&f[0], &pr, &wr, &wl)
            .unwrap_err()
            .to_string();
        assert!(e.contains("atom 9"), "{e}");
    }
}
