//! Query rows `[object,]x,y,z,nx,ny,nz` (scene coordinates), shared by
//! `ivga reference --points` and `ivga query --irradiance`: blank lines,
//! `#` comments and one header line without digits are skipped; any other
//! row that is not six finite numbers after an optional object name of
//! the scene is an error naming the file and the line.

use std::io::BufRead;
use std::path::Path;

use anyhow::{bail, Context};

use ivga::light::{QueryPoint, Scene};

/// A query row as read.
pub struct Row {
    pub object: Option<String>,
    pub query: QueryPoint,
}

impl Row {
    /// The row as read, for the answer's first columns: `object,` (when
    /// `named`, empty for a row without one) then `x,y,z,nx,ny,nz`.
    pub fn columns(&self, named: bool) -> String {
        let q = &self.query;
        let v = [
            q.position[0],
            q.position[1],
            q.position[2],
            q.normal[0],
            q.normal[1],
            q.normal[2],
        ];
        let cols: Vec<String> = v.iter().map(|x| format!("{x}")).collect();
        if named {
            format!(
                "{},{}",
                self.object.as_deref().unwrap_or(""),
                cols.join(",")
            )
        } else {
            cols.join(",")
        }
    }
}

pub fn read(path: &Path, scene: &Scene) -> anyhow::Result<Vec<Row>> {
    let input: Box<dyn BufRead> = if path.as_os_str() == "-" {
        Box::new(std::io::stdin().lock())
    } else {
        let f = std::fs::File::open(path)
            .with_context(|| format!("{}: cannot open", path.display()))?;
        Box::new(std::io::BufReader::new(f))
    };
    let mut rows = Vec::new();
    let mut header_seen = false;
    for (i, line) in input.lines().enumerate() {
        let n = i + 1;
        let line = line.with_context(|| format!("{}: line {n}: cannot read", path.display()))?;
        let t = line.trim();
        if t.is_empty() || t.starts_with('#') {
            continue;
        }
        if !header_seen && rows.is_empty() && !t.bytes().any(|b| b.is_ascii_digit()) {
            header_seen = true;
            continue;
        }
        let fields: Vec<&str> = t
            .split([',', '\t', ' '])
            .filter(|f| !f.is_empty())
            .collect();
        let (object, nums) = match fields.len() {
            6 => (None, &fields[..]),
            7 => (Some(fields[0].to_string()), &fields[1..]),
            k => bail!(
                "{}: line {n}: expected 6 numbers x,y,z,nx,ny,nz (after an optional object name), found {k} fields",
                path.display()
            ),
        };
        let mut v = [0.0f64; 6];
        for (j, f) in nums.iter().enumerate() {
            v[j] = f
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .with_context(|| {
                    format!(
                        "{}: line {n}: field {}: expected a finite number, found {f:?}",
                        path.display(),
                        j + 1 + usize::from(object.is_some())
                    )
                })?;
        }
        if v[3] == 0.0 && v[4] == 0.0 && v[5] == 0.0 {
            bail!(
                "{}: line {n}: the normal is (0, 0, 0); expected a non-zero normal",
                path.display()
            );
        }
        if let Some(o) = &object {
            if !scene.objects.iter().any(|s| &s.name == o) {
                bail!(
                    "{}: line {n}: no object named {o:?} in {}",
                    path.display(),
                    scene.path.display()
                );
            }
        }
        rows.push(Row {
            object,
            query: QueryPoint {
                position: [v[0], v[1], v[2]],
                normal: [v[3], v[4], v[5]],
            },
        });
    }
    if rows.is_empty() {
        bail!("{}: no query rows", path.display());
    }
    Ok(rows)
}

/// The CSV answer `text` (a header line, then rows) as JSON rows, one
/// object a row keyed by the header's names: numbers as numbers, `true`
/// and `false` as booleans, anything else as a string (for `--json`).
pub fn csv_to_json(text: &str) -> serde_json::Value {
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let rows = lines
        .map(|l| {
            let row: serde_json::Map<String, serde_json::Value> = header
                .iter()
                .zip(l.split(','))
                .map(|(k, v)| {
                    let value = match v {
                        "true" => serde_json::Value::Bool(true),
                        "false" => serde_json::Value::Bool(false),
                        _ => v
                            .parse::<f64>()
                            .ok()
                            .and_then(serde_json::Number::from_f64)
                            .map_or_else(
                                || serde_json::Value::String(v.to_string()),
                                serde_json::Value::Number,
                            ),
                    };
                    (k.to_string(), value)
                })
                .collect();
            serde_json::Value::Object(row)
        })
        .collect();
    serde_json::Value::Array(rows)
}
