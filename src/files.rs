//! Reading and writing files without losing anything: bounded reads of
//! inputs, and the one rule every output path of every command goes through.
//!
//! The output rule (also in `docs/reliability.md`):
//! - an output that exists must be a regular file: a directory, device, pipe
//!   or socket is refused, never replaced;
//! - a symbolic link is followed: the file it points to is replaced and the
//!   link is kept; a link to nothing is refused;
//! - an output must not be any input of the same command (the same file, by
//!   device and inode, whatever the path says);
//! - the bytes go to a temporary file next to the target (`NAME.PID.tmp`, or
//!   the log's `NAME.partial`), renamed over the target only when complete;
//!   a temporary file is removed when writing fails. Whatever already lies
//!   under the temporary name (a stale file, a symbolic link planted there)
//!   is removed, never followed, and the temporary is created afresh
//!   ([`create_fresh`]).

use crate::error::{io_cause, Error, Result};
use std::io::{Read, Write};
use std::os::unix::fs::{FileTypeExt, MetadataExt};
use std::path::{Path, PathBuf};

/// Largest MJCF file read (bytes).
pub const MAX_MJCF_BYTES: u64 = 64 << 20;
/// Largest `config.json` read (bytes).
pub const MAX_CONFIG_BYTES: u64 = 1 << 20;
/// Largest checkpoint read (bytes): the largest replay buffer allowed fits.
pub const MAX_CHECKPOINT_BYTES: u64 = 4 << 30;
/// Largest MCAP log read (bytes).
pub const MAX_LOG_BYTES: u64 = 2 << 30;

/// A size in bytes as people read it.
fn human(bytes: u64) -> String {
    if bytes >= 1 << 30 {
        format!("{} GiB", bytes >> 30)
    } else {
        format!("{} MiB", bytes >> 20)
    }
}

/// What kind of thing `meta` describes, for messages.
fn kind(meta: &std::fs::Metadata) -> &'static str {
    let t = meta.file_type();
    if t.is_dir() {
        "a directory"
    } else if t.is_char_device() || t.is_block_device() {
        "a device"
    } else if t.is_fifo() {
        "a pipe"
    } else if t.is_socket() {
        "a socket"
    } else {
        "not a regular file"
    }
}

/// Reads at most `limit` bytes of the regular file (or pipe) `path`, `what`
/// naming it in errors ("the model", "a log", ...). A missing file, a
/// directory, a device or a file larger than `limit` is a one-line error;
/// `magic`, when given, must open the file (checked before reading the rest,
/// so `/dev/zero` or a huge foreign file is refused at once).
pub fn read_limited(path: &Path, what: &str, limit: u64, magic: Option<&[u8]>) -> Result<Vec<u8>> {
    let shown = path.display();
    let meta = std::fs::metadata(path)
        .map_err(|e| Error::new(format!("cannot read {what} {shown}: {}", io_cause(&e))))?;
    if !(meta.is_file() || meta.file_type().is_fifo()) {
        return Err(Error::new(format!(
            "cannot read {what} {shown}: it is {}",
            kind(&meta)
        )));
    }
    if meta.is_file() && meta.len() > limit {
        return Err(Error::new(format!(
            "cannot read {what} {shown}: {} bytes is more than the {} this program reads",
            meta.len(),
            human(limit)
        )));
    }
    let file = open_input(path, meta.file_type().is_fifo())
        .map_err(|e| Error::new(format!("cannot read {what} {shown}: {}", io_cause(&e))))?;
    let mut reader = file.take(limit + 1);
    let mut bytes = Vec::new();
    let read = |reader: &mut std::io::Take<Input>, bytes: &mut Vec<u8>, n: u64| {
        reader
            .by_ref()
            .take(n)
            .read_to_end(bytes)
            .map_err(|e| Error::new(format!("cannot read {what} {shown}: {}", io_cause(&e))))
    };
    if let Some(magic) = magic {
        read(&mut reader, &mut bytes, magic.len() as u64)?;
        if !bytes.starts_with(magic) {
            return Ok(bytes);
        }
    }
    read(&mut reader, &mut bytes, limit + 1)?;
    if bytes.len() as u64 > limit {
        return Err(Error::new(format!(
            "cannot read {what} {shown}: more than the {} this program reads",
            human(limit)
        )));
    }
    Ok(bytes)
}

/// `O_NONBLOCK` of Linux's `open(2)`.
const O_NONBLOCK: i32 = 0o4000;

/// An input file being read. A pipe is opened without blocking (a named
/// pipe nobody writes to reads as empty at once instead of hanging in
/// `open`) and then read patiently: no data yet is waited for, the end
/// comes when the writer closes it.
struct Input(std::fs::File);

impl Read for Input {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        loop {
            match self.0.read(buf) {
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                    std::thread::sleep(std::time::Duration::from_millis(5))
                }
                other => return other,
            }
        }
    }
}

/// Opens `path` for reading; a pipe (`pipe`) without blocking ([`Input`]).
fn open_input(path: &Path, pipe: bool) -> std::io::Result<Input> {
    use std::os::unix::fs::OpenOptionsExt;
    let mut options = std::fs::OpenOptions::new();
    options.read(true);
    if pipe {
        options.custom_flags(O_NONBLOCK);
    }
    options.open(path).map(Input)
}

/// [`read_limited`] as UTF-8 text.
pub fn read_text(path: &Path, what: &str, limit: u64) -> Result<String> {
    let bytes = read_limited(path, what, limit, None)?;
    String::from_utf8(bytes).map_err(|_| {
        Error::new(format!(
            "cannot read {what} {}: not UTF-8 text",
            path.display()
        ))
    })
}

/// The JSON object in the text file `path` (at most `limit` bytes), `what`
/// naming it in errors: anything else at the top — an array, which serde
/// would read into a struct field by field in order, a number, a string —
/// is refused, so a settings file is read by its keys only.
pub fn read_json_object(path: &Path, what: &str, limit: u64) -> Result<serde_json::Value> {
    let text = read_text(path, what, limit)?;
    let value: serde_json::Value = serde_json::from_str(&text).map_err(|e| {
        Error::new(format!(
            "cannot read {what} {}: not JSON: {e}",
            path.display()
        ))
    })?;
    if !value.is_object() {
        return Err(Error::new(format!(
            "cannot read {what} {}: it must be a JSON object of named keys, not {}",
            path.display(),
            json_kind(&value)
        )));
    }
    Ok(value)
}

/// What kind of JSON value `v` is, for messages.
fn json_kind(v: &serde_json::Value) -> &'static str {
    match v {
        serde_json::Value::Null => "null",
        serde_json::Value::Bool(_) => "a boolean",
        serde_json::Value::Number(_) => "a number",
        serde_json::Value::String(_) => "a string",
        serde_json::Value::Array(_) => "an array",
        serde_json::Value::Object(_) => "an object",
    }
}

/// The same file (device and inode), both existing.
fn same_file(a: &Path, b: &Path) -> bool {
    match (std::fs::metadata(a), std::fs::metadata(b)) {
        (Ok(x), Ok(y)) => x.dev() == y.dev() && x.ino() == y.ino(),
        _ => false,
    }
}

/// Checks `path` against the output rule and returns the file to write (the
/// link's target for a symbolic link). `what` names the output in errors
/// (the caller's word for it: "output", "run file"; the command line's flag); `inputs` are every file the
/// command reads.
pub fn output_target(path: &Path, what: &str, inputs: &[&Path]) -> Result<PathBuf> {
    let shown = path.display();
    let target = match std::fs::symlink_metadata(path) {
        Err(_) => path.to_path_buf(),
        Ok(m) if m.file_type().is_symlink() => std::fs::canonicalize(path).map_err(|_| {
            Error::new(format!(
                "{what} {shown} is a symbolic link to a missing file; give the path of a file to write"
            ))
        })?,
        Ok(_) => path.to_path_buf(),
    };
    if let Ok(meta) = std::fs::metadata(&target) {
        if !meta.is_file() {
            return Err(Error::new(format!(
                "{what} {shown} is {}; only a regular file is written (or replaced)",
                kind(&meta)
            )));
        }
        if let Some(input) = inputs.iter().find(|i| same_file(i, &target)) {
            return Err(Error::new(format!(
                "{what} {shown} is {}, an input of this command; it would be destroyed",
                input.display()
            )));
        }
    }
    Ok(target)
}

/// Creates the temporary file `path` afresh: an entry already there that is
/// not a directory (a file left by a killed run, a symbolic link to anything)
/// is removed first without following it, then the file is created
/// exclusively (`O_EXCL`: a link planted in between is refused, not followed).
pub fn create_fresh(path: &Path) -> std::io::Result<std::fs::File> {
    if let Ok(m) = std::fs::symlink_metadata(path) {
        if !m.is_dir() {
            std::fs::remove_file(path)?;
        }
    }
    std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(path)
}

/// Removes `path` when it is a stale temporary (a file or a symbolic link,
/// never followed), so that whoever writes it next creates it afresh.
fn remove_stale(path: &Path) -> std::io::Result<()> {
    match std::fs::symlink_metadata(path) {
        Ok(m) if !m.is_dir() => std::fs::remove_file(path),
        _ => Ok(()),
    }
}

/// The temporary file next to `target` for this process: `NAME.PID.tmp`.
pub fn temp_path(target: &Path) -> PathBuf {
    let mut name = target.file_name().unwrap_or_default().to_os_string();
    name.push(format!(".{}.tmp", std::process::id()));
    target.with_file_name(name)
}

/// Writes `target` (already checked by [`output_target`]) through a
/// temporary file: `fill` writes the temporary path, which is then synced
/// and renamed over `target`. On any error the temporary is removed and the
/// error names `target` and the cause.
pub fn write_via_temp(target: &Path, fill: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    let tmp = temp_path(target);
    let result = remove_stale(&tmp)
        .map_err(|e| Error::new(io_cause(&e)))
        .and_then(|_| fill(&tmp))
        .and_then(|_| {
            let sync = std::fs::File::open(&tmp).and_then(|f| f.sync_all());
            sync.and_then(|_| std::fs::rename(&tmp, target))
                .map_err(|e| Error::new(io_cause(&e)))
        });
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(e.context(format!("cannot write {}", target.display())));
    }
    Ok(())
}

/// [`write_via_temp`] of `bytes`.
pub fn write_bytes(target: &Path, bytes: &[u8]) -> Result<()> {
    write_via_temp(target, |tmp| {
        let mut f = create_fresh(tmp).map_err(|e| Error::new(io_cause(&e)))?;
        f.write_all(bytes).map_err(|e| Error::new(io_cause(&e)))
    })
}
