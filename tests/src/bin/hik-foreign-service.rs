//! Test helper: holds a publish–subscribe service of another payload type (`u64`) at the
//! service name given, prints `ready NODES-DIRECTORY NODE-ID PUBLISHER-ID`, and waits to be
//! killed. The end-to-end tests use it for a foreign program squatting on hik's names and,
//! killed with SIGKILL, for the orphaned static service configuration of
//! eclipse-iceoryx/iceoryx2#1584.

use iceoryx2::prelude::*;

fn main() {
    let name = std::env::args().nth(1).expect("usage: hik-foreign-service SERVICE-NAME");
    let node = NodeBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .expect("node");
    let service = node
        .service_builder(&name.as_str().try_into().expect("service name"))
        .publish_subscribe::<u64>()
        .open_or_create()
        .expect("service");
    let publisher = service.publisher_builder().create().expect("publisher");
    let _ = publisher.send_copy(7);
    let nodes = Config::global_config().global.node_dir();
    println!("ready {nodes} {} {}", node.id().value(), publisher.id().value());
    loop {
        std::thread::sleep(std::time::Duration::from_secs(1));
    }
}
