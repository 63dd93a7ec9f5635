//! Same seed → same trajectory, whatever the thread count.

use rand::{Rng, SeedableRng};
use stride_robot::RobotSpec;
use stride_sim::{SimConfig, SimModel, TerrainKind, VecEnv};

fn rollout(
    model: std::sync::Arc<SimModel>,
    threads: usize,
    seed: u64,
) -> (Vec<f32>, Vec<[f64; 3]>, usize) {
    let mut envs = VecEnv::new(model.clone(), 6, threads, seed).unwrap();
    let mut rng = rand_pcg::Pcg64::seed_from_u64(42);
    let mut actions = vec![0.0f32; envs.len() * model.num_actions()];
    let mut obs = Vec::new();
    let mut dones = 0;
    for _ in 0..150 {
        actions
            .iter_mut()
            .for_each(|a| *a = rng.random_range(-1.5..1.5));
        envs.step(&actions).unwrap();
        obs.extend_from_slice(envs.observations());
        dones += envs.outcomes().iter().filter(|o| o.done()).count();
    }
    let pos = envs.envs().iter().map(|e| e.state().base_pos).collect();
    (obs, pos, dones)
}

#[test]
fn same_seed_same_trajectory_on_one_and_two_threads() {
    let mut sim = SimConfig::default();
    sim.terrain.kind = TerrainKind::RandomUniform;
    sim.terrain.length = 12.0;
    let model = SimModel::new(RobotSpec::humanoid16(), sim).unwrap();
    let (o1, p1, d1) = rollout(model.clone(), 1, 5);
    let (o2, p2, d2) = rollout(model.clone(), 2, 5);
    assert!(
        d1 > 0,
        "the random actions should make some robots fall and reset"
    );
    assert_eq!(d1, d2);
    assert_eq!(p1, p2);
    assert!(o1 == o2, "observations differ between 1 and 2 threads");
    let (o3, _, _) = rollout(model, 2, 6);
    assert!(o1 != o3, "another seed should give another trajectory");
}
