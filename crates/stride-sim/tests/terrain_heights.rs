//! The heightfield MuJoCo collides with has the generator's heights, and the host-side height
//! query (used for base and foot heights) agrees with MuJoCo between the grid vertices too.

use mujoco_rs::prelude::*;
use rand::{Rng, SeedableRng};
use stride_robot::RobotSpec;
use stride_sim::{SimConfig, SimModel, Terrain, TerrainConfig, TerrainKind};

fn model(kind: TerrainKind, seed: u64) -> std::sync::Arc<SimModel> {
    let mut sim = SimConfig::default();
    sim.terrain.kind = kind;
    sim.terrain.seed = seed;
    sim.terrain.length = 12.0;
    SimModel::new(RobotSpec::humanoid16(), sim).unwrap()
}

/// The first geom a ray straight down from 5 m hits at (x, y), robot excluded, and its height.
fn cast_down(data: &mut MjData<std::sync::Arc<MjModel>>, x: f64, y: f64) -> (Option<usize>, f64) {
    let mut group = [0u8; 6];
    group[0] = 1;
    let (geom, dist) = data.ray(
        &[x, y, 5.0],
        &[0.0, 0.0, -1.0],
        Some(&group),
        true,
        None,
        None,
    );
    (geom, 5.0 - dist)
}

/// Height of the ground at (x, y), which the ray must hit first.
fn ray_height(data: &mut MjData<std::sync::Arc<MjModel>>, ground: usize, x: f64, y: f64) -> f64 {
    let (geom, h) = cast_down(data, x, y);
    assert_eq!(geom, Some(ground), "ray at ({x}, {y}) hit {geom:?}");
    h
}

#[test]
fn heightfield_heights_equal_the_generator() {
    for kind in [TerrainKind::Wave, TerrainKind::RandomUniform] {
        let m = model(kind, 3);
        let t = &m.terrain;
        let (lo, hi) = t.height_bounds();
        assert!(hi - lo > 0.02, "{kind}: terrain is not rough: {lo}..{hi}");
        let mut data = MjData::new(m.mujoco_arc());
        // Move the robot out of the way of the rays.
        data.qpos_mut()[2] = 50.0;
        data.forward();
        let ground = m
            .mujoco()
            .name_to_id(MjtObjBase::mjOBJ_GEOM, "ground")
            .unwrap();
        let tol = 1e-5 + (hi - lo) * 1e-6; // MuJoCo stores elevations as f32
        for r in (0..t.nrow).step_by(7) {
            for c in (1..t.ncol - 1).step_by(5) {
                let (x, y) = t.vertex(c, r);
                let want = t.heights[r * t.ncol + c];
                let got = ray_height(&mut data, ground, x, y);
                assert!(
                    (got - want).abs() < tol,
                    "{kind} vertex ({c},{r}) at ({x:.2},{y:.2}): MuJoCo {got}, generator {want}"
                );
            }
        }
        let mut rng = rand_pcg::Pcg64::seed_from_u64(9);
        for _ in 0..500 {
            let x = rng.random_range(-5.9..5.9);
            let y = rng.random_range(-9.9..9.9);
            let got = ray_height(&mut data, ground, x, y);
            let want = t.height(x, y);
            assert!(
                (got - want).abs() < tol,
                "{kind} at ({x:.3},{y:.3}): MuJoCo {got}, Terrain::height {want}"
            );
        }
    }
}

#[test]
fn terrain_is_a_function_of_its_seed_and_levels_rise_in_difficulty() {
    let mut cfg = TerrainConfig {
        kind: TerrainKind::RandomUniform,
        length: 10.0,
        ..TerrainConfig::default()
    };
    let a = Terrain::generate(&cfg);
    assert_eq!(a, Terrain::generate(&cfg), "same seed, same terrain");
    cfg.seed = 1;
    assert_ne!(
        a.heights,
        Terrain::generate(&cfg).heights,
        "another seed, another terrain"
    );
    for kind in [TerrainKind::Wave, TerrainKind::RandomUniform] {
        let t = Terrain::generate(&TerrainConfig {
            kind,
            length: 10.0,
            ..TerrainConfig::default()
        });
        let roughness = |level: u32| {
            let y = t.lane_center(0, level);
            (0..200)
                .map(|i| t.height(-2.0 + i as f64 * 0.03, y).abs())
                .fold(0.0, f64::max)
        };
        let r: Vec<f64> = (0..t.config.levels).map(roughness).collect();
        assert!(
            r.windows(2).all(|w| w[1] > w[0]),
            "{kind}: roughness by level {r:?}"
        );
        // The spawn pad is level.
        let (sx, sy) = t.spawn_point(0, 4);
        assert!(t.height(sx, sy).abs() < 1e-12);
    }
    // Random-uniform heights stay within the range, and on the hardest lane past the run-up
    // (difficulty 1, no blending) they are multiples of the step.
    let t = Terrain::generate(&TerrainConfig {
        kind: TerrainKind::RandomUniform,
        length: 10.0,
        ..TerrainConfig::default()
    });
    let ru = &t.config.random_uniform;
    let mut checked = 0;
    for r in 0..t.nrow {
        for c in 0..t.ncol {
            let (x, y) = t.vertex(c, r);
            let h = t.heights[r * t.ncol + c];
            assert!(h.abs() <= ru.height_range + 1e-12);
            if t.level_at(y) == t.config.levels - 1 && x > t.x_min() + t.config.spawn_pad + 1.0 {
                let q = h / ru.step;
                assert!(
                    (q - q.round()).abs() < 1e-9,
                    "height {h} is not a multiple of {}",
                    ru.step
                );
                checked += 1;
            }
        }
    }
    assert!(checked > 1000);
    assert!(
        Terrain::generate(&TerrainConfig::default())
            .heights
            .is_empty(),
        "flat terrain is a plane"
    );
}

#[test]
fn a_mixed_terrain_lays_its_kinds_side_by_side_and_each_env_keeps_to_its_block() {
    let mut sim = SimConfig::default();
    sim.terrain.mix = vec![
        TerrainKind::Flat,
        TerrainKind::Wave,
        TerrainKind::RandomUniform,
    ];
    sim.terrain.length = 12.0;
    sim.validate().unwrap();
    let t = Terrain::generate(&sim.terrain);
    let c = &t.config;
    assert_eq!(c.width(), 3.0 * c.levels as f64 * c.lane_width);
    // Past the run-up, the flat block is level, the wave block is smooth and the random block is
    // quantised to its step on its hardest lane; every block is rougher on its harder lanes.
    let (mut peak, mut off_step) = ([[0.0f64; 5]; 3], [0usize; 3]);
    for r in 0..t.nrow {
        for col in 0..t.ncol {
            let (x, y) = t.vertex(col, r);
            if x < t.x_min() + c.spawn_pad + 1.0 {
                continue;
            }
            let (b, level) = t.lane_at(y);
            let h = t.heights[r * t.ncol + col];
            let p = &mut peak[b as usize][level as usize];
            *p = p.max(h.abs());
            let q = h / c.random_uniform.step;
            if level == c.levels - 1 && (q - q.round()).abs() > 1e-9 {
                off_step[b as usize] += 1;
            }
        }
    }
    assert!(
        peak[0].iter().all(|&p| p == 0.0),
        "flat block {:?}",
        peak[0]
    );
    for b in [1, 2] {
        assert!(
            peak[b].windows(2).all(|w| w[1] > w[0]),
            "block {b}: {:?}",
            peak[b]
        );
    }
    assert!(off_step[1] > 100, "waves are not quantised");
    assert_eq!(
        off_step[2], 0,
        "random-uniform heights are multiples of the step"
    );
    let model = SimModel::new(RobotSpec::humanoid16(), sim).unwrap();
    let mut venv = stride_sim::VecEnv::new(model, 6, 1, 0).unwrap();
    for (i, e) in venv.envs().iter().enumerate() {
        assert_eq!(e.terrain_kind(), c.mix[i % 3], "env {i}");
        let (block, level) = t.lane_at(e.state().base_pos[1]);
        assert_eq!(
            (block, level),
            ((i % 3) as u32, 0),
            "env {i} spawned in its block"
        );
    }
    // Promoted, an environment stays in its block.
    venv.envs_mut()[4].set_level(3);
    venv.envs_mut()[4].reset();
    assert_eq!(t.lane_at(venv.envs()[4].state().base_pos[1]), (1, 3));
    let twice = vec![TerrainKind::Wave, TerrainKind::Wave];
    let mut bad = SimConfig::default();
    bad.terrain.mix = twice;
    let e = bad.validate().unwrap_err().to_string();
    assert!(e.contains("terrain.mix") && e.contains("twice"), "{e}");
}

#[test]
fn a_flat_border_surrounds_the_lanes_and_leaves_their_heights_as_they_were() {
    let build = |border: f64| {
        let mut sim = SimConfig::default();
        sim.terrain.kind = TerrainKind::RandomUniform;
        sim.terrain.length = 12.0;
        sim.terrain.border = border;
        SimModel::new(RobotSpec::humanoid16(), sim).unwrap()
    };
    let (bordered, bare) = (build(3.0), build(0.0));
    let (t, t0) = (&bordered.terrain, &bare.terrain);
    assert_eq!((t.ncol, t.nrow), (t0.ncol + 60, t0.nrow + 60));
    // Inside the lanes every height is the one the bare terrain has, to the bit.
    let mut rng = rand_pcg::Pcg64::seed_from_u64(4);
    for _ in 0..2000 {
        let (x, y) = (rng.random_range(-6.0..6.0), rng.random_range(-10.0..10.0));
        assert_eq!(t.height(x, y), t0.height(x, y), "at ({x}, {y})");
    }
    // Beyond each edge of the lanes there is level ground to stand on, and without a border
    // there is nothing.
    let beyond = [
        (-7.5, 0.0),
        (7.5, 0.0),
        (0.0, -11.5),
        (0.0, 11.5),
        (-8.5, -12.5),
    ];
    for (m, has_ground) in [(&bordered, true), (&bare, false)] {
        let mut data = MjData::new(m.mujoco_arc());
        data.qpos_mut()[2] = 50.0;
        data.forward();
        for &(x, y) in &beyond {
            let (geom, h) = cast_down(&mut data, x, y);
            if has_ground {
                assert!(geom.is_some(), "no ground at ({x}, {y})");
                assert!(h.abs() < 1e-5, "ground at ({x}, {y}) is at {h}");
                assert_eq!(m.terrain.height(x, y), 0.0);
            } else {
                assert_eq!(geom, None, "ground at ({x}, {y}) without a border");
            }
        }
    }
}
