//! Every method, under both rule sets, end to end on MountainCar: `n_skills` in metrics.csv
//! changes exactly where schedule.csv says the schedule added skills.

use crate::common::csv_rows as csv;

/// Train one method with one copy (so round e + 1 is the first episode started after round e)
/// and check metrics.csv against schedule.csv; returns the increments.
fn check(method: &str, rules: &str, extra: &[&str]) -> Vec<(usize, usize, usize)> {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let args = vec![
        "train",
        "--env",
        "mountain-car",
        "--envs",
        "1",
        "--method",
        method,
        "--rules",
        rules,
        "--episodes",
        "40",
        "--max-episode-steps",
        "12",
        "--hidden",
        "16",
        "--batch",
        "16",
        "--min-rounds",
        "3",
        "--min-rounds-mult",
        "1.0",
        "--interval",
        "4",
        "--window",
        "2",
        "--max-skills",
        "6",
        "--skills",
        "4",
        "--seed",
        "1",
        "--out",
        out.to_str().unwrap(),
    ];
    let args = crate::common::with_overrides(args, extra);
    let o = crate::common::run(&args);
    assert!(o.status.success(), "{method}/{rules}: {}", String::from_utf8_lossy(&o.stderr));
    let rows = csv(out.join("metrics.csv"));
    let incs: Vec<(usize, usize, usize)> = csv(out.join("schedule.csv"))
        .iter()
        .map(|r| (r[0].parse().unwrap(), r[1].parse().unwrap(), r[2].parse().unwrap()))
        .collect();
    let start = if method == "baseline" { 4 } else { 2 };
    let mut n = start;
    let mut pending = incs.iter().peekable();
    for (i, row) in rows.iter().enumerate() {
        let episode: usize = row[0].parse().unwrap();
        assert_eq!(episode, i + 1);
        assert_eq!(row[3].parse::<usize>().unwrap(), n, "{method}/{rules}: round {episode} was sampled under n = {n}");
        assert!(row[2].parse::<usize>().unwrap() < n, "skill below n");
        if method == "diverse2" {
            assert!(!row[9].is_empty(), "diverse2 records its metric");
        }
        if let Some(&&(e, from, to)) = pending.peek() {
            if e == episode {
                assert_eq!(from, n);
                assert!(to > from && to <= 6, "{method}/{rules}: increment {from} -> {to} within the cap");
                n = to;
                pending.next();
            }
        }
    }
    assert!(pending.next().is_none(), "{method}/{rules}: schedule.csv names rounds metrics.csv lacks");
    incs
}

#[test]
fn baseline_holds_n() {
    for rules in ["paper", "reference"] {
        assert!(check("baseline", rules, &[]).is_empty());
    }
}

#[test]
fn naive_adds_at_the_interval() {
    // R = 3 constant, j = 4, cap 6: paper adds at rounds 4, 8, 12, 16; reference checks before
    // episode e and adds where (e + 1) % 4 = 0, before episodes 3, 7, 11, 15: after rounds 2,
    // 6, 10, 14.
    let e: Vec<usize> = check("naive", "paper", &[]).iter().map(|i| i.0).collect();
    assert_eq!(e, vec![4, 8, 12, 16]);
    let e: Vec<usize> = check("naive", "reference", &[]).iter().map(|i| i.0).collect();
    assert_eq!(e, vec![2, 6, 10, 14]);
}

/// The published loop checks its schedule before each episode it plays, and plays none after its
/// last: a reference run makes no increment after its last round (the check before episode 11 of
/// a 10-episode run would add), while under paper rules the last round's own check is made.
#[test]
fn no_reference_increment_follows_the_last_round() {
    let e: Vec<usize> = check("naive", "reference", &["--episodes", "10"]).iter().map(|i| i.0).collect();
    assert_eq!(e, vec![2, 6]);
    let e: Vec<usize> = check("naive", "paper", &["--episodes", "8"]).iter().map(|i| i.0).collect();
    assert_eq!(e, vec![4, 8]);
}

/// The n each episode plays under the published code's loop: before episode e (from 1) it adds k
/// when `e − last ≥ R` and the method's test holds (naive: `(e + 1) mod j = 0`; envinformed:
/// `e − (the episode of the best return so far) ≥ R`), then `last = e`, `R ← R·R_mult`; then it
/// plays episode e and records its return.
fn published_loop(method: &str, returns: &[f64], (r0, mult, j, cap): (f64, f64, usize, usize)) -> Vec<usize> {
    let (mut n, mut r, mut last, mut best, mut best_at) = (2, r0, 0, f64::NEG_INFINITY, 0);
    let mut played = Vec::new();
    for e in 1..=returns.len() {
        if (e - last) as f64 >= r {
            let add = match method {
                "naive" => (e + 1) % j == 0,
                "envinformed" => (e - best_at) as f64 >= r,
                _ => unreachable!(),
            };
            if add {
                last = e;
                r *= mult;
                n = (n + 1).min(cap);
            }
        }
        played.push(n);
        if returns[e - 1] > best {
            best = returns[e - 1];
            best_at = e;
        }
    }
    played
}

/// With one copy, a reference run's schedule decisions fall on the episodes the published code's
/// do: naive by hand (R = 3, R_mult = 1.5, j = 4: before episode 3, R → 4.5; 7 too early; 11,
/// R → 6.75; 15 too early; 19), and envinformed from the run's own returns.
#[test]
fn reference_schedules_act_on_the_published_codes_episodes() {
    let rules = ["--min-rounds-mult", "1.5", "--episodes", "30", "--max-skills", "6"];
    let ns = |method: &str| -> (Vec<usize>, Vec<f64>) {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("run");
        let mut args = vec!["--envs", "1", "--method", method, "--rules", "reference", "--min-rounds", "3"];
        args.extend(["--interval", "4", "--max-episode-steps", "12"]);
        args.extend(rules);
        crate::common::ok(&crate::common::tiny(&out, &args));
        let rows = csv(out.join("metrics.csv"));
        (rows.iter().map(|r| r[3].parse().unwrap()).collect(), rows.iter().map(|r| r[4].parse().unwrap()).collect())
    };
    let (naive, returns) = ns("naive");
    let by_hand: Vec<usize> =
        (1..=30).map(|e| 2 + (e >= 3) as usize + (e >= 11) as usize + (e >= 19) as usize).collect();
    assert_eq!(naive, by_hand);
    assert_eq!(naive, published_loop("naive", &returns, (3.0, 1.5, 4, 6)));
    let (envinformed, returns) = ns("envinformed");
    let want = published_loop("envinformed", &returns, (3.0, 1.5, 4, 6));
    assert_eq!(envinformed, want, "returns {returns:?}");
    assert!(want.last() >= Some(&4), "the run's returns make the rule act at least twice: {want:?}");
}

#[test]
fn envinformed_diverse1_diverse2_follow_their_logs() {
    for method in ["envinformed", "diverse1", "diverse2"] {
        for rules in ["paper", "reference"] {
            // The reference rules' Diverse1 sums the batches' pseudo-rewards, negative in these
            // short runs, and divides by m1 itself: a rising negative sum reads as a fall, so the
            // default 70 % is never exceeded here; a low threshold lets the rule act.
            let extra: &[&str] =
                if (method, rules) == ("diverse1", "reference") { &["--threshold", "0.01"] } else { &[] };
            let increments = check(method, rules, extra);
            assert!(!increments.is_empty(), "{method}/{rules} never added a skill, so its rule was never shown to act");
        }
    }
    // With a threshold nothing can exceed, the diverse methods never add.
    assert!(check("diverse1", "paper", &["--threshold", "1e300"]).is_empty());
}
