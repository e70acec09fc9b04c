//! # hik-client
//!
//! The client side of hik: a typed API over the daemon's shared-memory channels. It depends
//! on the message types (`hik-shm-types`) and iceoryx2 only, so that a client program does not
//! compile the daemon; the `hikctl` tool is its own package (`client/hikctl`).
//!
//! ```no_run
//! use hik_client::{Connection, shm};
//! let hik = Connection::open("hik", "reem-like")?;
//! let tasks = hik.tasks(0x5eed)?;
//! let list = tasks.list()?;
//! println!("{} tasks", list.count);
//! # Ok::<(), hik_client::ClientError>(())
//! ```
//!
//! Every service is created by the daemon; a client only opens them, so a missing daemon is
//! [`ClientError::NotRunning`] and a daemon of another protocol version is
//! [`ClientError::ProtocolMismatch`] (naming both type names), never garbage.
//!
//! iceoryx2 must be the version the daemon uses (0.9.3, pinned): two versions cannot open each
//! other's services.

use std::time::{Duration, Instant};

pub use hik_shm_types as shm;

mod task;
pub use task::{Task, TaskBuildError};

use hik_shm_types::{
    Channel, Command, JointState, ObstacleSet, ResultCode, Status, TaskOp, TaskRequest,
    TaskResponse, TaskSpec, service_name,
};
use iceoryx2::port::client::Client as RrClient;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;

type Ipc = ipc::Service;

/// Why a client call failed.
#[derive(Debug, thiserror::Error)]
pub enum ClientError {
    /// The service does not exist, or exists without its daemon's server port (a daemon
    /// starting up or gone): no daemon serves this robot under this prefix.
    #[error("no hikd serves \"{service}\" (is the daemon running, with this --name/--prefix?)")]
    NotRunning {
        /// The service name.
        service: String,
    },
    /// The daemon's message type differs from this client's.
    #[error(
        "\"{service}\" carries \"{theirs}\", this client speaks \"{ours}\": client and daemon come \
         from different hik versions"
    )]
    ProtocolMismatch {
        /// The service name.
        service: String,
        /// This client's type name.
        ours: String,
        /// The service's type name (or "unknown").
        theirs: String,
    },
    /// A name iceoryx2 refuses.
    #[error("\"{0}\" is not a valid iceoryx2 name")]
    BadName(String),
    /// Another iceoryx2 failure.
    #[error("{what} \"{service}\": {detail}")]
    Iceoryx {
        /// What was being done.
        what: &'static str,
        /// Service name.
        service: String,
        /// iceoryx2's error.
        detail: String,
    },
    /// No response within the timeout.
    #[error("no response from hikd on \"{service}\" within {timeout:?}")]
    Timeout {
        /// Service name.
        service: String,
        /// The timeout.
        timeout: Duration,
    },
    /// The daemon answered with an error code.
    #[error("hikd refused the request: {} ({code:?})", code.as_str())]
    Refused {
        /// The code.
        code: ResultCode,
    },
}

fn ice(what: &'static str, service: &str, e: impl std::fmt::Debug) -> ClientError {
    ClientError::Iceoryx { what, service: service.to_owned(), detail: format!("{e:?}") }
}

/// A connection to one daemon: a node and the service names.
pub struct Connection {
    node: Node<Ipc>,
    cfg: Config,
    prefix: String,
    robot: String,
}

impl Connection {
    /// Connect to the daemon serving `robot` under `prefix` (services are opened per port).
    ///
    /// # Errors
    /// [`ClientError::Iceoryx`] if the node cannot be created.
    pub fn open(prefix: &str, robot: &str) -> Result<Self, ClientError> {
        // iceoryx2 warns about its missing config file and about dead peers it cleans up;
        // a client shows only errors unless IOX2_LOG_LEVEL asks for more.
        set_log_level_from_env_or(LogLevel::Error);
        let cfg = Config::global_config().clone();
        let name = format!("hik-client/{prefix}/{robot}/{}", std::process::id());
        let n = NodeName::new(&name).map_err(|_| ClientError::BadName(name.clone()))?;
        let node = NodeBuilder::new()
            .config(&cfg)
            .name(&n)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Ipc>()
            .map_err(|e| ice("creating node", &name, e))?;
        Ok(Self { node, cfg, prefix: prefix.to_owned(), robot: robot.to_owned() })
    }

    /// The service name of a channel.
    pub fn service(&self, c: Channel) -> String {
        service_name(&self.prefix, &self.robot, c)
    }

    fn name(&self, c: Channel) -> Result<(String, ServiceName), ClientError> {
        let s = self.service(c);
        let n = ServiceName::new(&s).map_err(|_| ClientError::BadName(s.clone()))?;
        Ok((s, n))
    }

    /// The payload type name the existing service `n` carries, for mismatch messages.
    fn their_type(&self, n: &ServiceName, pattern: MessagingPattern) -> String {
        match Ipc::details(n, &self.cfg, pattern) {
            Ok(Some(d)) => match pattern {
                MessagingPattern::RequestResponse => d
                    .static_details
                    .request_response()
                    .request_message_type_details()
                    .payload
                    .type_name()
                    .to_string(),
                _ => d
                    .static_details
                    .publish_subscribe()
                    .message_type_details()
                    .payload
                    .type_name()
                    .to_string(),
            },
            _ => "unknown".to_owned(),
        }
    }

    fn open_ps<T: std::fmt::Debug + ZeroCopySend + 'static>(
        &self,
        c: Channel,
    ) -> Result<
        iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, T, ()>,
        ClientError,
    > {
        use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenError as E;
        let (s, n) = self.name(c)?;
        self.node.service_builder(&n).publish_subscribe::<T>().open().map_err(|e| match e {
            E::DoesNotExist => ClientError::NotRunning { service: s.clone() },
            E::IncompatibleTypes => ClientError::ProtocolMismatch {
                service: s.clone(),
                ours: hik_shm_types::type_name::<T>().to_owned(),
                theirs: self.their_type(&n, MessagingPattern::PublishSubscribe),
            },
            e => ice("opening service", &s, e),
        })
    }

    /// A publisher of joint states (the robot driver's side, or a simulator).
    ///
    /// ```no_run
    /// # let hik = hik_client::Connection::open("hik", "reem-like")?;
    /// let states = hik.joint_state_publisher()?;
    /// let mut s = hik_client::shm::JointState::zeroed();
    /// s.sequence = 1;
    /// s.dof = 18;
    /// s.position[3] = 0.2; // [rad], the configuration's joint order
    /// states.send(&s)?;
    /// # Ok::<(), hik_client::ClientError>(())
    /// ```
    ///
    /// # Errors
    /// [`ClientError`].
    pub fn joint_state_publisher(&self) -> Result<StatePublisher, ClientError> {
        let s = self.service(Channel::JointState);
        let p = self.open_ps::<JointState>(Channel::JointState)?;
        let publisher =
            p.publisher_builder().create().map_err(|e| ice("creating publisher", &s, e))?;
        Ok(StatePublisher { publisher })
    }

    /// A subscriber of commands.
    ///
    /// ```no_run
    /// # let hik = hik_client::Connection::open("hik", "reem-like")?;
    /// let commands = hik.command_subscriber()?;
    /// if let Some(c) = commands.try_next()? {
    ///     let hold = c.flags & hik_client::shm::CMD_HOLD != 0;
    ///     println!("cycle {} answers state {}: hold {hold}", c.cycle, c.state_sequence);
    /// }
    /// # Ok::<(), hik_client::ClientError>(())
    /// ```
    ///
    /// # Errors
    /// [`ClientError`].
    pub fn command_subscriber(&self) -> Result<CommandSubscriber, ClientError> {
        let s = self.service(Channel::Command);
        let p = self.open_ps::<Command>(Channel::Command)?;
        let subscriber =
            p.subscriber_builder().create().map_err(|e| ice("creating subscriber", &s, e))?;
        Ok(CommandSubscriber { subscriber })
    }

    /// A subscriber of status messages.
    ///
    /// ```no_run
    /// # let hik = hik_client::Connection::open("hik", "reem-like")?;
    /// let status = hik.status_subscriber()?.wait(std::time::Duration::from_secs(1))?;
    /// println!("compute p99 {} ns, deadline misses {}", status.compute.p99_ns, status.overruns);
    /// # Ok::<(), hik_client::ClientError>(())
    /// ```
    ///
    /// # Errors
    /// [`ClientError`].
    pub fn status_subscriber(&self) -> Result<StatusSubscriber, ClientError> {
        let s = self.service(Channel::Status);
        let p = self.open_ps::<Status>(Channel::Status)?;
        let subscriber =
            p.subscriber_builder().create().map_err(|e| ice("creating subscriber", &s, e))?;
        Ok(StatusSubscriber { subscriber })
    }

    /// A publisher of obstacles.
    ///
    /// ```no_run
    /// use hik_client::shm::{ObstacleMsg, ObstacleSet};
    /// # let hik = hik_client::Connection::open("hik", "reem-like")?;
    /// let mut set = ObstacleSet::empty();
    /// set.count = 1;
    /// // id 7, radius 0.05 m, at (0.5, 0, 0.3) m in the world frame, for 0.5 s, at 0.2 m/s along y.
    /// set.obstacles[0] = ObstacleMsg::sphere(7, 0.05, [0.5, 0.0, 0.3], 0.5).moving([0.0, 0.2, 0.0]);
    /// hik.obstacle_publisher()?.send(&set)?;
    /// # Ok::<(), hik_client::ClientError>(())
    /// ```
    ///
    /// # Errors
    /// [`ClientError`].
    pub fn obstacle_publisher(&self) -> Result<ObstaclePublisher, ClientError> {
        let s = self.service(Channel::Obstacles);
        let p = self.open_ps::<ObstacleSet>(Channel::Obstacles)?;
        let publisher =
            p.publisher_builder().create().map_err(|e| ice("creating publisher", &s, e))?;
        Ok(ObstaclePublisher { publisher })
    }

    /// A task client with owner token `owner` (non-zero; the same token owns the same
    /// tasks across reconnections). While it lives it holds an owner node (named by
    /// [`hik_shm_types::owner_node_name`]); when that is gone — the client dropped, its process
    /// exited or was killed — for the daemon's `daemon.client-timeout-s`, the daemon pops the
    /// tasks it pushed (unless `daemon.client-tasks = "keep"`). See [`Connection::tasks_detached`]
    /// for tasks that outlive their client.
    ///
    /// ```no_run
    /// use hik_client::{ClientError, Task, shm::ResultCode};
    /// # let hik = hik_client::Connection::open("hik", "reem-like")?;
    /// let tasks = hik.tasks(42)?;
    /// let hand = Task::position("arm_left_7_link", [0.4, 0.2, 0.3]).gain(5.0).build().unwrap();
    /// let id = tasks.push(&hand)?;
    /// tasks.set_target(id, [0.4, 0.1, 0.3], [0.0, 0.0, 0.0, 1.0])?; // stream targets
    /// match tasks.push(&Task::position("no_link", [0.0; 3]).build().unwrap()) {
    ///     Err(ClientError::Refused { code: ResultCode::UnknownFrame }) => {}
    ///     other => panic!("{other:?}"),
    /// }
    /// tasks.pop(id)?;
    /// # Ok::<(), hik_client::ClientError>(())
    /// ```
    ///
    /// # Errors
    /// [`ClientError`].
    pub fn tasks(&self, owner: u64) -> Result<TaskClient, ClientError> {
        let name = hik_shm_types::owner_node_name(&self.prefix, &self.robot, owner);
        let n = NodeName::new(&name).map_err(|_| ClientError::BadName(name.clone()))?;
        let node = NodeBuilder::new()
            .config(&self.cfg)
            .name(&n)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Ipc>()
            .map_err(|e| ice("creating node", &name, e))?;
        let mut t = self.tasks_detached(owner)?;
        t.owner_node = Some(node);
        Ok(t)
    }

    /// A task client whose tasks outlive it: no owner node, so the daemon never pops its tasks
    /// when the process is gone (what `hikctl tasks push` uses). Its tasks live until popped,
    /// by it (the same owner token) or by an administrator.
    ///
    /// # Errors
    /// [`ClientError`].
    pub fn tasks_detached(&self, owner: u64) -> Result<TaskClient, ClientError> {
        use iceoryx2::service::builder::request_response::RequestResponseOpenError as E;
        let (s, n) = self.name(Channel::Tasks)?;
        let factory = self
            .node
            .service_builder(&n)
            .request_response::<TaskRequest, TaskResponse>()
            .open()
            .map_err(|e| match e {
                E::DoesNotExist => ClientError::NotRunning { service: s.clone() },
                E::IncompatibleRequestType | E::IncompatibleResponseType => {
                    ClientError::ProtocolMismatch {
                        service: s.clone(),
                        ours: hik_shm_types::type_name::<TaskRequest>().to_owned(),
                        theirs: self.their_type(&n, MessagingPattern::RequestResponse),
                    }
                }
                e => ice("opening service", &s, e),
            })?;
        // A daemon creates the service, then its server port: a request sent in between, or
        // after the daemon went, reaches nobody and would only time out.
        if !has_server(&factory) {
            return Err(ClientError::NotRunning { service: s });
        }
        let client =
            factory.client_builder().create().map_err(|e| ice("creating client", &s, e))?;
        Ok(TaskClient {
            client,
            factory,
            owner,
            service: s,
            timeout: DEFAULT_TIMEOUT,
            owner_node: None,
        })
    }
}

/// The tasks service as opened by a client.
type RrFactory = iceoryx2::service::port_factory::request_response::PortFactory<
    Ipc,
    TaskRequest,
    (),
    TaskResponse,
    (),
>;

/// Whether a server port is attached to the tasks service (the daemon adds it to the
/// service's shared state as the last step of creating it).
fn has_server(f: &RrFactory) -> bool {
    use iceoryx2::service::port_factory::PortFactory as _;
    f.dynamic_config().number_of_servers() > 0
}

/// Publishes joint states.
pub struct StatePublisher {
    publisher: Publisher<Ipc, JointState, ()>,
}

impl StatePublisher {
    /// Publish one state.
    ///
    /// # Errors
    /// [`ClientError::Iceoryx`].
    pub fn send(&self, s: &JointState) -> Result<(), ClientError> {
        self.publisher.send_copy(*s).map(|_| ()).map_err(|e| ice("publishing", "joint_state", e))
    }
}

/// Publishes obstacles.
pub struct ObstaclePublisher {
    publisher: Publisher<Ipc, ObstacleSet, ()>,
}

impl ObstaclePublisher {
    /// Publish one set.
    ///
    /// # Errors
    /// [`ClientError::Iceoryx`].
    pub fn send(&self, s: &ObstacleSet) -> Result<(), ClientError> {
        self.publisher.send_copy(*s).map(|_| ()).map_err(|e| ice("publishing", "obstacles", e))
    }
}

/// Receives commands.
pub struct CommandSubscriber {
    subscriber: Subscriber<Ipc, Command, ()>,
}

impl CommandSubscriber {
    /// The next command, if one arrived (never blocks).
    ///
    /// # Errors
    /// [`ClientError::Iceoryx`].
    pub fn try_next(&self) -> Result<Option<Command>, ClientError> {
        self.subscriber.receive().map(|s| s.map(|s| *s)).map_err(|e| ice("receiving", "command", e))
    }
}

/// Receives status messages.
pub struct StatusSubscriber {
    subscriber: Subscriber<Ipc, Status, ()>,
}

impl StatusSubscriber {
    /// The newest status that arrived since the last call, if any (never blocks).
    ///
    /// # Errors
    /// [`ClientError::Iceoryx`].
    pub fn latest(&self) -> Result<Option<Status>, ClientError> {
        let mut last = None;
        while let Some(s) = self.subscriber.receive().map_err(|e| ice("receiving", "status", e))? {
            last = Some(*s);
        }
        Ok(last)
    }

    /// Wait up to `timeout` for a status.
    ///
    /// # Errors
    /// [`ClientError::Timeout`] or [`ClientError::Iceoryx`].
    pub fn wait(&self, timeout: Duration) -> Result<Status, ClientError> {
        let end = Instant::now() + timeout;
        loop {
            if let Some(s) = self.latest()? {
                return Ok(s);
            }
            if Instant::now() >= end {
                return Err(ClientError::Timeout { service: "status".into(), timeout });
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }
}

/// How long a [`TaskClient`] waits for an answer unless told otherwise
/// ([`TaskClient::with_timeout`]), and `hikctl`'s default `--timeout`.
pub const DEFAULT_TIMEOUT: Duration = Duration::from_secs(2);

/// Pushes, updates, pops and lists tasks.
pub struct TaskClient {
    client: RrClient<Ipc, TaskRequest, (), TaskResponse, ()>,
    /// The service, to see whether a server (the daemon) is attached before each request.
    factory: RrFactory,
    owner: u64,
    service: String,
    timeout: Duration,
    /// Held while the client lives: the daemon pops the owner's tasks when it is gone.
    owner_node: Option<Node<Ipc>>,
}

impl TaskClient {
    /// The same client waiting up to `timeout` for each answer (default [`DEFAULT_TIMEOUT`]).
    /// A longer one suits a loaded machine or a debug-build daemon; the daemon answers
    /// requests off its real-time thread, typically within a millisecond.
    #[must_use]
    pub fn with_timeout(mut self, timeout: Duration) -> Self {
        self.timeout = timeout;
        self
    }

    /// How long this client waits for each answer.
    pub fn timeout(&self) -> Duration {
        self.timeout
    }

    /// Send a raw request (its `owner` is used as given) and wait for the response.
    ///
    /// # Errors
    /// [`ClientError::NotRunning`] when no daemon's server is attached to the service (it is
    /// gone or restarting), [`ClientError::Timeout`] or [`ClientError::Iceoryx`]; an error
    /// code is a response, not an error, here.
    pub fn request(&self, req: &TaskRequest) -> Result<TaskResponse, ClientError> {
        if !has_server(&self.factory) {
            return Err(ClientError::NotRunning { service: self.service.clone() });
        }
        let pending =
            self.client.send_copy(*req).map_err(|e| ice("sending request", &self.service, e))?;
        let end = Instant::now() + self.timeout;
        loop {
            if let Some(r) = pending.receive().map_err(|e| ice("receiving", &self.service, e))? {
                return Ok(*r);
            }
            if Instant::now() >= end {
                return Err(ClientError::Timeout {
                    service: self.service.clone(),
                    timeout: self.timeout,
                });
            }
            std::thread::sleep(Duration::from_micros(200));
        }
    }

    fn checked(&self, req: &TaskRequest) -> Result<TaskResponse, ClientError> {
        let r = self.request(req)?;
        match ResultCode::from_u32(r.code) {
            Some(ResultCode::Ok) => Ok(r),
            Some(code) => Err(ClientError::Refused { code }),
            None => Err(ice("decoding response", &self.service, r.code)),
        }
    }

    /// Push a task; returns its id.
    ///
    /// # Errors
    /// [`ClientError::Refused`] with the daemon's code, or a transport error.
    pub fn push(&self, spec: &TaskSpec) -> Result<u32, ClientError> {
        let mut req = TaskRequest::new(TaskOp::Push, self.owner);
        req.spec = *spec;
        self.checked(&req).map(|r| r.task)
    }

    /// Update the fields `update` (`UPDATE_*` bits) of task `id` from `spec`.
    ///
    /// # Errors
    /// As [`TaskClient::push`].
    pub fn update(&self, id: u32, update: u32, spec: &TaskSpec) -> Result<(), ClientError> {
        let mut req = TaskRequest::new(TaskOp::Update, self.owner);
        req.task = id;
        req.update = update;
        req.spec = *spec;
        self.checked(&req).map(|_| ())
    }

    /// Pop task `id`.
    ///
    /// # Errors
    /// As [`TaskClient::push`].
    pub fn pop(&self, id: u32) -> Result<(), ClientError> {
        let mut req = TaskRequest::new(TaskOp::Pop, self.owner);
        req.task = id;
        self.checked(&req).map(|_| ())
    }

    /// Stream a new target to task `id` (position and orientation; the other fields are kept).
    ///
    /// # Errors
    /// As [`TaskClient::push`].
    pub fn set_target(
        &self,
        id: u32,
        position: [f64; 3],
        orientation: [f64; 4],
    ) -> Result<(), ClientError> {
        let mut spec = TaskSpec::zeroed();
        spec.position = position;
        spec.orientation = orientation;
        self.update(id, hik_shm_types::UPDATE_TARGET, &spec)
    }

    /// Activate or deactivate task `id`.
    ///
    /// # Errors
    /// As [`TaskClient::push`].
    pub fn set_active(&self, id: u32, active: bool) -> Result<(), ClientError> {
        let mut spec = TaskSpec::zeroed();
        spec.active = u32::from(active);
        self.update(id, hik_shm_types::UPDATE_ACTIVE, &spec)
    }

    /// Every task (any owner).
    ///
    /// # Errors
    /// As [`TaskClient::push`].
    pub fn list(&self) -> Result<TaskResponse, ClientError> {
        self.checked(&TaskRequest::new(TaskOp::List, self.owner))
    }
}
