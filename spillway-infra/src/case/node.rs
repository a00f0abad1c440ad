//! A located TOML tree: every value remembers where it came from (file line and column, or the `--set`
//! argument that put it there).

use toml::de::{DeTable, DeValue};

use super::diag::Diagnostic;

/// Where a value came from.
#[derive(Clone, Debug, PartialEq)]
pub enum Origin {
    /// Line and column (1-based) in the case file.
    File {
        /// 1-based line.
        line: usize,
        /// 1-based column.
        col: usize,
    },
    /// A `--set KEY=VALUE` argument, quoted whole.
    Override(String),
}

/// A value with its origin.
#[derive(Clone, Debug, PartialEq)]
pub struct Node {
    /// The value.
    pub value: Value,
    /// Where it came from.
    pub origin: Origin,
}

/// A TOML value.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    /// A string.
    Str(String),
    /// An integer.
    Int(i64),
    /// A float.
    Float(f64),
    /// A boolean.
    Bool(bool),
    /// A date-time, as written.
    Datetime(String),
    /// An array.
    Array(Vec<Node>),
    /// A table, in document order.
    Table(Vec<Entry>),
}

/// One `key = value` of a table.
#[derive(Clone, Debug, PartialEq)]
pub struct Entry {
    /// The key.
    pub key: String,
    /// Where the key is written.
    pub key_origin: Origin,
    /// The value.
    pub node: Node,
}

impl Value {
    /// The TOML type name, for messages.
    pub fn type_name(&self) -> &'static str {
        match self {
            Value::Str(_) => "a string",
            Value::Int(_) => "an integer",
            Value::Float(_) => "a float",
            Value::Bool(_) => "a boolean",
            Value::Datetime(_) => "a date-time",
            Value::Array(_) => "an array",
            Value::Table(_) => "a table",
        }
    }
}

fn line_col(text: &str, offset: usize) -> Origin {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let col = before.len() - before.rfind('\n').map(|p| p + 1).unwrap_or(0) + 1;
    Origin::File { line, col }
}

/// Parses a TOML document into a located tree; a syntax error becomes one located diagnostic.
pub fn parse_document(text: &str) -> Result<Node, Diagnostic> {
    let doc = DeTable::parse(text).map_err(|e| {
        let origin = e
            .span()
            .map(|s| line_col(text, s.start))
            .unwrap_or(Origin::File { line: 1, col: 1 });
        Diagnostic {
            key: String::new(),
            origin,
            message: format!("not valid TOML: {}", e.message().trim()),
        }
    })?;
    let span = doc.span();
    Ok(convert_table(
        doc.get_ref(),
        &|off| line_col(text, off),
        span.start,
    ))
}

fn convert_table(table: &DeTable<'_>, loc: &dyn Fn(usize) -> Origin, start: usize) -> Node {
    let mut entries: Vec<Entry> = table
        .iter()
        .map(|(k, v)| Entry {
            key: k.get_ref().to_string(),
            key_origin: loc(k.span().start),
            node: convert_value(v.get_ref(), loc, v.span().start),
        })
        .collect();
    // Document order (the map itself is sorted by key).
    entries.sort_by_key(|e| match e.key_origin {
        Origin::File { line, col } => (line, col),
        Origin::Override(_) => (usize::MAX, 0),
    });
    Node {
        value: Value::Table(entries),
        origin: loc(start),
    }
}

fn convert_value(v: &DeValue<'_>, loc: &dyn Fn(usize) -> Origin, start: usize) -> Node {
    let value = match v {
        DeValue::String(s) => Value::Str(s.to_string()),
        DeValue::Integer(i) => {
            let digits = i.as_str().replace('_', "");
            let digits = digits
                .trim_start_matches("0x")
                .trim_start_matches("0o")
                .trim_start_matches("0b");
            match i64::from_str_radix(digits, i.radix()) {
                Ok(n) => Value::Int(n),
                Err(_) => Value::Str(i.as_str().to_string()),
            }
        }
        DeValue::Float(f) => {
            let s = f.as_str().replace('_', "");
            let x = match s.as_str() {
                "inf" | "+inf" => f64::INFINITY,
                "-inf" => f64::NEG_INFINITY,
                "nan" | "+nan" | "-nan" => f64::NAN,
                other => other.parse().unwrap_or(f64::NAN),
            };
            Value::Float(x)
        }
        DeValue::Boolean(b) => Value::Bool(*b),
        DeValue::Datetime(d) => Value::Datetime(d.to_string()),
        DeValue::Array(a) => Value::Array(
            a.iter()
                .map(|e| convert_value(e.get_ref(), loc, e.span().start))
                .collect(),
        ),
        DeValue::Table(t) => return convert_table(t, loc, start),
    };
    Node {
        value,
        origin: loc(start),
    }
}

/// One step of a dotted key path: a table key or an array index.
#[derive(Clone, Debug, PartialEq)]
pub enum Step {
    /// `key`
    Key(String),
    /// `[3]` or `.3`
    Index(usize),
}

/// Splits `fluid.blocks[0].min` (or `fluid.blocks.0.min`) into steps.
pub fn split_path(path: &str) -> Vec<Step> {
    let mut steps = Vec::new();
    for part in path.split('.').filter(|p| !p.is_empty()) {
        let (name, rest) = match part.find('[') {
            Some(p) => (&part[..p], &part[p..]),
            None => (part, ""),
        };
        if !name.is_empty() {
            match name.parse::<usize>() {
                Ok(i) => steps.push(Step::Index(i)),
                Err(_) => steps.push(Step::Key(name.to_string())),
            }
        }
        for idx in rest.split('[').filter(|s| !s.is_empty()) {
            if let Ok(i) = idx.trim_end_matches(']').parse::<usize>() {
                steps.push(Step::Index(i));
            }
        }
    }
    steps
}

impl Node {
    /// The node at a dotted path, if present.
    pub fn get(&self, path: &str) -> Option<&Node> {
        let mut node = self;
        for step in split_path(path) {
            node = match (&node.value, step) {
                (Value::Table(entries), Step::Key(k)) => &entries.iter().find(|e| e.key == k)?.node,
                (Value::Array(items), Step::Index(i)) => items.get(i)?,
                _ => return None,
            };
        }
        Some(node)
    }

    /// Removes the table entry at dotted `path` (keys only), if present.
    pub fn remove(&mut self, path: &str) {
        let (parent, last) = match path.rsplit_once('.') {
            Some((p, l)) => (Some(p), l),
            None => (None, path),
        };
        let mut node = self;
        for k in parent.into_iter().flat_map(|p| p.split('.')) {
            let Value::Table(entries) = &mut node.value else {
                return;
            };
            let Some(e) = entries.iter_mut().find(|e| e.key == k) else {
                return;
            };
            node = &mut e.node;
        }
        if let Value::Table(entries) = &mut node.value {
            entries.retain(|e| e.key != last);
        }
    }

    /// The origin of the deepest existing node along `path` (the key itself, or the table that should
    /// have held it).
    pub fn locate(&self, path: &str) -> Origin {
        let mut node = self;
        let mut origin = self.origin.clone();
        for step in split_path(path) {
            let next = match (&node.value, step) {
                (Value::Table(entries), Step::Key(k)) => {
                    entries.iter().find(|e| e.key == k).map(|e| {
                        origin = e.key_origin.clone();
                        &e.node
                    })
                }
                (Value::Array(items), Step::Index(i)) => {
                    items.get(i).inspect(|n| origin = n.origin.clone())
                }
                _ => None,
            };
            match next {
                Some(n) => node = n,
                None => break,
            }
        }
        if let Origin::Override(_) = node.origin {
            return node.origin.clone();
        }
        origin
    }
}

/// Applies one `KEY=VALUE` override to the tree, creating tables as needed.
pub fn apply_override(root: &mut Node, arg: &str) -> Result<(), Diagnostic> {
    let origin = Origin::Override(arg.to_string());
    let fail = |key: &str, message: String| Diagnostic {
        key: key.to_string(),
        origin: origin.clone(),
        message,
    };
    let Some((key, raw)) = arg.split_once('=') else {
        return Err(fail("", "expected KEY=VALUE".into()));
    };
    let key = key.trim();
    let raw = raw.trim();
    let mut value = match DeValue::parse(raw) {
        Ok(v) => convert_value(v.get_ref(), &|_| origin.clone(), 0),
        Err(_) => Node {
            value: Value::Str(raw.to_string()),
            origin: origin.clone(),
        },
    };
    set_origin(&mut value, &origin);
    let steps = split_path(key);
    if steps.is_empty() {
        return Err(fail(key, "empty key".into()));
    }
    let mut node = root;
    for (n, step) in steps.iter().enumerate() {
        let last = n + 1 == steps.len();
        match (&mut node.value, step) {
            (Value::Table(entries), Step::Key(k)) => {
                let pos = match entries.iter().position(|e| &e.key == k) {
                    Some(p) => p,
                    None => {
                        entries.push(Entry {
                            key: k.clone(),
                            key_origin: origin.clone(),
                            node: Node {
                                value: Value::Table(Vec::new()),
                                origin: origin.clone(),
                            },
                        });
                        entries.len() - 1
                    }
                };
                if last {
                    entries[pos].node = value;
                    entries[pos].key_origin = origin.clone();
                    return Ok(());
                }
                node = &mut entries[pos].node;
            }
            (Value::Array(items), Step::Index(i)) => {
                let len = items.len();
                let Some(item) = items.get_mut(*i) else {
                    return Err(fail(
                        key,
                        format!("index {i} is past the end of an array of {len}"),
                    ));
                };
                if last {
                    *item = value;
                    return Ok(());
                }
                node = item;
            }
            (other, _) => {
                return Err(fail(
                    key,
                    format!("cannot set a key inside {}", other.type_name()),
                ));
            }
        }
    }
    Ok(())
}

fn set_origin(node: &mut Node, origin: &Origin) {
    node.origin = origin.clone();
    match &mut node.value {
        Value::Array(items) => items.iter_mut().for_each(|n| set_origin(n, origin)),
        Value::Table(entries) => entries.iter_mut().for_each(|e| {
            e.key_origin = origin.clone();
            set_origin(&mut e.node, origin)
        }),
        _ => {}
    }
}
