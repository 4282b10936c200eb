//! State samples to other processes over shared memory (iceoryx2): the only module that touches
//! iceoryx2.
//!
//! Each emulator instance has one publish-subscribe service, `touchdown/<instance>/state`, that
//! carries [`StateSample`]s: one publisher (the solver thread), up to [`MAX_SUBSCRIBERS`]
//! subscribers (monitors, tools). A full subscriber buffer overwrites its oldest sample: the
//! solver never waits for a slow reader, and a reader sees the loss as a gap in the step
//! sequence.
//!
//! The ports are iceoryx2 `ipc` ports, which are not `Send`: create a [`StatePublisher`] on the
//! thread that publishes (the solver thread) and keep it there; the compiler enforces this.
//!
//! Isolation: if the environment variable `TOUCHDOWN_IOX2_PREFIX` is set, it becomes the
//! iceoryx2 global prefix (the default is `iox2_`): services, nodes and their shared memory under
//! one prefix are invisible to every other prefix, so parallel test runs do not meet. The
//! configuration is built in code, never read from a file, so iceoryx2's "no config file" warning
//! does not appear. Signal handling is left to the application (iceoryx2's is disabled).

use iceoryx2::node::NodeState;
use iceoryx2::port::backpressure_strategy::BackpressureStrategy;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::{
    CallbackProgression, Config, FileName, Node, NodeBuilder, NodeName, PortFactory as _,
    SemanticString as _, ServiceName, SignalHandlingMode, ipc,
};
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;

use crate::emulator::record::StateSample;

/// The environment variable whose value, if set, becomes the iceoryx2 global prefix.
pub const PREFIX_ENV: &str = "TOUCHDOWN_IOX2_PREFIX";

/// Samples each subscriber's buffer holds. At 1 kHz that is 1 s of samples: a reader polling
/// every few ms needs a handful, the rest covers a reader descheduled on a loaded machine (or a
/// 10 kHz undecimated stream for 0.1 s). About 0.4 kB each, per subscriber.
pub const SUBSCRIBER_BUFFER_SAMPLES: usize = 1024;

/// Samples the publisher keeps for a subscriber that connects late (a monitor started just after
/// the emulator): the last quarter second at 1 kHz.
pub const HISTORY_SAMPLES: usize = 256;

/// Subscribers one instance's service accepts.
pub const MAX_SUBSCRIBERS: usize = 8;

/// Publishers of one instance: its solver thread.
pub const MAX_PUBLISHERS: usize = 1;

/// The longest instance name.
pub const MAX_INSTANCE_LEN: usize = 64;

/// What failed in the shared-memory transport, with the service it concerned.
#[derive(Debug, thiserror::Error)]
pub enum ShmError {
    /// The instance name cannot name a service.
    #[error("instance {instance:?}: {reason}")]
    InvalidInstance {
        /// The name given.
        instance: String,
        /// Why it is rejected.
        reason: String,
    },
    /// `TOUCHDOWN_IOX2_PREFIX` is not a valid file-name prefix.
    #[error(
        "{PREFIX_ENV}={prefix:?} is not a valid iceoryx2 prefix (a file name: no '/', not empty)"
    )]
    InvalidPrefix {
        /// The value given.
        prefix: String,
    },
    /// An iceoryx2 operation failed.
    #[error("{service}: cannot {operation}: {cause}")]
    Iceoryx {
        /// The service, `touchdown/<instance>/state`.
        service: String,
        /// What was being done, e.g. "create the publisher".
        operation: &'static str,
        /// The iceoryx2 error.
        #[source]
        cause: Box<dyn std::error::Error + Send + Sync>,
    },
    /// A subscriber waited and nothing arrived.
    #[error("{service}: nothing received in {waited_s} s ({})", if *.publisher_seen {
        "a publisher is connected but sent nothing"
    } else {
        "no publisher appeared: is the emulator running with this --instance?"
    })]
    NoData {
        /// The service waited on.
        service: String,
        /// How long.
        waited_s: f64,
        /// Whether a publisher was ever connected meanwhile.
        publisher_seen: bool,
    },
}

/// The iceoryx2 side of one instance: its node and service.
struct Endpoint {
    service_name: String,
    /// Owns the ports' resources; kept for as long as they live.
    _node: Node<ipc::Service>,
    service: PortFactory<ipc::Service, StateSample, ()>,
}

impl Endpoint {
    /// Builds the configuration for `prefix` (iceoryx2's default if `None`), optionally cleans
    /// dead nodes under it, then creates a node named `role` and opens (or creates) the service.
    /// Returns the endpoint and the number of dead nodes cleaned.
    fn open(
        instance: &str,
        prefix: Option<&str>,
        role: &str,
        clean_dead_nodes: bool,
    ) -> Result<(Self, usize), ShmError> {
        let service_name = service_name(instance)?;
        let config = config_with_prefix(prefix)?;
        let fail = |operation, cause: Box<dyn std::error::Error + Send + Sync>| ShmError::Iceoryx {
            service: service_name.clone(),
            operation,
            cause,
        };
        let cleaned = if clean_dead_nodes {
            remove_dead_nodes(&config).map_err(|e| fail("list the nodes", e.into()))?
        } else {
            0
        };
        let node_name = NodeName::new(&format!("touchdown-{instance}-{role}"))
            .map_err(|e| fail("name the node", e.into()))?;
        let node = NodeBuilder::new()
            .name(&node_name)
            .config(&config)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|e| fail("create the node", e.into()))?;
        let name =
            ServiceName::new(&service_name).map_err(|e| fail("name the service", e.into()))?;
        let service = node
            .service_builder(&name)
            .publish_subscribe::<StateSample>()
            .max_publishers(MAX_PUBLISHERS)
            .max_subscribers(MAX_SUBSCRIBERS)
            .max_nodes(MAX_PUBLISHERS + MAX_SUBSCRIBERS)
            .subscriber_max_buffer_size(SUBSCRIBER_BUFFER_SAMPLES)
            .history_size(HISTORY_SAMPLES)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| fail("open or create the service", e.into()))?;
        let endpoint = Endpoint {
            service_name,
            _node: node,
            service,
        };
        Ok((endpoint, cleaned))
    }

    fn error(
        &self,
        operation: &'static str,
        cause: impl std::error::Error + Send + Sync + 'static,
    ) -> ShmError {
        ShmError::Iceoryx {
            service: self.service_name.clone(),
            operation,
            cause: Box::new(cause),
        }
    }
}

/// The service name of `instance`, checked: 1 to [`MAX_INSTANCE_LEN`] ASCII letters, digits,
/// `-`, `_` or `.`.
pub fn service_name(instance: &str) -> Result<String, ShmError> {
    let reject = |reason: &str| ShmError::InvalidInstance {
        instance: instance.to_owned(),
        reason: reason.to_owned(),
    };
    if instance.is_empty() || instance.len() > MAX_INSTANCE_LEN {
        return Err(reject(&format!(
            "must be 1 to {MAX_INSTANCE_LEN} characters long"
        )));
    }
    if !instance
        .bytes()
        .all(|b| b.is_ascii_alphanumeric() || matches!(b, b'-' | b'_' | b'.'))
    {
        return Err(reject(
            "may hold only ASCII letters, digits, '-', '_' and '.'",
        ));
    }
    Ok(format!("touchdown/{instance}/state"))
}

/// `TOUCHDOWN_IOX2_PREFIX`, if set.
fn prefix_from_env() -> Result<Option<String>, ShmError> {
    match std::env::var_os(PREFIX_ENV) {
        None => Ok(None),
        Some(v) => v
            .into_string()
            .map(Some)
            .map_err(|v| ShmError::InvalidPrefix {
                prefix: v.to_string_lossy().into_owned(),
            }),
    }
}

/// iceoryx2's default configuration with its resources under `prefix`, if given.
fn config_with_prefix(prefix: Option<&str>) -> Result<Config, ShmError> {
    let mut config = Config::default();
    if let Some(p) = prefix {
        config.global.prefix =
            FileName::new(p.as_bytes()).map_err(|_| ShmError::InvalidPrefix {
                prefix: p.to_owned(),
            })?;
    }
    Ok(config)
}

/// The iceoryx2 nodes under a prefix (iceoryx2's default if `None`), by state.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct NodeCounts {
    /// Nodes of live processes.
    pub alive: usize,
    /// Nodes of processes that died without cleaning up (their resources are stale).
    pub dead: usize,
}

/// Lists the nodes under `prefix` without touching them (`iceoryx2::node::Node::list`).
pub fn node_counts(prefix: Option<&str>) -> Result<NodeCounts, ShmError> {
    let config = config_with_prefix(prefix)?;
    let mut counts = NodeCounts::default();
    Node::<ipc::Service>::list(&config, |state| {
        match state {
            NodeState::Alive(_) => counts.alive += 1,
            NodeState::Dead(_) => counts.dead += 1,
            _ => {}
        }
        CallbackProgression::Continue
    })
    .map_err(|e| ShmError::Iceoryx {
        service: "touchdown".into(),
        operation: "list the nodes",
        cause: e.into(),
    })?;
    Ok(counts)
}

/// Removes the stale resources of every dead node under `config`'s prefix (processes that were
/// killed without cleaning up); returns how many were removed. Nodes this process may not clean
/// (another user's) or that another process is cleaning are skipped.
fn remove_dead_nodes(config: &Config) -> Result<usize, iceoryx2::node::NodeListFailure> {
    let mut cleaned = 0;
    Node::<ipc::Service>::list(config, |state| {
        if let NodeState::Dead(view) = state
            && view.try_remove_stale_resources().is_ok()
        {
            cleaned += 1;
        }
        CallbackProgression::Continue
    })?;
    Ok(cleaned)
}

/// The solver's end: publishes [`StateSample`]s of one instance. Not `Send` (iceoryx2 `ipc`
/// ports): create it on the thread that publishes.
pub struct StatePublisher {
    publisher: Publisher<ipc::Service, StateSample, ()>,
    endpoint: Endpoint,
    stale_nodes_cleaned: usize,
}

impl StatePublisher {
    /// The publisher of `instance`, under the prefix of `TOUCHDOWN_IOX2_PREFIX` if set. First
    /// removes the resources of dead nodes under that prefix (e.g. an emulator killed with
    /// SIGKILL, whose port would hold the service's one publisher slot) and counts them; iceoryx2
    /// would also clean them when the node is created, but silently.
    pub fn new(instance: &str) -> Result<Self, ShmError> {
        Self::with_prefix(instance, prefix_from_env()?.as_deref())
    }

    /// As [`StatePublisher::new`] with an explicit iceoryx2 prefix (`None`: iceoryx2's default),
    /// for callers that must not depend on the environment (tests in one process).
    pub fn with_prefix(instance: &str, prefix: Option<&str>) -> Result<Self, ShmError> {
        let (endpoint, stale_nodes_cleaned) = Endpoint::open(instance, prefix, "publisher", true)?;
        let publisher = endpoint
            .service
            .publisher_builder()
            .max_loaned_samples(1)
            .backpressure_strategy(BackpressureStrategy::DiscardData)
            .create()
            .map_err(|e| endpoint.error("create the publisher", e))?;
        Ok(StatePublisher {
            publisher,
            endpoint,
            stale_nodes_cleaned,
        })
    }

    /// Publishes one sample: loans a slot in shared memory, writes it, sends it. Never blocks (a
    /// slow subscriber loses its oldest sample instead). Allocation: none of its own, but
    /// iceoryx2 0.10.0 wraps each loan in an `Rc` (one 48-byte allocation, freed by the send);
    /// no public iceoryx2 API avoids it.
    pub fn publish(&self, sample: &StateSample) -> Result<(), ShmError> {
        let slot = self
            .publisher
            .loan_uninit()
            .map_err(|e| self.endpoint.error("loan a sample", e))?;
        slot.write_payload(*sample)
            .send()
            .map_err(|e| self.endpoint.error("send a sample", e))?;
        Ok(())
    }

    /// Dead nodes whose stale resources were removed before this publisher was created.
    pub fn stale_nodes_cleaned(&self) -> usize {
        self.stale_nodes_cleaned
    }

    /// Subscribers connected to the service now.
    pub fn subscriber_count(&self) -> usize {
        self.endpoint
            .service
            .dynamic_config()
            .number_of_subscribers()
    }

    /// The service name, `touchdown/<instance>/state`.
    pub fn service_name(&self) -> &str {
        &self.endpoint.service_name
    }
}

/// A reader's end: receives the [`StateSample`]s of one instance, from any process. Opens the
/// service if the emulator has created it, else creates it and waits for the publisher. Not
/// `Send`.
pub struct StateSubscriber {
    subscriber: Subscriber<ipc::Service, StateSample, ()>,
    endpoint: Endpoint,
}

impl StateSubscriber {
    /// The subscriber of `instance`, under the prefix of `TOUCHDOWN_IOX2_PREFIX` if set.
    pub fn new(instance: &str) -> Result<Self, ShmError> {
        Self::with_prefix(instance, prefix_from_env()?.as_deref())
    }

    /// As [`StateSubscriber::new`] with an explicit iceoryx2 prefix (`None`: iceoryx2's default).
    pub fn with_prefix(instance: &str, prefix: Option<&str>) -> Result<Self, ShmError> {
        let (endpoint, _) = Endpoint::open(instance, prefix, "subscriber", false)?;
        let subscriber = endpoint
            .service
            .subscriber_builder()
            .buffer_size(SUBSCRIBER_BUFFER_SAMPLES)
            .create()
            .map_err(|e| endpoint.error("create the subscriber", e))?;
        Ok(StateSubscriber {
            subscriber,
            endpoint,
        })
    }

    /// The oldest sample not yet received, copied out of shared memory; `None` if there is none.
    pub fn receive(&self) -> Result<Option<StateSample>, ShmError> {
        let sample = self
            .subscriber
            .receive()
            .map_err(|e| self.endpoint.error("receive a sample", e))?;
        Ok(sample.map(|s| *s.payload()))
    }

    /// Publishers connected to the service now.
    pub fn publisher_count(&self) -> usize {
        self.endpoint
            .service
            .dynamic_config()
            .number_of_publishers()
    }

    /// The service name, `touchdown/<instance>/state`.
    pub fn service_name(&self) -> &str {
        &self.endpoint.service_name
    }
}
