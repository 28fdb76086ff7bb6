//! The pore network: the dual of the particle lattice plus the boundary
//! layer above it. Geometry and topology only; what is wet lives in
//! [`crate::phase`], fluid properties in the scene.
//!
//! Numbering (the README repeats it):
//! - particle `(i,j,k)` → `i + Px·(j + Py·k)`;
//! - pore cell `(a,b,c)`, `a < Cx = Px−1` etc. → `a + Cx·(b + Cy·c)`;
//! - throats: internal x-faces `(a,b,c)|(a+1,b,c)` → `a + (Cx−1)(b + Cy c)`,
//!   then y-faces `(a,b,c)|(a,b+1,c)` → `Nx + a + Cx(b + (Cy−1)c)`, then
//!   z-faces `(a,b,c)|(a,b,c+1)` → `Nx + Ny + a + Cx(b + Cy c)`, then the
//!   surface throats above top cell `(a,b,Cz−1)` → `Nx + Ny + Nz + a + Cx b`;
//! - boundary-layer node `(a,b)` of layer `m` → `Ncells + m·Cx·Cy + a + Cx b`.
//!
//! A throat's first node is the one with the smaller coordinate; a surface
//! throat runs from its top cell to the layer-0 node above it.

use std::f64::consts::PI;

use rand::SeedableRng;
use rand_chacha::ChaCha12Rng;
use rand_distr::{Distribution, Normal};

use protocol::lattice::CubicLattice;

use crate::error::Error;
use crate::scene::{GAS_CONSTANT_J_MOL_K, Scene};

/// Adjacency entry that is a boundary-layer link, not a throat.
pub const NO_THROAT: u32 = u32::MAX;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ThroatAxis {
    X,
    Y,
    Z,
    Surface,
}

#[derive(Debug, Clone)]
pub struct Network {
    /// The particle lattice's numbering (particles per axis in `dims`).
    pub particles: CubicLattice,
    /// Pore cells per axis (`particles − 1`).
    pub cells: [usize; 3],
    pub cell_count: usize,
    /// Throats per axis class: internal x, y, z and surface.
    pub throats_by_axis: [usize; 4],
    pub throat_count: usize,
    /// Node layers of the boundary layer; the far field is one layer above.
    pub bl_layers: usize,
    /// Length of the last link, from the top node layer to the far field \[m\].
    pub bl_top_link_m: f64,
    /// Network cells plus boundary-layer nodes.
    pub node_count: usize,
    pub pore_length_m: f64,
    pub particle_radius_m: f64,
    pub throat_radius_m: Vec<f64>,
    /// Endpoints of each throat.
    pub throat_nodes: Vec<[u32; 2]>,
    /// Node adjacency (CSR): neighbour, throat id or [`NO_THROAT`], and the
    /// vapour conductance of the link [kg/s per unit of ln(p_g − p_v)].
    pub adj_ptr: Vec<u32>,
    pub adj_node: Vec<u32>,
    pub adj_throat: Vec<u32>,
    pub adj_conductance: Vec<f64>,
    /// Conductance from a node to the far field (top layer only, else 0).
    pub far_conductance: Vec<f64>,
}

impl Network {
    /// Builds the network of a validated scene: radii drawn from the seeded
    /// truncated normal, or read from `network.radii_file`.
    pub fn build(scene: &Scene) -> Result<Self, Error> {
        let mut net = Self::topology(scene)?;
        net.throat_radius_m = match &scene.network.radii_file {
            Some(path) => read_radii(path, net.throat_count, net.particle_radius_m)?,
            None => draw_radii(
                net.throat_count,
                scene.network.seed,
                scene.network.throat_radius_mean_m,
                scene.network.throat_radius_std_m,
                scene.network.throat_radius_truncation_sigmas,
            ),
        };
        net.set_conductances(scene);
        Ok(net)
    }

    /// Numbering and adjacency, with all radii at the scene mean.
    fn topology(scene: &Scene) -> Result<Self, Error> {
        let p = scene.lattice.particles.map(|v| v as usize);
        let particles = CubicLattice::new(p).map_err(|e| Error::InvalidValue {
            key: "lattice.particles".into(),
            value: format!("{p:?}"),
            allowed: e.to_string(),
        })?;
        let c = [p[0] - 1, p[1] - 1, p[2] - 1];
        let cell_count = c[0] * c[1] * c[2];
        let nx = (c[0] - 1) * c[1] * c[2];
        let ny = c[0] * (c[1] - 1) * c[2];
        let nz = c[0] * c[1] * (c[2] - 1);
        let ns = c[0] * c[1];
        let throat_count = nx + ny + nz + ns;
        debug_assert_eq!(throat_count, self::throat_count(scene.lattice.particles));
        let l = scene.pore_length_m();
        let b = scene.boundary_layer.thickness_m;
        let bl_layers = bl_link_count(b, l);
        let bl_top_link_m = b - (bl_layers as f64 - 1.0) * l;
        let node_count = cell_count + bl_layers * ns;

        let cell = |a: usize, bb: usize, cc: usize| (a + c[0] * (bb + c[1] * cc)) as u32;
        let mut throat_nodes = Vec::with_capacity(throat_count);
        for cc in 0..c[2] {
            for bb in 0..c[1] {
                for a in 0..c[0] - 1 {
                    throat_nodes.push([cell(a, bb, cc), cell(a + 1, bb, cc)]);
                }
            }
        }
        for cc in 0..c[2] {
            for bb in 0..c[1] - 1 {
                for a in 0..c[0] {
                    throat_nodes.push([cell(a, bb, cc), cell(a, bb + 1, cc)]);
                }
            }
        }
        for cc in 0..c[2] - 1 {
            for bb in 0..c[1] {
                for a in 0..c[0] {
                    throat_nodes.push([cell(a, bb, cc), cell(a, bb, cc + 1)]);
                }
            }
        }
        for bb in 0..c[1] {
            for a in 0..c[0] {
                throat_nodes.push([cell(a, bb, c[2] - 1), (cell_count + a + c[0] * bb) as u32]);
            }
        }
        debug_assert_eq!(throat_nodes.len(), throat_count);

        let mut net = Network {
            particles,
            cells: c,
            cell_count,
            throats_by_axis: [nx, ny, nz, ns],
            throat_count,
            bl_layers,
            bl_top_link_m,
            node_count,
            pore_length_m: l,
            particle_radius_m: scene.lattice.particle_radius_m,
            throat_radius_m: vec![scene.network.throat_radius_mean_m; throat_count],
            throat_nodes,
            adj_ptr: Vec::new(),
            adj_node: Vec::new(),
            adj_throat: Vec::new(),
            adj_conductance: Vec::new(),
            far_conductance: vec![0.0; node_count],
        };
        net.build_adjacency();
        Ok(net)
    }

    fn build_adjacency(&mut self) {
        let ns = self.throats_by_axis[3];
        let [cx, cy, _] = self.cells;
        let mut edges: Vec<(u32, u32, u32)> = self
            .throat_nodes
            .iter()
            .enumerate()
            .map(|(t, &[a, b])| (a, b, t as u32))
            .collect();
        let bl = |m: usize, a: usize, b: usize| (self.cell_count + m * ns + a + cx * b) as u32;
        for m in 0..self.bl_layers {
            for b in 0..cy {
                for a in 0..cx {
                    if a + 1 < cx {
                        edges.push((bl(m, a, b), bl(m, a + 1, b), NO_THROAT));
                    }
                    if b + 1 < cy {
                        edges.push((bl(m, a, b), bl(m, a, b + 1), NO_THROAT));
                    }
                    if m + 1 < self.bl_layers {
                        edges.push((bl(m, a, b), bl(m + 1, a, b), NO_THROAT));
                    }
                }
            }
        }
        let mut degree = vec![0u32; self.node_count];
        for &(a, b, _) in &edges {
            degree[a as usize] += 1;
            degree[b as usize] += 1;
        }
        let mut ptr = vec![0u32; self.node_count + 1];
        for n in 0..self.node_count {
            ptr[n + 1] = ptr[n] + degree[n];
        }
        let total = ptr[self.node_count] as usize;
        let mut fill = ptr.clone();
        let mut node = vec![0u32; total];
        let mut throat = vec![0u32; total];
        // Edges are visited in id order, so each node's list is ordered by
        // link id: deterministic sums everywhere downstream.
        for &(a, b, t) in &edges {
            for (from, to) in [(a, b), (b, a)] {
                let k = fill[from as usize] as usize;
                node[k] = to;
                throat[k] = t;
                fill[from as usize] += 1;
            }
        }
        self.adj_ptr = ptr;
        self.adj_node = node;
        self.adj_throat = throat;
        self.adj_conductance = vec![0.0; total];
    }

    /// Vapour conductances of Eq. 1: g = A·δ·p_g·M_v/(ℓ·R·T), A = πr² for a
    /// throat, L² for a boundary-layer link; ℓ = L except for the last link
    /// to the far field.
    fn set_conductances(&mut self, scene: &Scene) {
        let c = scene.air.vapour_diffusivity_m2_s
            * scene.air.gas_pressure_pa
            * scene.air.vapour_molar_mass_kg_mol
            / (GAS_CONSTANT_J_MOL_K * scene.air.temperature_k);
        let l = self.pore_length_m;
        for k in 0..self.adj_node.len() {
            let t = self.adj_throat[k];
            self.adj_conductance[k] = if t == NO_THROAT {
                l * l * c / l
            } else {
                let r = self.throat_radius_m[t as usize];
                PI * r * r * c / l
            };
        }
        let ns = self.throats_by_axis[3];
        let top = self.cell_count + (self.bl_layers - 1) * ns;
        for n in top..top + ns {
            self.far_conductance[n] = l * l * c / self.bl_top_link_m;
        }
    }

    pub fn particle_count(&self) -> usize {
        self.particles.particle_count
    }

    /// Solid bonds of the particle lattice (one per neighbour pair).
    pub fn bond_count(&self) -> usize {
        self.particles.bond_count()
    }

    pub fn surface_throat_count(&self) -> usize {
        self.throats_by_axis[3]
    }

    pub fn first_surface_throat(&self) -> usize {
        self.throat_count - self.throats_by_axis[3]
    }

    pub fn is_bl_node(&self, n: usize) -> bool {
        n >= self.cell_count
    }

    /// Boundary-layer layer of a node (`None` for a network cell).
    pub fn bl_layer(&self, n: usize) -> Option<usize> {
        (n >= self.cell_count).then(|| (n - self.cell_count) / self.throats_by_axis[3])
    }

    pub fn throat_axis(&self, t: usize) -> ThroatAxis {
        let [nx, ny, nz, _] = self.throats_by_axis;
        if t < nx {
            ThroatAxis::X
        } else if t < nx + ny {
            ThroatAxis::Y
        } else if t < nx + ny + nz {
            ThroatAxis::Z
        } else {
            ThroatAxis::Surface
        }
    }

    /// Cell coordinates `(a,b,c)` of a network node.
    pub fn cell_coords(&self, n: usize) -> [usize; 3] {
        let [cx, cy, _] = self.cells;
        [n % cx, (n / cx) % cy, n / (cx * cy)]
    }

    /// Position of a node \[m\]: cell centres at `2R·(a+½, b+½, c+½)`;
    /// boundary-layer layer m at `L·(m+1)` above the top cell centres.
    pub fn node_position_m(&self, n: usize) -> [f64; 3] {
        let l = self.pore_length_m;
        let [cx, _, cz] = self.cells;
        if let Some(m) = self.bl_layer(n) {
            let i = n - self.cell_count - m * self.throats_by_axis[3];
            let (a, b) = (i % cx, i / cx);
            [
                l * (a as f64 + 0.5),
                l * (b as f64 + 0.5),
                l * (cz as f64 - 0.5 + (m + 1) as f64),
            ]
        } else {
            let [a, b, c] = self.cell_coords(n);
            [
                l * (a as f64 + 0.5),
                l * (b as f64 + 0.5),
                l * (c as f64 + 0.5),
            ]
        }
    }

    /// The four particles at the corners of a throat's face.
    pub fn face_particles(&self, t: usize) -> [[usize; 3]; 4] {
        let [nx, ny, nz, _] = self.throats_by_axis;
        let [cx, cy, _] = self.cells;
        let corners = |base: [usize; 3], u: usize, v: usize| {
            let mut out = [[0; 3]; 4];
            for (k, (du, dv)) in [(0, 0), (1, 0), (0, 1), (1, 1)].into_iter().enumerate() {
                let mut p = base;
                p[u] += du;
                p[v] += dv;
                out[k] = p;
            }
            out
        };
        match self.throat_axis(t) {
            ThroatAxis::X => {
                let (a, b, c) = (t % (cx - 1), (t / (cx - 1)) % cy, t / ((cx - 1) * cy));
                corners([a + 1, b, c], 1, 2)
            }
            ThroatAxis::Y => {
                let i = t - nx;
                let (a, b, c) = (i % cx, (i / cx) % (cy - 1), i / (cx * (cy - 1)));
                corners([a, b + 1, c], 0, 2)
            }
            ThroatAxis::Z => {
                let i = t - nx - ny;
                let (a, b, c) = (i % cx, (i / cx) % cy, i / (cx * cy));
                corners([a, b, c + 1], 0, 1)
            }
            ThroatAxis::Surface => {
                let i = t - nx - ny - nz;
                let (a, b) = (i % cx, i / cx);
                corners([a, b, self.particles.dims[2] - 1], 0, 1)
            }
        }
    }

    /// Centre of a throat's face = centre of the cylinder \[m\].
    pub fn face_centre_m(&self, t: usize) -> [f64; 3] {
        let ps = self.face_particles(t);
        let l = self.pore_length_m;
        let mut c = [0.0; 3];
        for p in ps {
            for d in 0..3 {
                c[d] += 0.25 * l * p[d] as f64;
            }
        }
        c
    }

    pub fn particle_index(&self, p: [usize; 3]) -> usize {
        self.particles.index(p)
    }

    /// Liquid volume of a full throat: a cylinder of length L \[m³\].
    pub fn throat_volume_m3(&self, t: usize) -> f64 {
        let r = self.throat_radius_m[t];
        PI * r * r * self.pore_length_m
    }

    pub fn mean_radius_m(&self) -> f64 {
        self.throat_radius_m.iter().sum::<f64>() / self.throat_count as f64
    }

    pub fn neighbours(&self, n: usize) -> std::ops::Range<usize> {
        self.adj_ptr[n] as usize..self.adj_ptr[n + 1] as usize
    }
}

/// Throats (internal and surface) of the network of a particle lattice.
pub fn throat_count(particles: [u32; 3]) -> usize {
    let [cx, cy, cz] = particles.map(|p| p as usize - 1);
    (cx - 1) * cy * cz + cx * (cy - 1) * cz + cx * cy * (cz - 1) + cx * cy
}

/// Number of boundary-layer links per column: b/L rounded up (an integer
/// ratio within 1e-9 counts as exact), the last link being shortened so
/// that the column is exactly b long.
pub fn bl_link_count(b: f64, l: f64) -> usize {
    let ratio = b / l;
    let nearest = ratio.round();
    let n = if (ratio - nearest).abs() <= 1e-9 * nearest.max(1.0) {
        nearest
    } else {
        ratio.ceil()
    };
    (n as usize).max(1)
}

/// Radii from a truncated normal: a draw outside `mean ± k·std` is replaced
/// by the next draw (rejection), one throat after another in throat order.
pub fn draw_radii(count: usize, seed: u64, mean: f64, std: f64, k: f64) -> Vec<f64> {
    let mut rng = ChaCha12Rng::seed_from_u64(seed);
    let Ok(normal) = Normal::new(mean, std) else {
        return vec![mean; count];
    };
    let half_width = k * std;
    (0..count)
        .map(|_| {
            loop {
                let r: f64 = normal.sample(&mut rng);
                if (r - mean).abs() <= half_width {
                    break r;
                }
            }
        })
        .collect()
}

/// Bytes a radii file may hold per throat (a radius with a comment), on
/// top of [`protocol::input::MAX_SETTINGS_FILE_BYTES`] for a header.
pub const RADII_FILE_BYTES_PER_THROAT: u64 = 64;

/// Reads one radius \[m\] per line in throat order. Blank lines and `#`
/// comments are skipped; anything else that is not a number in (0, R] is an
/// error naming the line. A file larger than
/// [`RADII_FILE_BYTES_PER_THROAT`] per expected throat (plus 1 MiB) is
/// refused unread.
pub fn read_radii(path: &str, expected: usize, r_max: f64) -> Result<Vec<f64>, Error> {
    let limit = (expected as u64)
        .saturating_mul(RADII_FILE_BYTES_PER_THROAT)
        .saturating_add(protocol::input::MAX_SETTINGS_FILE_BYTES);
    let what = format!("radii file for {expected} throats");
    let text =
        protocol::input::read_text(std::path::Path::new(path), limit, &what).map_err(|source| {
            Error::Io {
                path: path.to_string(),
                source,
            }
        })?;
    let mut radii = Vec::with_capacity(expected);
    for (i, line) in text.lines().enumerate() {
        let s = line.split('#').next().unwrap_or("").trim();
        if s.is_empty() {
            continue;
        }
        let err = |message: String| Error::RadiiFile {
            path: path.to_string(),
            line: i + 1,
            message,
        };
        let r: f64 = s
            .parse()
            .map_err(|_| err(format!("`{s}` is not a number")))?;
        if !(r > 0.0 && r <= r_max) {
            return Err(err(format!(
                "radius {s} m is outside the allowed range (0, R = {r_max:e} m]"
            )));
        }
        radii.push(r);
    }
    if radii.len() != expected {
        return Err(Error::RadiiCount {
            path: path.to_string(),
            found: radii.len(),
            expected,
        });
    }
    Ok(radii)
}
