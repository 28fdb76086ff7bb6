//! Probes of quasi-static relaxation methods for issue 22 (not an engine):
//! FIRE and kinetic-damping dynamic relaxation on the explicit kernel with
//! sequential breaking, against the shipped damped dynamics run to the
//! same residual and the static engine. Results:
//! docs/notes/2026-12-22-quasi-static-probes.md.
//!
//! ```text
//! probe_quasi_static --rec REC.mcap --method fire|kdr|dyn|static|static-opening
//!     [--mu 0.5] [--frames N] [--tol 1e-9] [--max-steps N] [--check 20]
//!     [--dtmax F] [--time-limit S] [--load-scale S] [--out PREFIX] [--threads 1]
//! probe_quasi_static --compare A.breaks B.breaks
//! probe_quasi_static --compare-disp A.opening B.opening
//! ```
//!
//! Every explicit method relaxes each frame with unbreakable bonds to
//! `residual ≤ tol` (the static engine's `balance.residual`: 2-norm of the
//! net generalised force — forces and moments/R — over the 2-norm of the
//! largest load so far; here less its projection on the six reference
//! rigid modes, which the kernel's exact geometry and the dead loads put
//! there), then breaks the one intact bond with the largest counted
//! stress-to-strength ratio ≥ 1 (ties within 1e-9 → lowest id, as the
//! static engine), relaxes again, until none is over strength.
//!
//! The kernel's incremental shear laws take `v Δt` of the *next* step as
//! the move just made (leapfrog: `x_{n+1} = x_n + Δt v_{n+1/2}` is counted
//! by step n+1's slots with `v_{n+1/2}`). So whenever a method changes a
//! velocity after a step (FIRE's mixing and restarts, kinetic damping's
//! resets) or the time step (FIRE's adaptive Δt), the position is moved
//! with it (`u += Δt' v' − Δt v`): displacements and the slots' shear
//! state stay consistent. Rotations have no stored angle, so spins may be
//! changed freely.

use std::collections::BTreeMap;
use std::io::Write;
use std::time::Instant;

use dem_consumer::dem::Dem;
use dem_consumer::frame::{apply, lattice_from_header};
use dem_consumer::kernel::BreakEvent;
use dem_consumer::material::{DampingKind, MaterialSource};
use dem_consumer::relax::Relaxation;
use dem_consumer::static_relax::{StaticRelaxation, StaticSettings};
use dem_consumer::vec3::{V3, add, cross, dot, scale, sub};
use nalgebra::{Matrix3, Vector3};
use protocol::{CrackKind, ForceFrame, Message, RecordingHeader};

static TIE: std::sync::OnceLock<f64> = std::sync::OnceLock::new();

#[derive(Debug, Clone)]
struct Args {
    rec: String,
    method: String,
    material: String,
    mu: f64,
    frames: usize,
    tol: f64,
    max_steps: u64,
    check: u64,
    dtmax: f64,
    time_limit: f64,
    load_scale: f64,
    out: String,
    threads: usize,
    rot_scale: f64,
    tie: f64,
    stick_first: bool,
}

fn parse() -> Result<Args, String> {
    let mut a = Args {
        rec: String::new(),
        method: "fire".into(),
        material: "materials/stiff-alumina.toml".into(),
        mu: 0.5,
        frames: 5,
        tol: 1e-9,
        max_steps: 400_000,
        check: 20,
        dtmax: 1.0,
        time_limit: 280.0,
        load_scale: 1.0,
        out: String::new(),
        threads: 1,
        rot_scale: 1.0,
        tie: 1e-9,
        stick_first: false,
    };
    let v: Vec<String> = std::env::args().skip(1).collect();
    if v.first().map(String::as_str) == Some("--compare") && v.len() == 3 {
        compare_breaks(&v[1], &v[2]);
        std::process::exit(0);
    }
    if v.first().map(String::as_str) == Some("--compare-disp") && v.len() == 3 {
        compare_disp(&v[1], &v[2]);
        std::process::exit(0);
    }
    let mut i = 0;
    while i < v.len() {
        let val = v.get(i + 1).cloned().ok_or(format!("{} needs a value", v[i]))?;
        let f = || val.parse::<f64>().map_err(|e| format!("{}: {e}", v[i]));
        match v[i].as_str() {
            "--rec" => a.rec = val.clone(),
            "--method" => a.method = val.clone(),
            "--material" => a.material = val.clone(),
            "--mu" => a.mu = f()?,
            "--frames" => a.frames = f()? as usize,
            "--tol" => a.tol = f()?,
            "--max-steps" => a.max_steps = f()? as u64,
            "--check" => a.check = f()? as u64,
            "--dtmax" => a.dtmax = f()?,
            "--time-limit" => a.time_limit = f()?,
            "--load-scale" => a.load_scale = f()?,
            "--out" => a.out = val.clone(),
            "--threads" => a.threads = f()? as usize,
            "--rot-scale" => a.rot_scale = f()?,
            "--tie" => a.tie = f()?,
            "--stick-first" => a.stick_first = f()? != 0.0,
            o => return Err(format!("unknown option {o}")),
        }
        i += 2;
    }
    if a.rec.is_empty() {
        return Err("--rec is required".into());
    }
    Ok(a)
}

fn read_recording(path: &str, frames: usize) -> (RecordingHeader, Vec<ForceFrame>) {
    let mut src = protocol::transport::open_source(path).expect("open recording");
    let mut header = None;
    let mut out = Vec::new();
    while let Some(m) = src.next_message() {
        match m.expect("read recording") {
            Message::Header(h) => header = Some(h),
            Message::Forces(f) => {
                out.push(f);
                if out.len() >= frames {
                    break;
                }
            }
            _ => {}
        }
    }
    (header.expect("header"), out)
}

/// The six rigid modes of the reference lattice (generalised `(u, Rθ)`).
struct Rigid {
    r: Vec<V3>,
    /// Inverse of the orbital part only (displacement comparison).
    orbital_inv: Matrix3<f64>,
    orbital: Matrix3<f64>,
    with_spins_inv: Matrix3<f64>,
    spin_per_mass: f64,
    radius: f64,
}

impl Rigid {
    fn new(dem: &Dem) -> Self {
        let l = &dem.lattice;
        let n = l.particle_count;
        let mut c = [0.0; 3];
        for p in 0..n {
            c = add(c, l.position_m(p));
        }
        let c = scale(c, 1.0 / n as f64);
        let r: Vec<V3> = (0..n).map(|p| sub(l.position_m(p), c)).collect();
        let mut orb = Matrix3::zeros();
        for &x in &r {
            let v = Vector3::from(x);
            orb += Matrix3::identity() * v.norm_squared() - v * v.transpose();
        }
        let rr = l.radius_m;
        let spin_per_mass = dem.particles.inverse_mass_kg[0] / dem.particles.inverse_inertia[0];
        Self {
            r,
            orbital_inv: orb.try_inverse().expect("orbital"),
            orbital: orb,
            with_spins_inv: (orb + Matrix3::identity() * (n as f64 * spin_per_mass))
                .try_inverse()
                .expect("with spins"),
            spin_per_mass,
            radius: rr,
        }
    }
}

impl Rigid {
    /// Remove the rigid-body part of the velocities (mass-weighted, spins
    /// included: the `(V, Ω)` that carries the momenta), and the move it
    /// made in the last step.
    fn project_velocity(&self, dem: &mut Dem) {
        let p = &mut dem.particles;
        let n = p.len();
        let spin_per_mass = p.inverse_mass_kg[0] / p.inverse_inertia[0];
        let (mut sv, mut l) = ([0.0; 3], [0.0; 3]);
        for i in 0..n {
            sv = add(sv, p.velocity_m_s[i]);
            l = add(l, add(cross(self.r[i], p.velocity_m_s[i]), scale(p.angular_velocity_rad_s[i], spin_per_mass)));
        }
        let drift = scale(sv, 1.0 / n as f64);
        let with_spins = self.orbital + Matrix3::identity() * (n as f64 * spin_per_mass);
        let omega: V3 = (with_spins.try_inverse().expect("inertia") * Vector3::from(l)).into();
        let dt = dem.params.time_step_s;
        for i in 0..n {
            let dv = add(drift, cross(omega, self.r[i]));
            p.velocity_m_s[i] = sub(p.velocity_m_s[i], dv);
            p.displacement_m[i] = sub(p.displacement_m[i], scale(dv, dt));
            p.angular_velocity_rad_s[i] = sub(p.angular_velocity_rad_s[i], omega);
        }
    }
}

/// Net force and moment per particle from the slots' outputs of the last
/// step (the state before that step's integration) and the loads.
fn net_forces(dem: &Dem, f: &mut Vec<V3>, m: &mut Vec<V3>) {
    f.clear();
    f.extend_from_slice(&dem.particles.external_force_n);
    m.clear();
    m.resize(f.len(), [0.0; 3]);
    let st = dem.lattice.strides;
    for (d, p) in dem.lattice.slots() {
        let b = &dem.bonds.dirs[d];
        let q = p + st[d];
        f[q] = add(f[q], b.force_n[p]);
        f[p] = sub(f[p], b.force_n[p]);
        m[p] = add(m[p], b.moment_lower_nm[p]);
        m[q] = add(m[q], b.moment_upper_nm[p]);
    }
}

/// The static engine's residual measure (see the module docs).
fn residual(dem: &Dem, rig: &Rigid, scale_sq: f64, f: &mut Vec<V3>, m: &mut Vec<V3>) -> f64 {
    net_forces(dem, f, m);
    let n = f.len() as f64;
    let mut sf = [0.0; 3];
    let mut l = [0.0; 3];
    for p in 0..f.len() {
        sf = add(sf, f[p]);
        l = add(l, add(cross(rig.r[p], f[p]), m[p]));
    }
    // The support's reaction is distributed as the rigid-body inertia is
    // (the hold and the per-step projection are mass-weighted): force
    // a + b×r on every particle, moment (I/m) b.
    let a = scale(sf, 1.0 / n);
    let b: V3 = (rig.with_spins_inv * Vector3::from(l)).into();
    let rr = rig.radius;
    let mut s = 0.0;
    for p in 0..f.len() {
        let x = sub(f[p], add(a, cross(b, rig.r[p])));
        let y = scale(sub(m[p], scale(b, rig.spin_per_mass)), 1.0 / rr);
        s += dot(x, x) + dot(y, y);
    }
    (s / scale_sq).sqrt()
}

#[derive(Debug, Clone, Copy, Default)]
struct RelaxStats {
    steps: u64,
    residual: f64,
    converged: bool,
    restarts: u64,
}

/// Undo the move of the last step that no slot has counted yet and stop
/// every particle (so that a relaxation starts at rest consistently).
fn stop_consistently(dem: &mut Dem) {
    let dt = dem.time_step_s();
    let p = &mut dem.particles;
    for i in 0..p.len() {
        p.displacement_m[i] = sub(p.displacement_m[i], scale(p.velocity_m_s[i], dt));
        p.velocity_m_s[i] = [0.0; 3];
        p.angular_velocity_rad_s[i] = [0.0; 3];
    }
}

struct Explicit {
    method: String,
    dt0: f64,
    dtmax: f64,
    tol: f64,
    max_steps: u64,
    check: u64,
    vprev: Vec<V3>,
    wprev: Vec<V3>,
    f: Vec<V3>,
    m: Vec<V3>,
    trace: u64,
    project: bool,
    fixed_dt: bool,
}

impl Explicit {
    fn relax(&mut self, dem: &mut Dem, rig: &Rigid, scale_sq: f64) -> RelaxStats {
        match self.method.as_str() {
            "dyn" => self.relax_dyn(dem, rig, scale_sq),
            "fire" => self.relax_fire(dem, rig, scale_sq),
            "kdr" => self.relax_kdr(dem, rig, scale_sq),
            other => panic!("method {other}"),
        }
    }

    fn check(&mut self, dem: &Dem, rig: &Rigid, scale_sq: f64, st: &mut RelaxStats) -> bool {
        st.residual = residual(dem, rig, scale_sq, &mut self.f, &mut self.m);
        if self.trace > 0 && st.steps.is_multiple_of(self.trace) {
            // Worst particle.
            let (mut worst, mut wp) = (0.0, 0);
            for p in 0..self.f.len() {
                let x = dot(self.f[p], self.f[p]);
                if x > worst {
                    worst = x;
                    wp = p;
                }
            }
            eprintln!(
                "  step {} residual {:.3e} KE {:.3e} dt {:.3e} worst particle {} {:?} |F| {:.3e} u {:?}",
                st.steps,
                st.residual,
                kinetic(dem),
                dem.time_step_s(),
                wp,
                dem.lattice.coords(wp),
                worst.sqrt(),
                dem.particles.displacement_m[wp]
            );
        }
        st.converged = st.residual <= self.tol;
        st.converged
    }

    /// The shipped damped dynamics (viscous ζ of the material), stepped
    /// until the residual is reached.
    fn relax_dyn(&mut self, dem: &mut Dem, rig: &Rigid, scale_sq: f64) -> RelaxStats {
        let mut st = RelaxStats::default();
        while st.steps < self.max_steps {
            dem.step_with(false);
            if self.project {
                rig.project_velocity(dem);
            }
            st.steps += 1;
            if st.steps.is_multiple_of(self.check) && self.check(dem, rig, scale_sq, &mut st) {
                break;
            }
        }
        st
    }

    /// Kinetic damping: undamped leapfrog, every particle stopped when the
    /// total kinetic energy passes a peak (the move of that step undone,
    /// which puts the state at the peak's half-step neighbour).
    fn relax_kdr(&mut self, dem: &mut Dem, rig: &Rigid, scale_sq: f64) -> RelaxStats {
        stop_consistently(dem);
        dem.set_time_step(self.dt0);
        let mut st = RelaxStats::default();
        let mut ke_prev = 0.0;
        while st.steps < self.max_steps {
            dem.step_with(false);
            if self.project {
                rig.project_velocity(dem);
            }
            st.steps += 1;
            let ke = kinetic(dem);
            if ke < ke_prev {
                stop_consistently(dem);
                st.restarts += 1;
                ke_prev = 0.0;
            } else {
                ke_prev = ke;
            }
            if st.steps.is_multiple_of(self.check) && self.check(dem, rig, scale_sq, &mut st) {
                break;
            }
        }
        st
    }

    /// FIRE (Bitzek et al. 2006) with the FIRE 2.0 parameters of Guénolé
    /// et al. (2020), semi-implicit Euler (the kernel's kick-drift), no
    /// half-step backtrack on a restart (it cannot be made consistent with
    /// the incremental shear: the move is undone instead, see
    /// [`stop_consistently`]). Mixing in the mass metric:
    /// `v ← (1−α) v + α |v|_M â_M` with `a = M⁻¹ F` (translations and
    /// spins alike), so it adds no rigid-body motion to velocities whose
    /// rigid part is projected out.
    fn relax_fire(&mut self, dem: &mut Dem, rig: &Rigid, scale_sq: f64) -> RelaxStats {
        const N_DELAY: u64 = 20;
        const F_INC: f64 = 1.1;
        const F_DEC: f64 = 0.5;
        const ALPHA0: f64 = 0.25;
        const F_ALPHA: f64 = 0.99;
        stop_consistently(dem);
        let mut dt = self.dt0;
        let dtmax = self.dtmax;
        let dtmin = 0.02 * self.dt0;
        let mut alpha = ALPHA0;
        let mut npos = 0u64;
        let mut st = RelaxStats::default();
        let n = dem.particles.len();
        let mass = 1.0 / dem.particles.inverse_mass_kg[0];
        let inertia = 1.0 / dem.particles.inverse_inertia[0];
        let rot = dem.effect_set.rotation;
        while st.steps < self.max_steps {
            self.vprev.clear();
            self.vprev.extend_from_slice(&dem.particles.velocity_m_s);
            self.wprev.clear();
            self.wprev.extend_from_slice(&dem.particles.angular_velocity_rad_s);
            dem.set_time_step(dt);
            dem.step_with(false);
            if self.project {
                rig.project_velocity(dem);
            }
            st.steps += 1;
            let p = &mut dem.particles;
            // This step's accelerations from the kick (no damping):
            // a = Δv/Δt; power F·v_prev in the mass metric.
            let mut power = 0.0;
            let mut aa = 0.0;
            for i in 0..n {
                let dv = sub(p.velocity_m_s[i], self.vprev[i]);
                power += mass * dot(dv, self.vprev[i]);
                aa += mass * dot(dv, dv);
                if rot {
                    let dw = sub(p.angular_velocity_rad_s[i], self.wprev[i]);
                    power += inertia * dot(dw, self.wprev[i]);
                    aa += inertia * dot(dw, dw);
                }
            }
            // In units of Δt: a·Δt = Δv.
            let restart = power <= 0.0 && st.steps > 1;
            if self.trace > 1_000_000_000 && st.steps <= 40 {
                let (mut l, mut sv) = ([0.0; 3], [0.0; 3]);
                for i in 0..n {
                    sv = add(sv, self.vprev[i]);
                    l = add(l, add(cross(rig.r[i], self.vprev[i]), scale(self.wprev[i], inertia / mass)));
                }
                eprintln!("fire {} P {:e} aa {:e} dt {:e} vprev rigid lin {:e} ang {:e}", st.steps, power, aa, dt, dot(sv, sv).sqrt(), dot(l, l).sqrt());
            }
            let mut dt_next = dt;
            if !restart {
                npos += 1;
                if npos > N_DELAY {
                    dt_next = (dt * F_INC).min(dtmax);
                    alpha *= F_ALPHA;
                }
            } else {
                npos = 0;
                st.restarts += 1;
                dt_next = (dt * F_DEC).max(dtmin);
                alpha = ALPHA0;
            }
            if self.fixed_dt {
                dt_next = dt;
            }
            // Base velocity: the kicked one, or the kick alone on a restart.
            let mut vv = 0.0;
            for i in 0..n {
                let base = if restart {
                    sub(p.velocity_m_s[i], self.vprev[i])
                } else {
                    p.velocity_m_s[i]
                };
                vv += mass * dot(base, base);
                if rot {
                    let wb = if restart {
                        sub(p.angular_velocity_rad_s[i], self.wprev[i])
                    } else {
                        p.angular_velocity_rad_s[i]
                    };
                    vv += inertia * dot(wb, wb);
                }
            }
            // |v|_M / |Δv|_M: Δv has the direction of the accelerations.
            let mix = if aa > 0.0 { alpha * (vv / aa).sqrt() } else { 0.0 };
            for i in 0..n {
                let v_kicked = p.velocity_m_s[i];
                let dv = sub(v_kicked, self.vprev[i]);
                let base = if restart { dv } else { v_kicked };
                let vn = add(scale(base, 1.0 - alpha), scale(dv, mix));
                // Keep the move consistent with what the next step's slots count.
                p.displacement_m[i] = add(
                    p.displacement_m[i],
                    sub(scale(vn, dt_next), scale(v_kicked, dt)),
                );
                p.velocity_m_s[i] = vn;
                if rot {
                    let w_kicked = p.angular_velocity_rad_s[i];
                    let dw = sub(w_kicked, self.wprev[i]);
                    let wb = if restart { dw } else { w_kicked };
                    p.angular_velocity_rad_s[i] = add(scale(wb, 1.0 - alpha), scale(dw, mix));
                }
            }
            if self.project {
                // The mixing's Δv carries round-off rigid motion, amplified
                // by mix = α|v|/|Δv| ≫ 1 each step unless removed.
                rig.project_velocity(dem);
            }
            dt = dt_next;
            if st.steps.is_multiple_of(self.check) && self.check(dem, rig, scale_sq, &mut st) {
                break;
            }
        }
        // The kernel's step must be the one the last move was made with.
        dem.set_time_step(dt);
        st
    }
}

fn kinetic(dem: &Dem) -> f64 {
    let p = &dem.particles;
    let mut e = 0.0;
    for i in 0..p.len() {
        e += dot(p.velocity_m_s[i], p.velocity_m_s[i]) / p.inverse_mass_kg[i];
        e += dot(p.angular_velocity_rad_s[i], p.angular_velocity_rad_s[i]) / p.inverse_inertia[i];
    }
    0.5 * e
}

/// The intact bond most over its strength (counted stresses, as the
/// engines): (ratio, id, d, p, kind, σ, τ).
fn most_overstressed(dem: &Dem) -> Option<(f64, u32, usize, usize, CrackKind, f64, f64)> {
    let pb = dem.params.parallel?;
    let mut over = Vec::new();
    for (id, (d, p)) in dem.lattice.slots().enumerate() {
        if !dem.bonds.dirs[d].intact[p] {
            continue;
        }
        let Some((load, n)) = dem.bond_load(d, p) else {
            continue;
        };
        let c = load.since(&dem.locked_load(d, p));
        let (s, t) = pb.stresses_of(&c, n);
        let (rn, rs) = pb.ratios(s, t);
        let ratio = rn.max(rs);
        if ratio >= 1.0 {
            let kind = pb.crack(s, t).expect("ratio ≥ 1");
            over.push((ratio, id as u32, d, p, kind, s, t));
        }
    }
    let top = over.iter().map(|b| b.0).fold(f64::NEG_INFINITY, f64::max);
    over.into_iter()
        .filter(|b| b.0 >= top * (1.0 - TIE.get().copied().unwrap_or(1e-9)))
        .min_by_key(|b| b.1)
}

/// Debug: loads of a few bonds, from a closure giving (load, n).
fn dump_bonds(dem: &Dem, ids: &[u32], load: &dyn Fn(usize, usize) -> Option<(dem_consumer::parallel_bond::BondLoad, V3)>) {
    let pb = dem.params.parallel.expect("pb");
    for &id in ids {
        let (d, p) = dem.lattice.bond_slot(id).expect("id");
        if let Some((l, n)) = load(d, p) {
            let (s, t) = pb.stresses_of(&l, n);
            eprintln!(
                "bond {id} d {d} p {p}: Fn {:e} Fs {:?} M {:?} sigma {:e} tau {:e}",
                l.normal_n, l.shear_n, l.moment_nm, s, t
            );
        }
    }
}

fn kind_str(k: CrackKind) -> &'static str {
    match k {
        CrackKind::Normal => "N",
        CrackKind::Shear => "S",
    }
}

/// Displacements less their mass-weighted rigid part (translation and
/// small rotation about the reference centroid).
fn deformation(u: &[V3], rig: &Rigid) -> Vec<V3> {
    let n = u.len() as f64;
    let mut su = [0.0; 3];
    let mut ru = [0.0; 3];
    for (p, &x) in u.iter().enumerate() {
        su = add(su, x);
        ru = add(ru, cross(rig.r[p], x));
    }
    let a = scale(su, 1.0 / n);
    let t: V3 = (rig.orbital_inv * Vector3::from(ru)).into();
    u.iter()
        .enumerate()
        .map(|(p, &x)| sub(x, add(a, cross(t, rig.r[p]))))
        .collect()
}

fn write_opening(path: &str, u: &[V3]) {
    let mut f = std::fs::File::create(path).expect("opening file");
    for x in u {
        writeln!(f, "{:e} {:e} {:e}", x[0], x[1], x[2]).unwrap();
    }
}

fn read_vecs(path: &str) -> Vec<V3> {
    std::fs::read_to_string(path)
        .expect("read")
        .lines()
        .map(|l| {
            let v: Vec<f64> = l.split_whitespace().map(|x| x.parse().unwrap()).collect();
            [v[0], v[1], v[2]]
        })
        .collect()
}

fn compare_disp(a: &str, b: &str) {
    let (ua, ub) = (read_vecs(a), read_vecs(b));
    let mut dmax: f64 = 0.0;
    let mut umax: f64 = 0.0;
    for (x, y) in ua.iter().zip(&ub) {
        let d = sub(*x, *y);
        dmax = dmax.max(dot(d, d).sqrt());
        umax = umax.max(dot(*y, *y).sqrt());
    }
    println!(
        "max |u_a − u_b| = {dmax:e} m, max |u_b| = {umax:e} m, relative {:e}",
        dmax / umax
    );
}

/// `frame bond kind order` lines.
fn read_breaks(path: &str) -> Vec<(u64, u32, String)> {
    std::fs::read_to_string(path)
        .expect("read")
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| {
            let v: Vec<&str> = l.split_whitespace().collect();
            (v[0].parse().unwrap(), v[1].parse().unwrap(), v[2].to_string())
        })
        .collect()
}

fn compare_breaks(a: &str, b: &str) {
    let (ba, bb) = (read_breaks(a), read_breaks(b));
    let frames = ba.iter().chain(&bb).map(|x| x.0).max().unwrap_or(0);
    // Only the frames both cover.
    let last_a = ba.iter().map(|x| x.0).max().unwrap_or(0);
    let last_b = bb.iter().map(|x| x.0).max().unwrap_or(0);
    let _ = frames;
    let upto = u64::MAX;
    let _ = (last_a, last_b);
    let ma: BTreeMap<u32, (u64, String)> = ba
        .iter()
        .filter(|x| x.0 <= upto)
        .map(|x| (x.1, (x.0, x.2.clone())))
        .collect();
    let mb: BTreeMap<u32, (u64, String)> = bb
        .iter()
        .filter(|x| x.0 <= upto)
        .map(|x| (x.1, (x.0, x.2.clone())))
        .collect();
    let common = ma.keys().filter(|k| mb.contains_key(k)).count();
    let same_kind = ma
        .iter()
        .filter(|(k, v)| mb.get(k).is_some_and(|w| w.1 == v.1))
        .count();
    let same_frame_kind = ma.iter().filter(|(k, v)| mb.get(k) == Some(v)).count();
    // Order agreement: length of the common prefix of the break sequences.
    let prefix = ba
        .iter()
        .zip(&bb)
        .take_while(|(x, y)| x.1 == y.1)
        .count();
    println!(
        "A {} breaks, B {} breaks, common bonds {common}, same kind {same_kind}, \
         same frame and kind {same_frame_kind}, identical order for the first {prefix}",
        ma.len(),
        mb.len()
    );
}

fn main() {
    let args = match parse() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(2);
        }
    };
    let (header, frames) = read_recording(&args.rec, args.frames);
    let lattice = lattice_from_header(&header).expect("lattice");
    let mut src = MaterialSource::read(std::path::Path::new(&args.material)).expect("material");
    src.set(&format!("contact.friction={}", args.mu)).expect("mu");
    let mut material = src
        .resolve(header.particle_radius_m, header.force_scale_n)
        .expect("resolve");
    let explicit_undamped = matches!(args.method.as_str(), "fire" | "kdr");
    if explicit_undamped {
        material.damping_kind = DampingKind::None;
    }
    let mut dem = Dem::new(lattice, material, args.threads).expect("dem");
    if args.rot_scale != 1.0 {
        for w in &mut dem.particles.inverse_inertia {
            *w /= args.rot_scale;
        }
    }
    TIE.set(args.tie).expect("tie");
    if args.load_scale != 1.0 {
        // Loads and strengths scaled alike: the same problem in linear
        // theory, with the kernel's geometric nonlinearity scaled down.
        if let Some(pb) = dem.params.parallel.as_mut() {
            pb.normal_strength_pa *= args.load_scale;
            pb.shear_strength_pa *= args.load_scale;
        }
    }
    let rig = Rigid::new(&dem);
    let dt0 = dem.time_step_s();
    let strong = dem.params.parallel;
    eprintln!(
        "{} {:?} μ = {} method {} Δt0 = {:e} s tol {:e} frames {} threads {}",
        args.rec,
        header.lattice,
        args.mu,
        args.method,
        dt0,
        args.tol,
        frames.len(),
        args.threads
    );
    let mut explicit = Explicit {
        method: args.method.clone(),
        dt0,
        dtmax: args.dtmax * dt0,
        tol: args.tol,
        max_steps: args.max_steps,
        check: args.check.max(1),
        vprev: Vec::new(),
        wprev: Vec::new(),
        f: Vec::new(),
        m: Vec::new(),
        trace: std::env::var("QSP_TRACE").ok().and_then(|v| v.parse().ok()).unwrap_or(0),
        project: std::env::var("QSP_PROJECT").map_or(true, |v| v != "0"),
        fixed_dt: std::env::var("QSP_FIRE_FIXED_DT").is_ok_and(|v| v == "1"),
    };
    let mut engine = StaticRelaxation::new(StaticSettings::default());
    let mut breaks_out = (!args.out.is_empty() && args.method != "static-opening").then(|| {
        let mut f = std::fs::File::create(format!("{}.breaks", args.out)).expect("breaks file");
        writeln!(f, "# frame bond kind order ratio sigma tau").unwrap();
        f
    });
    let mut raw_forces = vec![[0.0; 3]; dem.particles.len()];
    let t_run = Instant::now();
    let mut scale_sq: f64 = 0.0;
    let (mut total_breaks, mut unconverged) = (0u64, 0u64);
    let (mut open_steps, mut open_n, mut re_steps, mut re_n, mut re_max) = (0u64, 0u64, 0u64, 0u64, 0u64);
    let mut frames_done = 0;
    let mut restarts = 0u64;
    for (fi, fr) in frames.iter().enumerate() {
        let t0 = Instant::now();
        // Sparse frames update the unscaled forces; the model gets them scaled.
        apply(fr, &mut raw_forces).expect("frame");
        for (x, r) in dem.particles.external_force_n.iter_mut().zip(&raw_forces) {
            *x = scale(*r, args.load_scale);
        }
        dem.external_forces_changed();
        let load_sq: f64 = dem
            .particles
            .external_force_n
            .iter()
            .map(|x| dot(*x, *x))
            .sum();
        scale_sq = scale_sq.max(load_sq);
        let frame_breaks: u64;
        let mut frame_ok = true;
        let line: String;
        match args.method.as_str() {
            "static" | "static-opening" => {
                if args.method == "static-opening" {
                    dem.params.parallel = strong.map(|p| p.unbreakable());
                }
                let mut evs: Vec<(u32, BreakEvent)> = Vec::new();
                let out = engine.relax(&mut dem, &mut |id, ev, _| evs.push((id, *ev)));
                for (k, (id, ev)) in evs.iter().enumerate() {
                    if let Some(f) = breaks_out.as_mut() {
                        writeln!(
                            f,
                            "{} {} {} {} - {:e} {:e}",
                            fr.seq,
                            id,
                            kind_str(ev.kind),
                            k,
                            ev.normal_stress_pa,
                            ev.shear_stress_pa
                        )
                        .unwrap();
                    }
                }
                frame_breaks = evs.len() as u64;
                frame_ok = out.converged;
                open_steps += out.steps;
                open_n += 1;
                line = format!(
                    "tresca {} residual {:.2e}",
                    out.steps,
                    out.balance.value()
                );
                if args.method == "static-opening" {
                    dump_bonds(&dem, &[24, 221, 28, 0, 1], &|d, p| engine.bond_load(&dem, d, p));
                    if !args.out.is_empty() {
                        let d = deformation(&dem.particles.displacement_m, &rig);
                        write_opening(&format!("{}.opening", args.out), &d);
                    }
                    eprintln!("static opening: {line} in {:.3} s", t0.elapsed().as_secs_f64());
                    return;
                }
            }
            _ => {
                let mut k = 0u64;
                let mut steps_list = Vec::new();
                let mut last_res;
                loop {
                    dem.params.parallel = strong.map(|p| p.unbreakable());
                    let mut pre = RelaxStats::default();
                    if args.stick_first && args.mu > 0.0 {
                        // Elastic predictor: every closed contact sticks
                        // (no Coulomb cap), then the cap is put back.
                        dem.params.contact.friction = 1e300;
                        pre = explicit.relax(&mut dem, &rig, scale_sq);
                        dem.params.contact.friction = args.mu;
                    }
                    let mut st = explicit.relax(&mut dem, &rig, scale_sq);
                    st.steps += pre.steps;
                    st.restarts += pre.restarts;
                    dem.params.parallel = strong;
                    restarts += st.restarts;
                    last_res = st.residual;
                    if !st.converged {
                        frame_ok = false;
                    }
                    steps_list.push(st.steps);
                    if k == 0 {
                        open_steps += st.steps;
                        open_n += 1;
                        if fi == 0 {
                            dump_bonds(&dem, &[24, 221, 28, 0, 1], &|d, p| dem.bond_load(d, p));
                        }
                        if fi == 0 && !args.out.is_empty() {
                            let d = deformation(&dem.particles.displacement_m, &rig);
                            write_opening(&format!("{}.opening", args.out), &d);
                        }
                    } else {
                        re_steps += st.steps;
                        re_n += 1;
                        re_max = re_max.max(st.steps);
                    }
                    let Some((ratio, id, d, p, kind, s, t)) = most_overstressed(&dem) else {
                        break;
                    };
                    let b = &mut dem.bonds.dirs[d];
                    b.intact[p] = false;
                    b.bond_shear_n[p] = [0.0; 3];
                    b.bond_moment_nm[p] = [0.0; 3];
                    if let Some(f) = breaks_out.as_mut() {
                        writeln!(
                            f,
                            "{} {} {} {} {:.12} {:e} {:e}",
                            fr.seq,
                            id,
                            kind_str(kind),
                            k,
                            ratio,
                            s,
                            t
                        )
                        .unwrap();
                    }
                    k += 1;
                    if t_run.elapsed().as_secs_f64() > args.time_limit {
                        break;
                    }
                }
                frame_breaks = k;
                let re: Vec<u64> = steps_list[1..].to_vec();
                line = format!(
                    "opening {} steps, re-relax {:?}{} residual {:.2e}",
                    steps_list[0],
                    &re[..re.len().min(8)],
                    if re.len() > 8 { "…" } else { "" },
                    last_res
                );
            }
        }
        total_breaks += frame_breaks;
        if !frame_ok {
            unconverged += 1;
        }
        frames_done += 1;
        println!(
            "frame {} breaks {} (total {}) {} converged {} wall {:.3} s",
            fr.seq,
            frame_breaks,
            total_breaks,
            line,
            frame_ok,
            t0.elapsed().as_secs_f64()
        );
        if t_run.elapsed().as_secs_f64() > args.time_limit {
            println!("time limit after frame {}", fr.seq);
            break;
        }
    }
    let wall = t_run.elapsed().as_secs_f64();
    println!(
        "SUMMARY method {} {:?} mu {} frames {} breaks {} unconverged {} wall {:.2} s ({:.3} s/frame) \
         opening steps/frame {:.0} re-relax steps mean {:.0} max {} ({} re-relaxations) restarts {} \
         total steps {} Δt0 {:e}",
        args.method,
        header.lattice,
        args.mu,
        frames_done,
        total_breaks,
        unconverged,
        wall,
        wall / frames_done.max(1) as f64,
        open_steps as f64 / open_n.max(1) as f64,
        re_steps as f64 / re_n.max(1) as f64,
        re_max,
        re_n,
        restarts,
        open_steps + re_steps,
        dt0
    );
}
