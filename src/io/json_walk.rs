//! Reading foreign JSON documents (QGroundControl plans, GeoJSON) field by field, so that every
//! error names the entry it is about (`mission.items[3].params[4]`) and why. Those formats carry
//! many fields we do not use, so they are walked as `serde_json::Value`s rather than derived.

use std::path::{Path, PathBuf};

use serde_json::Value;

/// An entry and the reason it cannot be used.
pub(crate) type WalkError = (String, String);

/// A JSON file that cannot be used (exit code 2): GeoJSON and QGroundControl plans fail to
/// read in the same three ways, so their errors share this shape.
#[derive(Debug, thiserror::Error)]
pub enum JsonFileError {
    #[error("{path}: cannot read: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: not a JSON document: {message}")]
    Syntax { path: PathBuf, message: String },
    #[error("{path}: {entry}: {reason}")]
    Invalid {
        path: PathBuf,
        entry: String,
        reason: String,
    },
}

/// The text of a JSON file.
pub(crate) fn read_text(path: &Path) -> Result<String, JsonFileError> {
    std::fs::read_to_string(path).map_err(|source| JsonFileError::Read {
        path: path.to_owned(),
        source,
    })
}

/// JSON text as a value; `path` names the file in errors.
pub(crate) fn parse_value(text: &str, path: &Path) -> Result<Value, JsonFileError> {
    serde_json::from_str(text).map_err(|e| JsonFileError::Syntax {
        path: path.to_owned(),
        message: e.to_string(),
    })
}

/// A walk's failure as the file's error (an empty entry is the whole document).
pub(crate) fn invalid(path: &Path, (entry, reason): WalkError) -> JsonFileError {
    JsonFileError::Invalid {
        path: path.to_owned(),
        entry: if entry.is_empty() {
            "the document".into()
        } else {
            entry
        },
        reason,
    }
}

/// An owned path for the children of a value.
#[derive(Debug, Clone)]
pub(crate) struct Node<'a> {
    pub value: &'a Value,
    pub entry: String,
}

impl<'a> Node<'a> {
    pub fn root(value: &'a Value, entry: &str) -> Self {
        Self {
            value,
            entry: entry.to_owned(),
        }
    }

    fn child(&self, key: &str) -> String {
        if self.entry.is_empty() {
            key.to_owned()
        } else {
            format!("{}.{key}", self.entry)
        }
    }

    pub fn fail<T>(&self, reason: impl Into<String>) -> Result<T, WalkError> {
        Err((self.entry.clone(), reason.into()))
    }

    /// A required key of an object.
    pub fn key(&self, key: &str) -> Result<Node<'a>, WalkError> {
        match self.opt(key)? {
            Some(n) => Ok(n),
            None => Err((self.child(key), "missing".into())),
        }
    }

    /// An optional key of an object (`null` counts as missing).
    pub fn opt(&self, key: &str) -> Result<Option<Node<'a>>, WalkError> {
        let Some(obj) = self.value.as_object() else {
            return self.fail(format!("expected an object, got {}", kind(self.value)));
        };
        Ok(obj.get(key).filter(|v| !v.is_null()).map(|value| Node {
            value,
            entry: self.child(key),
        }))
    }

    pub fn items(&self) -> Result<Vec<Node<'a>>, WalkError> {
        let Some(list) = self.value.as_array() else {
            return self.fail(format!("expected an array, got {}", kind(self.value)));
        };
        Ok(list
            .iter()
            .enumerate()
            .map(|(i, value)| Node {
                value,
                entry: format!("{}[{i}]", self.entry),
            })
            .collect())
    }

    pub fn f64(&self) -> Result<f64, WalkError> {
        match self.value.as_f64() {
            Some(x) if x.is_finite() => Ok(x),
            _ => self.fail(format!(
                "expected a finite number, got {}",
                kind(self.value)
            )),
        }
    }

    pub fn str(&self) -> Result<&'a str, WalkError> {
        match self.value.as_str() {
            Some(s) => Ok(s),
            None => self.fail(format!("expected a string, got {}", kind(self.value))),
        }
    }

    pub fn bool(&self) -> Result<bool, WalkError> {
        match self.value.as_bool() {
            Some(b) => Ok(b),
            None => self.fail(format!("expected true or false, got {}", kind(self.value))),
        }
    }

    pub fn int(&self) -> Result<i64, WalkError> {
        let x = self.f64()?;
        if x.fract() != 0.0 || x.abs() > 9.0e15 {
            return self.fail(format!("expected an integer, got {x}"));
        }
        Ok(x as i64)
    }
}

/// How a value is described in messages.
pub(crate) fn kind(v: &Value) -> String {
    match v {
        Value::Null => "null".into(),
        Value::Bool(b) => b.to_string(),
        Value::Number(n) => n.to_string(),
        Value::String(s) => format!("\"{s}\""),
        Value::Array(_) => "an array".into(),
        Value::Object(_) => "an object".into(),
    }
}

/// A `[lat, lon]` or `[lat, lon, alt]` position (QGroundControl's coordinate arrays).
pub(crate) fn lat_lon(n: &Node<'_>) -> Result<(f64, f64), WalkError> {
    let items = n.items()?;
    if !(2..=3).contains(&items.len()) {
        return n.fail(format!(
            "expected [latitude, longitude(, altitude)], got {} numbers",
            items.len()
        ));
    }
    let (lat, lon) = (items[0].f64()?, items[1].f64()?);
    if lat.abs() > 90.0 || lon.abs() > 180.0 {
        return n.fail(format!("[{lat}, {lon}] is not a latitude and longitude"));
    }
    Ok((lat, lon))
}
