//! Random initial states at any volume fraction up to 0.70.
//!
//! Random placement at phi = 0.6 overlaps badly, so the spheres are placed at
//! a reduced size (phi_0 = min(phi, 0.30)) and grown to full size in stages;
//! after each growth step a capped steepest descent on harmonic overlaps
//! (every move at most 5 % of a diameter) removes the overlaps it can. Above
//! random close packing some overlap must remain; the descent then stops when
//! it no longer makes progress. Finally the spheres are sorted by cell so that
//! neighbours sit close in memory, and given the linear streaming velocity.

use crate::config::SimConfig;
use crate::error::{DemError, Result};
use crate::lees_edwards::ShearBox;
use crate::math::{Real, Vector};
use crate::neighbor::NeighborList;
use crate::particles::Particles;
use crate::rng::Rng;

pub fn diameters(config: &SimConfig, rng: &mut Rng) -> Vec<Real> {
    let w = config.polydispersity;
    (0..config.n)
        .map(|_| config.diameter * (1.0 + w * (2.0 * rng.uniform() - 1.0)))
        .collect()
}

pub fn random_packing(config: &SimConfig) -> Result<(Particles, ShearBox)> {
    config.validate()?;
    if config.phi > 0.70 {
        return Err(DemError::param(
            "phi",
            config.phi,
            "random preparation is supported up to 0.70",
        ));
    }
    let mut rng = Rng::new(config.seed);
    let d = diameters(config, &mut rng);
    let solid: Real = d
        .iter()
        .map(|d| std::f64::consts::PI / 6.0 * d * d * d)
        .sum();
    let l = (solid / config.phi).cbrt();
    let mut bx = ShearBox::new(Vector::splat(l), 0.0);
    let mut p = Particles::new(&d, config.density);
    let reach_full = 2.0 * p.max_radius() + config.skin * config.diameter;
    crate::config::check_box_side(config.n, "L", l, 3.0, reach_full)?;
    for x in p.x.iter_mut() {
        *x = Vector::new(rng.uniform() * l, rng.uniform() * l, rng.uniform() * l);
    }
    let full_radius = p.radius.clone();
    let phi0 = config.phi.min(0.30);
    let stages = if config.phi > phi0 {
        (((config.phi - phi0) / 0.01).ceil() as usize).max(1)
    } else {
        0
    };
    for s in 0..=stages {
        let phi_s = if stages == 0 {
            config.phi
        } else {
            phi0 + (config.phi - phi0) * s as Real / stages as Real
        };
        let scale = (phi_s / config.phi).cbrt();
        for (r, r0) in p.radius.iter_mut().zip(&full_radius) {
            *r = r0 * scale;
        }
        let last = s == stages;
        relax(
            &mut p,
            &bx,
            if last { 1000 } else { 200 },
            if last { 0.01 } else { 0.02 },
            config.diameter,
        );
    }
    p.radius = full_radius;
    sort_by_cell(&mut p, &bx);
    // Start shearing from the linear streaming profile, at rest otherwise.
    bx.rate = config.shear_rate;
    for i in 0..p.len() {
        p.v[i] = Vector::new(bx.streaming_vx(p.x[i].z), 0.0, 0.0);
        p.w[i] = Vector::ZERO;
    }
    Ok((p, bx))
}

/// Capped steepest descent on E = sum (k/2) delta^2 until the largest overlap
/// is below `tol` (fraction of r_i + r_j), progress stalls, or `max_iter`.
fn relax(p: &mut Particles, bx: &ShearBox, max_iter: usize, tol: Real, diameter: Real) {
    // 0.3 mean diameters (an absolute 0.3 made a box of tiny spheres all skin).
    let skin = 0.3 * diameter;
    let mut nl = NeighborList::new(skin);
    nl.rebuild(p, bx, 0.0, false);
    let cap = 0.05 * 2.0 * p.radius.iter().cloned().fold(Real::INFINITY, Real::min);
    let mut prev_energy = Real::INFINITY;
    let mut dummy_v = Vector::ZERO;
    for it in 0..max_iter {
        p.f.iter_mut().for_each(|f| *f = Vector::ZERO);
        let mut max_ov: Real = 0.0;
        let mut energy = 0.0;
        for k in 0..nl.len() {
            let (i, j) = (nl.pi[k] as usize, nl.pj[k] as usize);
            let (d, _) = bx.separation(p.x[i], p.x[j]);
            let rs = p.radius[i] + p.radius[j];
            let r2 = d.length_squared();
            if r2 < rs * rs && r2 > 0.0 {
                let r = r2.sqrt();
                let delta = rs - r;
                max_ov = max_ov.max(delta / rs);
                energy += 0.5 * delta * delta;
                let f = d * (delta / r);
                p.f[i] += f;
                p.f[j] -= f;
            }
        }
        if max_ov < tol {
            break;
        }
        // Stalled above jamming: the packing cannot lose its overlaps.
        if it % 50 == 49 {
            if energy > 0.999 * prev_energy {
                break;
            }
            prev_energy = energy;
        }
        let mut max_drift: Real = 0.0;
        for i in 0..p.len() {
            // Step 0.1/k: stable for up to ~20 contacts of stiffness 1.
            let mut mv = p.f[i] * 0.1;
            let m = mv.length();
            if m > cap {
                mv *= cap / m;
            }
            p.x[i] += mv;
            p.drift[i] += mv;
            bx.wrap(&mut p.x[i], &mut dummy_v);
            max_drift = max_drift.max(p.drift[i].length());
        }
        if 2.0 * max_drift >= skin {
            nl.rebuild(p, bx, 0.0, false);
        }
    }
    p.f.iter_mut().for_each(|f| *f = Vector::ZERO);
    p.drift.iter_mut().for_each(|u| *u = Vector::ZERO);
}

/// Order particles by cell (z, then y, then x), cells about one diameter wide.
fn sort_by_cell(p: &mut Particles, bx: &ShearBox) {
    let cell = 2.0 * p.max_radius();
    let n = [
        (bx.l.x / cell).floor().max(1.0),
        (bx.l.y / cell).floor().max(1.0),
        (bx.l.z / cell).floor().max(1.0),
    ];
    let key = |x: Vector| {
        let c = |a: Real, l: Real, n: Real| ((a / l * n).floor()).clamp(0.0, n - 1.0) as u64;
        (c(x.z, bx.l.z, n[2]) * n[1] as u64 + c(x.y, bx.l.y, n[1])) * n[0] as u64
            + c(x.x, bx.l.x, n[0])
    };
    let mut order: Vec<usize> = (0..p.len()).collect();
    order.sort_by_key(|&i| (key(p.x[i]), i));
    p.permute(&order);
}
