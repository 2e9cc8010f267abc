//! The bridge's event log as JSON lines: one object per decision, with `t` in seconds and
//! `event` naming it. Each kind's fields come from its one description
//! (`EventKind::describe`); this file writes any description and names no kind.
//!
//! Owns the line's layout: `t` to the millisecond, `event`, the keys sorted, a float that is not
//! finite as `null`. May not touch files (it returns the line; the runner and `main.rs` write
//! it) nor the kinds: it names no `EventKind` variant, so a new kind needs no change here.

use serde_json::{json, Map, Value as Json};

use crate::bridge::events::{Event, Field, Value};

/// One JSON line (without the newline): the event's fields, `t` rounded to the millisecond and
/// `event`, keys sorted.
pub fn to_json_line(e: &Event) -> String {
    let d = e.kind.describe();
    let mut m = object(d.fields);
    m.insert("t".into(), json!((e.t * 1000.0).round() / 1000.0));
    m.insert("event".into(), json!(d.name));
    Json::Object(m).to_string()
}

fn object(fields: Vec<Field<'_>>) -> Map<String, Json> {
    fields
        .into_iter()
        .map(|(name, v)| (name.to_string(), to_json(v)))
        .collect()
}

/// A value as JSON; a float that is not finite is `null` (JSON has no infinity).
fn to_json(v: Value<'_>) -> Json {
    match v {
        Value::Str(s) => Json::String(s.into_owned()),
        Value::Int(n) => Json::from(n),
        Value::Float(x) => Json::from(x),
        Value::Bool(b) => Json::Bool(b),
        Value::Null => Json::Null,
        Value::List(items) => Json::Array(items.into_iter().map(to_json).collect()),
        Value::Record(fields) => Json::Object(object(fields)),
    }
}

#[cfg(test)]
mod tests;

/// One line of an event log read back (by a harness that runs the bridge as a process, such
/// as `bench --fleet`), or a value inside it: typed getters instead of serde outside `io`.
#[derive(Debug, Clone, PartialEq)]
pub struct EventLine(Json);

impl EventLine {
    /// The line parsed, or `None` when it is not a JSON object.
    pub fn parse(line: &str) -> Option<Self> {
        serde_json::from_str::<Json>(line)
            .ok()
            .filter(Json::is_object)
            .map(EventLine)
    }

    /// Its `event` name.
    pub fn name(&self) -> &str {
        self.text("event").unwrap_or("")
    }

    /// Its `t` (seconds since the bridge started), 0 when missing.
    pub fn t(&self) -> f64 {
        self.num("t").unwrap_or(0.0)
    }

    pub fn num(&self, key: &str) -> Option<f64> {
        self.0.get(key).and_then(Json::as_f64)
    }

    pub fn text(&self, key: &str) -> Option<&str> {
        self.0.get(key).and_then(Json::as_str)
    }

    /// The elements of the list at `key` (empty when there is none).
    pub fn items(&self, key: &str) -> Vec<EventLine> {
        self.0
            .get(key)
            .and_then(Json::as_array)
            .map(|a| a.iter().cloned().map(EventLine).collect())
            .unwrap_or_default()
    }
}
