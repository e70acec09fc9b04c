//! The daemon's iceoryx2 services: names, creation with the daemon's sizes, the ports of the
//! cycle thread and of the service thread, the single-instance check and stale cleanup.
//!
//! iceoryx2 is pinned to 0.9.3: 0.10.0 allocates 48 bytes per loan on the publish path
//! (NOTES.md §7.4), 0.9.3 allocates nothing on `send_copy`/`receive` (the cycle's allocation
//! counter, published in the status, checks it in every run). The cycle polls its
//! subscribers once per period; no WaitSet or listener is used on the real-time thread.

use hik_shm_types::{
    Channel, Command, JointState, ObstacleSet, Status, TaskRequest, TaskResponse, service_name,
};
use iceoryx2::node::NodeView;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::server::Server;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;

/// The iceoryx2 service type used everywhere (inter-process).
pub type Ipc = ipc::Service;

/// Why the daemon's services could not be set up.
#[derive(Debug, thiserror::Error)]
pub enum IpcError {
    /// Another live daemon serves the same robot.
    #[error(
        "another hikd is already running for robot \"{robot}\" (service prefix \"{prefix}\"): \
         stop it first, or start this one with another --name or --prefix"
    )]
    AlreadyRunning {
        /// Robot name.
        robot: String,
        /// Service prefix.
        prefix: String,
    },
    /// A name iceoryx2 refuses.
    #[error("\"{name}\" is not a valid iceoryx2 {what} name")]
    BadName {
        /// The name.
        name: String,
        /// Node or service.
        what: &'static str,
    },
    /// An iceoryx2 call failed.
    #[error("{what} \"{name}\": {detail}{}", hint(detail))]
    Iceoryx {
        /// What was being done.
        what: &'static str,
        /// Service or node name.
        name: String,
        /// iceoryx2's error.
        detail: String,
    },
}

/// Names of the daemon's services and nodes.
#[derive(Debug, Clone)]
pub struct Names {
    /// Service prefix.
    pub prefix: String,
    /// Robot name.
    pub robot: String,
}

impl Names {
    /// Service name of a channel.
    pub fn service(&self, c: Channel) -> String {
        service_name(&self.prefix, &self.robot, c)
    }

    /// Node name of the service thread (the one the instance check looks for).
    pub fn main_node(&self) -> String {
        format!("hikd/{}/{}", self.prefix, self.robot)
    }

    /// Node name of the cycle thread.
    pub fn cycle_node(&self) -> String {
        format!("hikd/{}/{}/cycle", self.prefix, self.robot)
    }
}

/// What to check for the iceoryx2 errors that come from files of another user, or from a
/// service of the same name with other types.
fn hint(detail: &str) -> &'static str {
    if detail.contains("InsufficientPermissions") || detail == "InternalError" {
        " (iceoryx2 keeps its files in /tmp/iceoryx2 and /dev/shm/iox2_*: if another user \
         created them, run hikd and its clients as that user or in its group)"
    } else if detail.contains("Incompatible") {
        " (a running program holds this service name with other message types or settings: \
         a client of another hik protocol version, or a program that is not hik's; stop it, or \
         start hikd with another --prefix)"
    } else {
        ""
    }
}

fn err(what: &'static str, name: &str, e: impl std::fmt::Debug) -> IpcError {
    IpcError::Iceoryx { what, name: name.to_owned(), detail: format!("{e:?}") }
}

/// iceoryx2's configuration (its defaults; `IOX2_*` variables apply).
pub fn config() -> Config {
    Config::global_config().clone()
}

/// A node named `name`, with iceoryx2's own signal handling off (hikd handles SIGTERM/SIGINT).
pub fn node(cfg: &Config, name: &str) -> Result<Node<Ipc>, IpcError> {
    let n = NodeName::new(name)
        .map_err(|_| IpcError::BadName { name: name.to_owned(), what: "node" })?;
    NodeBuilder::new()
        .config(cfg)
        .name(&n)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Ipc>()
        .map_err(|e| err("creating node", name, e))
}

/// Refuse when a live node with the daemon's name exists; remove the resources of dead ones
/// (a killed earlier instance or client). Returns how many dead nodes were cleaned.
pub fn claim(cfg: &Config, names: &Names) -> Result<usize, IpcError> {
    let ours = names.main_node();
    let mut alive = false;
    let mut dead = Vec::new();
    let listed = Node::<Ipc>::list(cfg, |state| {
        match state {
            NodeState::Alive(v) => {
                if v.details().as_ref().is_some_and(|d| d.name().as_str() == ours) {
                    alive = true;
                }
            }
            NodeState::Dead(v) => dead.push(v),
            NodeState::Inaccessible(_) | NodeState::Undefined(_) => {}
        }
        CallbackProgression::Continue
    });
    listed.map_err(|e| err("listing nodes", &ours, e))?;
    if alive {
        return Err(IpcError::AlreadyRunning {
            robot: names.robot.clone(),
            prefix: names.prefix.clone(),
        });
    }
    let mut cleaned = 0;
    for d in dead {
        if d.try_remove_stale_resources().is_ok() {
            cleaned += 1;
        }
    }
    Ok(cleaned)
}

/// Remove the static configurations of the robot's services that no node is attached to,
/// and return their names. Such a file survives a SIGKILL at the wrong moment and iceoryx2's
/// dead-node cleanup (eclipse-iceoryx/iceoryx2#1584); when its types differ from the
/// daemon's (another protocol version, a foreign program killed), every later start fails
/// with `IncompatibleTypes`. Call it only while holding the names (after [`claim`]): hik's
/// clients open services and never create them, so a configuration without a node is an
/// orphan. A service with a node attached (alive, or another user's) is left alone.
pub fn remove_orphaned_services(cfg: &Config, names: &Names) -> Result<Vec<String>, IpcError> {
    use iceoryx2::service::Service as _;
    use iceoryx2::service::messaging_pattern::MessagingPattern;
    let mut removed = Vec::new();
    for c in Channel::ALL {
        let (s, n) = service_name_of(names, c)?;
        let pattern = if c == Channel::Tasks {
            MessagingPattern::RequestResponse
        } else {
            MessagingPattern::PublishSubscribe
        };
        let Some(d) = Ipc::details(&n, cfg, pattern).map_err(|e| err("reading service", &s, e))?
        else {
            continue;
        };
        let attached = d
            .dynamic_details
            .as_ref()
            .is_some_and(|dd| dd.nodes.iter().any(|node| !matches!(node, NodeState::Dead(_))));
        if attached {
            continue;
        }
        let g = &cfg.global;
        let file = format!(
            "{}/{}{}{}",
            g.service_dir(),
            g.prefix,
            d.static_details.service_hash().as_str(),
            g.service.static_config_storage_suffix
        );
        match std::fs::remove_file(&file) {
            Ok(()) => removed.push(s),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => {
                return Err(err("removing the orphaned static configuration", &s, (file, e)));
            }
        }
    }
    Ok(removed)
}

/// Owner tokens of the live owner nodes of `names`' robot (task clients that are running).
pub fn alive_owners(cfg: &Config, names: &Names) -> Result<Vec<u64>, IpcError> {
    let mut owners = Vec::new();
    Node::<Ipc>::list(cfg, |state| {
        if let NodeState::Alive(v) = state
            && let Some(o) = v.details().as_ref().and_then(|d| {
                hik_shm_types::owner_of_node(d.name().as_str(), &names.prefix, &names.robot)
            })
        {
            owners.push(o);
        }
        CallbackProgression::Continue
    })
    .map_err(|e| err("listing nodes", &names.main_node(), e))?;
    owners.sort_unstable();
    owners.dedup();
    Ok(owners)
}

fn service_name_of(names: &Names, c: Channel) -> Result<(String, ServiceName), IpcError> {
    let s = names.service(c);
    let n =
        ServiceName::new(&s).map_err(|_| IpcError::BadName { name: s.clone(), what: "service" })?;
    Ok((s, n))
}

type PsFactory<T> = iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, T, ()>;

/// The cycle thread's ports.
pub struct CyclePorts {
    services:
        (PsFactory<JointState>, PsFactory<ObstacleSet>, PsFactory<Command>, PsFactory<Status>),
    /// Joint state in.
    pub state: Subscriber<Ipc, JointState, ()>,
    /// Obstacles in.
    pub obstacles: Subscriber<Ipc, ObstacleSet, ()>,
    /// Command out.
    pub command: Publisher<Ipc, Command, ()>,
    /// Status out.
    pub status: Publisher<Ipc, Status, ()>,
}

/// The daemon's sizes of one publish–subscribe service: how many publishers and subscribers
/// it admits, each subscriber's buffer and the history a new subscriber gets. Every service
/// overflows safely (the newest sample replaces the oldest).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PsSizes {
    /// Publishers at most.
    pub publishers: usize,
    /// Subscribers at most.
    pub subscribers: usize,
    /// Samples a subscriber buffers.
    pub buffer: usize,
    /// Samples a new subscriber receives from before it connected.
    pub history: usize,
}

/// The sizes of every publish–subscribe channel (`None` for the request–response one).
pub const fn ps_sizes(c: Channel) -> Option<PsSizes> {
    let (publishers, subscribers, buffer, history) = match c {
        // One driver (and a second during a hand-over), a few observers.
        Channel::JointState => (2, 8, 8, 0),
        // Several obstacle sources.
        Channel::Obstacles => (8, 4, 16, 0),
        // The daemon alone publishes its outputs; a late subscriber gets the newest sample.
        Channel::Command => (1, 8, 4, 1),
        Channel::Status => (1, 16, 4, 1),
        Channel::Tasks => return None,
    };
    Some(PsSizes { publishers, subscribers, buffer, history })
}

/// Open or create the publish–subscribe service of `channel` with its [`ps_sizes`]; returns
/// the service name with the factory.
fn ps_service<T: std::fmt::Debug + ZeroCopySend + 'static>(
    node: &Node<Ipc>,
    names: &Names,
    channel: Channel,
) -> Result<(String, PsFactory<T>), IpcError> {
    let (s, n) = service_name_of(names, channel)?;
    let z = ps_sizes(channel).expect("a publish-subscribe channel");
    let f = node
        .service_builder(&n)
        .publish_subscribe::<T>()
        .max_publishers(z.publishers)
        .max_subscribers(z.subscribers)
        .subscriber_max_buffer_size(z.buffer)
        .history_size(z.history)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| err("opening service", &s, e))?;
    Ok((s, f))
}

/// Open or create the four publish–subscribe services and the cycle's ports on `node`.
pub fn cycle_ports(node: &Node<Ipc>, names: &Names) -> Result<CyclePorts, IpcError> {
    let (s, state_s) = ps_service::<JointState>(node, names, Channel::JointState)?;
    let state =
        state_s.subscriber_builder().create().map_err(|e| err("creating subscriber", &s, e))?;
    let (s, obstacles_s) = ps_service::<ObstacleSet>(node, names, Channel::Obstacles)?;
    let obstacles =
        obstacles_s.subscriber_builder().create().map_err(|e| err("creating subscriber", &s, e))?;
    let (s, command_s) = ps_service::<Command>(node, names, Channel::Command)?;
    let command =
        command_s.publisher_builder().create().map_err(|e| err("creating publisher", &s, e))?;
    let (s, status_s) = ps_service::<Status>(node, names, Channel::Status)?;
    let status =
        status_s.publisher_builder().create().map_err(|e| err("creating publisher", &s, e))?;
    Ok(CyclePorts {
        services: (state_s, obstacles_s, command_s, status_s),
        state,
        obstacles,
        command,
        status,
    })
}

/// The cycle's ports, for [`CyclePorts::peer_count`].
#[derive(Debug, Clone, Copy)]
pub enum Port {
    /// Joint state subscriber.
    State = 0,
    /// Obstacle subscriber.
    Obstacles = 1,
    /// Command publisher.
    Command = 2,
    /// Status publisher.
    Status = 3,
}

impl CyclePorts {
    /// The peers of a port: publishers of an input, subscribers of an output. It changes when
    /// a peer connects or leaves, which is when iceoryx2 sets up or tears down a connection
    /// inside the port's next send or receive (and allocates). Reads a shared-memory counter;
    /// allocates nothing.
    pub fn peer_count(&self, p: Port) -> usize {
        use iceoryx2::service::port_factory::PortFactory as _;
        let (a, b, c, d) = &self.services;
        match p {
            Port::State => a.dynamic_config().number_of_publishers(),
            Port::Obstacles => b.dynamic_config().number_of_publishers(),
            Port::Command => c.dynamic_config().number_of_subscribers(),
            Port::Status => d.dynamic_config().number_of_subscribers(),
        }
    }
}

/// The task server of the service thread.
pub type TaskServer = Server<Ipc, TaskRequest, (), TaskResponse, ()>;
/// A task request received, its answer not yet sent.
pub type TaskRequestIn =
    iceoryx2::active_request::ActiveRequest<Ipc, TaskRequest, (), TaskResponse, ()>;

/// Open or create the tasks request–response service and its server on `node`.
pub fn task_server(node: &Node<Ipc>, names: &Names) -> Result<TaskServer, IpcError> {
    let (s, n) = service_name_of(names, Channel::Tasks)?;
    node.service_builder(&n)
        .request_response::<TaskRequest, TaskResponse>()
        .max_servers(1)
        .max_clients(16)
        .max_active_requests_per_client(4)
        .max_response_buffer_size(4)
        .open_or_create()
        .map_err(|e| err("opening service", &s, e))?
        .server_builder()
        .create()
        .map_err(|e| err("creating server", &s, e))
}
