//! `hikctl` against a live `hikd`: the simulator plays the robot; tasks are pushed, listed and
//! popped; obstacles added and removed; status and watch print; refusals exit 1 with the
//! daemon's reason.

use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// `hikctl --prefix <prefix> <args>`, waiting up to 10 s for answers: the demo, bench and
/// soak tests beside this one load the machine's two cores with daemons of their own.
fn run(prefix: &str, args: &[&str]) -> Output {
    Command::new(hik_tests::hikctl())
        .args(["--prefix", prefix, "--timeout", "10"])
        .args(args)
        .output()
        .expect("hikctl")
}

/// The demo, bench and soak each start a daemon at 1 kHz (in a debug build, one core's worth of
/// work each) and a simulated robot: on CI's two cores, run at once they starve each other and
/// the bench's figures mean nothing. They take turns.
fn one_daemon_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    static TURN: std::sync::Mutex<()> = std::sync::Mutex::new(());
    TURN.lock().unwrap_or_else(|e| e.into_inner())
}

fn text(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned() + &String::from_utf8_lossy(&o.stderr)
}

/// Poll `hikctl status` until `ok` holds.
fn wait_status(prefix: &str, what: &str, ok: impl Fn(&str) -> bool) -> String {
    let end = Instant::now() + Duration::from_secs(60);
    loop {
        let o = run(prefix, &["status"]);
        let t = text(&o);
        if o.status.success() && ok(&t) {
            return t;
        }
        assert!(Instant::now() < end, "{what}: last status:\n{t}");
        std::thread::sleep(Duration::from_millis(100));
    }
}

#[test]
fn hikctl_drives_a_daemon_with_its_simulator() {
    let prefix = format!("hik-ctl-{}", std::process::id());
    let mut daemon = Command::new(hik_tests::hikd())
        .args(["run", "--prefix", &prefix, "--priority", "0", "--log", "warn", "--duration", "120"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("hikd");
    // The daemon's services appear; before that hikctl says the daemon is not running.
    let end = Instant::now() + Duration::from_secs(60);
    while !run(&prefix, &["tasks", "list"]).status.success() {
        assert!(Instant::now() < end, "hikd did not come up");
        std::thread::sleep(Duration::from_millis(100));
    }
    let mut sim = Command::new(hik_tests::hikctl())
        .args([
            "--prefix",
            &prefix,
            "sim",
            "--duration",
            "100",
            "--latency-ms",
            "1",
            "--noise",
            "1e-5",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("hikctl sim");
    wait_status(&prefix, "commanding", |t| t.contains("commanding"));

    let push = run(
        &prefix,
        &[
            "tasks",
            "push",
            "position",
            "--frame",
            "arm_left_7_link",
            "--point",
            "0,0,-0.1",
            "--position",
            "0.35,0.3,0.2",
            "--gain",
            "5",
        ],
    );
    assert!(push.status.success(), "{}", text(&push));
    let id = String::from_utf8_lossy(&push.stdout).trim().to_owned();
    let list = text(&run(&prefix, &["tasks", "list"]));
    assert!(list.contains("Position") && list.contains("hikctl"), "{list}");
    let st = wait_status(&prefix, "task converged", |t| {
        t.lines().any(|l| {
            l.trim_start().starts_with(&format!("{id}  level 0"))
                && l.contains("satisfied")
                && l.split("error ")
                    .nth(1)
                    .and_then(|e| e.trim().parse::<f64>().ok())
                    .is_some_and(|e| e < 1e-3)
        })
    });
    assert!(st.contains("cycle allocations 0"), "{st}");

    // Obstacles in and out.
    let add = run(
        &prefix,
        &["obstacle", "add", "--id", "4", "--size", "0.05", "--position", "0.5,-0.3,0.2"],
    );
    assert!(add.status.success(), "{}", text(&add));
    wait_status(&prefix, "obstacle alive", |t| t.contains("(1 alive)"));
    assert!(run(&prefix, &["obstacle", "remove", "--id", "4"]).status.success());
    wait_status(&prefix, "obstacle removed", |t| t.contains("(0 alive)"));

    // Refusals carry the daemon's reason and exit 1.
    let bad = run(
        &prefix,
        &["tasks", "push", "position", "--frame", "no_such_link", "--position", "0,0,0"],
    );
    assert!(!bad.status.success());
    assert!(text(&bad).contains("unknown frame"), "{}", text(&bad));
    let unknown = run(&prefix, &["tasks", "pop", "17"]);
    assert!(!unknown.status.success() && text(&unknown).contains("unknown task"));
    assert!(run(&prefix, &["tasks", "pop", &id]).status.success());
    let watch = run(&prefix, &["watch", "--count", "1"]);
    assert!(watch.status.success() && text(&watch).contains("wake-up"), "{}", text(&watch));

    let _ = sim.kill();
    let _ = sim.wait();
    let _ = Command::new("kill").args(["-TERM", &daemon.id().to_string()]).status();
    let st = daemon.wait().expect("hikd exit");
    assert!(st.success(), "hikd exit {st}");
    // Without a daemon, hikctl says so.
    let none = run(&prefix, &["status"]);
    assert!(!none.status.success() && text(&none).contains("no hikd serves"), "{}", text(&none));
    // A timeout that is not a positive number of seconds is refused before anything runs.
    let zero = Command::new(hik_tests::hikctl())
        .args(["--prefix", &prefix, "--timeout", "0", "status"])
        .output()
        .expect("hikctl");
    assert!(
        !zero.status.success() && text(&zero).contains("is not a number of seconds"),
        "{}",
        text(&zero)
    );
}

#[test]
fn the_demo_runs_the_daemon_and_the_simulator_and_writes_its_report() {
    let _turn = one_daemon_at_a_time();
    let _ = hik_tests::hikd(); // the demo starts the hikd beside hikctl
    let dir = hik_tests::TempDir::new("demo");
    let out = dir.path().join("report");
    let o = Command::new(hik_tests::hikctl())
        .args(["demo", "--duration", "5", "--no-live", "--out", out.to_str().unwrap()])
        .output()
        .expect("hikctl demo");
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(t.contains("demo finished") && t.contains("cycle allocations 0"), "{t}");
    // Every command it recorded, on the simulated drive, within the velocity and acceleration
    // limits (1e-9 relative).
    assert!(t.contains("simulated drive: lag") && t.contains("(within the drive limits)"), "{t}");
    for f in
        ["demo.csv", "distances.svg", "task-errors.svg", "compute.svg", "summary.txt", "hikd.log"]
    {
        let p = out.join(f);
        assert!(p.metadata().is_ok_and(|m| m.len() > 0), "{} missing or empty", p.display());
    }
    let csv = std::fs::read_to_string(out.join("demo.csv")).unwrap();
    // A sample per round of the script (three task updates answered, an obstacle sent): on a
    // loaded 2-core machine with a debug daemon, a few per second.
    assert!(csv.lines().count() > 20, "{} samples", csv.lines().count());
    // The daemon the demo started is gone, its services with it.
    let log = std::fs::read_to_string(out.join("hikd.log")).unwrap();
    assert!(log.contains("shared-memory resources removed"), "{log}");
}

#[test]
fn bench_records_the_daemon_beside_a_baseline_and_writes_its_report() {
    let _turn = one_daemon_at_a_time();
    let _ = hik_tests::hikd();
    let dir = hik_tests::TempDir::new("bench");
    let out = dir.path().join("report");
    let o = Command::new(hik_tests::hikctl())
        .args(["bench", "--duration", "3", "--priority", "0", "--out", out.to_str().unwrap()])
        .output()
        .expect("hikctl bench");
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    for row in [
        "baseline wake-up",
        "daemon wake-up",
        "daemon compute",
        "solve",
        "state → command",
        "daemon / baseline wake-up: p50",
    ] {
        assert!(t.contains(row), "no {row:?} in\n{t}");
    }
    assert!(t.contains("cycle allocations 0"), "{t}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("bench.json")).unwrap()).unwrap();
    assert_eq!(json["schema"], "hik.bench.v1");
    assert!(json["daemon"]["cycles"].as_u64().unwrap() > 1000, "{}", json["daemon"]["cycles"]);
    // Every consecutive pair of commands within the drive limits (1e-9 relative), nearly every
    // command checked (a debug daemon on a loaded machine sends fewer than one per period).
    let c = &json["commands"];
    let (pairs, commands) = (c["pairs"].as_u64().unwrap(), c["commands"].as_u64().unwrap());
    assert!(commands > 100 && pairs * 10 >= commands * 9, "{c}");
    assert!(c["max_velocity_ratio"].as_f64().unwrap() <= 1.0 + 1e-9, "{c}");
    assert!(c["max_acceleration_ratio"].as_f64().unwrap() <= 1.0 + 1e-9, "{c}");
    assert_eq!(c["within_limits"], true);
    for k in ["baseline_wake", "state_to_command"] {
        assert!(!json[k]["buckets_ns_count"].as_array().unwrap().is_empty(), "{k}");
    }
    let svg = std::fs::read_to_string(out.join("latency-histogram.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("baseline wake-up"));
}

/// The short soak of CI (`hikctl soak --duration 600` is the long one): 30 s at 1 kHz with
/// moving obstacles and task churn every 100 ms; every check of the soak must pass.
#[test]
fn a_30_s_soak_passes_its_checks() {
    let _turn = one_daemon_at_a_time();
    let _ = hik_tests::hikd();
    let dir = hik_tests::TempDir::new("soak");
    let out = dir.path().join("report");
    let o = Command::new(hik_tests::hikctl())
        .args(["soak", "--duration", "30", "--priority", "0", "--out", out.to_str().unwrap()])
        .output()
        .expect("hikctl soak");
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("soak.json")).unwrap()).unwrap();
    assert_eq!(json["schema"], "hik.soak.v1");
    assert_eq!(json["passed"], true, "{t}");
    for c in json["checks"].as_array().unwrap() {
        assert_eq!(c["ok"], true, "{c}");
    }
    // 30 s of churn every 100 ms, and the refusals it provokes, all answered.
    assert!(json["task_requests"].as_u64().unwrap() >= 250, "{t}");
    assert!(json["expected_refusals"].as_u64().unwrap() >= 30, "{t}");
    assert!(json["daemon"]["cycles"].as_u64().unwrap() > 20_000, "{t}");
    assert_eq!(json["nonfinite_commands"], 0);
    let c = &json["commands"];
    let (pairs, commands) = (c["pairs"].as_u64().unwrap(), c["commands"].as_u64().unwrap());
    assert!(commands > 1_000 && pairs * 10 >= commands * 9, "{c}");
    assert!(c["max_acceleration_ratio"].as_f64().unwrap() <= 1.0 + 1e-9, "{c}");
}
