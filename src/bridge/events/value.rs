//! What an event's description is made of (`EventKind::describe`): typed values, in no
//! format. `io::events` writes them as JSON; the bridge names no serialisation crate.

use std::borrow::Cow;

/// A value of an event: what its JSON line holds.
#[derive(Debug, Clone, PartialEq)]
pub enum Value<'a> {
    Str(Cow<'a, str>),
    /// Every count, id, index and sequence number of an event is unsigned.
    Int(u64),
    Float(f64),
    Bool(bool),
    /// An optional value that is absent.
    Null,
    List(Vec<Value<'a>>),
    /// Named values, e.g. one vehicle's assignment in a plan.
    Record(Vec<Field<'a>>),
}

/// A named value of an event.
pub type Field<'a> = (&'static str, Value<'a>);

/// An event kind as data: its name (the JSON line's `event`) and its fields, in order.
#[derive(Debug, Clone, PartialEq)]
pub struct Description<'a> {
    pub name: &'static str,
    pub fields: Vec<Field<'a>>,
}

impl<'a> From<&'a str> for Value<'a> {
    fn from(s: &'a str) -> Self {
        Value::Str(Cow::Borrowed(s))
    }
}

impl<'a> From<&'a String> for Value<'a> {
    fn from(s: &'a String) -> Self {
        Value::Str(Cow::Borrowed(s))
    }
}

impl From<String> for Value<'_> {
    fn from(s: String) -> Self {
        Value::Str(Cow::Owned(s))
    }
}

macro_rules! unsigned {
    ($($t:ty),*) => {$(
        impl From<$t> for Value<'_> {
            fn from(n: $t) -> Self {
                Value::Int(u64::from(n))
            }
        }
    )*};
}
unsigned!(u8, u16, u32, u64);

impl From<usize> for Value<'_> {
    fn from(n: usize) -> Self {
        Value::Int(n as u64)
    }
}

impl From<f64> for Value<'_> {
    fn from(x: f64) -> Self {
        Value::Float(x)
    }
}

impl From<bool> for Value<'_> {
    fn from(b: bool) -> Self {
        Value::Bool(b)
    }
}

impl<'a, T: Into<Value<'a>>> From<Option<T>> for Value<'a> {
    fn from(v: Option<T>) -> Self {
        v.map_or(Value::Null, Into::into)
    }
}

impl<'a> From<&'a Vec<String>> for Value<'a> {
    fn from(v: &'a Vec<String>) -> Self {
        list(v)
    }
}

/// A list of values.
pub(super) fn list<'a, T: Into<Value<'a>>>(items: impl IntoIterator<Item = T>) -> Value<'a> {
    Value::List(items.into_iter().map(Into::into).collect())
}

/// `fields!["name" => value, ...]` (each value `Into<Value>`): fields, in that order.
macro_rules! fields {
    ($($name:literal => $value:expr),* $(,)?) => {
        vec![$(($name, $crate::bridge::events::Value::from($value))),*]
    };
}

/// `described!("name"; "field" => value, ...)`: a `Description`.
macro_rules! described {
    ($name:literal; $($fields:tt)*) => {
        $crate::bridge::events::Description {
            name: $name,
            fields: $crate::bridge::events::value::fields![$($fields)*],
        }
    };
}

pub(super) use {described, fields};
