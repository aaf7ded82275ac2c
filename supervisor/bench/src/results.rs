//! The figures of one invocation: a nested JSON document keyed like
//! `train_wall_s.multi`, and the table rows (key, value, target, met?).

use crate::machine::Machine;
use anyhow::{Context, Result};
use serde_json::{Map, Value};
use std::fmt::Write as _;
use std::path::Path;

/// One table row.
#[derive(Debug, Clone)]
struct Row {
    key: String,
    value: String,
    target: String,
    met: Option<bool>,
}

/// Everything measured so far.
#[derive(Debug)]
pub struct Results {
    doc: Map<String, Value>,
    rows: Vec<Row>,
}

impl Results {
    /// An empty document stamped with the machine and the mode.
    pub fn new(machine: Machine, quick: bool) -> Results {
        let mut doc = Map::new();
        let meta = serde_json::json!({
            "machine": machine,
            "quick": quick,
            "unix_time": std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_secs()),
        });
        doc.insert("meta".into(), meta);
        Results {
            doc,
            rows: Vec::new(),
        }
    }

    /// Sets `key` (dots make nested objects) to `value`.
    pub fn set(&mut self, key: &str, value: impl Into<Value>) {
        let mut parts: Vec<&str> = key.split('.').collect();
        let last = parts.pop().unwrap_or(key);
        let mut node = &mut self.doc;
        for p in parts {
            let entry = node
                .entry(p.to_string())
                .or_insert_with(|| Value::Object(Map::new()));
            if !entry.is_object() {
                *entry = Value::Object(Map::new());
            }
            node = match entry {
                Value::Object(m) => m,
                _ => unreachable!("made an object above"),
            };
        }
        node.insert(last.to_string(), value.into());
    }

    /// Sets `key` to a number (rounded to 3 decimals; `null` for NaN) and adds
    /// a table row for it.
    pub fn figure(
        &mut self,
        key: &str,
        value: f64,
        unit_digits: usize,
        target: &str,
        met: Option<bool>,
    ) {
        self.set(key, number(value));
        self.row(key, &format!("{value:.unit_digits$}"), target, met);
        if let Some(met) = met {
            let targets = self
                .doc
                .entry("targets")
                .or_insert_with(|| Value::Object(Map::new()));
            if let Value::Object(m) = targets {
                m.insert(
                    key.into(),
                    serde_json::json!({ "target": target, "met": met }),
                );
            }
        }
    }

    /// Adds a table row (the value already formatted).
    pub fn row(&mut self, key: &str, value: &str, target: &str, met: Option<bool>) {
        self.rows.push(Row {
            key: key.into(),
            value: value.into(),
            target: target.into(),
            met,
        });
    }

    /// Records a group that could not be measured.
    pub fn error(&mut self, group: &str, message: &str) {
        self.set(&format!("errors.{group}"), message);
        self.row(group, "error", message, None);
    }

    /// The table, as Markdown.
    pub fn table(&self) -> String {
        let mut out = String::new();
        let width = self
            .rows
            .iter()
            .map(|r| r.key.len())
            .max()
            .unwrap_or(3)
            .max(3);
        let vwidth = self
            .rows
            .iter()
            .map(|r| r.value.len())
            .max()
            .unwrap_or(5)
            .max(5);
        writeln!(
            out,
            "| {:width$} | {:>vwidth$} | target | met? |",
            "key", "value"
        )
        .ok();
        writeln!(
            out,
            "|{:-<w$}|{:->v$}:|---|---|",
            "",
            "",
            w = width + 2,
            v = vwidth + 1
        )
        .ok();
        for r in &self.rows {
            let met = match r.met {
                Some(true) => "yes",
                Some(false) => "NO",
                None => "",
            };
            writeln!(
                out,
                "| {:width$} | {:>vwidth$} | {} | {met} |",
                r.key, r.value, r.target
            )
            .ok();
        }
        out
    }

    /// Writes the JSON document (creating the directory).
    pub fn write(&self, path: &Path) -> Result<()> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)
                .with_context(|| format!("cannot create {}", dir.display()))?;
        }
        let mut text = serde_json::to_string_pretty(&self.doc)?;
        text.push('\n');
        std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))
    }
}

/// A finite number rounded to 3 decimals, or `null`.
pub fn number(v: f64) -> Value {
    if v.is_finite() {
        serde_json::json!((v * 1000.0).round() / 1000.0)
    } else {
        Value::Null
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dotted_keys_make_nested_objects_and_rows() {
        let machine = Machine {
            nproc: 2,
            cpu: "x".into(),
            kernel: "k".into(),
            load_1min: None,
        };
        let mut r = Results::new(machine, true);
        r.figure("a.b", 1.23456, 2, "≤ 2", Some(true));
        r.set("a.c", 3);
        assert_eq!(r.doc["a"]["b"], serde_json::json!(1.235));
        assert_eq!(r.doc["a"]["c"], serde_json::json!(3));
        assert_eq!(r.doc["targets"]["a.b"]["met"], serde_json::json!(true));
        assert!(r.table().contains("| a.b |  1.23 | ≤ 2 | yes |"));
    }
}
