//! A client built against another protocol version gets a clear error naming both message
//! types, never garbage: here the "daemon" side is a service of a different message version.
// The ZeroCopySend derive expands to an `unsafe impl` (the promise that the type has no
// pointers): the only unsafe code of this test.
#![allow(unsafe_code)]

use hik_client::{ClientError, Connection};
use hik_shm_types::{Channel, ResultCode, TaskRequest, TaskResponse, service_name};
use iceoryx2::prelude::*;

/// A status message of an imagined protocol version 0.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("hik.Status/v0")]
struct OldStatus {
    stamp_ns: u64,
    cycle: u64,
}

/// A task request of protocol version 0.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("hik.TaskRequest/v0")]
struct OldRequest {
    op: u32,
    task: u32,
}

/// A node of this test process (no signal handling: the test harness owns the signals).
fn test_node() -> Node<ipc::Service> {
    NodeBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .expect("node")
}

#[test]
fn another_protocol_version_is_named_not_misread() {
    set_log_level(LogLevel::Error);
    let prefix = format!("hik-proto-{}", std::process::id());
    let node = test_node();
    let status_name = service_name(&prefix, "reem-like", Channel::Status);
    let _status = node
        .service_builder(&status_name.as_str().try_into().unwrap())
        .publish_subscribe::<OldStatus>()
        .create()
        .expect("old status service");
    let tasks_name = service_name(&prefix, "reem-like", Channel::Tasks);
    let _tasks = node
        .service_builder(&tasks_name.as_str().try_into().unwrap())
        .request_response::<OldRequest, OldRequest>()
        .create()
        .expect("old tasks service");

    let c = Connection::open(&prefix, "reem-like").expect("client");
    match c.status_subscriber() {
        Err(e @ ClientError::ProtocolMismatch { .. }) => {
            let text = e.to_string();
            assert!(text.contains("hik.Status/v0") && text.contains("hik.Status/v4"), "{text}");
            assert!(text.contains("different hik versions"), "{text}");
        }
        Err(e) => panic!("expected a protocol mismatch, got {e}"),
        Ok(_) => panic!("a v0 status service must not open as v1"),
    }
    match c.tasks(1) {
        Err(ClientError::ProtocolMismatch { ours, theirs, .. }) => {
            assert_eq!(
                (ours.as_str(), theirs.as_str()),
                ("hik.TaskRequest/v4", "hik.TaskRequest/v0")
            );
        }
        Err(e) => panic!("expected a protocol mismatch, got {e}"),
        Ok(_) => panic!("a v0 task service must not open as v1"),
    }
    // A service nobody created: the daemon is not running.
    assert!(matches!(c.command_subscriber(), Err(ClientError::NotRunning { .. })));
}

/// A daemon creates its tasks service, then attaches its server: a client that opened the
/// service in between would send a request nobody receives and wait out its timeout. It is
/// told that no daemon serves the robot, and a request made after the server went is too.
#[test]
fn a_tasks_service_without_its_server_is_not_running() {
    set_log_level(LogLevel::Error);
    let prefix = format!("hik-noserver-{}", std::process::id());
    let node = test_node();
    let name = service_name(&prefix, "reem-like", Channel::Tasks);
    let svc = node
        .service_builder(&name.as_str().try_into().unwrap())
        .request_response::<TaskRequest, TaskResponse>()
        .create()
        .expect("tasks service");
    let c = Connection::open(&prefix, "reem-like").expect("client");
    match c.tasks(1) {
        Err(ClientError::NotRunning { service }) => {
            assert!(service.ends_with("/tasks"), "{service}")
        }
        Err(e) => panic!("expected NotRunning, got {e}"),
        Ok(_) => panic!("a tasks service without a server must not open"),
    }
    // With the server attached (by another thread: iceoryx2's ports stay on their thread)
    // the client opens and its request is answered; after the server went, the next request
    // is refused at once, not timed out.
    let (attached_tx, attached_rx) = std::sync::mpsc::channel();
    let (done_tx, done_rx) = std::sync::mpsc::channel::<()>();
    let serving = std::thread::spawn(move || {
        let node = test_node();
        let server = node
            .service_builder(&name.as_str().try_into().unwrap())
            .request_response::<TaskRequest, TaskResponse>()
            .open()
            .expect("open tasks service")
            .server_builder()
            .create()
            .expect("server");
        attached_tx.send(()).unwrap();
        let end = std::time::Instant::now() + std::time::Duration::from_secs(10);
        while std::time::Instant::now() < end {
            if let Some(active) = server.receive().expect("receive") {
                active.send_copy(TaskResponse::with_code(ResultCode::Ok)).expect("answer");
                break;
            }
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
        // Detach the server once the client has its answer.
        let _ = done_rx.recv();
    });
    attached_rx.recv().unwrap();
    let tasks = c.tasks(1).expect("a served tasks service opens");
    let answer = tasks.list();
    assert!(answer.is_ok(), "{answer:?}");
    done_tx.send(()).unwrap();
    serving.join().unwrap();
    drop(svc);
    // NotRunning, not Timeout: refused before sending, without waiting.
    assert!(matches!(tasks.list(), Err(ClientError::NotRunning { .. })));
}
