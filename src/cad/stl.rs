//! STL files (ASCII and binary). Written here because no crate of the project's dependency
//! set reads STL, and the format is small: a binary file is an 80-byte header, a triangle
//! count and 50 bytes per triangle (normal, three vertices as little-endian f32, two spare
//! bytes); an ASCII file is `solid … facet normal … outer loop vertex x y z ×3 endloop
//! endfacet … endsolid`. The stored normals are ignored (the winding defines the faces).

use std::path::Path;

use nalgebra::Vector3;

use crate::error::{Error, Result};

/// The triangles of an STL file, in the file's units. Errors name the file and, for ASCII,
/// the line.
pub fn read_stl(path: &Path) -> Result<Vec<[Vector3<f64>; 3]>> {
    let bytes = std::fs::read(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let err = |line: usize, message: String| Error::Parse {
        path: path.to_path_buf(),
        line,
        message,
    };
    // A binary file whose size matches its triangle count is binary, even if its header
    // starts with "solid" (many exporters write that).
    if bytes.len() >= 84 {
        let n = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as usize;
        if bytes.len() == 84 + 50 * n {
            let f = |o: usize| {
                f32::from_le_bytes([bytes[o], bytes[o + 1], bytes[o + 2], bytes[o + 3]]) as f64
            };
            let mut tris = Vec::with_capacity(n);
            for t in 0..n {
                let base = 84 + 50 * t + 12;
                let v = |k: usize| {
                    let o = base + 12 * k;
                    Vector3::new(f(o), f(o + 4), f(o + 8))
                };
                tris.push([v(0), v(1), v(2)]);
            }
            return Ok(tris);
        }
    }
    let text = std::str::from_utf8(&bytes).map_err(|_| {
        err(
            0,
            "neither a binary STL (its size does not match its triangle count) nor ASCII text"
                .into(),
        )
    })?;
    if !text.trim_start().starts_with("solid") {
        return Err(err(1, "an ASCII STL must start with `solid`".into()));
    }
    let mut tris = Vec::new();
    let mut corners: Vec<Vector3<f64>> = Vec::with_capacity(3);
    for (i, line) in text.lines().enumerate() {
        let mut words = line.split_whitespace();
        match words.next() {
            Some("vertex") => {
                let xyz: Vec<f64> = words
                    .map(|w| w.parse::<f64>())
                    .collect::<std::result::Result<_, _>>()
                    .map_err(|e| err(i + 1, format!("bad vertex coordinate: {e}")))?;
                if xyz.len() != 3 || !xyz.iter().all(|v| v.is_finite()) {
                    return Err(err(i + 1, "a vertex needs three finite coordinates".into()));
                }
                if corners.len() == 3 {
                    return Err(err(i + 1, "a facet with more than three vertices".into()));
                }
                corners.push(Vector3::new(xyz[0], xyz[1], xyz[2]));
            }
            Some("endloop") => {
                if corners.len() != 3 {
                    return Err(err(
                        i + 1,
                        format!("a facet with {} vertices (needs 3)", corners.len()),
                    ));
                }
                tris.push([corners[0], corners[1], corners[2]]);
                corners.clear();
            }
            _ => {}
        }
    }
    if !corners.is_empty() {
        return Err(err(0, "the file ends inside a facet".into()));
    }
    // A file cut between two facets is whole facet by facet: only the missing `endsolid`
    // tells (the rest of the part would be missing without a word).
    let lines: Vec<&str> = text.lines().collect();
    let last = lines
        .iter()
        .rposition(|l| !l.trim().is_empty())
        .unwrap_or(0);
    let closed = lines
        .get(last)
        .is_some_and(|l| l.trim_start().starts_with("endsolid"));
    if !closed {
        return Err(err(
            last + 1,
            format!(
                "the file ends after {} facet(s) without `endsolid`: cut short?",
                tris.len()
            ),
        ));
    }
    Ok(tris)
}
