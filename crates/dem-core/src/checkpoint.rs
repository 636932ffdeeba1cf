//! Whole-state checkpoints in a plain binary format that can hold no code:
//!
//! ```text
//! magic "JAMRHEO\0" | version u32 | payload length u64 | payload | FNV-1a-64 of payload
//! ```
//! All numbers little-endian. The payload holds the configuration, the step
//! counters, the Lees-Edwards offset, every per-particle array, the forces and
//! torques of the last step (velocity Verlet needs them), the nonzero tangential
//! histories by particle pair, and the samples. A restarted run continues
//! bitwise identically; a truncated, corrupted or foreign file is refused.

use crate::config::{ContactModel, Damping, SimConfig};
use crate::contact::Material;
use crate::error::{DemError, Result};
use crate::lees_edwards::ShearBox;
use crate::math::{Real, Vector};
use crate::observe::Sample;
use crate::particles::Particles;
use crate::simulation::{Restored, Simulation};
use std::path::Path;

const MAGIC: &[u8; 8] = b"JAMRHEO\0";
const VERSION: u32 = 1;

/// FNV-1a-64 offset basis: the hash of no bytes.
pub const FNV1A_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;

/// FNV-1a-64 continued over `bytes` from the hash `h` (start at
/// [`FNV1A_OFFSET`]). The one implementation: checkpoints and
/// `Simulation::state_hash` both use it.
pub fn fnv1a_extend(mut h: u64, bytes: &[u8]) -> u64 {
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

fn fnv1a(bytes: &[u8]) -> u64 {
    fnv1a_extend(FNV1A_OFFSET, bytes)
}

#[derive(Default)]
struct Writer(Vec<u8>);

impl Writer {
    fn u64(&mut self, v: u64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f64(&mut self, v: Real) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn vecs(&mut self, a: &[Vector]) {
        self.u64(a.len() as u64);
        for v in a {
            self.f64(v.x);
            self.f64(v.y);
            self.f64(v.z);
        }
    }
    fn reals(&mut self, a: &[Real]) {
        self.u64(a.len() as u64);
        for &v in a {
            self.f64(v);
        }
    }
}

struct Reader<'a> {
    b: &'a [u8],
    pos: usize,
}

impl Reader<'_> {
    fn take(&mut self, n: usize) -> Result<&[u8]> {
        if self.pos + n > self.b.len() {
            return Err(DemError::Checkpoint("payload ends early".into()));
        }
        let s = &self.b[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }
    fn u64(&mut self) -> Result<u64> {
        Ok(u64::from_le_bytes(
            self.take(8)?.try_into().unwrap_or([0; 8]),
        ))
    }
    fn f64(&mut self) -> Result<Real> {
        Ok(f64::from_le_bytes(
            self.take(8)?.try_into().unwrap_or([0; 8]),
        ))
    }
    fn len(&mut self, max: usize) -> Result<usize> {
        let n = self.u64()? as usize;
        if n > max {
            return Err(DemError::Checkpoint(format!(
                "array length {n} exceeds the {max} the file can hold"
            )));
        }
        Ok(n)
    }
    fn vecs(&mut self, expect: usize) -> Result<Vec<Vector>> {
        let n = self.len(self.b.len() / 24)?;
        if n != expect {
            return Err(DemError::Checkpoint(format!(
                "array of {n} vectors, expected {expect}"
            )));
        }
        (0..n)
            .map(|_| Ok(Vector::new(self.f64()?, self.f64()?, self.f64()?)))
            .collect()
    }
    fn reals(&mut self) -> Result<Vec<Real>> {
        let n = self.len(self.b.len() / 8)?;
        (0..n).map(|_| self.f64()).collect()
    }
}

/// The configuration in format version 1: every field in `SimConfig` order,
/// the two enums as a tag (then the damping's value). `SimConfig` is
/// destructured without `..`, so a new field does not compile until it is
/// written here (and `read_config` builds the struct by name, so it must be
/// read too); `every_field_round_trips` then checks the pair.
fn write_config(w: &mut Writer, c: &SimConfig) {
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
    } = *c;
    w.u64(n as u64);
    w.f64(phi);
    w.f64(polydispersity);
    w.f64(diameter);
    w.f64(density);
    w.u64(match contact {
        ContactModel::Hooke => 0,
        ContactModel::Hertz => 1,
    });
    w.f64(kn);
    w.f64(kt_over_kn);
    match damping {
        Damping::Restitution(e) => {
            w.u64(0);
            w.f64(e);
        }
        Damping::GammaN(g) => {
            w.u64(1);
            w.f64(g);
        }
    }
    w.f64(gamma_t);
    w.f64(mu);
    w.f64(shear_rate);
    w.f64(dt_over_tc);
    w.f64(skin);
    w.f64(hertz_ref_overlap);
    w.u64(sample_interval);
    w.f64(max_overlap);
    w.u64(seed);
    w.u64(threads as u64);
    w.u64(clamp_normal_force as u64);
}

fn read_config(r: &mut Reader) -> Result<SimConfig> {
    let n = r.u64()? as usize;
    let phi = r.f64()?;
    let polydispersity = r.f64()?;
    let diameter = r.f64()?;
    let density = r.f64()?;
    let contact = match r.u64()? {
        0 => ContactModel::Hooke,
        1 => ContactModel::Hertz,
        k => {
            return Err(DemError::Checkpoint(format!(
                "unknown contact model tag {k}"
            )))
        }
    };
    let kn = r.f64()?;
    let kt_over_kn = r.f64()?;
    let damping = match r.u64()? {
        0 => Damping::Restitution(r.f64()?),
        1 => Damping::GammaN(r.f64()?),
        k => return Err(DemError::Checkpoint(format!("unknown damping tag {k}"))),
    };
    let c = SimConfig {
        n,
        phi,
        polydispersity,
        diameter,
        density,
        contact,
        kn,
        kt_over_kn,
        damping,
        gamma_t: r.f64()?,
        mu: r.f64()?,
        shear_rate: r.f64()?,
        dt_over_tc: r.f64()?,
        skin: r.f64()?,
        hertz_ref_overlap: r.f64()?,
        sample_interval: r.u64()?,
        max_overlap: r.f64()?,
        seed: r.u64()?,
        threads: r.u64()? as usize,
        clamp_normal_force: r.u64()? != 0,
    };
    c.validate()
        .map_err(|e| DemError::Checkpoint(format!("stored configuration is invalid: {e}")))?;
    Ok(c)
}

impl Simulation {
    pub fn checkpoint_bytes(&self) -> Vec<u8> {
        let mut w = Writer::default();
        write_config(&mut w, &self.config);
        w.u64(self.step);
        w.f64(self.time);
        w.f64(self.strain);
        w.f64(self.bx.l.x);
        w.f64(self.bx.l.y);
        w.f64(self.bx.l.z);
        w.f64(self.bx.offset);
        let p = &self.particles;
        w.reals(&p.radius.iter().map(|r| 2.0 * r).collect::<Vec<_>>());
        w.vecs(&p.x);
        w.vecs(&p.v);
        w.vecs(&p.w);
        w.vecs(&p.f);
        w.vecs(&p.torque);
        let hist = self.nlist.contact_histories();
        w.u64(hist.len() as u64);
        for (i, j, u) in hist {
            w.u64(((i as u64) << 32) | j as u64);
            w.f64(u.x);
            w.f64(u.y);
            w.f64(u.z);
        }
        w.u64(self.samples.len() as u64);
        for s in &self.samples {
            for v in s.to_row() {
                w.f64(v);
            }
        }
        let payload = w.0;
        let mut out = Vec::with_capacity(payload.len() + 28);
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&VERSION.to_le_bytes());
        out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        out.extend_from_slice(&payload);
        out.extend_from_slice(&fnv1a(&payload).to_le_bytes());
        out
    }

    pub fn from_checkpoint_bytes(bytes: &[u8]) -> Result<Self> {
        if bytes.len() < 8 || &bytes[..8] != MAGIC {
            return Err(DemError::Checkpoint(
                "not a jamrheo checkpoint (bad magic)".into(),
            ));
        }
        if bytes.len() < 20 {
            return Err(DemError::Checkpoint("truncated header".into()));
        }
        let version = u32::from_le_bytes(bytes[8..12].try_into().unwrap_or([0; 4]));
        if version != VERSION {
            return Err(DemError::Checkpoint(format!(
                "format version {version}, this build reads {VERSION}"
            )));
        }
        let len = u64::from_le_bytes(bytes[12..20].try_into().unwrap_or([0; 8])) as usize;
        if bytes.len() != 20usize.saturating_add(len).saturating_add(8) {
            return Err(DemError::Checkpoint(format!(
                "truncated or padded: {} bytes, header says {}",
                bytes.len(),
                len + 28
            )));
        }
        let payload = &bytes[20..20 + len];
        let stored = u64::from_le_bytes(bytes[20 + len..].try_into().unwrap_or([0; 8]));
        if stored != fnv1a(payload) {
            return Err(DemError::Checkpoint(
                "checksum mismatch: the file is corrupted".into(),
            ));
        }
        let mut r = Reader { b: payload, pos: 0 };
        let config = read_config(&mut r)?;
        let material = Material::from_config(&config)?;
        let step = r.u64()?;
        let time = r.f64()?;
        let strain = r.f64()?;
        let l = Vector::new(r.f64()?, r.f64()?, r.f64()?);
        let offset = r.f64()?;
        let diameters = r.reals()?;
        if diameters.len() != config.n || diameters.iter().any(|d| !(*d > 0.0 && d.is_finite())) {
            return Err(DemError::Checkpoint(
                "particle diameters do not match the configuration".into(),
            ));
        }
        let mut p = Particles::new(&diameters, config.density);
        if !(l.is_finite() && l.min_element() > 0.0 && offset.is_finite()) {
            return Err(DemError::Checkpoint(
                "box lengths and offset must be positive and finite".into(),
            ));
        }
        crate::simulation::check_given_box(&config, l, &p)
            .map_err(|e| DemError::Checkpoint(format!("impossible box: {e}")))?;
        let n = config.n;
        p.x = r.vecs(n)?;
        p.v = r.vecs(n)?;
        p.w = r.vecs(n)?;
        let f = r.vecs(n)?;
        let torque = r.vecs(n)?;
        let nh = r.len(payload.len() / 32)?;
        let mut hist = Vec::with_capacity(nh);
        for _ in 0..nh {
            let ij = r.u64()?;
            let (i, j) = ((ij >> 32) as u32, ij as u32);
            if i as usize >= n || j as usize >= n || i >= j {
                return Err(DemError::Checkpoint(format!(
                    "history for an impossible pair ({i}, {j})"
                )));
            }
            hist.push((i, j, Vector::new(r.f64()?, r.f64()?, r.f64()?)));
        }
        let ns = r.len(payload.len() / (8 * Sample::ROW_LEN))?;
        let mut samples = Vec::with_capacity(ns);
        for _ in 0..ns {
            let row: Vec<Real> = (0..Sample::ROW_LEN)
                .map(|_| r.f64())
                .collect::<Result<_>>()?;
            samples.push(
                Sample::from_row(&row)
                    .ok_or_else(|| DemError::Checkpoint("bad sample row".into()))?,
            );
        }
        if r.pos != payload.len() {
            return Err(DemError::Checkpoint("trailing bytes in payload".into()));
        }
        let bx = ShearBox {
            l,
            rate: config.shear_rate,
            offset,
        };
        let saved = Restored {
            step,
            time,
            strain,
            force: f,
            torque,
            histories: hist,
            samples,
        };
        Simulation::assemble(config, material, p, bx, Some(saved))
    }

    pub fn save_checkpoint(&self, path: impl AsRef<Path>) -> Result<()> {
        // Write then rename, so a crash never leaves half a checkpoint behind.
        let path = path.as_ref();
        let tmp = path.with_extension("tmp");
        std::fs::write(&tmp, self.checkpoint_bytes())?;
        std::fs::rename(&tmp, path)?;
        Ok(())
    }

    pub fn load_checkpoint(path: impl AsRef<Path>) -> Result<Self> {
        Self::from_checkpoint_bytes(&std::fs::read(path)?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::FIELDS;

    fn round_trip(c: &SimConfig) -> SimConfig {
        let mut w = Writer::default();
        write_config(&mut w, c);
        let mut r = Reader { b: &w.0, pos: 0 };
        let back = read_config(&mut r).expect("a valid configuration reads back");
        assert_eq!(
            r.pos,
            w.0.len(),
            "read_config reads what write_config wrote"
        );
        back
    }

    /// Every field set away from its default (no `..`: a new field must be
    /// given here), written and read back.
    #[test]
    fn every_field_round_trips() {
        let d = SimConfig::default();
        for damping in [Damping::GammaN(0.25), Damping::Restitution(0.9)] {
            let c = SimConfig {
                n: 777,
                phi: 0.55,
                polydispersity: 0.2,
                diameter: 1.5,
                density: 2.5,
                contact: ContactModel::Hertz,
                kn: 3.0,
                kt_over_kn: 0.5,
                damping,
                gamma_t: 0.125,
                mu: 0.75,
                shear_rate: -2e-4,
                dt_over_tc: 0.03,
                skin: 0.2,
                hertz_ref_overlap: 0.02,
                sample_interval: 7,
                max_overlap: 0.4,
                seed: 99,
                threads: 3,
                clamp_normal_force: true,
            };
            let (cv, dv) = (c.values(), d.values());
            assert_eq!(cv.len(), FIELDS.len());
            for ((name, v), (_, dflt)) in cv.iter().zip(&dv) {
                // The damping is one field spelled as two keywords: one differs.
                if !matches!(*name, "restitution" | "gamma_n") {
                    assert_ne!(v, dflt, "`{name}` is not set away from its default");
                }
            }
            assert_ne!(c.damping, d.damping);
            assert_eq!(round_trip(&c), c);
        }
        assert_eq!(round_trip(&d), d);
    }

    /// Format version 1 is unchanged: the default configuration encodes to
    /// the 21 words (n, phi, ..., clamp_normal_force; the enums as tags) it
    /// always did. The hash was computed independently, from that layout.
    #[test]
    fn config_encoding_is_version_1() {
        let mut w = Writer::default();
        write_config(&mut w, &SimConfig::default());
        assert_eq!(VERSION, 1);
        assert_eq!(w.0.len(), 21 * 8);
        assert_eq!(fnv1a(&w.0), 0x61f4_5fd8_fb61_c335);
    }

    #[test]
    fn fnv1a_known_values() {
        // Published FNV-1a-64 test vectors.
        assert_eq!(fnv1a(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a(b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(fnv1a_extend(fnv1a(b"fo"), b"obar"), fnv1a(b"foobar"));
    }
}
