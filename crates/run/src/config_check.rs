//! A resumed run continues the experiment it started: the checkpoint records
//! `config.resolved.toml` as the run wrote it (its text and an FNV-1a hash), and `--resume` refuses
//! a file edited since, naming each key that changed, unless every changed key is one that is safe
//! to change mid-run ([`SAFE_TO_CHANGE`]).
//!
//! Without this, an edited popsize or algorithm was silently ignored (the optimizer state carries
//! its own) and an edited objective or scenario was half applied (the generations before the edit
//! scored on one function, the rest on another).

use std::collections::BTreeMap;

/// Keys of `config.resolved.toml` that a resumed run may change: the generation budget (extend a
/// run), the worker count (results are identical for any count) and the label (a name in run.json
/// and the report). docs/keys.md lists them.
pub const SAFE_TO_CHANGE: &[&str] = &["generations", "workers", "label"];

/// The fingerprint recorded in the checkpoint: `fnv1a64:` and 16 hex digits of the file's bytes.
/// It detects edits; it is not meant to resist a forger (the text is recorded beside it anyway).
pub fn fingerprint(text: &str) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.as_bytes() {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("fnv1a64:{h:016x}")
}

/// One key whose value differs between two resolved configurations (None: absent on that side).
#[derive(Debug, Clone, PartialEq)]
pub struct Change {
    /// The dotted key.
    pub key: String,
    /// Its value when the run started.
    pub before: Option<String>,
    /// Its value now.
    pub after: Option<String>,
}

impl Change {
    /// "`key` 8 → 16" (or "added"/"removed").
    pub fn describe(&self) -> String {
        match (&self.before, &self.after) {
            (Some(b), Some(a)) => format!("`{}` {b} → {a}", self.key),
            (None, Some(a)) => format!("`{}` added ({a})", self.key),
            (Some(b), None) => format!("`{}` removed (was {b})", self.key),
            (None, None) => format!("`{}`", self.key),
        }
    }

    /// Whether this key may change in a resumed run.
    pub fn is_safe(&self) -> bool {
        SAFE_TO_CHANGE.contains(&self.key.as_str())
    }
}

/// The keys whose values differ between two TOML texts (arrays compared whole). A text that does
/// not parse gives an error in words (without quoting the text).
pub fn changes(before: &str, after: &str) -> Result<Vec<Change>, String> {
    let parse = |t: &str, which: &str| -> Result<BTreeMap<String, String>, String> {
        let table: toml::Table = t.parse().map_err(|e: toml::de::Error| {
            format!("the {which} configuration does not parse: {}", e.message())
        })?;
        let mut flat = BTreeMap::new();
        flatten("", &toml::Value::Table(table), &mut flat);
        Ok(flat)
    };
    let b = parse(before, "recorded")?;
    let a = parse(after, "current")?;
    let mut out = Vec::new();
    for key in b.keys().chain(a.keys().filter(|k| !b.contains_key(*k))) {
        let (x, y) = (b.get(key), a.get(key));
        if x != y {
            out.push(Change {
                key: key.clone(),
                before: x.cloned(),
                after: y.cloned(),
            });
        }
    }
    Ok(out)
}

fn flatten(prefix: &str, v: &toml::Value, out: &mut BTreeMap<String, String>) {
    match v {
        toml::Value::Table(t) => {
            for (k, child) in t {
                let key = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                flatten(&key, child, out);
            }
        }
        other => {
            out.insert(prefix.to_string(), other.to_string());
        }
    }
}

/// Checks config.resolved.toml (`current`) against the text and hash a checkpoint recorded: the
/// same, or edited only in [`SAFE_TO_CHANGE`] keys. Shared by the single- and multi-objective
/// resumes; returns notes for the user (a safe edit, a checkpoint that predates the record).
pub fn check_config(
    dir: &std::path::Path,
    recorded: Option<&str>,
    hash: Option<&str>,
    current: &str,
) -> Result<Vec<String>, crate::error::RunError> {
    let refuse = |reason: String| crate::error::RunError::Resume {
        dir: dir.display().to_string(),
        reason,
    };
    let mut notes = Vec::new();
    match (recorded, hash) {
        (Some(recorded), Some(hash)) => {
            if fingerprint(recorded) != hash {
                return Err(refuse(
                    "checkpoint.json: the recorded configuration does not match its recorded hash \
                     (the checkpoint was edited)"
                        .into(),
                ));
            }
            if fingerprint(current) != hash {
                let changed = changes(recorded, current).map_err(refuse)?;
                let unsafe_: Vec<String> = changed
                    .iter()
                    .filter(|c| !c.is_safe())
                    .map(Change::describe)
                    .collect();
                if !unsafe_.is_empty() {
                    return Err(refuse(format!(
                        "config.resolved.toml was edited since the run started: {}; a resumed run \
                         continues the experiment it started (only {} may change): restore the \
                         file, or start a new run in another --out",
                        unsafe_.join(", "),
                        SAFE_TO_CHANGE.join(", ")
                    )));
                }
                if !changed.is_empty() {
                    let d: Vec<String> = changed.iter().map(Change::describe).collect();
                    notes.push(format!(
                        "config.resolved.toml was edited: {} (safe to change in a resumed run)",
                        d.join(", ")
                    ));
                }
            }
        }
        _ => notes.push(
            "the checkpoint predates the recorded configuration, so edits to config.resolved.toml \
             made before this resume cannot be detected; it is recorded from now on"
                .into(),
        ),
    }
    Ok(notes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fingerprint_is_fnv1a() {
        // FNV-1a 64 of "a" (the published test vector).
        assert_eq!(fingerprint("a"), "fnv1a64:af63dc4c8601ec8c");
        assert_ne!(fingerprint("popsize = 8"), fingerprint("popsize = 9"));
    }

    #[test]
    fn changes_name_each_dotted_key() {
        let c = changes(
            "popsize = 8\ngenerations = 3\n[scenario.field]\nfrequency_hz = 10.0\n",
            "popsize = 8\ngenerations = 9\n[scenario.field]\nfrequency_hz = 20.0\nx = 1\n",
        )
        .unwrap();
        let d: Vec<String> = c.iter().map(Change::describe).collect();
        assert_eq!(
            d,
            [
                "`generations` 3 → 9",
                "`scenario.field.frequency_hz` 10.0 → 20.0",
                "`scenario.field.x` added (1)"
            ]
        );
        assert!(c[0].is_safe() && !c[1].is_safe());
    }
}
