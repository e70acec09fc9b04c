//! Clients: a killed one's tasks, two at once, one stuck and flooding.

use super::*;

#[test]
fn the_tasks_of_a_killed_client_are_popped_after_the_timeout_or_kept_by_config() {
    for keep in [false, true] {
        let prefix = prefix(if keep { "keep" } else { "expire" });
        let dir = hik_tests::TempDir::new("faults");
        let cfg = dir.path().join("reem-like.toml");
        std::fs::write(
            &cfg,
            format!(
                "[robot]\nurdf = \"builtin:reem-like\"\n[daemon]\nclient-timeout-s = 0.3\nclient-tasks = \"{}\"\n",
                if keep { "keep" } else { "remove" }
            ),
        )
        .unwrap();
        let mut d = Daemon::start_config(&prefix, cfg.to_str().unwrap(), &[]);
        let (_c, tasks, status) = d.connect();
        // A detached task of hikctl's (no owner node): it outlives its client.
        let out = Process::new(hik_tests::hikctl())
            .args(["--prefix", &prefix, "--timeout", ANSWER_TIMEOUT_S, "tasks", "push", "position"])
            .args(["--frame", "arm_right_7_link"])
            .args(["--position", "0.3,-0.3,0.2"])
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        // A held one, by another owner, then the holder is killed.
        let mut holder = Hikctl::start(
            &prefix,
            &["tasks", "--owner", "77", "push", "position", "--frame", "arm_left_7_link", "--hold"],
        );
        let id: u32 = holder.first_line().parse().expect("task id");
        let listed = |t: &hik_client::TaskClient| {
            let r = t.list().unwrap();
            r.list[..r.count as usize].iter().map(|i| (i.id, i.owner)).collect::<Vec<_>>()
        };
        assert!(listed(&tasks).contains(&(id, 77)));
        holder.kill9();
        std::thread::sleep(Duration::from_millis(1500));
        let now = listed(&tasks);
        assert_eq!(now.len(), if keep { 2 } else { 1 }, "keep {keep}: {now:?}");
        assert_eq!(now.contains(&(id, 77)), keep, "keep {keep}: {now:?}");
        let st = wait_status(&status, Duration::from_secs(5), "expired count", |s| {
            s.expired_tasks == u64::from(!keep)
        });
        assert_eq!(st.task_count as usize, now.len());
        drop(tasks);
        let (st, err) = d.terminate();
        assert!(st.success(), "hikd exit {st}: {err}");
        if !keep {
            assert!(err.contains("its client is gone"), "{err}");
        }
    }
}

#[test]
fn two_clients_changing_tasks_at_once_each_get_their_own_answers_and_a_consistent_end() {
    let prefix = prefix("concurrent");
    let mut d = Daemon::start_other(&prefix);
    let (_c, tasks, _s) = d.connect();
    let spec = |link: &str, level: u32| {
        let mut s = pose_spec(link, [0.0; 3], [0.3, 0.0, 0.9], [0.0, 0.0, 0.0, 1.0]);
        s.kind = TaskKindCode::Position as u32;
        s.level = level;
        s
    };
    // Each client pushes 6 tasks, then 300 times: moves one of its own to another level, tries
    // to move one of the other's (refused), and every 50 rounds pops and re-pushes one of its
    // own. Every answer must be its own: Ok for its tasks, NotOwner for the other's.
    let barrier = Arc::new(std::sync::Barrier::new(2));
    // The clients stay connected until the daemon's list is read: a client that is gone has
    // its tasks popped after the timeout, which on a loaded machine can come first.
    let listed = Arc::new(std::sync::Barrier::new(3));
    let (done, results) = std::sync::mpsc::channel();
    let ids: Arc<Mutex<[Vec<u32>; 2]>> = Arc::new(Mutex::new([Vec::new(), Vec::new()]));
    let workers: Vec<_> = (0..2u64)
        .map(|w| {
            let (prefix, barrier, ids) = (prefix.clone(), barrier.clone(), ids.clone());
            let (listed, done) = (listed.clone(), done.clone());
            std::thread::spawn(move || {
                let conn = Connection::open(&prefix, ROBOT).expect("node");
                let t = conn.tasks(100 + w).expect("task client");
                let link = if w == 0 { "arm_left_7_link" } else { "arm_right_7_link" };
                let mut mine: Vec<u32> =
                    (0..6).map(|i| t.push(&spec(link, i % 3)).expect("push")).collect();
                ids.lock().unwrap()[w as usize] = mine.clone();
                barrier.wait();
                let theirs = ids.lock().unwrap()[1 - w as usize].clone();
                let mut r = SplitMix64::new(7 + w);
                for round in 0..300u32 {
                    let i = (r.next_u64() % mine.len() as u64) as usize;
                    let mut u = TaskSpec::zeroed();
                    u.level = round % 4;
                    t.update(mine[i], UPDATE_LEVEL, &u).expect("update my own task");
                    // Change one of the other's first ids. Ids are slots and are reused: after
                    // the other popped it, this client's own re-push may have taken it, and then
                    // the answer must be Ok; otherwise NotOwner (or UnknownTask while free).
                    let other = theirs[(r.next_u64() % theirs.len() as u64) as usize];
                    let res = t.update(other, UPDATE_LEVEL, &u);
                    match (mine.contains(&other), res) {
                        (true, Ok(())) => {}
                        (false, Err(ClientError::Refused { code: ResultCode::NotOwner })) => {}
                        (false, Err(ClientError::Refused { code: ResultCode::UnknownTask })) => {}
                        (own, res) => {
                            panic!("client {w}: updating task {other} (mine: {own}): {res:?}")
                        }
                    }
                    if round % 50 == 49 {
                        t.pop(mine[i]).expect("pop my own");
                        mine[i] = t.push(&spec(link, 1)).expect("re-push");
                    }
                }
                // The end state this client expects: its tasks, at level 3 each.
                let mut u = TaskSpec::zeroed();
                u.level = 3;
                for &id in &mine {
                    t.update(id, UPDATE_LEVEL, &u).expect("final update");
                }
                done.send((100 + w, mine)).expect("report");
                drop(done);
                listed.wait();
            })
        })
        .collect();
    drop(done);
    let mut expected: Vec<(u32, u64)> = Vec::new();
    for _ in 0..2 {
        // A worker that panicked has dropped its sender (and the other its own after
        // reporting), and its message is on stderr.
        let Ok((owner, mine)) = results.recv() else { panic!("a worker panicked (see above)") };
        expected.extend(mine.into_iter().map(|id| (id, owner)));
    }
    expected.sort_unstable();
    let list = tasks.list().unwrap();
    listed.wait();
    for h in workers {
        h.join().expect("worker");
    }
    let mut got: Vec<(u32, u64)> =
        list.list[..list.count as usize].iter().map(|i| (i.id, i.owner)).collect();
    got.sort_unstable();
    assert_eq!(got, expected, "the daemon's tasks are exactly what each client was told");
    assert!(list.list[..list.count as usize].iter().all(|i| i.level == 3), "{list:?}");
    drop(tasks);
    let (st, err) = d.terminate();
    assert!(st.success(), "hikd exit {st}: {err}");
}

/// A client that floods task requests and never reads an answer: the daemon keeps answering
/// the others, and the cycle does not notice: its skipped periods during the flood stay within
/// twice what the same daemon skipped in a quiet window of the same length just before, plus a
/// quarter of the window (room for this VM's host stalls; a cycle held up by the flood would
/// skip most of the window). iceoryx2 itself bounds a client to a few requests in flight.
#[test]
fn a_stuck_client_flooding_requests_disturbs_neither_the_others_nor_the_cycle() {
    use iceoryx2::prelude::*;
    let prefix = prefix("stuck");
    let mut d = Daemon::start(&prefix);
    let (_c, tasks, status) = d.connect();
    let _sim = Sim::start(&prefix, velocity_limits());
    wait_status(&status, Duration::from_secs(30), "commanding", |s| s.flags & CMD_HOLD == 0);
    let window = Duration::from_secs(2);
    let skipped = || status.latest().expect("status").map_or(0, |s| s.skipped_periods);
    // A quiet window, with the well-behaved client asking every 20 ms.
    let ask = |until: Instant| {
        let mut n = 0;
        while Instant::now() < until {
            tasks.list().expect("a well-behaved client is answered");
            n += 1;
            std::thread::sleep(Duration::from_millis(20));
        }
        n
    };
    std::thread::sleep(Duration::from_millis(200));
    let s0 = skipped();
    let quiet_answers = ask(Instant::now() + window);
    let s1 = skipped();
    // The stuck client: its own node and port, requests as fast as iceoryx2 takes them, the
    // answers never read (the pending ones held until iceoryx2 refuses another send, then the
    // oldest dropped unread).
    let stop = Arc::new(Flag::new());
    let flood = {
        let (stop, name) = (stop.clone(), service_name(&prefix, ROBOT, Channel::Tasks));
        std::thread::spawn(move || {
            let node = NodeBuilder::new()
                .signal_handling_mode(SignalHandlingMode::Disabled)
                .create::<ipc::Service>()
                .expect("node");
            let svc = node
                .service_builder(&name.as_str().try_into().unwrap())
                .request_response::<TaskRequest, TaskResponse>()
                .open()
                .expect("tasks service");
            let client = svc.client_builder().create().expect("client");
            let (mut held, mut sent, mut refused) = (Vec::new(), 0u64, 0u64);
            while !stop.is_raised() {
                let mut req = TaskRequest::new(TaskOp::Push, 0xdead);
                req.spec.kind = 999; // refused (BadKind) if it were ever read
                match client.send_copy(req) {
                    Ok(p) => {
                        sent += 1;
                        held.push(p);
                    }
                    Err(_) => {
                        // iceoryx2 lets a client have only a few requests in flight: drop the
                        // oldest unread one and go on flooding.
                        refused += 1;
                        if !held.is_empty() {
                            held.remove(0);
                        }
                        // Not a spin: the tests beside this one share the machine's two cores.
                        std::thread::sleep(Duration::from_micros(20));
                    }
                }
            }
            (sent, refused, held.len())
        })
    };
    std::thread::sleep(Duration::from_millis(200));
    let s2 = skipped();
    let flood_answers = ask(Instant::now() + window);
    let s3 = skipped();
    stop.raise();
    let (sent, refused, held) = flood.join().expect("flood thread");
    eprintln!(
        "stuck client: {sent} requests sent, {refused} sends refused by iceoryx2, {held} held; \
         skipped periods quiet {} / flood {}; answers to the other client {quiet_answers} / {flood_answers}",
        s1 - s0,
        s3 - s2
    );
    assert!(sent > 100, "the flood did not flood ({sent})");
    assert!(flood_answers * 2 >= quiet_answers, "{flood_answers} vs {quiet_answers} answers");
    let periods = window.as_millis() as u64; // 1 kHz
    assert!(
        s3 - s2 <= 2 * (s1 - s0) + periods / 4,
        "the cycle skipped {} periods during the flood, {} in the quiet window",
        s3 - s2,
        s1 - s0
    );
    let st = wait_status(&status, Duration::from_secs(5), "a status", |_| true);
    assert_eq!(st.cycle_allocations, 0);
    drop(tasks);
    let (st, err) = d.terminate();
    assert!(st.success(), "hikd exit {st}: {err}");
    assert!(err.matches("task responses not delivered").count() <= 10, "log flooded:\n{err}");
}
