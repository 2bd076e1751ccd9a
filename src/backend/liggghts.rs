//! LIGGGHTS 3.8 driver: writes an equivalent input deck for a case, runs `liggghts` as a
//! child process, and parses its dumps into the same [`ParticleFrame`] the native solver
//! produces, so both go through one analysis path.
//!
//! Contact-law mapping (checked against the LIGGGHTS 3.8 documentation in `liggghts-doc`,
//! `gran_model_hooke_stiffness.html` and `gran_model_hertz.html`):
//!
//! | silo-verify | LIGGGHTS |
//! |---|---|
//! | `linear` (eqs A.5-A.6) | `pair_style gran model hooke/stiffness tangential history`; `kn`, `kt`, `gamman`, `gammat` as `fix property/global ... peratomtypepair 2`. With `absolute_damping off` (the default) the damping force is `gamman m_eff v_n`, eq A.5. |
//! | `hertz-mindlin` | `model hertz tangential history`; `youngsModulus`, `poissonsRatio` per type, `coefficientRestitution`, `coefficientFriction` per type pair |
//! | `hertz` (appendix, f = (δ/d)^½) | no LIGGGHTS equivalent: refused with an error |
//!
//! Tangential force: LIGGGHTS 3.8 (`tangential_model_history.h`) caps the spring −k_t u_t at
//! μ|F_n| and adds the damping −γ_t v_t only while sticking; that is the native
//! `contact.tangential_cap = "spring"`. The native default, `"spring-and-damping"` (LAMMPS
//! gran/hooke/history), caps the sum: the same law without tangential damping (the paper's
//! linear law, γ_t = 0), another while sliding with it (Hertz-Mindlin): a LIGGGHTS result of
//! such a case carries a warning (`tangential_cap_warning`).
//!
//! Atom type 1 is the particles, type 2 the walls. LIGGGHTS uses m_eff = m for a
//! particle-wall contact (the wall is infinitely heavy), the same convention as the native
//! solver, so the wall damping constant computed for the case's wall restitution gives that
//! restitution in both codes.
//!
//! Tangential history differs in detail: LIGGGHTS integrates `v_t dt` and rotates the
//! stored displacement into the current tangent plane; the native solver integrates eq A.4
//! (rigid-rotation term). Both truncate at the Coulomb limit.

use super::process;
use crate::analysis::ParticleFrame;
use crate::case::{Case, ContactLaw, Scene};
use crate::dem::V3;
use anyhow::{Context, Result, bail};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// The `liggghts` executable: `$LIGGGHTS` if set, else `liggghts` on PATH.
pub fn find_binary() -> Result<PathBuf> {
    find_binary_from(
        std::env::var_os("LIGGGHTS"),
        std::env::var_os("PATH").unwrap_or_default(),
    )
}

/// [`find_binary`] for a given `$LIGGGHTS` and `$PATH`.
fn find_binary_from(var: Option<std::ffi::OsString>, path: std::ffi::OsString) -> Result<PathBuf> {
    process::find_tool(
        ("LIGGGHTS", var),
        &path,
        "liggghts",
        "install it (Debian: apt-get install -y liggghts openmpi-bin, see scripts/install-deps.sh)",
    )
}

/// Files of a written deck.
#[derive(Clone, Debug)]
pub struct Deck {
    pub dir: PathBuf,
    pub input: PathBuf,
    pub dump: PathBuf,
}

impl Deck {
    /// Writes `in.deck` into `dir`; the deck dumps to `dump.txt` there.
    fn write(dir: &Path, text: &str) -> Result<Deck> {
        let input = dir.join("in.deck");
        std::fs::write(&input, text)?;
        Ok(Deck {
            dir: dir.to_path_buf(),
            dump: dir.join("dump.txt"),
            input,
        })
    }
}

fn not_supported(case: &Case, key: &str, what: &str) -> anyhow::Error {
    anyhow::anyhow!(
        "{}: key `{key}`: {what} has no LIGGGHTS equivalent in this driver; fix: run this case with --backend native-dem only",
        case.source
    )
}

/// The `fix property/global` line of the friction coefficients (particle-particle, and
/// particle-wall for the wall type); re-issuing it with the same ID replaces it.
fn friction_line(mu: f64, mu_w: f64) -> String {
    format!(
        "fix m_coefficientFriction all property/global coefficientFriction peratomtypepair 2 {mu:e} {mu_w:e} {mu_w:e} {mu_w:e}\n"
    )
}

/// `fix property/global` lines and the pair style for the case's contact law, with the
/// friction coefficients `friction` (particle, wall).
fn contact_lines(case: &Case, friction: (f64, f64), out: &mut String) -> Result<&'static str> {
    let (mu, mu_w) = friction;
    let pair2 = |name: &str, pp: f64, pw: f64| {
        format!(
            "fix m_{name} all property/global {name} peratomtypepair 2 {pp:e} {pw:e} {pw:e} {pw:e}\n"
        )
    };
    match (case.contact.pair, case.contact.wall) {
        (ContactLaw::Linear(p), ContactLaw::Linear(w)) => {
            out.push_str(&pair2("kn", p.kn, w.kn));
            out.push_str(&pair2("kt", p.kt, w.kt));
            out.push_str(&pair2("gamman", p.gamma_n, w.gamma_n));
            out.push_str(&pair2("gammat", p.gamma_t, w.gamma_t));
            out.push_str(&friction_line(mu, mu_w));
            Ok("hooke/stiffness tangential history")
        }
        (ContactLaw::HertzMindlin(_), ContactLaw::HertzMindlin(_)) => {
            let c = &case.file.contact;
            let y = c.youngs_modulus.unwrap_or_default();
            let nu = c.poisson_ratio.unwrap_or_default();
            let e = c.restitution;
            let e_w = case.file.wall.restitution.unwrap_or(e);
            // type 2 (the walls) has the wall material, as the native wall law
            // (HertzMindlin::between): LIGGGHTS combines the two types' moduli the same way.
            let y_w = case.file.wall.youngs_modulus.unwrap_or(y);
            let nu_w = case.file.wall.poisson_ratio.unwrap_or(nu);
            let _ = writeln!(
                out,
                "fix m_Y all property/global youngsModulus peratomtype {y:e} {y_w:e}"
            );
            let _ = writeln!(
                out,
                "fix m_nu all property/global poissonsRatio peratomtype {nu} {nu_w}"
            );
            out.push_str(&pair2("coefficientRestitution", e, e_w));
            out.push_str(&friction_line(mu, mu_w));
            Ok("hertz tangential history")
        }
        _ => Err(not_supported(
            case,
            "contact.model",
            "the appendix Hertzian variant (\"hertz\")",
        )),
    }
}

/// Deck lines shared by every scene: provenance, atom style, boundaries, units, the data
/// file, neighbour settings, the contact law and the time step. Returns the text and the
/// `gran model ...` words that walls must use too.
fn deck_preamble(
    case: &Case,
    periodic: [bool; 3],
    ranks: usize,
    data: &str,
    skin: f64,
    friction: (f64, f64),
) -> Result<(String, &'static str)> {
    let mut s = format!(
        "# LIGGGHTS deck written by silo-verify {} for case {} (hash {})\n",
        env!("CARGO_PKG_VERSION"),
        crate::output::one_line(&case.name),
        &case.hash[..case.hash.len().min(12)]
    );
    s.push_str("# reduced units: d = 1, m = 1, g = 1, written with `units si` (LIGGGHTS needs a unit system; the numbers are the reduced ones)\n");
    s.push_str("\n# --- particles, box and units\n");
    s.push_str("atom_style granular\natom_modify map array\n");
    let b = periodic.map(|p| if p { "p" } else { "f" });
    let _ = writeln!(s, "boundary {} {} {}", b[0], b[1], b[2]);
    s.push_str("newton off\ncommunicate single vel yes\nunits si\n");
    if ranks > 1 {
        // a silo bed fills the lower part of the box: split along x, not z
        s.push_str("processors * 1 1\n");
    }
    let _ = writeln!(
        s,
        "read_data {data}\nneighbor {skin} bin\nneigh_modify delay 0"
    );
    s.push_str("\n# --- contact law (type 1 particles, type 2 walls) and time step\n");
    let model = contact_lines(case, friction, &mut s)?;
    let _ = writeln!(
        s,
        "pair_style gran model {model}\npair_coeff * *\ntimestep {:e}",
        case.dt
    );
    Ok((s, model))
}

pub use super::lammps_format::data_file;

/// An axis-aligned plane as a LIGGGHTS primitive wall (`xplane`, `yplane`, `zplane`).
fn primitive_plane(point: [f64; 3], normal: [f64; 3]) -> Option<String> {
    let n = V3::from(normal).normalize();
    for (ax, name) in ["xplane", "yplane", "zplane"].iter().enumerate() {
        if (n[ax].abs() - 1.0).abs() < 1e-12 {
            return Some(format!("{name} {}", point[ax]));
        }
    }
    None
}

/// Writes the deck of an explicit-particles case into `dir`: `in.deck`, `particles.data`;
/// the run dumps every `dump_interval` (sqrt(d/g)) to `dump.txt`.
pub fn write_particles_deck(
    case: &Case,
    frame: &ParticleFrame,
    dir: &Path,
    dump_interval: f64,
) -> Result<Deck> {
    if case.file.scene != Scene::Particles {
        bail!(
            "{}: write_particles_deck needs scene = \"particles\"",
            case.source
        );
    }
    let e = case
        .file
        .particles
        .as_ref()
        .context("no [particles] table")?;
    if !e.rotation {
        return Err(not_supported(
            case,
            "particles.rotation",
            "a run without rotation",
        ));
    }
    std::fs::create_dir_all(dir)?;
    let lo = V3::from(e.domain_lo);
    let hi = V3::from(e.domain_hi);
    std::fs::write(dir.join("particles.data"), data_file(frame, lo, hi))?;
    let (mut s, model) = deck_preamble(
        case,
        e.periodic,
        1,
        "particles.data",
        0.3 * case.file.particle().diameter,
        (case.file.contact.friction, case.file.wall.friction),
    )?;
    let g = V3::from(e.gravity);
    if g.norm() > 0.0 {
        let _ = writeln!(
            s,
            "fix grav all gravity {} vector {} {} {}",
            g.norm(),
            g.x / g.norm(),
            g.y / g.norm(),
            g.z / g.norm()
        );
    }
    for (k, pl) in e.planes.iter().enumerate() {
        let prim = primitive_plane(pl.point, pl.normal).ok_or_else(|| {
            not_supported(
                case,
                &format!("particles.planes[{k}]"),
                "a plane that is not axis-aligned",
            )
        })?;
        if pl.friction.is_some_and(|f| f != case.file.wall.friction) {
            return Err(not_supported(
                case,
                &format!("particles.planes[{k}].friction"),
                "a per-plane friction",
            ));
        }
        let _ = writeln!(
            s,
            "fix wall{k} all wall/gran model {model} primitive type 2 {prim}"
        );
    }
    let every = ((dump_interval / case.dt).round() as u64).max(1);
    let steps = (e.duration / case.dt).round() as u64;
    s.push_str("fix integr all nve/sphere\n");
    let _ = writeln!(
        s,
        "thermo_style custom step atoms ke\nthermo {every}\nthermo_modify lost ignore norm no"
    );
    let _ = writeln!(
        s,
        "dump d all custom {every} dump.txt id type x y z vx vy vz omegax omegay omegaz radius mass"
    );
    s.push_str("dump_modify d sort id\n");
    let _ = writeln!(s, "run {steps}");
    Deck::write(dir, &s)
}

/// LIGGGHTS 3.8 caps the tangential spring only (`tangential_model_history.h`): a case
/// that caps spring and damping together, with tangential damping, is not the same law
/// there while contacts slide. None when the two agree.
pub fn tangential_cap_warning(case: &Case) -> Option<String> {
    let damped = match case.contact.pair {
        ContactLaw::Linear(l) => l.gamma_t > 0.0,
        ContactLaw::Hertz(_) => case.file.contact.gamma_t_over_gamma_n > 0.0,
        ContactLaw::HertzMindlin(h) => h.beta != 0.0,
    };
    (damped && case.file.contact.tangential_cap == crate::dem::TangentialCap::SpringAndDamping).then(|| {
        "contact.tangential_cap = \"spring-and-damping\" with tangential damping: LIGGGHTS 3.8 caps the spring only (tangential_model_history.h), so sliding contacts differ between the two codes; set contact.tangential_cap = \"spring\" to run LIGGGHTS's law natively".to_string()
    })
}

/// `Allrun` beside the deck: the command silo-verify ran, to rerun it by hand in the
/// result directory (which keeps the deck, its data file and its STL meshes); its log goes
/// to `log.liggghts.rerun`, leaving the analysed `log.liggghts` as it was.
pub fn write_allrun(dir: &Path, deck: &Deck, ranks: usize) -> Result<PathBuf> {
    let input = deck
        .input
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_else(|| "in.deck".into());
    let launcher = if ranks > 1 {
        format!("mpirun --allow-run-as-root -np {ranks} ")
    } else {
        String::new()
    };
    let text = format!(
        "#!/bin/sh\n\
         # Reruns this LIGGGHTS run by hand as silo-verify ran it (LIGGGHTS 3.8, Debian package\n\
         # `liggghts`): `sh Allrun` in this directory. The dumps (dump*.txt, snap.txt) are\n\
         # written here; the log goes to log.liggghts.rerun (log.liggghts is the analysed one).\n\
         set -e\n\
         cd \"$(dirname \"$0\")\"\n\
         {launcher}liggghts -in {input} -log none > log.liggghts.rerun 2>&1\n"
    );
    let path = dir.join("Allrun");
    std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))?;
    Ok(path)
}

/// Runs `liggghts -in in.deck` (or `mpirun -np N liggghts ...` for `ranks > 1`) in the
/// deck's directory with a timeout; the log is kept as `log.liggghts`. `progress` sees the
/// log's last line about twice a second. A missing binary, an `ERROR` line, a crash or the
/// timeout is an error that names the deck and the failing line.
pub fn run_deck_with(
    deck: &Deck,
    timeout: Duration,
    ranks: usize,
    progress: &mut dyn FnMut(&str),
) -> Result<PathBuf> {
    let bin = find_binary()?;
    let log = deck.dir.join("log.liggghts");
    let mut cmd = if ranks > 1 {
        let mut c = std::process::Command::new("mpirun");
        if crate::backend::process::is_root() {
            c.arg("--allow-run-as-root");
        }
        c.arg("-np").arg(ranks.to_string()).arg(&bin);
        c
    } else {
        std::process::Command::new(&bin)
    };
    cmd.arg("-in")
        .arg(deck.input.file_name().unwrap_or_default())
        .arg("-log")
        .arg("none")
        .current_dir(&deck.dir);
    let mut child = process::spawn(cmd, &format!("LIGGGHTS (ranks {ranks})"), &log)?;
    let ended = child
        .supervise(
            std::time::Instant::now(),
            timeout,
            Duration::from_millis(500),
            || {
                if let Ok(text) = std::fs::read_to_string(&log)
                    && let Some(last) = text.lines().rev().find(|l| !l.trim().is_empty())
                {
                    progress(last);
                }
                Ok(process::Tick::Continue)
            },
        )
        .with_context(|| format!("running {}", deck.input.display()))?;
    let process::Ended::Exited(status) = ended else {
        bail!("LIGGGHTS was stopped before it finished");
    };
    let text = std::fs::read_to_string(&log).unwrap_or_default();
    if let Some(line) = text.lines().find(|l| l.contains("ERROR")) {
        bail!(
            "LIGGGHTS failed on {}: {line} (log: {})",
            deck.input.display(),
            log.display()
        );
    }
    if !status.success() {
        bail!(
            "LIGGGHTS exited with {status} on {} (log: {})",
            deck.input.display(),
            log.display()
        );
    }
    Ok(log)
}

/// [`run_deck_with`] on one rank without progress.
pub fn run_deck(deck: &Deck, timeout: Duration) -> Result<PathBuf> {
    run_deck_with(deck, timeout, 1, &mut |_| {})
}

/// `(seconds, steps, atoms)` of the first `Loop time of X on N procs for M steps with K
/// atoms` line of a log.
pub fn loop_time(log: &str) -> Option<(f64, u64, u64)> {
    let line = log.lines().find(|l| l.starts_with("Loop time of"))?;
    let w: Vec<&str> = line.split_whitespace().collect();
    let secs = w.get(3)?.parse().ok()?;
    let steps = w
        .iter()
        .position(|x| *x == "for")
        .and_then(|i| w.get(i + 1))?
        .parse()
        .ok()?;
    let atoms = w
        .iter()
        .position(|x| *x == "with")
        .and_then(|i| w.get(i + 1))?
        .parse()
        .ok()?;
    Some((secs, steps, atoms))
}

/// The LIGGGHTS version line of a log (`LIGGGHTS (Version ...)`).
pub fn version_of_log(log: &str) -> Option<String> {
    log.lines()
        .find(|l| l.starts_with("LIGGGHTS"))
        .map(|l| l.trim().to_string())
}

pub use super::lammps_format::parse_dump;

/// Settings of a silo deck that come from the run, not the case.
#[derive(Clone, Debug)]
pub struct SiloDeckSettings {
    /// Stop when the mass left in the box falls below this (m).
    pub stop_mass: f64,
    /// Longest discharge, sqrt(d/g).
    pub max_time: f64,
    /// Steps per run chunk (the stop test runs between chunks).
    pub chunk_steps: u64,
    /// Steps between thermo lines (the time resolution of the discharge curve).
    pub thermo_every: u64,
    /// Steps between analysis dumps.
    pub dump_every: u64,
    /// The y range the analysis reads; only these particles are dumped.
    pub slab_y: (f64, f64),
    /// Steps between dumps of every particle (the VTK snapshots); 0: none.
    pub snapshot_every: u64,
    /// Steps between dumps of every contact and particle for the stress field (a multiple
    /// of `dump_every`, so they coincide with analysis frames); 0: none (the walls are then
    /// primitive planes).
    pub stress_every: u64,
    /// MPI ranks (1: no processors line).
    pub ranks: usize,
}

/// Writes the deck of a silo discharge that starts from `packing` (the native settled
/// packing, exported as a data file): side walls as primitive planes, the bottom plate with
/// its orifice as an STL mesh, removal by the box floor at `-removal_depth`
/// (`thermo_modify lost ignore`), and the mass left in the box logged every `thermo_every`.
pub fn write_silo_deck(
    case: &Case,
    spec: &crate::dem::silo::SiloSpec,
    packing: &ParticleFrame,
    dir: &Path,
    set: &SiloDeckSettings,
) -> Result<Deck> {
    let top = write_silo_data(dir, "packing.data", spec, packing)?;
    let friction = (case.file.contact.friction, case.file.wall.friction);
    let (mut s, model) = deck_preamble(
        case,
        [false; 3],
        set.ranks,
        "packing.data",
        spec.skin,
        friction,
    )?;
    s.push_str("\n# --- gravity and walls (the plate with the orifice open)\n");
    if set.stress_every > 0 {
        s.push_str("fix grav all gravity 1.0 vector 0 0 -1\n");
        mesh_walls_lines(dir, &mut s, spec, model, (-spec.removal_depth, top))?;
    } else {
        silo_walls_lines(&mut s, spec, model);
        write_plate(dir, spec, "plate", true)?;
        plate_lines(&mut s, model, "plate");
    }
    s.push_str("\n# --- integration, then the discharge: thermo, dumps and the run loop\n");
    s.push_str("fix integr all nve/sphere\n");
    discharge_lines(&mut s, case, spec, top, set);
    Deck::write(dir, &s)
}

/// Settings of the LIGGGHTS-only fill (`--backend liggghts-fill`).
#[derive(Clone, Debug)]
pub struct FillDeckSettings {
    /// Friction (particle, wall) while settling, then the case's.
    pub fill_friction: (f64, f64),
    /// Settled once past `min_time` with translational kinetic energy per particle below
    /// `ke_tol` (m g d), tested every `check_steps`; at most `max_time`.
    pub min_time: f64,
    pub max_time: f64,
    pub ke_tol: f64,
    pub check_steps: u64,
    /// Relaxation with the case's friction, orifice closed, sqrt(d/g).
    pub relax_time: f64,
}

/// The LIGGGHTS-only fill and discharge: the native fill's jittered lattice (the same
/// start as the native fill) settles in LIGGGHTS under the fill friction with the orifice
/// plugged, the case's friction is switched on and the bed relaxes, the packing is written
/// (`packing.txt`), the plugged plate is swapped for the open one and the discharge runs as
/// in [`write_silo_deck`], with the time step counter reset at the opening.
pub fn write_fill_deck(
    case: &Case,
    spec: &crate::dem::silo::SiloSpec,
    lattice: &ParticleFrame,
    dir: &Path,
    fill: &FillDeckSettings,
    set: &SiloDeckSettings,
) -> Result<Deck> {
    let top = write_silo_data(dir, "lattice.data", spec, lattice)?;
    let (mut s, model) = deck_preamble(
        case,
        [false; 3],
        set.ranks,
        "lattice.data",
        spec.skin,
        fill.fill_friction,
    )?;
    silo_walls_lines(&mut s, spec, model);
    write_plate(dir, spec, "plugged", false)?;
    plate_lines(&mut s, model, "plugged");
    s.push_str("fix integr all nve/sphere\n");
    let steps = |t: f64| ((t / case.dt).round() as u64).max(1);
    let n = lattice.len().max(1);
    let _ = writeln!(
        s,
        "compute ke all ke\nvariable keper equal c_ke/{n}\nthermo_style custom step v_keper\nthermo {}\nthermo_modify norm no",
        fill.check_steps
    );
    let _ = writeln!(
        s,
        "print \"silo-verify: fill starts\"\nvariable st equal step\nrun {}\nvariable fchunk loop {}\nlabel fill_chunk\nrun {}\nif \"${{keper}} < {:e}\" then \"jump SELF settled\"\nnext fchunk\njump SELF fill_chunk\nlabel settled\nprint \"silo-verify: settled at step ${{st}} with kinetic energy per particle ${{keper}}\"",
        steps(fill.min_time),
        ((fill.max_time - fill.min_time).max(0.0) / case.dt / fill.check_steps as f64)
            .ceil()
            .max(1.0) as u64,
        fill.check_steps,
        fill.ke_tol,
    );
    s.push_str(&friction_line(
        case.file.contact.friction,
        case.file.wall.friction,
    ));
    let _ = writeln!(
        s,
        "run {}\nwrite_dump all custom packing.txt id type x y z vx vy vz omegax omegay omegaz radius mass\nunfix wplugged\nunfix plugged\nreset_timestep 0\nprint \"silo-verify: discharge starts\"",
        steps(fill.relax_time)
    );
    if set.stress_every > 0 {
        // the side walls become meshes at the opening (their contact history restarts
        // there, as the plate's does)
        for w in SIDE_WALLS {
            let _ = writeln!(s, "unfix w{w}");
        }
        mesh_walls_lines(dir, &mut s, spec, model, (-spec.removal_depth, top))?;
    } else {
        write_plate(dir, spec, "plate", true)?;
        plate_lines(&mut s, model, "plate");
    }
    discharge_lines(&mut s, case, spec, top, set);
    Deck::write(dir, &s)
}

/// Writes the particles of a silo deck as a data file in `dir`, in a box from the removal
/// floor to 2 d above the highest particle (or the silo top); returns the box top.
fn write_silo_data(
    dir: &Path,
    name: &str,
    spec: &crate::dem::silo::SiloSpec,
    frame: &ParticleFrame,
) -> Result<f64> {
    std::fs::create_dir_all(dir)?;
    let top = frame.pos.iter().map(|p| p.z).fold(spec.height, f64::max) + 2.0;
    let lo = V3::new(0.0, 0.0, -spec.removal_depth);
    std::fs::write(
        dir.join(name),
        data_file(frame, lo, V3::new(spec.width[0], spec.width[1], top)),
    )?;
    Ok(top)
}

/// Gravity and the four side walls as primitive planes (the fill, and discharges without a
/// contact dump).
fn silo_walls_lines(s: &mut String, spec: &crate::dem::silo::SiloSpec, model: &str) {
    let [wx, wy] = spec.width;
    s.push_str("fix grav all gravity 1.0 vector 0 0 -1\n");
    for (id, prim) in [
        ("xlo", "xplane 0.0".to_string()),
        ("xhi", format!("xplane {wx}")),
        ("ylo", "yplane 0.0".into()),
        ("yhi", format!("yplane {wy}")),
    ] {
        let _ = writeln!(
            s,
            "fix w{id} all wall/gran model {model} primitive type 2 {prim}"
        );
    }
}

/// The side walls, in the order of [`silo_walls_lines`].
const SIDE_WALLS: [&str; 4] = ["xlo", "xhi", "ylo", "yhi"];

/// The plate (with its orifice) and the four side walls as meshes of one `fix wall/gran`
/// named `walls`: LIGGGHTS 3.8's `compute wall/gran/local` reports mesh walls only, and only
/// those of the last mesh wall fix (`compute_pair_gran_local.cpp`, `init_cpgl`), so a
/// discharge whose wall contacts feed the stress field has every wall in that one fix. The
/// side walls span the data box in z (`z_lo` to `z_hi`), like the infinite primitive planes
/// within it; a face contact of a mesh is the plane contact of the same law.
fn mesh_walls_lines(
    dir: &Path,
    s: &mut String,
    spec: &crate::dem::silo::SiloSpec,
    model: &str,
    z: (f64, f64),
) -> Result<()> {
    let [wx, wy] = spec.width;
    let (lo, hi) = z;
    let quads = [
        [[0.0, 0.0, lo], [0.0, wy, lo], [0.0, wy, hi], [0.0, 0.0, hi]],
        [[wx, 0.0, lo], [wx, wy, lo], [wx, wy, hi], [wx, 0.0, hi]],
        [[0.0, 0.0, lo], [wx, 0.0, lo], [wx, 0.0, hi], [0.0, 0.0, hi]],
        [[0.0, wy, lo], [wx, wy, lo], [wx, wy, hi], [0.0, wy, hi]],
    ];
    write_plate(dir, spec, "plate", true)?;
    let _ = writeln!(s, "fix plate all mesh/surface file plate.stl type 2");
    for (name, q) in SIDE_WALLS.iter().zip(quads) {
        std::fs::write(
            dir.join(format!("{name}.stl")),
            crate::output::stl::quad_stl(name, q),
        )?;
        let _ = writeln!(s, "fix {name} all mesh/surface file {name}.stl type 2");
    }
    let _ = writeln!(
        s,
        "fix walls all wall/gran model {model} mesh n_meshes 5 meshes plate {}",
        SIDE_WALLS.join(" ")
    );
    Ok(())
}

/// `<name>.stl`: the bottom plate, with the case's orifice when `open`.
fn write_plate(
    dir: &Path,
    spec: &crate::dem::silo::SiloSpec,
    name: &str,
    open: bool,
) -> Result<()> {
    let o = spec.orifice();
    std::fs::write(
        dir.join(format!("{name}.stl")),
        crate::output::stl::plate_stl(
            name,
            spec.width[0],
            spec.width[1],
            0.0,
            open.then_some(&o),
            96,
        ),
    )?;
    Ok(())
}

fn plate_lines(s: &mut String, model: &str, name: &str) {
    let _ = writeln!(
        s,
        "fix {name} all mesh/surface file {name}.stl type 2\nfix w{name} all wall/gran model {model} mesh n_meshes 1 meshes {name}"
    );
}

/// Thermo of the mass left, the analysis and snapshot dumps, and the chunked stop loop:
/// chunks of `stall_time`; stop once the mass left is below `stop_mass`, or when a whole
/// chunk discharged nothing (the flow arrested, the native solver's stall rule).
fn discharge_lines(
    s: &mut String,
    case: &Case,
    spec: &crate::dem::silo::SiloSpec,
    top: f64,
    set: &SiloDeckSettings,
) {
    let [wx, _] = spec.width;
    s.push_str("compute pm all property/atom mass\ncompute mt all reduce sum c_pm\nvariable mleft equal c_mt\n");
    let _ = writeln!(
        s,
        "thermo_style custom step atoms c_mt\nthermo {}\nthermo_modify lost ignore norm no",
        set.thermo_every
    );
    let _ = writeln!(
        s,
        "region slab block 0 {wx} {} {} {} {top} units box",
        set.slab_y.0, set.slab_y.1, -spec.removal_depth
    );
    let _ = writeln!(
        s,
        "dump d all custom {} dump.txt id type x y z vx vy vz omegax omegay omegaz radius mass\ndump_modify d region slab sort id",
        set.dump_every
    );
    if set.stress_every > 0 {
        stress_dump_lines(s, set.stress_every);
    }
    if set.snapshot_every > 0 {
        let _ = writeln!(
            s,
            "dump snap all custom {} snap.txt id type x y z vx vy vz omegax omegay omegaz radius mass\ndump_modify snap sort id",
            set.snapshot_every
        );
    }
    let chunks = ((set.max_time / case.dt) / set.chunk_steps as f64)
        .ceil()
        .max(1.0) as u64;
    let _ = writeln!(
        s,
        "variable chunk loop {chunks}\nvariable mprev equal 1e300\nlabel next_chunk\nrun {}\nif \"${{mleft}} < {:e}\" then \"jump SELF done\"\nif \"${{mleft}} >= ${{mprev}}\" then \"jump SELF done\"\nvariable mprev equal ${{mleft}}\nnext chunk\njump SELF next_chunk\nlabel done\nprint \"silo-verify: discharge finished\"",
        set.chunk_steps, set.stop_mass
    );
}

/// The stress-field dumps, every `every` steps: all contacts (`compute pair/gran/local`
/// and `wall/gran/local`, columns `lammps_format::PAIR_COLUMNS` and `WALL_COLUMNS`) and
/// all particles, with 10 significant digits (the default `%g` keeps 6).
fn stress_dump_lines(s: &mut String, every: u64) {
    let digits = |n: usize| vec!["%.10g"; n].join(" ");
    use super::lammps_format::{PAIR_COLUMNS, PARTICLE_COLUMNS, WALL_COLUMNS};
    for (compute, style, file, n) in [
        ("cpair", "pair/gran/local", "pairs.txt", PAIR_COLUMNS),
        ("cwall", "wall/gran/local", "walls.txt", WALL_COLUMNS),
    ] {
        let cols: Vec<String> = (1..=n).map(|k| format!("c_{compute}[{k}]")).collect();
        let _ = writeln!(
            s,
            "compute {compute} all {style} pos id force\ndump d{compute} all local {every} {file} {}\ndump_modify d{compute} format \"{}\"",
            cols.join(" "),
            digits(cols.len())
        );
    }
    let _ = writeln!(
        s,
        "dump sp all custom {every} stress_particles.txt {}\ndump_modify sp sort id format \"%d %d {}\"",
        PARTICLE_COLUMNS,
        // id and type are integers
        digits(PARTICLE_COLUMNS.split_whitespace().count() - 2)
    );
}

/// Thermo rows `(step, atoms, mass left)` of a log, in order, duplicates of a chunk's first
/// row removed.
pub fn parse_thermo_mass(log: &str) -> Vec<(u64, u64, f64)> {
    let mut rows: Vec<(u64, u64, f64)> = Vec::new();
    let mut in_table = false;
    for line in log.lines() {
        let t = line.trim();
        if t.starts_with("Step") && t.contains("Atoms") {
            in_table = true;
            continue;
        }
        if !in_table {
            continue;
        }
        let f: Vec<&str> = t.split_whitespace().collect();
        let parsed = (f.len() == 3).then(|| {
            (
                f[0].parse::<u64>(),
                f[1].parse::<u64>(),
                f[2].parse::<f64>(),
            )
        });
        match parsed {
            Some((Ok(step), Ok(atoms), Ok(m))) => {
                if rows.last().is_none_or(|r| r.0 < step) {
                    rows.push((step, atoms, m));
                }
            }
            _ => in_table = false,
        }
    }
    rows
}

/// Runs a silo case in LIGGGHTS from the native settled packing and writes
/// `OUT/<case>/liggghts/` through the same analysis as the native backend.
pub fn run_silo_case(
    case: &Case,
    opts: &crate::options::RunOptions,
    ranks: usize,
    timeout: Duration,
) -> Result<PathBuf> {
    run_silo(case, opts, ranks, timeout, false)
}

/// The silo case with the fill run in LIGGGHTS too (`--backend liggghts-fill`), into
/// `OUT/<case>/liggghts-fill/`.
pub fn run_silo_case_with_fill(
    case: &Case,
    opts: &crate::options::RunOptions,
    ranks: usize,
    timeout: Duration,
) -> Result<PathBuf> {
    run_silo(case, opts, ranks, timeout, true)
}

fn run_silo(
    case: &Case,
    opts: &crate::options::RunOptions,
    ranks: usize,
    timeout: Duration,
    own_fill: bool,
) -> Result<PathBuf> {
    let backend = if own_fill {
        "liggghts-fill"
    } else {
        "liggghts"
    };
    use crate::backend::native_dem::settled_packing;
    use crate::case::{materials, silo_specs};
    use crate::dem::silo::EndReason;
    use crate::output::progress::ProgressUi;
    use crate::result::particles::{SiloObservables, SiloRun, write_silo_result};
    if case.file.scene != Scene::Silo {
        bail!(
            "{}: the LIGGGHTS silo driver needs scene = \"silo\"",
            case.source
        );
    }
    let bin_check = find_binary()?;
    let (spec, fill_spec, dspec, _) = silo_specs(case);
    let mut ui = ProgressUi::new(opts.quiet, &format!("{} ({backend})", case.name));
    let (mut packing, mut fill) = if own_fill {
        let lattice = spec.lattice();
        let info = crate::result::FillInfo {
            friction: fill_spec.friction,
            wall_friction: fill_spec.wall_friction,
            settled: false,
            settle_time: f64::NAN,
            relax_time: fill_spec.relax_time,
            kinetic_energy_per_particle: f64::NAN,
            steps: 0,
            cache_file: String::new(),
            reused_from_cache: false,
            packing_file: None,
            packing_sha256: None,
        };
        (lattice, info)
    } else {
        crate::with_contact_models!(case.contact, |pair, wall| {
            settled_packing(
                case,
                opts,
                &spec,
                &fill_spec,
                &materials(case, pair, wall),
                &mut ui,
            )
        })?
    };
    let frame0 = ParticleFrame::from(&packing);
    let m0: f64 = packing.mass.iter().sum();
    let mut obs = SiloObservables::new(case, &spec);
    let steps_of = |t: f64| ((t / case.dt).round() as u64).max(1);
    let set = SiloDeckSettings {
        stop_mass: (1.0 - dspec.stop_fraction.min(0.999)) * m0,
        max_time: dspec.max_time,
        chunk_steps: steps_of(dspec.stall_time),
        thermo_every: steps_of(0.02),
        dump_every: steps_of(dspec.sample_interval),
        slab_y: obs.slab_y(),
        // the native run's snapshot interval: T_d / 80 estimated from Beverloo
        snapshot_every: steps_of(
            crate::result::particles::beverloo_reduced(case, &spec)
                .map(|r| m0 / spec.reference_mass() / r / 80.0)
                .unwrap_or(200.0 / 80.0),
        ),
        stress_every: steps_of(dspec.sample_interval) * dspec.stress_every.max(1),
        ranks,
    };
    let work = opts.out.join(&case.name).join(format!("{backend}.work"));
    if work.exists() {
        std::fs::remove_dir_all(&work)?;
    }
    let deck = if own_fill {
        let fset = FillDeckSettings {
            fill_friction: (fill_spec.friction, fill_spec.wall_friction),
            min_time: fill_spec.min_time,
            max_time: fill_spec.max_time,
            ke_tol: fill_spec.ke_tol,
            check_steps: 500,
            relax_time: fill_spec.relax_time,
        };
        write_fill_deck(case, &spec, &frame0, &work, &fset, &set)?
    } else {
        write_silo_deck(case, &spec, &frame0, &work, &set)?
    };
    let t0 = std::time::Instant::now();
    let end_steps = steps_of(dspec.max_time) as f64;
    let log = run_deck_with(&deck, timeout, ranks, &mut |line| {
        if let Some(step) = line
            .split_whitespace()
            .next()
            .and_then(|w| w.parse::<f64>().ok())
        {
            let atoms = line
                .split_whitespace()
                .nth(1)
                .and_then(|w| w.parse::<usize>().ok())
                .unwrap_or(0);
            // the mass left (thermo column 3) against the stop mass, or the time
            let mass = line
                .split_whitespace()
                .nth(2)
                .and_then(|w| w.parse::<f64>().ok());
            let mut p = crate::dem::silo::Progress::of_time(
                "liggghts",
                step * case.dt,
                end_steps * case.dt,
                atoms,
                step as u64,
            );
            if let Some(m) = mass.filter(|m| m.is_finite()) {
                p.done = p
                    .done
                    .max(((m0 - m) / (m0 - set.stop_mass).max(1e-300)).clamp(0.0, 1.0));
            }
            ui.update(p);
        }
    })?;
    let wall_discharge = t0.elapsed().as_secs_f64();
    ui.finish();
    let text = std::fs::read_to_string(&log)?;
    if own_fill {
        packing = read_liggghts_fill(case, &work, &text, &mut fill, fill_spec.ke_tol)?;
    }
    let rows = parse_thermo_mass(&text);
    if rows.len() < 2 {
        bail!(
            "{}: no thermo rows with the mass left; the run did not start (log: {})",
            deck.input.display(),
            log.display()
        );
    }
    let (events, particle_steps) = discharge_events(&rows, case.dt);
    sample_with_contacts(&mut obs, &deck, case.dt)?;
    let snap = work.join("snap.txt");
    if snap.exists() {
        for f in parse_dump(&snap, case.dt)? {
            obs.snapshot(&f);
        }
    }
    let last = rows.last().unwrap();
    let end_reason = if last.2 < set.stop_mass {
        EndReason::StopFraction
    } else if last.0 as f64 >= end_steps {
        EndReason::MaxTime
    } else {
        EndReason::Stalled
    };
    let extra = liggghts_summary_keys(&text, &bin_check, ranks, set.thermo_every as f64 * case.dt);
    let run = SiloRun {
        backend: if own_fill {
            "liggghts-fill"
        } else {
            "liggghts"
        },
        packing,
        fill,
        events,
        end_reason,
        end_time: last.0 as f64 * case.dt,
        steps: last.0,
        neighbor_rebuilds: None,
        contact_selections: None,
        threads: ranks,
        wall_seconds_fill: 0.0,
        wall_seconds_discharge: wall_discharge,
        particle_steps,
        observables: obs,
        warnings: tangential_cap_warning(case)
            .into_iter()
            .chain(std::iter::once(if own_fill {
            "the fill ran in LIGGGHTS from the native fill's lattice (same start, same fill procedure)".into()
        } else {
            "the fill is the native one (same settled packing); LIGGGHTS runs the discharge only"
                .into()
        }))
        .collect(),
        extra,
        keep: std::iter::once(deck.input.clone())
            .chain([
                log.clone(),
                work.join("plate.stl"),
                write_allrun(&work, &deck, ranks)?,
            ])
            .chain(
                ["packing.data", "lattice.data"]
                    .iter()
                    .map(|f| work.join(f))
                    .filter(|p| p.exists()),
            )
            .chain(
                SIDE_WALLS
                    .iter()
                    .map(|w| work.join(format!("{w}.stl")))
                    .filter(|p| p.exists()),
            )
            .collect(),
    };
    let dir = write_silo_result(case, opts, &spec, run)?;
    std::fs::remove_dir_all(&work)?;
    Ok(dir)
}

/// Feeds the analysis frames of a discharge to `obs`: the slab dump's frames, where a
/// stress dump exists at the same step its frame of every particle with the step's contacts
/// instead (same slab particles, plus the partners and the contacts the stress needs).
fn sample_with_contacts(
    obs: &mut crate::result::particles::SiloObservables,
    deck: &Deck,
    dt: f64,
) -> Result<()> {
    use super::lammps_format::{DumpReader, gran_local_contacts, particle_frame};
    let full_path = deck.dir.join("stress_particles.txt");
    let mut stress = if full_path.exists() {
        Some((
            DumpReader::open(&full_path)?,
            DumpReader::open(&deck.dir.join("pairs.txt"))?,
            DumpReader::open(&deck.dir.join("walls.txt"))?,
        ))
    } else {
        None
    };
    let mut next_full: Option<ParticleFrame> = None;
    let read_full =
        |st: &mut (DumpReader, DumpReader, DumpReader)| -> Result<Option<ParticleFrame>> {
            let Some(raw) = st.0.next_frame()? else {
                return Ok(None);
            };
            let (Some(pairs), Some(walls)) = (st.1.next_frame()?, st.2.next_frame()?) else {
                bail!(
                    "{}: the contact dumps end before the particle dump",
                    full_path.display()
                );
            };
            if pairs.step != raw.step || walls.step != raw.step {
                bail!(
                    "{}: step {} of the particle dump meets steps {} and {} of pairs.txt and walls.txt",
                    full_path.display(),
                    raw.step,
                    pairs.step,
                    walls.step
                );
            }
            let mut f = particle_frame(&raw, dt, &full_path)?;
            f.contacts = Some(gran_local_contacts(&f, &pairs, &walls, &full_path)?);
            Ok(Some(f))
        };
    if let Some(st) = stress.as_mut() {
        next_full = read_full(st)?;
    }
    for f in parse_dump(&deck.dump, dt)? {
        let step = (f.time / dt).round() as u64;
        let full_step = |g: &ParticleFrame| (g.time / dt).round() as u64;
        while let (Some(st), Some(g)) = (stress.as_mut(), next_full.as_ref()) {
            if full_step(g) >= step {
                break;
            }
            next_full = read_full(st)?;
        }
        match next_full.take() {
            Some(g) if full_step(&g) == step => {
                obs.sample(&g);
                if let Some(st) = stress.as_mut() {
                    next_full = read_full(st)?;
                }
            }
            other => {
                next_full = other;
                obs.sample(&f);
            }
        }
    }
    Ok(())
}

/// The packing LIGGGHTS settled (`packing.txt`, last frame) and the fill's bookkeeping from
/// the deck's `silo-verify: settled at step N ... ke` line.
fn read_liggghts_fill(
    case: &Case,
    work: &Path,
    log: &str,
    fill: &mut crate::result::FillInfo,
    ke_tol: f64,
) -> Result<crate::dem::Particles> {
    let frames = parse_dump(&work.join("packing.txt"), case.dt)?;
    let f = frames.last().context("packing.txt holds no frame")?;
    let mut packing = crate::dem::Particles::default();
    for p in 0..f.len() {
        packing.push(
            f.id[p],
            f.pos[p],
            f.vel[p],
            f.omega[p],
            f.radius[p],
            f.mass[p],
        );
    }
    if let Some(line) = log
        .lines()
        .find(|l| l.starts_with("silo-verify: settled at step"))
    {
        let w: Vec<&str> = line.split_whitespace().collect();
        fill.settle_time = w
            .get(4)
            .and_then(|x| x.parse::<f64>().ok())
            .unwrap_or(f64::NAN)
            * case.dt;
        fill.kinetic_energy_per_particle =
            w.last().and_then(|x| x.parse().ok()).unwrap_or(f64::NAN);
        // the loop also falls through to this line when max_time ran out
        fill.settled = fill.kinetic_energy_per_particle < ke_tol;
    }
    Ok(packing)
}

/// Discharge events at thermo resolution (time in sqrt(d/g), the mass that left between
/// two rows) and the particle-steps, from `(step, atoms, mass)` rows.
fn discharge_events(rows: &[(u64, u64, f64)], dt: f64) -> (Vec<(f64, f64)>, u64) {
    let mut events = Vec::new();
    let mut particle_steps = 0u64;
    for w in rows.windows(2) {
        let dm = w[0].2 - w[1].2;
        if dm > 0.0 {
            events.push((w[1].0 as f64 * dt, dm));
        }
        particle_steps += w[0].1 * (w[1].0 - w[0].0);
    }
    (events, particle_steps)
}

/// LIGGGHTS' own keys in the summary: version, binary, ranks, deck, time resolution.
fn liggghts_summary_keys(
    log: &str,
    bin: &Path,
    ranks: usize,
    resolution: f64,
) -> serde_json::Map<String, serde_json::Value> {
    let mut extra = serde_json::Map::new();
    extra.insert(
        "liggghts_version".into(),
        version_of_log(log).unwrap_or_default().into(),
    );
    extra.insert("liggghts_binary".into(), bin.display().to_string().into());
    extra.insert("liggghts_ranks".into(), ranks.into());
    extra.insert("deck".into(), "in.deck".into());
    extra.insert("discharge_time_resolution".into(), resolution.into());
    extra
}

#[cfg(test)]
mod tests {
    use super::*;

    const LOG: &str = "LIGGGHTS (Version LIGGGHTS-PUBLIC 3.8.0, compiled 2022)\n\
Step Atoms c_mt \n       0     1200         1200 \n      64     1200         1200 \n     128     1199         1199 \n\
Loop time of 0.29 on 1 procs for 128 steps with 1199 atoms\n\
Step Atoms c_mt \n     128     1199         1199 \n     192     1197         1197 \n\
Loop time of 0.1 on 1 procs for 64 steps with 1197 atoms\n";

    #[test]
    fn thermo_rows_skip_the_repeated_first_row_of_each_chunk() {
        let rows = parse_thermo_mass(LOG);
        assert_eq!(
            rows,
            vec![
                (0, 1200, 1200.0),
                (64, 1200, 1200.0),
                (128, 1199, 1199.0),
                (192, 1197, 1197.0)
            ]
        );
        assert_eq!(loop_time(LOG), Some((0.29, 128, 1199)));
        assert!(version_of_log(LOG).unwrap().contains("3.8.0"));
    }

    #[test]
    fn dump_parser_reads_frames_and_rejects_garbage() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("dump.txt");
        std::fs::write(&p, "ITEM: TIMESTEP\n100\nITEM: NUMBER OF ATOMS\n1\nITEM: BOX BOUNDS ff ff ff\n0 1\n0 1\n0 1\nITEM: ATOMS id type x y z vx vy vz omegax omegay omegaz radius mass\n3 1 0.5 0.5 0.5 1 0 -2 0 0 0 0.5 1\n").unwrap();
        let f = parse_dump(&p, 0.01).unwrap();
        assert_eq!(f.len(), 1);
        assert!((f[0].time - 1.0).abs() < 1e-12 && f[0].id == vec![2] && f[0].vel[0].z == -2.0);
        std::fs::write(&p, "ITEM: TIMESTEP\n100\nITEM: NUMBER OF ATOMS\n1\nITEM: ATOMS id type x y z vx vy vz omegax omegay omegaz radius mass\n3 1 x 0.5 0.5 1 0 -2 0 0 0 0.5 1\n").unwrap();
        let e = parse_dump(&p, 0.01).unwrap_err().to_string();
        assert!(e.contains("dump.txt") && e.contains("line 6"), "{e}");
    }

    #[test]
    fn missing_binary_error_says_how_to_install() {
        let e = find_binary_from(Some("/nonexistent/liggghts".into()), "".into())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("LIGGGHTS=/nonexistent/liggghts") && e.contains("unset it"),
            "{e}"
        );
        let e = find_binary_from(None, "/nonexistent-dir".into())
            .unwrap_err()
            .to_string();
        assert!(e.contains("apt-get install -y liggghts"), "{e}");
    }
}
