//! The service around the daemon: one daemon per robot, systemd's notifications, services of
//! other types and other users' leftovers, a restart among live and killed clients.

use super::*;

#[test]
fn one_daemon_per_robot_and_a_killed_one_is_cleaned_up() {
    let prefix = prefix("instance");
    let mut first = Daemon::start_other(&prefix);
    let _ = first.connect();
    // A second instance for the same robot refuses with a clear message.
    let out = Process::new(hik_tests::hikd())
        .args(["run", "--prefix", &prefix, "--duration", "5", "--log", "warn"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "second instance must refuse");
    assert!(err.contains("already running"), "{err}");
    // Killed without cleanup: the next start removes the leftovers and runs.
    first.signal("-KILL");
    let _ = first.child.wait();
    let mut second = Daemon::start_other(&prefix);
    // For a moment after the start the killed daemon's services may still be there (the new
    // one removes them as it starts): a client that opened those gets no answer, and connects
    // again until the new daemon answers (or is told that no server is attached yet).
    let end = Instant::now() + Duration::from_secs(60);
    let count = loop {
        let (_c, tasks, _s) = second.connect();
        match tasks.list() {
            Ok(l) => break l.count,
            Err(ClientError::Timeout { .. } | ClientError::NotRunning { .. })
                if Instant::now() < end => {}
            Err(e) => panic!("the restarted daemon's task list: {e}"),
        }
    };
    assert_eq!(count, 0);
    let (st, err) = second.terminate();
    assert!(st.success(), "hikd exit {st}: {err}");
}

#[test]
fn systemd_hears_ready_then_watchdog_pings_then_stopping() {
    use std::os::unix::net::UnixDatagram;
    let dir = hik_tests::TempDir::new("notify");
    let path = dir.path().join("notify.sock");
    let sock = UnixDatagram::bind(&path).expect("bind the notify socket");
    sock.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
    let prefix = prefix("notify");
    let daemon = Daemon::start_config(
        &prefix,
        "builtin:reem-like",
        &[("NOTIFY_SOCKET", path.to_str().unwrap()), ("WATCHDOG_USEC", "200000")],
    );
    let mut buf = [0u8; 512];
    let mut next = |sock: &UnixDatagram| {
        let n = sock.recv(&mut buf).expect("a notification within 30 s");
        String::from_utf8_lossy(&buf[..n]).into_owned()
    };
    let first = next(&sock);
    assert!(first.lines().any(|l| l == "READY=1"), "{first}");
    // Pings every half interval (100 ms) while the cycle counter advances.
    let t0 = Instant::now();
    let mut pings = 0;
    while pings < 5 {
        if next(&sock).lines().any(|l| l == "WATCHDOG=1") {
            pings += 1;
        }
    }
    let per = t0.elapsed() / 5;
    assert!(per >= Duration::from_millis(80) && per <= Duration::from_millis(400), "{per:?}");
    daemon.signal("-TERM");
    let mut stopping = false;
    for _ in 0..20 {
        if next(&sock).lines().any(|l| l == "STOPPING=1") {
            stopping = true;
            break;
        }
    }
    assert!(stopping, "STOPPING=1 on SIGTERM");
    let (st, err) = daemon.terminate_signalled();
    assert!(st.success(), "hikd exit {st}: {err}");
}

/// A service under the daemon's name with other types (a foreign program, or a client of
/// another protocol version): while its program runs, hikd refuses to start and says why;
/// killed, it is no obstacle, both after iceoryx2's dead-node cleanup and in the state of
/// eclipse-iceoryx/iceoryx2#1584 (a static configuration no node refers to: made here by
/// removing the program's node directory, the part a SIGKILL at the wrong moment leaves out,
/// before killing it).
#[test]
fn a_service_of_other_types_blocks_a_start_only_while_its_program_runs() {
    use std::io::BufRead as _;
    for orphan in [false, true] {
        let prefix = prefix(if orphan { "orphan" } else { "foreign" });
        let mut foreign = Process::new(env!("CARGO_BIN_EXE_hik-foreign-service"))
            .arg(service_name(&prefix, ROBOT, Channel::Status))
            .stdout(Stdio::piped())
            .spawn()
            .expect("start the foreign program");
        let mut line = String::new();
        std::io::BufReader::new(foreign.stdout.take().unwrap()).read_line(&mut line).unwrap();
        let ready: Vec<String> = line.split_whitespace().map(str::to_owned).collect();
        let [_, nodes, id, publisher] = &ready[..] else { panic!("ready line: {line}") };
        // Alive: refused, with the reason and what to do.
        let err = refused_start(Process::new(hik_tests::hikd()), &prefix);
        assert!(err.contains("IncompatibleTypes") && err.contains("another --prefix"), "{err}");
        if orphan {
            // For #1584, its node's files gone: taken out of the node directory while it
            // still runs, each by one rename, so that the dead-node cleanup that running
            // daemons of the other tests do every second can never see (and clean up) the
            // node in between. Removed afterwards.
            let mut gone = Vec::new();
            for e in std::fs::read_dir(nodes).expect("node directory").flatten() {
                let name = e.file_name().to_string_lossy().into_owned();
                if name.contains(id.as_str()) {
                    let to = std::path::Path::new(nodes)
                        .with_file_name(format!("hik-test-removed-{}-{name}", std::process::id()));
                    std::fs::rename(e.path(), &to).expect("move a file of the foreign node");
                    gone.push(to);
                }
            }
            assert!(!gone.is_empty(), "no file of node {id} in {nodes}");
            for p in gone {
                let r =
                    if p.is_dir() { std::fs::remove_dir_all(&p) } else { std::fs::remove_file(&p) };
                r.expect("remove a file of the foreign node");
            }
        }
        // Killed without a chance to clean up.
        Process::new("kill").args(["-KILL", &foreign.id().to_string()]).status().unwrap();
        let _ = foreign.wait();
        let mut d = Daemon::start_other(&prefix);
        let (c, _t, _s) = d.connect();
        let _sim = Sim::start(&prefix, velocity_limits());
        let cmds = c.command_subscriber().expect("command subscriber");
        watch_commands(
            &cmds,
            Duration::from_secs(60),
            "commanding",
            |_| {},
            |c| c.flags & CMD_HOLD == 0,
        );
        let (st, err) = d.terminate();
        assert!(st.success(), "hikd exit {st}: {err}");
        assert_eq!(err.contains("removed an orphaned iceoryx2 service"), orphan, "{err}");
        if orphan {
            // The data segment of the killed publisher, lost with its node's files.
            for e in std::fs::read_dir("/dev/shm").into_iter().flatten().flatten() {
                if e.file_name().to_string_lossy().ends_with(&format!("_{publisher}.data")) {
                    let _ = std::fs::remove_file(e.path());
                }
            }
        }
    }
}

/// eclipse-iceoryx/iceoryx2#862: the leftovers of a killed daemon belong to its user, and
/// another user cannot remove them. A hikd started by that other user stops at once with
/// the reason and what to do (exit code 1), and hangs, crashes or touches nothing. Needs root
/// (to run as `nobody`) and `setpriv`; skipped with a message otherwise.
#[test]
fn another_users_leftovers_are_refused_with_the_reason() {
    let root = Process::new("id").arg("-u").output().is_ok_and(|o| o.stdout == b"0\n");
    let as_nobody = || {
        let mut p = Process::new("setpriv");
        p.args(["--reuid=nobody", "--regid=nogroup", "--clear-groups"]).arg(hik_tests::hikd());
        p
    };
    // `nobody` must be able to run the binary where this checkout is.
    let runs = root && as_nobody().arg("--version").output().is_ok_and(|o| o.status.success());
    if !runs {
        hik_tests::skip(
            "another_users_leftovers_are_refused_with_the_reason",
            "needs root, setpriv and a hikd binary that user nobody may run",
        );
        return;
    }
    let prefix = prefix("user");
    let mut first = Daemon::start_other(&prefix);
    let _ = first.connect();
    first.signal("-KILL");
    let _ = first.child.wait();
    let err = refused_start(as_nobody(), &prefix);
    assert!(err.contains("InsufficientPermissions") && err.contains("another user"), "{err}");
    // The owner's next start cleans up and runs.
    let mut again = Daemon::start_other(&prefix);
    let _ = again.connect();
    let (st, err) = again.terminate();
    assert!(st.success(), "hikd exit {st}: {err}");
}

/// The leftovers iceoryx2's issues describe (NOTES.md §7.6: #601 a restart reusing the name
/// after a kill -9, #1967 port files of a crashed pure consumer, ports of live clients still
/// attached): hikd killed while a simulator (publisher and subscriber) and a status watcher
/// are connected, the watcher killed too; a new hikd starts without any manual clean-up, and a
/// new simulator gets commands from it.
#[test]
fn a_killed_daemon_restarts_with_live_and_killed_clients_around() {
    let prefix = prefix("restart");
    let mut first = Daemon::start_other(&prefix);
    let (c, tasks, _s) = first.connect();
    let mut sim = Hikctl::start(&prefix, &["sim"]);
    let mut watch = Hikctl::start(&prefix, &["watch", "--interval-ms", "50"]);
    let cmds = c.command_subscriber().expect("command subscriber");
    let live = |c: &Command| c.flags & CMD_HOLD == 0 && c.state_age_cycles <= 1;
    watch_commands(&cmds, Duration::from_secs(60), "first daemon commanding", |_| {}, live);
    drop(tasks);
    first.signal("-KILL");
    let _ = first.child.wait();
    watch.kill9();
    sim.kill9();
    // This process's node and ports stay, attached to the dead daemon's services.
    let mut second = Daemon::start_other(&prefix);
    let (c2, tasks2, status2) = second.connect();
    assert_eq!(tasks2.list().unwrap().count, 0, "a fresh task book");
    let _sim2 = Hikctl::start(&prefix, &["sim"]);
    let cmds2 = c2.command_subscriber().expect("command subscriber");
    let cmd =
        watch_commands(&cmds2, Duration::from_secs(60), "second daemon commanding", |_| {}, live);
    assert!(cmd.velocity[..cmd.nv as usize].iter().all(|v| v.is_finite()));
    let st = wait_status(&status2, Duration::from_secs(5), "status", |_| true);
    assert_eq!(st.cycle_allocations, 0);
    drop((tasks2, cmds, c));
    let (st, err) = second.terminate();
    assert!(st.success(), "hikd exit {st}: {err}");
}
