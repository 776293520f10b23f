//! The file `urdraw teach` writes and `draw t --taught` reads: `[points] NAME = [6 joints]`,
//! rad, TOML.

use std::path::Path;

use anyhow::{Context, Result, anyhow};
use urdraw_kin::JointVector;

/// Writes `[points] NAME = [6 joints]`, rad, as `urdraw teach` does.
pub fn write_taught(path: &Path, points: &[(String, JointVector)]) -> Result<()> {
    let mut text = String::from("# joints in rad, recorded by `urdraw teach`\n[points]\n");
    for (name, q) in points {
        let values: Vec<String> = q.iter().map(|v| format!("{v}")).collect();
        text.push_str(&format!("{name} = [{}]\n", values.join(", ")));
    }
    crate::files::write(path, text)
}

/// Reads `[points] NAME = [6 numbers]` from a file written by `urdraw teach`.
pub fn read_taught(path: &Path, name: &str) -> Result<JointVector> {
    let text = crate::files::read_to_string(path)?;
    let table: toml::Table = text
        .parse()
        .with_context(|| format!("{}: not TOML", path.display()))?;
    let values = table
        .get("points")
        .and_then(|p| p.get(name))
        .and_then(|v| v.as_array())
        .ok_or_else(|| anyhow!("{}: no point `{name}` under [points]", path.display()))?;
    let q: Vec<f64> = values
        .iter()
        .map(|v| v.as_float().or_else(|| v.as_integer().map(|i| i as f64)))
        .collect::<Option<_>>()
        .ok_or_else(|| {
            anyhow!(
                "{}: point `{name}` holds a value that is not a number",
                path.display()
            )
        })?;
    let q: [f64; 6] = q.as_slice().try_into().map_err(|_| {
        anyhow!(
            "{}: point `{name}` needs 6 joints, has {}",
            path.display(),
            q.len()
        )
    })?;
    Ok(JointVector::from(q))
}
