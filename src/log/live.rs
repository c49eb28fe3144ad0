//! Live streaming of a log's channels to Foxglove over its WebSocket protocol
//! (`foxglove.websocket.v1`), with the official `foxglove` crate's server.
//!
//! A [`Live`] server is started once per command (`train --live`, `eval
//! --live`); each log written while it runs advertises the same channels, with
//! the same schemas, as its MCAP file, and sends every message the file gets,
//! at the same log time. With no client subscribed, sending costs a check per
//! message and nothing is serialized twice: the MCAP writer's bytes are sent.

use super::format::{MESSAGE_ENCODING, SCHEMA_ENCODING};
use crate::error::{Error, Result};
use foxglove::{Context, PartialMetadata, RawChannel, Schema, WebSocketServer};
use std::net::SocketAddr;
use std::sync::Arc;

/// Address `--live` serves on when given without one (Foxglove's default; loopback only).
pub const DEFAULT_ADDR: &str = "127.0.0.1:8765";

/// Messages queued per client before the oldest are dropped: one eval episode
/// of 20 s is about 2 000 messages, sent as fast as they are written.
const BACKLOG: usize = 1 << 16;

/// Parses `--live`'s address (`HOST:PORT`, an IP address; port 0 picks a free one).
pub fn parse_addr(s: &str) -> std::result::Result<SocketAddr, String> {
    s.parse().map_err(|_| {
        format!("expected HOST:PORT with an IP address, e.g. {DEFAULT_ADDR}; got '{s}'")
    })
}

/// A running Foxglove WebSocket server.
pub struct Live {
    context: Arc<Context>,
    server: Option<foxglove::WebSocketServerHandle>,
    addr: SocketAddr,
}

impl Live {
    /// Starts serving on `addr` (a clear error when it cannot be bound).
    pub fn start(addr: SocketAddr) -> Result<Live> {
        let context = Context::new();
        let server = WebSocketServer::new()
            .name(concat!("shellflip ", env!("CARGO_PKG_VERSION")))
            .bind(addr.ip().to_string(), addr.port())
            .message_backlog_size(BACKLOG)
            .context(&context)
            .start_blocking()
            .map_err(|e| Error::new(format!("cannot serve Foxglove WebSocket on {addr}: {e}")))?;
        let addr = SocketAddr::new(addr.ip(), server.port());
        Ok(Live {
            context,
            server: Some(server),
            addr,
        })
    }

    /// The address served (with the port actually bound).
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// Advertises `topic` (JSON messages of the JSON Schema `schema_text` named `schema`).
    pub(crate) fn channel(
        &self,
        topic: &str,
        schema: &str,
        schema_text: &str,
    ) -> Result<LiveChannel> {
        let channel = self
            .context
            .channel_builder(topic)
            .message_encoding(MESSAGE_ENCODING)
            .schema(Schema::new(
                schema,
                SCHEMA_ENCODING,
                schema_text.as_bytes().to_vec(),
            ))
            .build_raw()
            .map_err(|e| Error::new(format!("cannot advertise {topic}: {e}")))?;
        Ok(LiveChannel(channel))
    }
}

impl Drop for Live {
    fn drop(&mut self) {
        if let Some(server) = self.server.take() {
            // Ends client connections now rather than waiting for them.
            drop(server.stop());
        }
    }
}

/// One advertised channel; closed (unadvertised) when dropped.
pub(crate) struct LiveChannel(Arc<RawChannel>);

impl LiveChannel {
    /// A client is subscribed: a message sent now reaches someone.
    pub fn wanted(&self) -> bool {
        self.0.has_sinks()
    }

    /// Sends `msg` with log time `log_ns` to every subscribed client.
    pub fn send(&self, msg: &[u8], log_ns: u64) {
        if self.0.has_sinks() {
            self.0.log_with_meta(
                msg,
                PartialMetadata {
                    log_time: Some(log_ns),
                },
            );
        }
    }
}

impl Drop for LiveChannel {
    fn drop(&mut self) {
        self.0.close();
    }
}
