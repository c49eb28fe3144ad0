//! Live streaming: a WebSocket client on loopback speaking the Foxglove WebSocket
//! protocol gets the advertisements of a log's channels (with their schemas) and
//! messages on every channel; `--live` refuses a bad or busy address (exit 2, no
//! panic). The `foxglove` crate's server negotiates the subprotocol
//! `foxglove.sdk.v1` (the protocol's current name; it refuses a client that
//! offers only the older name `foxglove.websocket.v1`).

use serde_json::Value;
use shellflip::env::EnvConfig;
use shellflip::eval::Batch;
use shellflip::log::{EvalLog, Live, RunInfo, TrainEpisode, TrainLog};
use shellflip::registry::factory;
use shellflip::robot::Robot;
use shellflip::rollout::Trace;
use shellflip::sim::Model;
use std::collections::{BTreeMap, BTreeSet};
use std::net::{SocketAddr, TcpListener};
use std::process::Command;
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tungstenite::client::IntoClientRequest;
use tungstenite::stream::MaybeTlsStream;
use tungstenite::Message;

const MJCF: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/mjcf/robot.xml");

/// What the client has seen: channels advertised (id → advertisement) and
/// messages received per topic (their payloads, parsed).
#[derive(Default)]
struct Seen {
    advertised: BTreeMap<u64, Value>,
    messages: BTreeMap<String, Vec<(u64, Value)>>,
    protocol: Option<String>,
}

/// The subprotocol the `foxglove` crate's server speaks.
const SUBPROTOCOL: &str = "foxglove.sdk.v1";

/// A Foxglove WebSocket client in a thread: subscribes to every channel it is
/// told about and records what arrives, until `stop` is set.
fn client(
    addr: SocketAddr,
    seen: Arc<Mutex<Seen>>,
    stop: Arc<Mutex<bool>>,
) -> std::thread::JoinHandle<()> {
    let mut request = format!("ws://{addr}").into_client_request().unwrap();
    request
        .headers_mut()
        .insert("Sec-WebSocket-Protocol", SUBPROTOCOL.parse().unwrap());
    let (mut ws, response) = tungstenite::connect(request).expect("connects on loopback");
    seen.lock().unwrap().protocol = response
        .headers()
        .get("Sec-WebSocket-Protocol")
        .map(|v| v.to_str().unwrap().to_string());
    if let MaybeTlsStream::Plain(s) = ws.get_ref() {
        s.set_read_timeout(Some(Duration::from_millis(50))).unwrap();
    }
    std::thread::spawn(move || {
        let mut subscriptions: BTreeMap<u32, String> = BTreeMap::new();
        while !*stop.lock().unwrap() {
            let msg = match ws.read() {
                Ok(m) => m,
                Err(tungstenite::Error::Io(e))
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) =>
                {
                    continue
                }
                Err(_) => break,
            };
            match msg {
                Message::Text(text) => {
                    let v: Value = serde_json::from_str(&text).unwrap();
                    if v["op"] == "advertise" {
                        let mut subs = Vec::new();
                        for c in v["channels"].as_array().unwrap() {
                            let id = c["id"].as_u64().unwrap();
                            let sub = subscriptions.len() as u32 + 1;
                            subscriptions.insert(sub, c["topic"].as_str().unwrap().to_string());
                            subs.push(serde_json::json!({"id": sub, "channelId": id}));
                            seen.lock().unwrap().advertised.insert(id, c.clone());
                        }
                        let op = serde_json::json!({"op": "subscribe", "subscriptions": subs});
                        ws.send(Message::text(op.to_string())).unwrap();
                    } else if let Some(id) = v["message"]
                        .as_str()
                        .and_then(|m| m.strip_prefix("Unknown channel ID: "))
                        .and_then(|n| n.parse::<u64>().ok())
                    {
                        // The foxglove crate can advertise a channel created while a client
                        // connects before it accepts subscriptions to it: subscribe again.
                        std::thread::sleep(Duration::from_millis(20));
                        let sub = subscriptions
                            .iter()
                            .find(|(_, t)| {
                                seen.lock().unwrap().advertised[&id]["topic"] == t.as_str()
                            })
                            .map(|(s, _)| *s)
                            .unwrap();
                        let subs = [serde_json::json!({"id": sub, "channelId": id})];
                        let op = serde_json::json!({"op": "subscribe", "subscriptions": subs});
                        ws.send(Message::text(op.to_string())).unwrap();
                    }
                }
                Message::Binary(data) => {
                    // opcode 1: message data = u32 subscription id, u64 log time, payload.
                    assert_eq!(data[0], 1, "a message-data frame");
                    let sub = u32::from_le_bytes(data[1..5].try_into().unwrap());
                    let time = u64::from_le_bytes(data[5..13].try_into().unwrap());
                    let payload: Value = serde_json::from_slice(&data[13..]).unwrap();
                    let topic = subscriptions[&sub].clone();
                    seen.lock()
                        .unwrap()
                        .messages
                        .entry(topic)
                        .or_default()
                        .push((time, payload));
                }
                _ => {}
            }
        }
    })
}

fn swing_traces(model: &Model, robot: &Robot) -> Vec<Trace> {
    let f = factory("swing", None, model, robot).unwrap();
    let batch = Batch {
        model,
        robot,
        cfg: EnvConfig::default(),
        threads: 2,
        record_poses: true,
    };
    batch.run(f.as_ref(), 5, 1, 0).unwrap()
}

fn info(controller: &str) -> RunInfo {
    RunInfo {
        controller: controller.into(),
        seed: 5,
        mjcf_text: std::fs::read_to_string(MJCF).unwrap(),
        parameters: serde_json::json!({}),
    }
}

/// Writes `write` (one rollout and so on) again and again — at most 200 times —
/// until the client has messages on every topic of `topics`.
fn until_all_seen(seen: &Arc<Mutex<Seen>>, topics: &BTreeSet<String>, mut write: impl FnMut()) {
    for _ in 0..200 {
        write();
        std::thread::sleep(Duration::from_millis(20));
        let s = seen.lock().unwrap();
        if topics.iter().all(|t| s.messages.contains_key(t)) {
            return;
        }
    }
}

#[test]
fn a_websocket_client_gets_every_channel_of_an_eval_log() {
    let model = Model::from_xml_file(MJCF).unwrap();
    let robot = Robot::new(&model).unwrap();
    let traces = swing_traces(&model, &robot);
    let live = Live::start("127.0.0.1:0".parse().unwrap()).unwrap();
    assert!(live.addr().ip().is_loopback() && live.addr().port() != 0);
    let seen = Arc::new(Mutex::new(Seen::default()));
    let stop = Arc::new(Mutex::new(false));
    let thread = client(live.addr(), seen.clone(), stop.clone());

    // Live only, no file: the same channels as `eval --log`.
    let mut log =
        EvalLog::create(None, Some(&live), &info("swing"), &model, robot.edge_angle).unwrap();
    let topics: BTreeSet<String> = ["state", "event", "tf", "scene"]
        .iter()
        .map(|t| format!("/swing/{t}"))
        .collect();
    until_all_seen(&seen, &topics, || log.trace(&traces[0]).unwrap());
    *stop.lock().unwrap() = true;
    thread.join().unwrap();

    let s = seen.lock().unwrap();
    assert_eq!(s.protocol.as_deref(), Some(SUBPROTOCOL));
    let advertised: BTreeSet<String> = s
        .advertised
        .values()
        .map(|c| c["topic"].as_str().unwrap().to_string())
        .collect();
    assert_eq!(advertised, topics);
    for c in s.advertised.values() {
        assert_eq!(c["encoding"], "json");
        assert_eq!(c["schemaEncoding"], "jsonschema");
        let schema: Value = serde_json::from_str(c["schema"].as_str().unwrap()).unwrap();
        assert_eq!(
            schema["title"], c["schemaName"],
            "the file's schema text, named"
        );
        assert_eq!(schema["type"], "object");
    }
    let got: BTreeSet<String> = s.messages.keys().cloned().collect();
    assert_eq!(got, topics, "messages on every channel");
    let states = &s.messages["/swing/state"];
    assert!(states.iter().all(|(time, m)| {
        // Log time as in the file: slot start + t.
        (*time as i64 - (m["t"].as_f64().unwrap() * 1e9).round() as i64) % 20_000_000_000 == 0
    }));
    assert!(s.messages["/swing/event"]
        .iter()
        .any(|(_, m)| m["kind"] == "episode_start" && m["seed"].is_string()));
    assert!(s.messages["/swing/scene"][0].1["entities"]
        .as_array()
        .is_some_and(|e| !e.is_empty()));
    assert_eq!(
        s.messages["/swing/tf"][0].1["transforms"]
            .as_array()
            .unwrap()
            .len(),
        model.nbody() - 1
    );
    log.finish(&shellflip::metrics::table2("swing", &traces, None))
        .unwrap();
}

#[test]
fn a_websocket_client_gets_the_training_curve_and_rollouts() {
    let model = Model::from_xml_file(MJCF).unwrap();
    let robot = Robot::new(&model).unwrap();
    let traces = swing_traces(&model, &robot);
    let live = Live::start("127.0.0.1:0".parse().unwrap()).unwrap();
    let seen = Arc::new(Mutex::new(Seen::default()));
    let stop = Arc::new(Mutex::new(false));
    let thread = client(live.addr(), seen.clone(), stop.clone());
    let dir = std::env::temp_dir().join(format!("shellflip-live-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("train.mcap");
    let mut log = TrainLog::create(&path, Some(&live), &info("ddpg"), &model).unwrap();
    let topics: BTreeSet<String> = [
        "/ddpg/state",
        "/ddpg/event",
        "/ddpg/tf",
        "/ddpg/scene",
        "/train/episode",
    ]
    .iter()
    .map(|t| t.to_string())
    .collect();
    let mut episode = 0;
    until_all_seen(&seen, &topics, || {
        log.episode(&TrainEpisode {
            episode,
            env_steps: 100 * (episode as u64 + 1),
            ret: -1.0,
            length: 100,
            recovered: false,
            critic_loss: None,
            actor_loss: Some(0.5),
            steps_per_s: 1000.0,
        })
        .unwrap();
        episode += 1;
        log.rollout(&traces[0]).unwrap();
    });
    *stop.lock().unwrap() = true;
    thread.join().unwrap();
    log.finish().unwrap();
    let s = seen.lock().unwrap();
    let got: BTreeSet<String> = s.messages.keys().cloned().collect();
    assert_eq!(got, topics);
    let curve = &s.messages["/train/episode"];
    assert!(curve
        .iter()
        .all(|(_, m)| m["critic_loss"].is_null() && m["actor_loss"] == 0.5));
    // The file was written as without --live.
    let run = shellflip::log::read_run(&path).unwrap();
    assert_eq!(run.traces.len(), episode);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn live_refuses_a_bad_or_busy_address() {
    let busy = TcpListener::bind("127.0.0.1:0").unwrap();
    let port = busy.local_addr().unwrap().port();
    for (addr, says) in [
        (
            "localhost:8765".to_string(),
            "expected HOST:PORT with an IP address",
        ),
        (
            format!("127.0.0.1:{port}"),
            "cannot serve Foxglove WebSocket",
        ),
    ] {
        let out = Command::new(env!("CARGO_BIN_EXE_shellflip"))
            .args([
                "eval",
                MJCF,
                "--controller",
                "swing",
                "--episodes",
                "1",
                "--live",
                &addr,
            ])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{err}");
        assert!(err.contains(says), "{err}");
        assert!(!err.contains("panicked"), "{err}");
        if says.starts_with("cannot") {
            assert!(
                err.starts_with("error: ") && err.trim_end().lines().count() == 1,
                "{err}"
            );
        }
    }
}
