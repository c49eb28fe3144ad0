//! MCAP logs with headless MuJoCo: `eval --log` → `compare` gives the live
//! Table 2, every message validates against its embedded schema, files are
//! byte-reproducible, and cut or foreign files are read or refused cleanly.

use serde_json::Value;
use shellflip::env::{EnvConfig, Push};
use shellflip::eval::{evaluate, Batch, EvalPlan};
use shellflip::log::{read_run, write_eval, RunInfo};
use shellflip::registry::factory;
use shellflip::robot::Robot;
use shellflip::sim::Model;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const MJCF: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/mjcf/robot.xml");

/// A fresh directory for one test.
fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("shellflip-mcap-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn shellflip(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_shellflip"))
        .args(args)
        .output()
        .unwrap()
}

fn ok(out: &Output) -> String {
    assert!(
        out.status.success(),
        "failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout.clone()).unwrap()
}

/// `eval --controller swing` of 3 episodes (and 3 pushed) logged to `path`; returns its JSON line.
fn eval_logged(path: &Path, extra: &[&str]) -> String {
    let p = path.to_str().unwrap();
    let mut args = vec![
        "eval",
        MJCF,
        "--controller",
        "swing",
        "--episodes",
        "3",
        "--seed",
        "7",
    ];
    args.extend_from_slice(&["--push", "10", "--json", "--log", p]);
    args.extend_from_slice(extra);
    ok(&shellflip(&args))
}

/// A refusal: exit 2, one line `error: …` on stderr, nothing on stdout.
fn assert_refused(out: &Output, says: &str) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "stderr: {err}");
    assert!(
        err.starts_with("error: ") && err.trim_end().lines().count() == 1,
        "{err}"
    );
    assert!(err.contains(says), "expected '{says}' in: {err}");
}

#[test]
fn compare_of_the_log_gives_the_live_table2_exactly() {
    let d = tmp("roundtrip");
    let log = d.join("swing.mcap");
    let live = eval_logged(&log, &[]);
    assert!(log.is_file() && !d.join("swing.mcap.partial").exists());
    let replayed = ok(&shellflip(&["compare", log.to_str().unwrap(), "--json"]));
    assert_eq!(replayed.trim(), format!("{{\"runs\":[{}]}}", live.trim()));
    let row: Value = serde_json::from_str(&live).unwrap();
    assert_eq!(row["episodes"], 3);
    assert!(row["push_success_rate"].is_number());

    // The table names the controller, the paper's column and the differences.
    let table = ok(&shellflip(&[
        "compare",
        log.to_str().unwrap(),
        log.to_str().unwrap(),
    ]));
    for word in [
        "swing",
        "adjustment time",
        "paper",
        "difference",
        "push tolerance",
        // No worst-case search ran: the log says so, as old logs do.
        "worst-case tolerance (N)",
        "not measured",
    ] {
        assert!(table.contains(word), "{word} missing from:\n{table}");
    }
    assert!(row.get("worst_tolerance").is_none(), "{row}");
}

#[test]
fn traces_read_back_equal_the_live_traces() {
    let d = tmp("traces");
    let model = Model::from_xml_file(MJCF).unwrap();
    let robot = Robot::new(&model).unwrap();
    let f = factory("swing", None, &model, &robot).unwrap();
    let batch = Batch {
        model: &model,
        robot: &robot,
        cfg: EnvConfig::default(),
        threads: 4,
        record_poses: true,
    };
    let plan = EvalPlan {
        episodes: 2,
        seed: 3,
        push: Some(Push::standard()),
        tolerance: false,
    };
    let (row, traces) = evaluate(&batch, "swing", f.as_ref(), &plan).unwrap();
    let info = RunInfo {
        controller: "swing".into(),
        seed: 3,
        mjcf_text: std::fs::read_to_string(MJCF).unwrap(),
        parameters: serde_json::json!({"env": batch.cfg}),
    };
    let path = d.join("t.mcap");
    write_eval(&path, &info, &model, &traces, &row).unwrap();
    let run = read_run(&path).unwrap();
    assert!(run.complete);
    assert_eq!(run.controller, "swing");
    assert_eq!(run.push_tolerance_n, Some(None));
    let mut expected = traces.clone();
    for t in &mut expected {
        assert!(!t.poses.is_empty());
        t.poses.clear();
    }
    assert_eq!(run.traces, expected);
    assert_eq!(
        run.metadata["edge_angle"].parse::<f64>().unwrap(),
        robot.edge_angle
    );
}

#[test]
fn same_seed_gives_a_byte_identical_file_whatever_the_threads() {
    let d = tmp("determinism");
    let (a, b) = (d.join("a.mcap"), d.join("b.mcap"));
    eval_logged(&a, &["--threads", "1"]);
    eval_logged(&b, &["--threads", "4"]);
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
}

/// Checks `v` against the JSON Schema `s`, for the keywords the logs' schemas
/// use (a `null` passes a number marked `"nullable": true`: a non-finite value).
fn validate(v: &Value, s: &Value, path: &str) -> Result<(), String> {
    let err = |what: String| Err(format!("{path}: {what}"));
    if v.is_null() && s.get("nullable") == Some(&Value::Bool(true)) {
        return Ok(());
    }
    if let Some(t) = s.get("type") {
        let types: Vec<&str> = match t {
            Value::String(t) => vec![t.as_str()],
            Value::Array(ts) => ts.iter().filter_map(Value::as_str).collect(),
            _ => return err(format!("bad type {t}")),
        };
        let fits = types.iter().any(|t| match *t {
            "object" => v.is_object(),
            "array" => v.is_array(),
            "string" => v.is_string(),
            "boolean" => v.is_boolean(),
            "null" => v.is_null(),
            "number" => v.is_number(),
            "integer" => v.is_u64() || v.is_i64(),
            _ => false,
        });
        if !fits {
            return err(format!("{v} is not {types:?}"));
        }
    }
    if let Some(c) = s.get("const") {
        if v != c {
            return err(format!("{v} != {c}"));
        }
    }
    if let Some(Value::Array(options)) = s.get("enum") {
        if !options.contains(v) {
            return err(format!("{v} not in {options:?}"));
        }
    }
    if let Some(n) = v.as_f64() {
        if s.get("minimum")
            .and_then(Value::as_f64)
            .is_some_and(|m| n < m)
        {
            return err(format!("{n} below minimum"));
        }
        if s.get("maximum")
            .and_then(Value::as_f64)
            .is_some_and(|m| n > m)
        {
            return err(format!("{n} above maximum"));
        }
    }
    if let Some(Value::Array(options)) = s.get("oneOf") {
        let fits = options
            .iter()
            .filter(|o| validate(v, o, path).is_ok())
            .count();
        if fits != 1 {
            return err(format!("{v} fits {fits} of oneOf"));
        }
    }
    if let (Some(obj), Some(Value::Array(required))) = (v.as_object(), s.get("required")) {
        for r in required.iter().filter_map(Value::as_str) {
            if !obj.contains_key(r) {
                return err(format!("missing {r}"));
            }
        }
    }
    if let (Some(obj), Some(Value::Object(props))) = (v.as_object(), s.get("properties")) {
        for (k, sub) in props {
            if let Some(x) = obj.get(k) {
                validate(x, sub, &format!("{path}.{k}"))?;
            }
        }
    }
    if let (Some(items), Some(schema)) = (v.as_array(), s.get("items")) {
        for (i, x) in items.iter().enumerate() {
            validate(x, schema, &format!("{path}[{i}]"))?;
        }
    }
    if let Some(s) = s.get("pattern").and_then(Value::as_str) {
        // The logs' only pattern: a decimal number.
        assert_eq!(s, "^[0-9]+$");
        let digits = v
            .as_str()
            .is_some_and(|t| !t.is_empty() && t.bytes().all(|b| b.is_ascii_digit()));
        if !digits {
            return err(format!("{v} is not decimal digits"));
        }
    }
    if let Some(Value::Array(conditions)) = s.get("allOf") {
        for c in conditions {
            if validate(v, &c["if"], path).is_ok() {
                validate(v, &c["then"], path)?;
            }
        }
    }
    Ok(())
}

#[test]
fn every_message_validates_against_its_embedded_schema() {
    let d = tmp("schemas");
    let log = d.join("swing.mcap");
    eval_logged(&log, &[]);
    let bytes = std::fs::read(&log).unwrap();
    let mut count: BTreeMap<String, usize> = BTreeMap::new();
    let (mut seeds, mut pushed) = (Vec::new(), 0);
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let schema = m
            .channel
            .schema
            .as_ref()
            .expect("every channel has a schema");
        assert_eq!(m.channel.message_encoding, "json");
        assert_eq!(schema.encoding, "jsonschema");
        assert_eq!(m.log_time, m.publish_time);
        let s: Value = serde_json::from_slice(&schema.data).unwrap();
        assert_eq!(s["title"], schema.name.as_str());
        let v: Value = serde_json::from_slice(&m.data).unwrap();
        validate(&v, &s, &m.channel.topic).unwrap();
        *count.entry(m.channel.topic.clone()).or_default() += 1;
        if m.channel.topic == "/swing/event" && v["kind"] == "episode_start" {
            // Seeds as decimal strings, exact (a JavaScript number would round
            // those above 2^53); the push only in pushed episodes (3 of 6).
            let seed = v["seed"].as_str().expect("the seed is a string");
            seeds.push(seed.parse::<u64>().unwrap());
            pushed += usize::from(v.get("push").is_some());
        }
        if m.channel.topic == "/swing/tf" {
            let tf = v["transforms"].as_array().unwrap();
            assert_eq!(tf.len(), 9, "one transform per body but the world");
            assert!(tf.iter().all(|t| t["parent_frame_id"] == "world"));
            assert!(tf.iter().any(|t| t["child_frame_id"] == "swing/shell"));
        }
        if m.channel.topic == "/swing/scene" {
            let entities = v["entities"].as_array().unwrap();
            let shell = entities
                .iter()
                .find(|e| e["frame_id"] == "swing/shell")
                .unwrap();
            assert!(!shell["triangles"][0]["indices"]
                .as_array()
                .unwrap()
                .is_empty());
            assert_eq!(m.log_time, 0);
        }
    }
    let topics: Vec<&str> = count.keys().map(String::as_str).collect();
    assert_eq!(
        topics,
        ["/swing/event", "/swing/scene", "/swing/state", "/swing/tf"]
    );
    assert_eq!(count["/swing/scene"], 1);
    assert_eq!(count["/swing/state"], count["/swing/tf"]);
    assert_eq!((seeds.len(), pushed), (6, 3));
    assert!(seeds.iter().any(|&s| s > 1 << 53), "{seeds:?}");
    let run = read_run(&log).unwrap();
    let read: Vec<u64> = run.traces.iter().map(|t| t.seed).collect();
    assert_eq!(read, seeds, "the reader gets the seeds exactly");

    // Metadata and attachment.
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let mut names = Vec::new();
    for index in &summary.metadata_indexes {
        let md = mcap::read::metadata(&bytes, index).unwrap();
        if md.name == "shellflip" {
            for key in [
                "controller",
                "seed",
                "model_sha256",
                "program_version",
                "mujoco_version",
                "edge_angle",
                "parameters",
            ] {
                assert!(md.metadata.contains_key(key), "metadata lacks {key}");
            }
            assert_eq!(md.metadata["seed"], "7");
            assert_eq!(md.metadata["model_sha256"].len(), 64);
            let params: Value = serde_json::from_str(&md.metadata["parameters"]).unwrap();
            assert_eq!(params["plan"]["episodes"], 3);
        }
        names.push(md.name);
    }
    assert_eq!(names, ["shellflip", "shellflip.summary"]);
    let att = mcap::read::attachment(&bytes, &summary.attachment_indexes[0]).unwrap();
    assert_eq!(att.name, "robot.xml");
    assert_eq!(att.media_type, "application/xml");
    assert_eq!(&att.data[..], std::fs::read(MJCF).unwrap().as_slice());
}

#[test]
fn a_file_cut_short_gives_its_complete_episodes_or_a_clear_refusal() {
    let d = tmp("truncated");
    let log = d.join("swing.mcap");
    eval_logged(&log, &[]);
    let bytes = std::fs::read(&log).unwrap();
    let full: Value = serde_json::from_str(&ok(&shellflip(&[
        "compare",
        log.to_str().unwrap(),
        "--json",
    ])))
    .unwrap();
    let n = bytes.len();
    let mut read_some = 0;
    for cut in [
        0,
        4,
        8,
        30,
        200,
        2000,
        n / 5,
        n / 3,
        n / 2,
        2 * n / 3,
        9 * n / 10,
        n - 30,
        n - 1,
    ] {
        let part = d.join(format!("cut{cut}.mcap"));
        std::fs::write(&part, &bytes[..cut]).unwrap();
        let out = shellflip(&["compare", part.to_str().unwrap(), "--json"]);
        match out.status.code() {
            Some(0) => {
                let v: Value = serde_json::from_slice(&out.stdout).unwrap();
                let row = &v["runs"][0];
                let episodes = row["episodes"].as_u64().unwrap();
                assert!(episodes <= 3, "cut at {cut}");
                read_some += 1;
            }
            Some(2) => assert_refused(&out, ""),
            other => panic!(
                "compare exited {other:?} on a file cut at {cut}/{n}: {}",
                String::from_utf8_lossy(&out.stderr)
            ),
        }
    }
    assert!(read_some >= 2, "only {read_some} cuts were readable");
    // Only the end magic missing: every episode and the summary are still there.
    let last = shellflip(&[
        "compare",
        d.join(format!("cut{}.mcap", n - 1)).to_str().unwrap(),
        "--json",
    ]);
    let last: Value = serde_json::from_slice(&last.stdout).unwrap();
    assert_eq!(last["runs"], full["runs"]);
    assert!(
        last["cut_short"].is_array(),
        "a file cut short is named: {last}"
    );
    // Cut in the metadata, or before the first episode ended: refused, saying why.
    let refused = |cut: usize, says: &str| {
        let path = d.join(format!("cut{cut}.mcap"));
        assert_refused(&shellflip(&["compare", path.to_str().unwrap()]), says);
    };
    refused(200, "cut short");
    refused(2000, "before its first complete episode");
}

#[test]
fn foreign_files_are_refused_in_one_line() {
    let d = tmp("foreign");
    let text = d.join("notes.mcap");
    std::fs::write(&text, "not a log at all\n").unwrap();
    assert_refused(
        &shellflip(&["compare", text.to_str().unwrap()]),
        "not an MCAP file",
    );
    let empty = d.join("empty.mcap");
    std::fs::write(&empty, "").unwrap();
    assert_refused(
        &shellflip(&["compare", empty.to_str().unwrap()]),
        "not an MCAP file",
    );
    assert_refused(
        &shellflip(&["compare", d.join("missing.mcap").to_str().unwrap()]),
        "cannot read",
    );

    // A valid MCAP file that is not a shellflip log.
    let other = d.join("other.mcap");
    {
        let mut w = mcap::Writer::new(std::io::BufWriter::new(
            std::fs::File::create(&other).unwrap(),
        ))
        .unwrap();
        let ch = w
            .add_channel(0, "/chatter", "json", &BTreeMap::new())
            .unwrap();
        let header = mcap::records::MessageHeader {
            channel_id: ch,
            sequence: 0,
            log_time: 0,
            publish_time: 0,
        };
        w.write_to_known_channel(&header, b"{}").unwrap();
        w.finish().unwrap();
    }
    assert_refused(
        &shellflip(&["compare", other.to_str().unwrap()]),
        "no shellflip metadata",
    );
}

#[test]
fn a_training_log_streams_episodes_and_rollouts_and_survives_being_dropped() {
    use shellflip::log::{TrainEpisode, TrainLog};
    let d = tmp("train");
    let model = Model::from_xml_file(MJCF).unwrap();
    let robot = Robot::new(&model).unwrap();
    let f = factory("swing", None, &model, &robot).unwrap();
    let batch = Batch {
        model: &model,
        robot: &robot,
        cfg: EnvConfig::default(),
        threads: 2,
        record_poses: true,
    };
    let traces = batch.run(f.as_ref(), 11, 2, 0).unwrap();
    let info = RunInfo {
        controller: "ddpg".into(),
        seed: 11,
        mjcf_text: std::fs::read_to_string(MJCF).unwrap(),
        parameters: serde_json::json!({"steps": 1000}),
    };
    let episode = |i: usize| TrainEpisode {
        episode: i,
        env_steps: 500 * (i as u64 + 1),
        ret: -12.5,
        length: 500,
        recovered: i.is_multiple_of(2),
        critic_loss: (i > 0).then_some(0.25),
        actor_loss: (i > 0).then_some(-1.5),
        steps_per_s: 900.0,
    };
    let write = |path: &Path, finish: bool| {
        let mut log = TrainLog::create(path, None, &info, &model).unwrap();
        for i in 0..120 {
            log.episode(&episode(i)).unwrap();
            if i % 60 == 59 {
                // Validation rollouts restart their episode numbers each time.
                for t in &traces {
                    log.rollout(t).unwrap();
                }
            }
        }
        if finish {
            log.finish().unwrap();
        }
    };
    let done = d.join("train.mcap");
    write(&done, true);
    let run = read_run(&done).unwrap();
    assert_eq!(run.controller, "ddpg");
    assert_eq!(run.traces.len(), 4);
    assert_eq!(run.push_tolerance_n, None, "no summary in a training log");

    // The episodes decode, NaN losses as null, and validate against their schema.
    let bytes = std::fs::read(&done).unwrap();
    let mut seen = 0;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        if m.channel.topic == "/train/episode" {
            let v: Value = serde_json::from_slice(&m.data).unwrap();
            let s: Value =
                serde_json::from_slice(&m.channel.schema.as_ref().unwrap().data).unwrap();
            validate(&v, &s, "/train/episode").unwrap();
            assert_eq!(m.log_time, seen as u64 * 20_000_000_000);
            assert_eq!(v["critic_loss"].is_null(), seen == 0);
            seen += 1;
        }
    }
    assert_eq!(seen, 120);

    // Dropped without finish (an error path): the partial file is still readable.
    let dropped = d.join("dropped.mcap");
    write(&dropped, false);
    assert!(!dropped.exists());
    let partial = d.join("dropped.mcap.partial");
    assert_eq!(read_run(&partial).unwrap().traces, run.traces);
}
