//! A serde deserializer over the located tree that records problems and keeps going.
//!
//! * An unknown key is recorded (with the nearest valid key as a hint) and skipped.
//! * A key of the wrong type, or a string that is none of an enum's choices, is recorded and replaced by
//!   a placeholder (zero, empty, the first choice), so the rest of the case is still read.
//! * A key the schema lists but the file lacks is handed to serde as "absent": an `Option` field becomes
//!   `None` silently, any other field records "missing key". Schemas therefore use `Option<T>` for every
//!   optional key and no `#[serde(default)]`.
//! * Inside a placeholder nothing more is recorded, so one mistake gives one message.

use std::cell::RefCell;
use std::fmt;

use serde::de::{self, DeserializeSeed, IntoDeserializer, Visitor};

use super::diag::{Checker, Diagnostic};
use super::node::{Node, Origin, Value};
use super::suggest::nearest;

/// Deserialises `root` into `T`, recording every problem in `checker`. `None` only when a type's own
/// `Deserialize` impl failed in a way no placeholder could absorb (also recorded).
pub fn deserialize<T: de::DeserializeOwned>(root: &Node, checker: &mut Checker) -> Option<T> {
    deserialize_at(root, "", checker)
}

/// As [`deserialize`], for the node at dotted key `path` of the case (its problems are located under
/// `path`).
pub fn deserialize_at<T: de::DeserializeOwned>(
    root: &Node,
    path: &str,
    checker: &mut Checker,
) -> Option<T> {
    let ctx = Ctx::default();
    let result = T::deserialize(NodeDe {
        node: Some(root),
        table_origin: &root.origin,
        path,
        ctx: &ctx,
        silent: false,
    });
    for d in ctx.diags.into_inner() {
        checker.push(d);
    }
    for key in ctx.placeholders.into_inner() {
        checker.mark_placeholder(key);
    }
    match result {
        Ok(v) => Some(v),
        Err(e) => {
            checker.push(Diagnostic {
                key: String::new(),
                origin: root.origin.clone(),
                message: e.0,
            });
            None
        }
    }
}

#[derive(Default)]
struct Ctx {
    diags: RefCell<Vec<Diagnostic>>,
    /// Keys whose value was replaced by a placeholder (missing, wrong type, bad choice): the solver's
    /// later range checks say nothing more about them or the keys inside them.
    placeholders: RefCell<Vec<String>>,
}

/// The error type serde needs; real problems go to the context, this only carries the unexpected.
#[derive(Debug)]
pub struct DeError(String);

impl fmt::Display for DeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}
impl std::error::Error for DeError {}
impl de::Error for DeError {
    fn custom<T: fmt::Display>(msg: T) -> Self {
        DeError(msg.to_string())
    }
}

#[derive(Clone, Copy)]
struct NodeDe<'a> {
    node: Option<&'a Node>,
    /// Origin of the table holding this key (where a missing key is reported).
    table_origin: &'a Origin,
    path: &'a str,
    ctx: &'a Ctx,
    silent: bool,
}

// `path` is owned by the caller frame; this wrapper owns it.
struct Owned<'a> {
    node: Option<&'a Node>,
    table_origin: &'a Origin,
    path: String,
    ctx: &'a Ctx,
    silent: bool,
}

impl<'a> Owned<'a> {
    fn de(&self) -> NodeDe<'_> {
        NodeDe {
            node: self.node,
            table_origin: self.table_origin,
            path: &self.path,
            ctx: self.ctx,
            silent: self.silent,
        }
    }
}

fn join(path: &str, key: &str) -> String {
    if path.is_empty() {
        key.to_string()
    } else {
        format!("{path}.{key}")
    }
}

impl<'a> NodeDe<'a> {
    fn record(&self, origin: Origin, message: String) {
        if self.silent {
            return;
        }
        self.ctx
            .placeholders
            .borrow_mut()
            .push(self.path.to_string());
        self.ctx.diags.borrow_mut().push(Diagnostic {
            key: self.path.to_string(),
            origin,
            message,
        });
    }

    /// Records a missing key (if absent) or a type mismatch; returns whether it was fine.
    fn mismatch(&self, expected: &str) {
        match self.node {
            None if expected == "a table" => self.record(
                self.table_origin.clone(),
                format!("missing table `[{}]` (it is required)", self.path),
            ),
            None => self.record(
                self.table_origin.clone(),
                "missing key (it is required)".to_string(),
            ),
            Some(n) => self.record(
                n.origin.clone(),
                format!("expected {expected}, found {}", n.value.type_name()),
            ),
        }
    }

    fn value(&self) -> Option<&'a Value> {
        self.node.map(|n| &n.value)
    }
}

macro_rules! ints {
    ($(($method:ident, $t:ty)),*) => {$(
        fn $method<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
            match self.value() {
                Some(Value::Int(i)) if <$t>::try_from(*i).is_ok() => visitor.visit_i64(*i),
                Some(Value::Int(i)) => {
                    self.record(
                        self.node.unwrap().origin.clone(),
                        format!("{i} is out of range (from {} to {})", <$t>::MIN, <$t>::MAX),
                    );
                    visitor.visit_i64(0)
                }
                _ => { self.mismatch("an integer"); visitor.visit_i64(0) }
            }
        }
    )*};
}
macro_rules! uints {
    ($(($method:ident, $t:ty)),*) => {$(
        fn $method<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
            match self.value() {
                Some(Value::Int(i)) if *i >= 0 && <$t>::try_from(*i).is_ok() => visitor.visit_u64(*i as u64),
                Some(Value::Int(i)) if *i >= 0 => {
                    self.record(
                        self.node.unwrap().origin.clone(),
                        format!("{i} is out of range (at most {})", <$t>::MAX),
                    );
                    visitor.visit_u64(0)
                }
                Some(Value::Int(i)) => {
                    self.record(self.node.unwrap().origin.clone(), format!("must be zero or positive, got {i}"));
                    visitor.visit_u64(0)
                }
                _ => { self.mismatch("a non-negative integer"); visitor.visit_u64(0) }
            }
        }
    )*};
}

impl<'de, 'a> de::Deserializer<'de> for NodeDe<'a> {
    type Error = DeError;

    fn deserialize_any<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        match self.value() {
            None => {
                self.mismatch("a value");
                visitor.visit_unit()
            }
            Some(Value::Str(s)) | Some(Value::Datetime(s)) => visitor.visit_str(s),
            Some(Value::Int(i)) => visitor.visit_i64(*i),
            Some(Value::Float(f)) => visitor.visit_f64(*f),
            Some(Value::Bool(b)) => visitor.visit_bool(*b),
            Some(Value::Array(_)) => self.deserialize_seq(visitor),
            Some(Value::Table(_)) => self.deserialize_map(visitor),
        }
    }

    fn deserialize_bool<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        match self.value() {
            Some(Value::Bool(b)) => visitor.visit_bool(*b),
            _ => {
                self.mismatch("a boolean (true or false)");
                visitor.visit_bool(false)
            }
        }
    }

    ints!(
        (deserialize_i8, i8),
        (deserialize_i16, i16),
        (deserialize_i32, i32),
        (deserialize_i64, i64)
    );
    uints!(
        (deserialize_u8, u8),
        (deserialize_u16, u16),
        (deserialize_u32, u32),
        (deserialize_u64, u64)
    );

    fn deserialize_f32<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        self.deserialize_f64(visitor)
    }

    fn deserialize_f64<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        match self.value() {
            Some(Value::Float(f)) => visitor.visit_f64(*f),
            Some(Value::Int(i)) => visitor.visit_f64(*i as f64),
            _ => {
                self.mismatch("a number");
                visitor.visit_f64(0.0)
            }
        }
    }

    fn deserialize_char<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        match self.value() {
            Some(Value::Str(s)) if s.chars().count() == 1 => {
                visitor.visit_char(s.chars().next().unwrap())
            }
            _ => {
                self.mismatch("a single character");
                visitor.visit_char(' ')
            }
        }
    }

    fn deserialize_str<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        match self.value() {
            Some(Value::Str(s)) => visitor.visit_str(s),
            _ => {
                self.mismatch("a string");
                visitor.visit_str("")
            }
        }
    }

    fn deserialize_string<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        self.deserialize_str(visitor)
    }

    fn deserialize_bytes<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        self.deserialize_str(visitor)
    }

    fn deserialize_byte_buf<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        self.deserialize_str(visitor)
    }

    fn deserialize_option<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        match self.node {
            None => visitor.visit_none(),
            Some(_) => visitor.visit_some(self),
        }
    }

    fn deserialize_unit<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        visitor.visit_unit()
    }

    fn deserialize_unit_struct<V: Visitor<'de>>(
        self,
        _name: &'static str,
        visitor: V,
    ) -> Result<V::Value, DeError> {
        visitor.visit_unit()
    }

    fn deserialize_newtype_struct<V: Visitor<'de>>(
        self,
        _name: &'static str,
        visitor: V,
    ) -> Result<V::Value, DeError> {
        visitor.visit_newtype_struct(self)
    }

    fn deserialize_seq<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        match self.value() {
            Some(Value::Array(items)) => visitor.visit_seq(SeqDe {
                items: items.iter().enumerate(),
                parent: self,
            }),
            _ => {
                self.mismatch("an array");
                visitor.visit_seq(SeqDe {
                    items: [].iter().enumerate(),
                    parent: self,
                })
            }
        }
    }

    fn deserialize_tuple<V: Visitor<'de>>(
        self,
        _len: usize,
        visitor: V,
    ) -> Result<V::Value, DeError> {
        self.deserialize_seq(visitor)
    }

    fn deserialize_tuple_struct<V: Visitor<'de>>(
        self,
        _name: &'static str,
        _len: usize,
        visitor: V,
    ) -> Result<V::Value, DeError> {
        self.deserialize_seq(visitor)
    }

    fn deserialize_map<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        let entries: Vec<KeyEntry<'_>> = match self.value() {
            Some(Value::Table(entries)) => entries
                .iter()
                .map(|e| (e.key.as_str(), Some(&e.node), &e.node.origin))
                .collect(),
            _ => {
                self.mismatch("a table");
                Vec::new()
            }
        };
        visitor.visit_map(MapDe::new(self, entries, self.silent))
    }

    fn deserialize_struct<V: Visitor<'de>>(
        self,
        _name: &'static str,
        fields: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value, DeError> {
        let (entries, silent): (Vec<KeyEntry<'_>>, bool) = match self.node {
            Some(Node {
                value: Value::Table(entries),
                origin,
            }) => {
                let mut out = Vec::new();
                for e in entries {
                    if let Some(field) = fields.iter().find(|f| **f == e.key) {
                        out.push((*field, Some(&e.node), origin));
                    } else {
                        let hint = match nearest(&e.key, fields) {
                            Some(s) => format!("did you mean `{s}`? "),
                            None => String::new(),
                        };
                        let mut valid: Vec<&str> = fields.to_vec();
                        valid.sort();
                        if !self.silent {
                            self.ctx.diags.borrow_mut().push(Diagnostic {
                                key: join(self.path, &e.key),
                                origin: e.key_origin.clone(),
                                message: format!(
                                    "unknown key; {hint}valid keys here: {}",
                                    valid.join(", ")
                                ),
                            });
                        }
                    }
                }
                for f in fields {
                    if !entries.iter().any(|e| e.key == *f) {
                        out.push((*f, None, origin));
                    }
                }
                (out, self.silent)
            }
            _ => {
                self.mismatch("a table");
                (
                    fields
                        .iter()
                        .map(|f| (*f, None, self.table_origin))
                        .collect(),
                    true,
                )
            }
        };
        visitor.visit_map(MapDe::new(self, entries, silent))
    }

    fn deserialize_enum<V: Visitor<'de>>(
        self,
        _name: &'static str,
        variants: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value, DeError> {
        let choices = variants
            .iter()
            .map(|v| format!("\"{v}\""))
            .collect::<Vec<_>>()
            .join(", ");
        let chosen = match self.value() {
            Some(Value::Str(s)) if variants.contains(&s.as_str()) => s.as_str(),
            Some(Value::Str(s)) => {
                let hint = match nearest(s, variants) {
                    Some(v) => format!("; did you mean \"{v}\"?"),
                    None => String::new(),
                };
                self.record(
                    self.node.unwrap().origin.clone(),
                    format!("unknown choice \"{s}\"; expected one of {choices}{hint}"),
                );
                variants[0]
            }
            _ => {
                self.mismatch(&format!("a string, one of {choices}"));
                variants[0]
            }
        };
        visitor.visit_enum(IntoDeserializer::<DeError>::into_deserializer(chosen))
    }

    fn deserialize_identifier<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        self.deserialize_str(visitor)
    }

    fn deserialize_ignored_any<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        visitor.visit_unit()
    }
}

struct SeqDe<'a, I> {
    items: I,
    parent: NodeDe<'a>,
}

impl<'de, 'a, I: Iterator<Item = (usize, &'a Node)>> de::SeqAccess<'de> for SeqDe<'a, I> {
    type Error = DeError;

    fn next_element_seed<T: DeserializeSeed<'de>>(
        &mut self,
        seed: T,
    ) -> Result<Option<T::Value>, DeError> {
        match self.items.next() {
            None => Ok(None),
            Some((i, node)) => {
                let owned = Owned {
                    node: Some(node),
                    table_origin: &node.origin,
                    path: format!("{}[{i}]", self.parent.path),
                    ctx: self.parent.ctx,
                    silent: self.parent.silent,
                };
                seed.deserialize(owned.de()).map(Some)
            }
        }
    }
}

/// One key of a table being read: its name, its node (absent if missing) and the table's origin.
type KeyEntry<'a> = (&'a str, Option<&'a Node>, &'a Origin);

struct MapDe<'a> {
    parent: NodeDe<'a>,
    entries: std::vec::IntoIter<KeyEntry<'a>>,
    pending: Option<KeyEntry<'a>>,
    silent: bool,
}

impl<'a> MapDe<'a> {
    fn new(
        parent: NodeDe<'a>,
        entries: Vec<(&'a str, Option<&'a Node>, &'a Origin)>,
        silent: bool,
    ) -> Self {
        Self {
            parent,
            entries: entries.into_iter(),
            pending: None,
            silent,
        }
    }
}

impl<'de, 'a> de::MapAccess<'de> for MapDe<'a> {
    type Error = DeError;

    fn next_key_seed<K: DeserializeSeed<'de>>(
        &mut self,
        seed: K,
    ) -> Result<Option<K::Value>, DeError> {
        match self.entries.next() {
            None => Ok(None),
            Some(entry) => {
                self.pending = Some(entry);
                seed.deserialize(IntoDeserializer::<DeError>::into_deserializer(entry.0))
                    .map(Some)
            }
        }
    }

    fn next_value_seed<V: DeserializeSeed<'de>>(&mut self, seed: V) -> Result<V::Value, DeError> {
        let (key, node, table_origin) = self
            .pending
            .take()
            .ok_or_else(|| DeError("value asked before key".into()))?;
        let owned = Owned {
            node,
            table_origin,
            path: join(self.parent.path, key),
            ctx: self.parent.ctx,
            silent: self.silent,
        };
        seed.deserialize(owned.de())
    }
}
