//! The offline proposer: deterministic per seed and sample, diverse across samples, task-aware,
//! valid reward code, and revisions that follow the reflection statistics.

use stride_llm::{Candidate, ChatBackend, ChatRequest, Message, OfflineProposer, Role, sample};

fn request(task: &str) -> ChatRequest {
    ChatRequest {
        messages: vec![
            Message::new(Role::System, "sys"),
            Message::new(Role::User, task),
        ],
        temperature: 1.0,
        max_tokens: 4000,
        turn: None,
    }
}

/// A reflection request: the task, the proposer's first answer, then the feedback.
fn reflection(task: &str, answer: &str, feedback: &str) -> ChatRequest {
    let mut req = request(task);
    req.messages.push(Message::new(Role::Assistant, answer));
    req.messages.push(Message::new(Role::User, feedback));
    req
}

fn code(reply: &str) -> String {
    stride_reward::extract_reward(reply, false).expect("a fenced reward block")
}

#[test]
fn initial_candidates_are_deterministic_diverse_task_aware_and_valid() {
    let sprint = request(
        "Sprint with a flight phase, arm swing opposite to the legs and a slight torso lean.",
    );
    let p = OfflineProposer::new(7);
    let a: Vec<String> = sample(&p, &sprint, 4, 2)
        .into_iter()
        .map(|r| code(&r.unwrap().text))
        .collect();
    let b: Vec<String> = sample(&OfflineProposer::new(7), &sprint, 4, 4)
        .into_iter()
        .map(|r| code(&r.unwrap().text))
        .collect();
    assert_eq!(
        a, b,
        "same seed, same K candidates in the same order, whatever the concurrency"
    );
    let distinct: std::collections::BTreeSet<&String> = a.iter().collect();
    assert_eq!(distinct.len(), 4, "K candidates differ");
    let c = sample(&OfflineProposer::new(8), &sprint, 1, 1)
        .pop()
        .unwrap()
        .unwrap();
    assert_ne!(code(&c.text), a[0], "another seed, another search");
    assert_eq!(c.backend, "offline-proposer");
    for src in &a {
        stride_reward::validate(src).unwrap_or_else(|f| panic!("{f}\n{src}"));
        let cand = Candidate::parse(src).unwrap();
        let names: Vec<&str> = cand.terms.iter().map(|(n, _)| n.as_str()).collect();
        for want in [
            "forward_speed",
            "alive",
            "termination",
            "flight_phase",
            "arm_leg_opposition",
            "torso_lean",
        ] {
            assert!(
                names.contains(&want),
                "sprint candidate lacks {want}: {names:?}"
            );
        }
    }
    let walk = code(&p.complete(&request("Walk forward steadily.")).unwrap().text);
    assert!(
        Candidate::parse(&walk)
            .unwrap()
            .terms
            .iter()
            .any(|(n, _)| n == "gait_contact"),
        "a walking task gets the gait clock"
    );
}

#[test]
fn candidates_compile_for_the_robot() {
    let cache = tempfile::tempdir().unwrap();
    let compiler = stride_reward::Compiler {
        cache_dir: cache.path().to_path_buf(),
        ..Default::default()
    };
    let p = OfflineProposer::new(1);
    let reply = p.complete(&request("Sprint: hips, knees, elbows, arms opposite to legs, lean, no knock knees, step length.")).unwrap();
    compiler
        .compile(&code(&reply.text), &stride_robot::RobotSpec::humanoid16())
        .unwrap_or_else(|f| panic!("{f}"));
}

#[test]
fn revisions_follow_the_statistics() {
    let p = OfflineProposer::new(3);
    let first = p
        .complete(&request("Walk forward, alternating steps."))
        .unwrap();
    let best = Candidate::parse(&code(&first.text)).unwrap();
    let w = |c: &Candidate, n: &str| c.weight(n);
    let feedback = "\
component forward_speed: max 0.020 mean 0.010 min 0.001 corr 0.60
component torque: max -0.900 mean -1.500 min -2.000 corr -0.40
component gait_contact: max 0.0300 mean 0.0300 min 0.0300 corr 0.30
component alive: max 0.040 mean 0.040 min 0.040 corr 0.10
success_rate 0.00
fall_rate 0.60
";
    let req = reflection("Walk forward, alternating steps.", &first.text, feedback);
    let reply = p.complete(&req).unwrap();
    assert!(
        reply.text.contains("dominates")
            && reply.text.contains("nearly constant")
            && reply.text.contains("falls"),
        "{}",
        reply.text
    );
    let revised = Candidate::parse(&code(&reply.text)).unwrap();
    let (t0, t1) = (w(&best, "torque").unwrap(), w(&revised, "torque").unwrap());
    assert!(
        t1 < t0 / 2.0,
        "the dominant torque term is scaled down: {t0} → {t1}"
    );
    assert!(
        w(&revised, "gait_contact").is_none(),
        "the constant gait term is dropped"
    );
    assert!(
        w(&revised, "upright").unwrap() > w(&best, "upright").unwrap() * 1.2,
        "falls strengthen upright"
    );
    assert!(
        w(&revised, "body_contact").is_some(),
        "falls add a body-contact penalty"
    );
    stride_reward::validate(&code(&reply.text)).unwrap();
}

#[test]
fn revision_samples_explore_beyond_the_rules() {
    let p = OfflineProposer::new(5);
    let task =
        "Sprint with a flight phase, arm swing opposite to the legs and a slight torso lean.";
    let first = p.complete(&request(task)).unwrap();
    let best = Candidate::parse(&code(&first.text)).unwrap();
    // Stable but slow: the only rule that fires is "forward speed up".
    let feedback = "\
component forward_speed: max 0.020 mean 0.010 min 0.001 corr 0.60
component alive: max 0.040 mean 0.040 min 0.040 corr 0.10
success_rate 0.00
fall_rate 0.00
";
    let req = reflection(task, &first.text, feedback);
    let replies: Vec<String> = sample(&p, &req, 6, 2)
        .into_iter()
        .map(|r| r.unwrap().text)
        .collect();
    assert!(
        !replies[0].contains("exploring"),
        "sample 0 applies the rules only: {}",
        replies[0]
    );
    let names = |c: &Candidate| c.terms.iter().map(|(n, _)| n.clone()).collect::<Vec<_>>();
    let mut structural = 0;
    for r in &replies[1..] {
        assert!(r.contains("exploring"), "{r}");
        let c = Candidate::parse(&code(r)).unwrap();
        stride_reward::validate(&code(r)).unwrap();
        let ratio = |c: &Candidate, n: &str| c.weight(n).zip(best.weight(n)).map(|(a, b)| a / b);
        // A term added or dropped, or one weight moved far beyond the ±20 % jitter.
        if names(&c) != names(&best)
            || best.terms.iter().any(|(n, _)| {
                n != "forward_speed" && ratio(&c, n).is_some_and(|q| !(0.75..=1.35).contains(&q))
            })
        {
            structural += 1;
        }
    }
    assert!(
        structural >= 4,
        "at least 4 of 5 exploring samples make a real move, got {structural}: {replies:#?}"
    );
    assert_eq!(
        sample(&p, &req, 6, 2)
            .into_iter()
            .map(|r| r.unwrap().text)
            .collect::<Vec<_>>(),
        replies,
        "deterministic per seed and sample"
    );
}

#[test]
fn the_dominant_progress_term_is_kept_while_the_robot_is_slow() {
    let p = OfflineProposer::new(11);
    let task = "Walk forward, alternating steps.";
    let first = p.complete(&request(task)).unwrap();
    let best = Candidate::parse(&code(&first.text)).unwrap();
    let feedback = "\
component forward_speed: max 2.000 mean 1.000 min 0.100 corr 0.91
component torque: max -0.500 mean -1.000 min -2.000 corr -0.40
component upright: max -0.005 mean -0.010 min -0.020 corr 0.30
component action_rate: max -0.005 mean -0.010 min -0.020 corr 0.20
component termination: max 0.000 mean -0.010 min -0.020 corr 0.60
success_rate 0.00
fall_rate 0.00
";
    let req = reflection(task, &first.text, feedback);
    let reply = p.complete(&req).unwrap();
    let revised = Candidate::parse(&code(&reply.text)).unwrap();
    let w = |c: &Candidate, n: &str| c.weight(n).unwrap();
    assert!(
        reply
            .text
            .contains("`forward_speed` dominates, but it pays for the task"),
        "{}",
        reply.text
    );
    assert!(
        w(&revised, "forward_speed") > w(&best, "forward_speed"),
        "kept, and pushed up because the robot is stable but slow"
    );
    assert!(
        w(&revised, "torque") < w(&best, "torque") / 2.0,
        "a dominant penalty is still scaled down"
    );
}
