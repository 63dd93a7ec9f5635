//! Terrains: flat ground, waves and random-uniform roughness, generated from a seed.
//!
//! The terrain is a strip along +x (the direction of travel) split across y into `levels` lanes of
//! rising difficulty, as in legged_gym's terrain curriculum: lane `k` has its roughness scaled by
//! `(k + 1) / levels`, and a curriculum raises an environment's level so its next episode starts in
//! a harder lane. A terrain may also `mix` kinds, as legged_gym's terrain types: one block of
//! `levels` lanes per kind, side by side across y, each environment staying in its own block. A flat
//! border surrounds the lanes (legged_gym's `border_size`): MuJoCo has no ground beyond a heightfield,
//! so without it a robot that drifted out of the outermost lane fell into the void and the fall was
//! scored as the policy's. Heights are sampled on a regular grid and handed to MuJoCo as a
//! heightfield; flat terrain is a plane (same surface, half the collision cost).
//! [`Terrain::height`] reproduces MuJoCo's triangulation exactly, so `State.base_height` and
//! `foot_height` are measured against the surface the robot actually touches.

use std::str::FromStr;

use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use serde::{Deserialize, Serialize};

use crate::config::check;
use crate::error::SimError;

/// Which generator shapes the ground.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TerrainKind {
    /// Height 0 everywhere.
    Flat,
    /// Smooth sinusoidal hills in x and y.
    Wave,
    /// Independent uniform heights on a coarse grid, interpolated (Isaac Gym's `random_uniform_terrain`).
    RandomUniform,
}

impl TerrainKind {
    /// All kinds, in the order the CLI lists them.
    pub const ALL: [TerrainKind; 3] = [
        TerrainKind::Flat,
        TerrainKind::Wave,
        TerrainKind::RandomUniform,
    ];

    /// The CLI / config name.
    pub fn name(self) -> &'static str {
        match self {
            TerrainKind::Flat => "flat",
            TerrainKind::Wave => "wave",
            TerrainKind::RandomUniform => "random-uniform",
        }
    }
}

impl FromStr for TerrainKind {
    type Err = SimError;
    fn from_str(s: &str) -> Result<Self, SimError> {
        TerrainKind::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| SimError::UnknownTerrain(s.to_string()))
    }
}

impl std::fmt::Display for TerrainKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Terrain parameters. Lengths in metres.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TerrainConfig {
    /// Generator of every lane, unless `mix` is given. Default flat.
    pub kind: TerrainKind,
    /// Kinds laid side by side, each a block of `levels` lanes (environment `i` runs in block
    /// `i mod mix.len()`); empty: one block of `kind`. Default empty.
    pub mix: Vec<TerrainKind>,
    /// Seed of the random-uniform generator (waves are deterministic). Default 0.
    pub seed: u64,
    /// Extent along x, the direction of travel \[m\]. Default 80 (20 s at 3.5 m/s plus margins).
    pub length: f64,
    /// Width of one difficulty lane along y \[m\]. Default 4.
    pub lane_width: f64,
    /// Number of difficulty lanes. Default 5.
    pub levels: u32,
    /// Horizontal grid spacing of the heightfield \[m\]. Default 0.1.
    pub cell: f64,
    /// Length of the flat run-up at the start of every lane where robots spawn \[m\]. Default 2.
    pub spawn_pad: f64,
    /// Width of the flat margin around all the lanes \[m\], rounded to whole cells. Default 10:
    /// a 20-s episode at 2.5 m/s that starts 0.1 rad off course drifts 5 m sideways, and the
    /// default run's final policy, 1.5–2.5 m from the edge at its start, ran off it in every fall
    /// of its held episodes on wave and random-uniform before there was a border (README, "The
    /// environment").
    pub border: f64,
    /// Wave parameters.
    pub wave: WaveConfig,
    /// Random-uniform parameters.
    pub random_uniform: RandomUniformConfig,
}

/// `h = amplitude · ½(sin(2πx/λ) + cos(2πy/λ))` at the hardest level.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WaveConfig {
    /// Peak height at the hardest level \[m\]. Default 0.1.
    pub amplitude: f64,
    /// Wavelength λ \[m\]. Default 2.0.
    pub wavelength: f64,
}

/// Uniform heights in ±`height_range`, quantised to `step`, on a grid of `patch` spacing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RandomUniformConfig {
    /// Half-range of heights at the hardest level \[m\]. Default 0.05.
    pub height_range: f64,
    /// Height quantisation \[m\]. Default 0.005.
    pub step: f64,
    /// Spacing of the random samples, interpolated bilinearly onto the cell grid \[m\]. Default 0.2.
    pub patch: f64,
}

impl Default for TerrainConfig {
    fn default() -> Self {
        TerrainConfig {
            kind: TerrainKind::Flat,
            mix: Vec::new(),
            seed: 0,
            length: 80.0,
            lane_width: 4.0,
            levels: 5,
            cell: 0.1,
            spawn_pad: 2.0,
            border: 10.0,
            wave: WaveConfig::default(),
            random_uniform: RandomUniformConfig::default(),
        }
    }
}

impl Default for WaveConfig {
    fn default() -> Self {
        WaveConfig {
            amplitude: 0.1,
            wavelength: 2.0,
        }
    }
}

impl Default for RandomUniformConfig {
    fn default() -> Self {
        RandomUniformConfig {
            height_range: 0.05,
            step: 0.005,
            patch: 0.2,
        }
    }
}

impl TerrainConfig {
    /// Checks every field; the error names the first bad one.
    pub fn validate(&self) -> Result<(), SimError> {
        check("terrain.length", self.length, 4.0, 2000.0)?;
        check("terrain.lane_width", self.lane_width, 0.5, 100.0)?;
        check("terrain.levels", self.levels as f64, 1.0, 50.0)?;
        check("terrain.cell", self.cell, 0.02, 1.0)?;
        check("terrain.spawn_pad", self.spawn_pad, 0.0, self.length / 2.0)?;
        check("terrain.border", self.border, 0.0, 100.0)?;
        check("terrain.wave.amplitude", self.wave.amplitude, 0.0, 2.0)?;
        check("terrain.wave.wavelength", self.wave.wavelength, 0.1, 100.0)?;
        check(
            "terrain.random_uniform.height_range",
            self.random_uniform.height_range,
            0.0,
            2.0,
        )?;
        check(
            "terrain.random_uniform.step",
            self.random_uniform.step,
            0.0,
            1.0,
        )?;
        check(
            "terrain.random_uniform.patch",
            self.random_uniform.patch,
            self.cell,
            10.0,
        )?;
        for (i, k) in self.mix.iter().enumerate() {
            if self.mix[..i].contains(k) {
                return Err(SimError::Config {
                    field: "terrain.mix".into(),
                    reason: format!("`{k}` is listed twice"),
                });
            }
        }
        let margin = 2.0 * self.border;
        let cells = ((self.length + margin) / self.cell) * ((self.width() + margin) / self.cell);
        if cells > 4.0e6 {
            return Err(SimError::Config {
                field: "terrain.cell".into(),
                reason: format!(
                    "the grid would have {cells:.0} cells (limit 4e6); use a larger cell"
                ),
            });
        }
        Ok(())
    }

    /// Grid cells of the border on each side.
    fn border_cells(&self) -> usize {
        (self.border / self.cell).round() as usize
    }

    /// Total width across all lanes \[m\].
    pub fn width(&self) -> f64 {
        self.lane_width * (self.levels * self.blocks()) as f64
    }

    /// Blocks of `levels` lanes: one per kind of the mix, else one.
    pub fn blocks(&self) -> u32 {
        self.mix.len().max(1) as u32
    }

    /// The kind of block `b`.
    pub fn block_kind(&self, b: u32) -> TerrainKind {
        self.mix.get(b as usize).copied().unwrap_or(self.kind)
    }

    /// The one kind of every lane, or `None` for a mix of several.
    pub fn single_kind(&self) -> Option<TerrainKind> {
        match self.mix.as_slice() {
            [] => Some(self.kind),
            [k] => Some(*k),
            _ => None,
        }
    }
}

/// A generated terrain: the height grid shared by the MuJoCo model and the host-side height queries.
#[derive(Debug, Clone, PartialEq)]
pub struct Terrain {
    /// The parameters it was generated from.
    pub config: TerrainConfig,
    /// Vertices along x (MuJoCo `ncol`).
    pub ncol: usize,
    /// Vertices along y (MuJoCo `nrow`).
    pub nrow: usize,
    /// Heights \[m\], row-major: `heights[r * ncol + c]` is at [`Terrain::vertex`]`(c, r)`. Empty
    /// if flat.
    pub heights: Vec<f64>,
    /// Grid cells of the flat border on each side of the lanes.
    border: usize,
    /// Cells along x and y covered by the lanes.
    lane_cells: (usize, usize),
}

impl Terrain {
    /// Generates the heights for a validated config.
    pub fn generate(config: &TerrainConfig) -> Terrain {
        let config = config.clone();
        let lane_cells = (
            (config.length / config.cell).round() as usize,
            (config.width() / config.cell).round() as usize,
        );
        if config.single_kind() == Some(TerrainKind::Flat) {
            return Terrain {
                config,
                ncol: 0,
                nrow: 0,
                heights: Vec::new(),
                border: 0,
                lane_cells,
            };
        }
        let border = config.border_cells();
        let ncol = lane_cells.0 + 2 * border + 1;
        let nrow = lane_cells.1 + 2 * border + 1;
        let mut t = Terrain {
            config,
            ncol,
            nrow,
            heights: vec![0.0; ncol * nrow],
            border,
            lane_cells,
        };
        let random = t.random_patches();
        for r in 0..nrow {
            for c in 0..ncol {
                let in_lanes = (border..=border + lane_cells.0).contains(&c)
                    && (border..=border + lane_cells.1).contains(&r);
                if in_lanes {
                    let (x, y) = t.vertex(c, r);
                    t.heights[r * ncol + c] = t.height_at_vertex(x, y, &random);
                }
            }
        }
        t
    }

    /// Grid spacing along x and y \[m\].
    fn spacing(&self) -> (f64, f64) {
        (
            self.config.length / self.lane_cells.0 as f64,
            self.config.width() / self.lane_cells.1 as f64,
        )
    }

    /// World coordinates of grid vertex (column `c`, row `r`); the border's vertices lie outside
    /// `x_min()..x_min() + length` and `±width / 2`.
    pub fn vertex(&self, c: usize, r: usize) -> (f64, f64) {
        let (dx, dy) = self.spacing();
        let b = self.border as f64;
        (
            self.x_min() + (c as f64 - b) * dx,
            -self.config.width() / 2.0 + (r as f64 - b) * dy,
        )
    }

    /// Half the extent of the grid along x and y, border included \[m\]: the heightfield's
    /// radii in MuJoCo's terms (the grid is centred on the origin).
    pub fn half_extent(&self) -> (f64, f64) {
        let (dx, dy) = self.spacing();
        let b = self.border as f64;
        (
            self.config.length / 2.0 + b * dx,
            self.config.width() / 2.0 + b * dy,
        )
    }

    /// x of the terrain's start edge \[m\] (the terrain is centred on x = 0).
    pub fn x_min(&self) -> f64 {
        -self.config.length / 2.0
    }

    /// Whether the ground is a plane (flat everywhere), not a heightfield.
    pub fn is_plane(&self) -> bool {
        self.heights.is_empty()
    }

    /// Centre y of the lane of difficulty `level` in block `block` \[m\].
    pub fn lane_center(&self, block: u32, level: u32) -> f64 {
        let c = &self.config;
        let lane = block.min(c.blocks() - 1) * c.levels + level.min(c.levels - 1);
        -c.width() / 2.0 + (lane as f64 + 0.5) * c.lane_width
    }

    /// Where robots spawn in the lane of difficulty `level` in block `block`: the middle of the
    /// flat run-up.
    pub fn spawn_point(&self, block: u32, level: u32) -> (f64, f64) {
        (
            self.x_min() + (self.config.spawn_pad / 2.0).max(0.5),
            self.lane_center(block, level),
        )
    }

    /// The (block, difficulty level) of the lane that contains `y`.
    pub fn lane_at(&self, y: f64) -> (u32, u32) {
        let c = &self.config;
        let lanes = c.levels * c.blocks();
        let lane = (((y + c.width() / 2.0) / c.lane_width).floor().max(0.0) as u32).min(lanes - 1);
        (lane / c.levels, lane % c.levels)
    }

    /// The difficulty level of the lane that contains `y`.
    pub fn level_at(&self, y: f64) -> u32 {
        self.lane_at(y).1
    }

    fn random_patches(&self) -> Option<(usize, usize, Vec<f64>)> {
        let c = &self.config;
        if !(0..c.blocks()).any(|b| c.block_kind(b) == TerrainKind::RandomUniform) {
            return None;
        }
        let ru = &self.config.random_uniform;
        let nx = (self.config.length / ru.patch).ceil() as usize + 1;
        let ny = (self.config.width() / ru.patch).ceil() as usize + 1;
        let mut rng = Pcg64::seed_from_u64(self.config.seed);
        let mut v = Vec::with_capacity(nx * ny);
        for _ in 0..nx * ny {
            let h: f64 = rng.random_range(-1.0..=1.0);
            v.push(h);
        }
        Some((nx, ny, v))
    }

    /// The generator's height at a vertex, before MuJoCo sees it.
    fn height_at_vertex(&self, x: f64, y: f64, random: &Option<(usize, usize, Vec<f64>)>) -> f64 {
        let c = &self.config;
        let (block, level) = self.lane_at(y);
        let difficulty = (level + 1) as f64 / c.levels as f64;
        // Blend in over one metre after the run-up, so spawning is on level ground.
        let along = x - self.x_min();
        let ramp = ((along - c.spawn_pad) / 1.0).clamp(0.0, 1.0);
        let tau = std::f64::consts::TAU;
        let raw = match c.block_kind(block) {
            TerrainKind::Flat => 0.0,
            TerrainKind::Wave => {
                c.wave.amplitude
                    * 0.5
                    * ((tau * x / c.wave.wavelength).sin() + (tau * y / c.wave.wavelength).cos())
            }
            TerrainKind::RandomUniform => {
                let (nx, ny, v) = random
                    .as_ref()
                    .expect("random patches exist for random-uniform");
                let ru = &c.random_uniform;
                let fx = (along / ru.patch).clamp(0.0, (nx - 1) as f64);
                let fy = ((y + c.width() / 2.0) / ru.patch).clamp(0.0, (ny - 1) as f64);
                let (ix, iy) = (
                    (fx.floor() as usize).min(nx - 2),
                    (fy.floor() as usize).min(ny - 2),
                );
                let (tx, ty) = (fx - ix as f64, fy - iy as f64);
                let at = |i: usize, j: usize| v[j * nx + i];
                let h = (1.0 - ty) * ((1.0 - tx) * at(ix, iy) + tx * at(ix + 1, iy))
                    + ty * ((1.0 - tx) * at(ix, iy + 1) + tx * at(ix + 1, iy + 1));
                let h = h * ru.height_range;
                if ru.step > 0.0 {
                    (h / ru.step).round() * ru.step
                } else {
                    h
                }
            }
        };
        raw * difficulty * ramp
    }

    /// Terrain height at any (x, y) \[m\], on the same triangles MuJoCo collides with: each grid cell is
    /// split along the diagonal from its (c, r) corner to its (c+1, r+1) corner. Outside the grid,
    /// border included, the nearest edge is used.
    pub fn height(&self, x: f64, y: f64) -> f64 {
        if self.heights.is_empty() {
            return 0.0;
        }
        let (dx, dy) = self.spacing();
        // Cell coordinates counted from the lanes' corner, so a point in the lanes interpolates
        // exactly as it would with no border.
        let b = self.border as f64;
        let (nx, ny) = (self.lane_cells.0 as f64, self.lane_cells.1 as f64);
        let fx = ((x - self.x_min()) / dx).clamp(-b, nx + b);
        let fy = ((y + self.config.width() / 2.0) / dy).clamp(-b, ny + b);
        let (cx, cy) = (fx.floor().min(nx + b - 1.0), fy.floor().min(ny + b - 1.0));
        let (tx, ty) = (fx - cx, fy - cy);
        let (c, r) = ((cx + b) as usize, (cy + b) as usize);
        let h = |c: usize, r: usize| self.heights[r * self.ncol + c];
        let (h00, h10, h01, h11) = (h(c, r), h(c + 1, r), h(c, r + 1), h(c + 1, r + 1));
        if tx >= ty {
            h00 + tx * (h10 - h00) + ty * (h11 - h10)
        } else {
            h00 + ty * (h01 - h00) + tx * (h11 - h01)
        }
    }

    /// Lowest and highest height \[m\] (0, 0 when flat).
    pub fn height_bounds(&self) -> (f64, f64) {
        self.heights
            .iter()
            .fold((0.0f64, 0.0f64), |(lo, hi), &h| (lo.min(h), hi.max(h)))
    }
}
