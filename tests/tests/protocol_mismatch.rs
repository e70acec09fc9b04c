//! A client built against another protocol version gets a clear error naming both message
//! types, never garbage: here the "daemon" side is a service of a different message version.
// The ZeroCopySend derive expands to an `unsafe impl` (the promise that the type has no
// pointers): the only unsafe code of this test.
#![allow(unsafe_code)]

use hik_client::{ClientError, Connection};
use hik_shm_types::{Channel, service_name};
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

#[test]
fn another_protocol_version_is_named_not_misread() {
    set_log_level(LogLevel::Error);
    let prefix = format!("hik-proto-{}", std::process::id());
    let node = NodeBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .expect("node");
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
