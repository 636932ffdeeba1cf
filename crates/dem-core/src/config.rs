//! What a run is: every parameter of the model with the paper's defaults
//! (d = rho_s = k_n = 1, so the dimensionless shear rate equals `shear_rate`),
//! and its validation. Derived contact constants live in [`crate::contact::Material`].

// `!(x > 0.0)` on purpose throughout: unlike `x <= 0.0` it also catches NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use crate::error::{DemError, Result};
use crate::math::Real;

/// Normal-force shape function f(delta/d) of Eqs. 1-2.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ContactModel {
    /// Linear spring-dashpot, f = 1.
    Hooke,
    /// Hertzian, f = sqrt(delta / d_ij) with d_ij = 4 R_eff (= d for equal spheres).
    Hertz,
}

impl ContactModel {
    pub fn name(self) -> &'static str {
        match self {
            ContactModel::Hooke => "hooke",
            ContactModel::Hertz => "hertz",
        }
    }
    pub fn from_name(s: &str) -> Result<Self> {
        match s {
            "hooke" | "lsd" | "linear" => Ok(ContactModel::Hooke),
            "hertz" => Ok(ContactModel::Hertz),
            _ => Err(DemError::param("contact", s, "expected 'hooke' or 'hertz'")),
        }
    }
}

/// How the normal damping is specified.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Damping {
    /// Coefficient of restitution e in (0, 1]; gamma_n follows from it (see `Material`).
    Restitution(Real),
    /// gamma_n directly (per unit effective mass, as in Eq. 1 and LAMMPS), >= 0.
    GammaN(Real),
}

/// Every field must also be listed in [`FIELDS`] and [`SimConfig::values`]
/// (a compile error until it is) and in [`SimConfig::set`] (a test fails).
#[derive(Clone, Debug, PartialEq)]
pub struct SimConfig {
    /// Number of spheres.
    pub n: usize,
    /// Solid volume fraction.
    pub phi: Real,
    /// Relative half-width w of the uniform diameter distribution d in [1-w, 1+w] (0 = monodisperse).
    pub polydispersity: Real,
    /// Mean diameter (length unit).
    pub diameter: Real,
    /// Solid density rho_s.
    pub density: Real,
    pub contact: ContactModel,
    /// Normal stiffness k_n.
    pub kn: Real,
    /// k_t / k_n (paper: 2/7).
    pub kt_over_kn: Real,
    pub damping: Damping,
    /// Tangential damping gamma_t (per unit effective mass; paper: 0).
    pub gamma_t: Real,
    /// Interparticle friction coefficient.
    pub mu: Real,
    /// Imposed shear rate d v_x / d z.
    pub shear_rate: Real,
    /// Time step as a fraction of the binary collision time t_c (paper-style default 1/50).
    pub dt_over_tc: Real,
    /// Verlet skin as a fraction of the mean diameter.
    pub skin: Real,
    /// Hertz only: overlap delta/d of the reference collision that defines t_c (and e).
    pub hertz_ref_overlap: Real,
    /// Steps between observations.
    pub sample_interval: u64,
    /// A run stops with `Unstable` when any overlap exceeds this fraction of the pair diameter.
    pub max_overlap: Real,
    pub seed: u64,
    /// Worker threads (0 = all cores). Never changes the answer.
    pub threads: usize,
    /// Clamp the normal force at zero so the dashpot never pulls. Off by default
    /// (Eq. 1 and LAMMPS do not clamp, and the paper's e(gamma_n) assumes no
    /// clamp); on, Coulomb's law holds for impulses exactly (see the tests).
    pub clamp_normal_force: bool,
}

/// What kind of value a configuration keyword takes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// A non-negative integer.
    Int,
    /// A real number.
    Float,
    Bool,
    /// A name (`contact`: "hooke" or "hertz").
    Str,
    /// A real number or none (`restitution`, `gamma_n`: give at most one).
    OptFloat,
}

impl Kind {
    pub fn name(self) -> &'static str {
        match self {
            Kind::Int => "int",
            Kind::Float => "float",
            Kind::Bool => "bool",
            Kind::Str => "str",
            Kind::OptFloat => "optional float",
        }
    }
}

/// One value of a configuration keyword.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Value {
    Int(u64),
    Float(Real),
    Bool(bool),
    Str(&'static str),
    /// An `OptFloat` that is not given.
    None,
}

impl std::fmt::Display for Value {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Value::Int(i) => write!(f, "{i}"),
            Value::Float(x) => write!(f, "{x}"),
            Value::Bool(b) => write!(f, "{b}"),
            Value::Str(s) => write!(f, "{s}"),
            Value::None => write!(f, "None"),
        }
    }
}

/// One configuration keyword: the schema entry every binding, stub, checkpoint
/// and command line is derived from or checked against.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Field {
    pub name: &'static str,
    pub kind: Kind,
    /// The value in `SimConfig::default()` (checked by a test).
    pub default: Value,
    /// One line.
    pub doc: &'static str,
}

const fn field(name: &'static str, kind: Kind, default: Value, doc: &'static str) -> Field {
    Field {
        name,
        kind,
        default,
        doc,
    }
}

/// THE configuration schema: every keyword of a run, in `SimConfig` order.
/// `damping` is spelled as two keywords, `restitution` and `gamma_n` (at most
/// one given). [`SimConfig::values`] lists a configuration in this order and
/// destructures `SimConfig` exhaustively, so a new field does not compile
/// until it is listed there, and the tests then demand it here.
pub const FIELDS: &[Field] = &[
    field("n", Kind::Int, Value::Int(2000), "number of spheres"),
    field("phi", Kind::Float, Value::Float(0.60), "solid volume fraction"),
    field(
        "polydispersity",
        Kind::Float,
        Value::Float(0.0),
        "relative half-width w of the uniform diameter distribution d in [1-w, 1+w] (0 = monodisperse)",
    ),
    field("diameter", Kind::Float, Value::Float(1.0), "mean diameter (length unit)"),
    field("density", Kind::Float, Value::Float(1.0), "solid density rho_s"),
    field(
        "contact",
        Kind::Str,
        Value::Str("hooke"),
        "normal force law: 'hooke' (linear spring-dashpot) or 'hertz'",
    ),
    field("kn", Kind::Float, Value::Float(1.0), "normal stiffness k_n"),
    field("kt_over_kn", Kind::Float, Value::Float(2.0 / 7.0), "k_t / k_n (paper: 2/7)"),
    field(
        "restitution",
        Kind::OptFloat,
        Value::Float(0.7),
        "normal coefficient of restitution in (0, 1]; none when gamma_n is given",
    ),
    field(
        "gamma_n",
        Kind::OptFloat,
        Value::None,
        "normal damping per unit effective mass, instead of restitution",
    ),
    field(
        "gamma_t",
        Kind::Float,
        Value::Float(0.0),
        "tangential damping per unit effective mass (paper: 0)",
    ),
    field("mu", Kind::Float, Value::Float(0.5), "interparticle friction coefficient"),
    field("shear_rate", Kind::Float, Value::Float(1e-3), "imposed shear rate d v_x / d z"),
    field(
        "dt_over_tc",
        Kind::Float,
        Value::Float(1.0 / 50.0),
        "time step as a fraction of the binary collision time t_c",
    ),
    field(
        "skin",
        Kind::Float,
        Value::Float(0.1),
        "Verlet skin as a fraction of the mean diameter",
    ),
    field(
        "hertz_ref_overlap",
        Kind::Float,
        Value::Float(0.01),
        "Hertz only: overlap delta/d of the reference collision that defines t_c and e",
    ),
    field("sample_interval", Kind::Int, Value::Int(100), "steps between observations"),
    field(
        "max_overlap",
        Kind::Float,
        Value::Float(0.3),
        "a run stops as unstable when an overlap exceeds this fraction of the pair diameter",
    ),
    field("seed", Kind::Int, Value::Int(1), "seed of the random initial packing"),
    field(
        "threads",
        Kind::Int,
        Value::Int(1),
        "worker threads (0 = all cores); never changes the answer",
    ),
    field(
        "clamp_normal_force",
        Kind::Bool,
        Value::Bool(false),
        "clamp the normal force at zero so the dashpot never pulls",
    ),
];

/// The schema entry of a keyword.
pub fn field_named(name: &str) -> Option<&'static Field> {
    FIELDS.iter().find(|f| f.name == name)
}

impl SimConfig {
    /// Every keyword's value, in [`FIELDS`] order. Destructures `SimConfig`
    /// without `..`: a field added to the struct is a compile error here.
    pub fn values(&self) -> Vec<(&'static str, Value)> {
        let SimConfig {
            n,
            phi,
            polydispersity,
            diameter,
            density,
            contact,
            kn,
            kt_over_kn,
            damping,
            gamma_t,
            mu,
            shear_rate,
            dt_over_tc,
            skin,
            hertz_ref_overlap,
            sample_interval,
            max_overlap,
            seed,
            threads,
            clamp_normal_force,
        } = *self;
        let (restitution, gamma_n) = match damping {
            Damping::Restitution(e) => (Value::Float(e), Value::None),
            Damping::GammaN(g) => (Value::None, Value::Float(g)),
        };
        vec![
            ("n", Value::Int(n as u64)),
            ("phi", Value::Float(phi)),
            ("polydispersity", Value::Float(polydispersity)),
            ("diameter", Value::Float(diameter)),
            ("density", Value::Float(density)),
            ("contact", Value::Str(contact.name())),
            ("kn", Value::Float(kn)),
            ("kt_over_kn", Value::Float(kt_over_kn)),
            ("restitution", restitution),
            ("gamma_n", gamma_n),
            ("gamma_t", Value::Float(gamma_t)),
            ("mu", Value::Float(mu)),
            ("shear_rate", Value::Float(shear_rate)),
            ("dt_over_tc", Value::Float(dt_over_tc)),
            ("skin", Value::Float(skin)),
            ("hertz_ref_overlap", Value::Float(hertz_ref_overlap)),
            ("sample_interval", Value::Int(sample_interval)),
            ("max_overlap", Value::Float(max_overlap)),
            ("seed", Value::Int(seed)),
            ("threads", Value::Int(threads as u64)),
            ("clamp_normal_force", Value::Bool(clamp_normal_force)),
        ]
    }

    /// Sets one keyword (not validated). `restitution` and `gamma_n` each set
    /// the damping; `Value::None` for them leaves it alone. A value of the
    /// wrong kind, or an unknown name, is an error naming the keyword.
    pub fn set(&mut self, name: &'static str, v: Value) -> Result<()> {
        let bad = |why: &str| DemError::param(name, v, why.to_string());
        let size = |i: u64| usize::try_from(i).map_err(|_| bad("too large"));
        match (name, v) {
            ("n", Value::Int(i)) => self.n = size(i)?,
            ("phi", Value::Float(x)) => self.phi = x,
            ("polydispersity", Value::Float(x)) => self.polydispersity = x,
            ("diameter", Value::Float(x)) => self.diameter = x,
            ("density", Value::Float(x)) => self.density = x,
            ("contact", Value::Str(s)) => self.contact = ContactModel::from_name(s)?,
            ("kn", Value::Float(x)) => self.kn = x,
            ("kt_over_kn", Value::Float(x)) => self.kt_over_kn = x,
            ("restitution", Value::Float(x)) => self.damping = Damping::Restitution(x),
            ("gamma_n", Value::Float(x)) => self.damping = Damping::GammaN(x),
            ("restitution" | "gamma_n", Value::None) => {}
            ("gamma_t", Value::Float(x)) => self.gamma_t = x,
            ("mu", Value::Float(x)) => self.mu = x,
            ("shear_rate", Value::Float(x)) => self.shear_rate = x,
            ("dt_over_tc", Value::Float(x)) => self.dt_over_tc = x,
            ("skin", Value::Float(x)) => self.skin = x,
            ("hertz_ref_overlap", Value::Float(x)) => self.hertz_ref_overlap = x,
            ("sample_interval", Value::Int(i)) => self.sample_interval = i,
            ("max_overlap", Value::Float(x)) => self.max_overlap = x,
            ("seed", Value::Int(i)) => self.seed = i,
            ("threads", Value::Int(i)) => self.threads = size(i)?,
            ("clamp_normal_force", Value::Bool(b)) => self.clamp_normal_force = b,
            _ => {
                return Err(match field_named(name) {
                    Some(f) => bad(&format!("expected {}", f.kind.name())),
                    None => bad("unknown parameter"),
                })
            }
        }
        Ok(())
    }
}

/// Memory one particle needs, in bytes: the state arrays, the neighbour list
/// (pairs and tangential histories) and the preparation's temporaries.
/// Measured peak RSS: about 560 bytes per particle at phi = 0.5 (N = 50 000);
/// rounded up for the denser lists of packings near 0.74.
pub const BYTES_PER_PARTICLE: u64 = 600;

/// Bytes of memory available to a new run: `MemAvailable` of /proc/meminfo
/// (Linux), or None where it cannot be read (then no size is refused).
pub fn available_memory() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb.saturating_mul(1024))
}

/// Refuse a particle count whose state cannot fit in the available memory
/// (an allocation failure aborts the process; this is a named error instead).
pub fn check_memory(n: usize) -> Result<()> {
    let need = (n as u64).saturating_mul(BYTES_PER_PARTICLE);
    match available_memory() {
        Some(avail) if need > avail => Err(DemError::param(
            "n",
            n,
            format!(
                "does not fit in memory: about {:.3} GB needed ({BYTES_PER_PARTICLE} bytes per particle), {:.3} GB available",
                need as f64 / 1e9,
                avail as f64 / 1e9
            ),
        )),
        _ => Ok(()),
    }
}

/// Largest box side, in cutoffs (2 r_max + skin): beyond it the cell grid and
/// the positions' rounding (ulp(L) against the overlaps) stop being sane.
pub const MAX_BOX_CUTOFFS: Real = 1e6;

/// The one box-size refusal: a periodic box side `l` (called `label` in the
/// message, e.g. "L" or "L_x") must be at least `cells` cutoffs `reach` wide.
pub fn check_box_side(n: usize, label: &str, l: Real, cells: Real, reach: Real) -> Result<()> {
    if l < cells * reach {
        return Err(DemError::param(
            "n",
            n,
            format!("box too small for the cutoff: {label} = {l:.3} < {cells} x (2 r_max + skin) = {:.3}; use more particles", cells * reach),
        ));
    }
    Ok(())
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            n: 2000,
            phi: 0.60,
            polydispersity: 0.0,
            diameter: 1.0,
            density: 1.0,
            contact: ContactModel::Hooke,
            kn: 1.0,
            kt_over_kn: 2.0 / 7.0,
            damping: Damping::Restitution(0.7),
            gamma_t: 0.0,
            mu: 0.5,
            shear_rate: 1e-3,
            dt_over_tc: 1.0 / 50.0,
            skin: 0.1,
            hertz_ref_overlap: 0.01,
            sample_interval: 100,
            max_overlap: 0.3,
            seed: 1,
            threads: 1,
            clamp_normal_force: false,
        }
    }
}

/// Largest allowed dt / t_c whatever the damping: a backstop. The binding
/// limit is the fraction [`crate::stability::stability_safety`] of the
/// stability limit of [`crate::stability::stable_dt_over_tc`] (checked by
/// [`crate::stability::material`] for every new run), set from the measured
/// map in docs/stability.md ("Time step: the measured edge",
/// `bench/dt_stability.py`); for equal spheres it is below 1/5 at every
/// restitution (Hooke: 0.3 x 0.635 = 0.19 at e = 1; Hertz at the default
/// max_overlap: 0.5 x 0.21 = 0.11). 1/5 still caps what the map does not
/// cover (a Hertzian run with a small max_overlap, whose limit grows as
/// max_overlap^(-1/4)); it is not itself a measured edge, though no Hookean
/// edge at e >= 0.5 lies below 0.25 (1.25 x 1/5).
pub const MAX_DT_OVER_TC: Real = 0.2;

fn finite(name: &'static str, v: Real) -> Result<Real> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(DemError::param(name, v, "must be finite"))
    }
}

impl SimConfig {
    /// Checks every parameter's own domain (the box-size check needs the
    /// particles and is done when the box is built).
    pub fn validate(&self) -> Result<()> {
        if self.n < 2 {
            return Err(DemError::param("n", self.n, "need at least 2 particles"));
        }
        if self.n > u32::MAX as usize / 2 {
            return Err(DemError::param(
                "n",
                self.n,
                "too many particles for 32-bit indices",
            ));
        }
        check_memory(self.n)?;
        let phi = finite("phi", self.phi)?;
        if !(phi > 0.0 && phi < 0.74) {
            return Err(DemError::param("phi", phi, "must lie in (0, 0.74)"));
        }
        let w = finite("polydispersity", self.polydispersity)?;
        if !(0.0..=0.5).contains(&w) {
            return Err(DemError::param(
                "polydispersity",
                w,
                "relative half-width must lie in [0, 0.5]",
            ));
        }
        for (name, v) in [
            ("diameter", self.diameter),
            ("density", self.density),
            ("kn", self.kn),
        ] {
            if !(finite(name, v)? > 0.0) {
                return Err(DemError::param(name, v, "must be positive"));
            }
            // Masses go as density d^3 and times as sqrt(m / k_n): outside this
            // range they underflow to 0 (a 5e-324 diameter has radius 0) or overflow.
            if !(1e-100..=1e100).contains(&v) {
                return Err(DemError::param(
                    name,
                    v,
                    "must lie in [1e-100, 1e100] (derived masses and times would underflow or overflow)",
                ));
            }
        }
        if !(finite("kt_over_kn", self.kt_over_kn)? >= 0.0) {
            return Err(DemError::param(
                "kt_over_kn",
                self.kt_over_kn,
                "must be >= 0",
            ));
        }
        if self.kt_over_kn > 1.0 {
            // Above k_n the tangential-rotational mode outruns the normal one and
            // dt = t_c/50 no longer means what it says.
            return Err(DemError::param(
                "kt_over_kn",
                self.kt_over_kn,
                "must be <= 1 (stability of the tangential mode)",
            ));
        }
        match self.damping {
            Damping::Restitution(e) => {
                let e = finite("restitution", e)?;
                if !(e > 0.0 && e <= 1.0) {
                    return Err(DemError::param("restitution", e, "must lie in (0, 1]"));
                }
            }
            Damping::GammaN(g) => {
                if !(finite("gamma_n", g)? >= 0.0) {
                    return Err(DemError::param("gamma_n", g, "must be >= 0"));
                }
            }
        }
        if !(finite("gamma_t", self.gamma_t)? >= 0.0) {
            return Err(DemError::param("gamma_t", self.gamma_t, "must be >= 0"));
        }
        if !(finite("mu", self.mu)? >= 0.0) {
            return Err(DemError::param("mu", self.mu, "must be >= 0"));
        }
        finite("shear_rate", self.shear_rate)?;
        let f = finite("dt_over_tc", self.dt_over_tc)?;
        if !(f > 0.0) {
            return Err(DemError::param("dt_over_tc", f, "must be positive"));
        }
        if f > MAX_DT_OVER_TC && !crate::stability::dt_refusal_lifted() {
            return Err(DemError::param(
                "dt_over_tc",
                f,
                format!(
                    "time step beyond the stability limit (dt/t_c must be <= {MAX_DT_OVER_TC})"
                ),
            ));
        }
        let s = finite("skin", self.skin)?;
        if !(s > 0.0 && s <= 1.0) {
            return Err(DemError::param(
                "skin",
                s,
                "must lie in (0, 1] (fraction of the diameter)",
            ));
        }
        let h = finite("hertz_ref_overlap", self.hertz_ref_overlap)?;
        if !(h > 0.0 && h < 0.5) {
            return Err(DemError::param(
                "hertz_ref_overlap",
                h,
                "must lie in (0, 0.5)",
            ));
        }
        if self.sample_interval == 0 {
            return Err(DemError::param("sample_interval", 0, "must be at least 1"));
        }
        let m = finite("max_overlap", self.max_overlap)?;
        if !(m > 0.0 && m < 1.0) {
            return Err(DemError::param("max_overlap", m, "must lie in (0, 1)"));
        }
        if self.threads > 1024 {
            return Err(DemError::param(
                "threads",
                self.threads,
                "must be <= 1024 (0 = all cores)",
            ));
        }
        Ok(())
    }

    /// For a random initial state (`Simulation::new`): is the cubic box these
    /// parameters imply at least 3 cutoffs wide? Uses the expected volume of
    /// the diameter distribution, E[d^3] = d^3 (1 + w^2) for the uniform
    /// distribution of half-width w; `prepare` checks the drawn diameters again.
    pub fn check_random_box(&self) -> Result<()> {
        self.validate()?;
        let (d, w) = (self.diameter, self.polydispersity);
        let solid = self.n as Real * std::f64::consts::PI / 6.0 * d * d * d * (1.0 + w * w);
        let l = (solid / self.phi).cbrt();
        let reach = (1.0 + w) * d + self.skin * d;
        if !(l <= MAX_BOX_CUTOFFS * reach) {
            return Err(DemError::param(
                "phi",
                self.phi,
                format!(
                    "too dilute: the box side L = {l:.3e} would exceed {MAX_BOX_CUTOFFS:e} cutoffs"
                ),
            ));
        }
        check_box_side(self.n, "L", l, 3.0, reach)
    }

    /// True when the run needs tangential springs and rotation at all.
    pub fn frictional(&self) -> bool {
        self.mu > 0.0
    }
}
