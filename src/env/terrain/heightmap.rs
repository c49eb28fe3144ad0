//! [`HeightMap`]: a user's own height map, a PNG or a `.npy` array.

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// A user's own height map: a PNG (its grey levels, 0 the lowest) or a `.npy`
/// array of heights (float32 or float64, 2-D), as an image is seen from
/// above: its first row is the +y edge, its first column the −x edge. The
/// map is centred on the origin, where the robot falls.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HeightMap {
    pub file: PathBuf,
    /// Extent along x and y (m).
    pub size_m: [f64; 2],
    /// A PNG: the height of its brightest level above its darkest (m). A
    /// `.npy` holds heights in metres; this scales them (1 keeps them).
    pub height_m: f64,
}

/// Most vertices along a side of a user's height map.
pub const MAX_MAP_VERTICES: usize = 2048;
/// Largest height map file read (bytes).
const MAX_MAP_BYTES: u64 = 64 << 20;

/// The formats of a height map file, by its first bytes.
pub(super) enum MapFormat {
    Png,
    Npy,
}

impl HeightMap {
    /// A one-line error unless the size and height are usable (each side
    /// 2–100 m: the robot is 1 m long and rolls; the height 0–10 m).
    pub fn validate(&self) -> std::result::Result<(), String> {
        let [x, y] = self.size_m;
        if !(x.is_finite()
            && y.is_finite()
            && (2.0..=100.0).contains(&x)
            && (2.0..=100.0).contains(&y))
        {
            return Err(format!(
                "terrain map size_m must be two sides from 2 to 100 m, got [{x}, {y}]"
            ));
        }
        let h = self.height_m;
        if !(h.is_finite() && (0.0..=10.0).contains(&h)) {
            return Err(format!(
                "terrain map height_m must be from 0 to 10 m, got {h}"
            ));
        }
        Ok(())
    }

    /// The file's bytes and its format (by its first bytes), or a one-line error.
    pub(super) fn read(&self) -> Result<(Vec<u8>, MapFormat)> {
        let bytes = crate::files::read_limited(&self.file, "the height map", MAX_MAP_BYTES, None)?;
        let format = if bytes.starts_with(b"\x89PNG\r\n\x1a\n") {
            MapFormat::Png
        } else if bytes.starts_with(b"\x93NUMPY") {
            MapFormat::Npy
        } else {
            return Err(Error::new(format!(
                "height map {}: not a PNG or a .npy file",
                self.file.display()
            )));
        };
        Ok((bytes, format))
    }
}

/// Heights read from a `.npy` file, row after row as stored.
pub(super) struct Grid {
    pub(super) rows: usize,
    pub(super) cols: usize,
    pub(super) values: Vec<f64>,
}

/// Reads a 2-D float32 or float64 `.npy` array (C or Fortran order), or a
/// one-line error: not an array of that kind, too small (< 2 × 2) or too
/// large, cut short, or holding a NaN or infinity.
pub(super) fn parse_npy(bytes: &[u8]) -> std::result::Result<Grid, String> {
    let bad = |why: &str| why.to_string();
    let (header_len, start) = match bytes.get(6) {
        Some(1) if bytes.len() >= 10 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        Some(2 | 3) if bytes.len() >= 12 => (
            u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
            12,
        ),
        _ => return Err(bad("not a .npy file of a known version")),
    };
    let header = bytes
        .get(start..start + header_len)
        .and_then(|h| std::str::from_utf8(h).ok())
        .ok_or_else(|| bad("its .npy header is cut short"))?;
    let field = |key: &str| -> Option<&str> {
        let at = header.find(&format!("'{key}'"))? + key.len() + 2;
        let rest = header[at..].trim_start().strip_prefix(':')?.trim_start();
        Some(rest)
    };
    let descr = field("descr")
        .and_then(|r| r.strip_prefix('\''))
        .and_then(|r| r.split('\'').next())
        .ok_or_else(|| bad("its .npy header has no dtype"))?;
    let width = match descr {
        "<f4" => 4,
        "<f8" => 8,
        other => {
            return Err(bad(&format!(
                "holds {other} values; a height map must be float32 or float64 (little-endian)"
            )))
        }
    };
    let fortran = field("fortran_order")
        .map(|r| r.starts_with("True"))
        .ok_or_else(|| bad("its .npy header has no fortran_order"))?;
    let shape: Vec<usize> = field("shape")
        .and_then(|r| r.strip_prefix('('))
        .and_then(|r| r.split(')').next())
        .map(|s| {
            s.split(',')
                .map(str::trim)
                .filter(|t| !t.is_empty())
                .map(|t| t.parse::<usize>())
                .collect::<std::result::Result<Vec<_>, _>>()
        })
        .and_then(|r| r.ok())
        .ok_or_else(|| bad("its .npy header has no shape"))?;
    let [rows, cols] = shape[..] else {
        return Err(bad(&format!(
            "a height map must be a 2-D array, this one has shape {shape:?}"
        )));
    };
    if rows < 2 || cols < 2 || rows > MAX_MAP_VERTICES || cols > MAX_MAP_VERTICES {
        return Err(bad(&format!(
            "a height map must be from 2 x 2 to {MAX_MAP_VERTICES} x {MAX_MAP_VERTICES} values, this one is {rows} x {cols}"
        )));
    }
    let body = &bytes[start + header_len..];
    if body.len() != rows * cols * width {
        return Err(bad(&format!(
            "holds {} bytes of data, {rows} x {cols} values take {}",
            body.len(),
            rows * cols * width
        )));
    }
    let read: Vec<f64> = body
        .chunks_exact(width)
        .map(|b| match width {
            4 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            _ => f64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]),
        })
        .collect();
    if let Some(i) = read.iter().position(|v| !v.is_finite()) {
        return Err(bad(&format!(
            "value {i} is {}; every height must be finite",
            read[i]
        )));
    }
    let values = if fortran {
        (0..rows * cols)
            .map(|i| read[(i % cols) * rows + i / cols])
            .collect()
    } else {
        read
    };
    Ok(Grid { rows, cols, values })
}
