//! `stride run --executor slurm` against a real single-host Slurm (slurmctld, slurmd and munge
//! from Debian, brought up by `scripts/setup-slurm.sh`, which the README's test command and CI
//! run): a tiny search whose candidates train as sbatch array tasks (one at a time), one of them
//! cancelled with `scancel` while it runs and one while it is still queued. Each becomes a failed
//! candidate with Slurm's reason, their repairs train, and the search finishes.

mod common;

use std::process::Command;
use std::time::{Duration, Instant};

use stride_reward::FailureClass;
use stride_search::{CandidateKind, Status, Store};

use common::search::{job_handle, spawn_cluster_run};

fn slurm_up() {
    let ok = Command::new("sinfo")
        .args(["-h", "-o", "%T"])
        .output()
        .is_ok_and(|o| {
            let state = String::from_utf8_lossy(&o.stdout);
            o.status.success()
                && ["idle", "mixed", "allocated"]
                    .iter()
                    .any(|s| state.contains(s))
        });
    assert!(
        ok,
        "no Slurm node up: run scripts/setup-slurm.sh first (the README's test command does)"
    );
}

fn scontrol(handle: &str) -> String {
    let out = Command::new("scontrol")
        .args(["show", "job", "-o", handle])
        .output()
        .unwrap();
    String::from_utf8_lossy(&out.stdout).into_owned()
}

#[test]
fn a_tiny_search_trains_as_slurm_jobs_and_a_cancelled_job_fails_its_candidate() {
    slurm_up();
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    // Polled often, so the test is quick; 2 GiB per job fits the CI machine; one task at a time,
    // so the last one is still queued while the first runs.
    // Long enough (about 10 s each) that a cancel reaches a running job before it is done.
    let child = spawn_cluster_run(
        dir.path(),
        &run,
        "slurm",
        3,
        100_000,
        "[executor.slurm]\npoll_s = 0.2\nmem_gb = 2\nmax_parallel = 1\n",
    );
    let queued = job_handle(&run, "flat/i0/s2a0", Duration::from_secs(300));
    assert!(
        scontrol(&queued).contains("JobState=PENDING"),
        "{}",
        scontrol(&queued)
    );
    let cancel = Command::new("scancel").arg(&queued).output().unwrap();
    assert!(cancel.status.success(), "{cancel:?}");
    let victim = job_handle(&run, "flat/i0/s1a0", Duration::from_secs(300));
    // Cancelled once it runs (a task cancelled while queued vanishes from Slurm at once; the
    // executor handles that too, but this test wants Slurm's own CANCELLED state).
    let t0 = Instant::now();
    while !scontrol(&victim).contains("JobState=RUNNING") {
        assert!(
            t0.elapsed() < Duration::from_secs(300),
            "{victim} never ran"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let cancel = Command::new("scancel").arg(&victim).output().unwrap();
    assert!(cancel.status.success(), "{cancel:?}");
    let out = child.wait_with_output().unwrap();
    common::assert_success(&out);

    let store = Store::open(&run).unwrap();
    let cancelled = store.candidate("flat/i0/s1a0").unwrap().unwrap();
    assert_eq!(
        cancelled.failure_class(),
        Some(FailureClass::TrainCancelled),
        "{cancelled:?}"
    );
    assert!(
        cancelled.message().contains("slurm job") && cancelled.message().contains("CANCELLED"),
        "{}",
        cancelled.message()
    );
    assert!(
        scontrol(&victim).contains("JobState=CANCELLED"),
        "{}",
        scontrol(&victim)
    );
    // The others trained as Slurm jobs, and so did the cancelled one's repair.
    let all = store.candidates("flat").unwrap();
    let trained: Vec<_> = all
        .iter()
        .filter(|c| c.status() == Status::Trained)
        .collect();
    assert_eq!(trained.len(), 3, "{all:#?}");
    for c in &trained {
        assert!(matches!(c.kind, CandidateKind::Llm { .. }));
        let h = store.meta(&format!("job:{}", c.id)).unwrap().unwrap();
        let (array, task) = h.split_once('_').unwrap();
        assert!(
            array.parse::<u64>().is_ok() && task.parse::<u32>().is_ok(),
            "{h}"
        );
        let info = scontrol(&h);
        assert!(info.contains("JobState=COMPLETED"), "{h}: {info}");
        assert!(info.contains("JobName=stride"), "{info}");
        assert!(c.fitness().unwrap().is_finite());
    }
    for repair in ["flat/i0/s1a1", "flat/i0/s2a1"] {
        assert_eq!(
            store.candidate(repair).unwrap().unwrap().status(),
            Status::Trained
        );
    }
    // Slurm's own logs of each array task are kept in the run directory.
    let logs = std::fs::read_dir(run.join("slurm"))
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .unwrap()
                .path()
                .extension()
                .is_some_and(|x| x == "out")
        })
        .count();
    assert!(logs >= 3, "{logs} Slurm logs");
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(run.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["finished"], true);
}

#[test]
fn a_resumed_run_reattaches_to_its_slurm_jobs_instead_of_submitting_them_again() {
    slurm_up();
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let mut child = spawn_cluster_run(
        dir.path(),
        &run,
        "slurm",
        2,
        100_000,
        "[executor.slurm]\npoll_s = 0.2\nmem_gb = 2\nmax_parallel = 1\n",
    );
    // The orchestrator dies (SIGKILL) while the first task runs and the second is queued; Slurm
    // keeps both.
    let first = job_handle(&run, "flat/i0/s0a0", Duration::from_secs(300));
    let t0 = Instant::now();
    while !scontrol(&first).contains("JobState=RUNNING") {
        assert!(t0.elapsed() < Duration::from_secs(300), "{first} never ran");
        std::thread::sleep(Duration::from_millis(50));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let second = job_handle(&run, "flat/i0/s1a0", Duration::from_secs(10));
    let out = Command::new(env!("CARGO_BIN_EXE_stride"))
        .args(["run", "--media-seconds", "0", "--quiet", "--resume"])
        .arg(&run)
        .output()
        .unwrap();
    common::assert_success(&out);
    let store = Store::open(&run).unwrap();
    for (id, h) in [("flat/i0/s0a0", &first), ("flat/i0/s1a0", &second)] {
        let c = store.candidate(id).unwrap().unwrap();
        assert_eq!(c.status(), Status::Trained, "{c:?}");
        // Submitted once, by the first session; the resume followed the same Slurm job.
        assert_eq!(
            store.training_starts(id).unwrap(),
            1,
            "{id} was submitted again"
        );
        assert_eq!(&store.meta(&format!("job:{id}")).unwrap().unwrap(), h);
        assert!(
            scontrol(h).contains("JobState=COMPLETED"),
            "{}",
            scontrol(h)
        );
    }
}
