//! ROS 2 parameters: typed values, parameter files, and the *taking* API that each
//! node's config struct uses to read and validate its parameters at start-up.
//!
//! # Values
//! [`ParamValue`] holds the nine ROS 2 parameter types. Values come from YAML (a
//! parameter file, a launch file) or from a `name:=value` string on the command line
//! (`--ros-args -p window_ms:=0.5`); both go through the same YAML scalar reading:
//! `true`/`false` are booleans, `3` an integer, `3.0`, `1e-3`, `.inf` doubles,
//! `[1, 2]` an array, anything else text. Two deliberate differences from rcl:
//! - YAML 1.2 booleans only: `yes`, `no`, `on`, `off` are strings (rcl reads them as
//!   booleans, YAML 1.1 style).
//! - A list mixing integers and doubles is a double array (rcl rejects it); an empty
//!   list is an empty string array, which every array getter accepts as empty.
//!
//! # Parameter files
//! The ROS 2 format, read by [`ParamsFile::parse`]:
//! ```yaml
//! /**:                          # every node
//!   ros__parameters: {frame_id: left}
//! marker_detector:              # the node /marker_detector (root namespace)
//!   ros__parameters:
//!     window_ms: 0.5
//!     ring: {delay_ms: 55}      # flattens to `ring.delay_ms`
//! /left/marker_detector:        # fully qualified; same as `left: {marker_detector: …}`
//!   ros__parameters: {min_neighbours: 6}
//! ```
//! As in rcl, a key without a leading `/` is taken from the root namespace, so a node
//! pushed into `/left` needs `/left/marker_detector` or `/**/marker_detector`. In a key,
//! `*` matches one name token (or part of one) and `**` any number of tokens.
//! [`ParamsFile::params_for`] applies the matching wildcard sections first, then the
//! exact one, each in file order, later values overriding earlier ones.
//!
//! # Taking parameters
//! ```
//! # use beeline_runtime::params::{ParamSet, ParamValue};
//! # fn main() -> Result<(), beeline_runtime::RuntimeError> {
//! let mut given = ParamSet::new();
//! given.insert("window_ms", ParamValue::Integer(1));
//! let mut p = given.reader("marker_detector");
//! let window_ms = p.doc("coincidence window").f64_in("window_ms", 0.5, 0.01..=100.0)?;
//! let frame_id = p.string_or("frame_id", "left")?;
//! let table = p.finish()?; // fails on any parameter given but never taken
//! assert_eq!((window_ms, frame_id.as_str(), table.params.len()), (1.0, "left", 2));
//! # Ok(()) }
//! ```
//! Every getter records a [`ParamDecl`] (name, type, default, range, unit read from the
//! name's suffix, doc string set with [`ParamReader::doc`]), so a node's `--help` and
//! README can print [`ParamTable::to_markdown`]. Wrong types, out-of-range values and
//! unknown parameters are [`RuntimeError`]s naming the node, the parameter, the value
//! and what is allowed. An integer is accepted where a double is expected (ROS itself
//! refuses `1` for a double parameter, but people write it); a double is never accepted
//! for an integer.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt;
use std::ops::RangeInclusive;
use std::path::{Path, PathBuf};

use serde_yaml::Value;

use crate::error::RuntimeError;

/// The key under a node's section that holds its parameters.
pub const ROS_PARAMETERS_KEY: &str = "ros__parameters";

/// One ROS 2 parameter value (the types of `rcl_interfaces/msg/ParameterValue`).
#[derive(Debug, Clone, PartialEq)]
pub enum ParamValue {
    Bool(bool),
    Integer(i64),
    Double(f64),
    String(String),
    /// Has no YAML spelling of its own: it prints as an integer list.
    ByteArray(Vec<u8>),
    BoolArray(Vec<bool>),
    IntegerArray(Vec<i64>),
    DoubleArray(Vec<f64>),
    StringArray(Vec<String>),
}

/// The type of a parameter, for declarations and error messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParamKind {
    Bool,
    Integer,
    Double,
    String,
    ByteArray,
    BoolArray,
    IntegerArray,
    DoubleArray,
    StringArray,
}

impl ParamKind {
    /// The ROS 2 name of the type (`bool`, `integer`, `double`, `string`, `double_array`…).
    pub fn ros_name(self) -> &'static str {
        match self {
            ParamKind::Bool => "bool",
            ParamKind::Integer => "integer",
            ParamKind::Double => "double",
            ParamKind::String => "string",
            ParamKind::ByteArray => "byte_array",
            ParamKind::BoolArray => "bool_array",
            ParamKind::IntegerArray => "integer_array",
            ParamKind::DoubleArray => "double_array",
            ParamKind::StringArray => "string_array",
        }
    }
}

impl fmt::Display for ParamKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.ros_name())
    }
}

impl ParamValue {
    /// The value's type.
    pub fn kind(&self) -> ParamKind {
        match self {
            ParamValue::Bool(_) => ParamKind::Bool,
            ParamValue::Integer(_) => ParamKind::Integer,
            ParamValue::Double(_) => ParamKind::Double,
            ParamValue::String(_) => ParamKind::String,
            ParamValue::ByteArray(_) => ParamKind::ByteArray,
            ParamValue::BoolArray(_) => ParamKind::BoolArray,
            ParamValue::IntegerArray(_) => ParamKind::IntegerArray,
            ParamValue::DoubleArray(_) => ParamKind::DoubleArray,
            ParamValue::StringArray(_) => ParamKind::StringArray,
        }
    }

    /// Reads a `name:=value` right-hand side (or any text meant as a YAML value):
    /// `true` → Bool, `3` → Integer, `3.0` → Double, `[1, 2]` → IntegerArray, other
    /// text (including an empty string and text YAML reads as a map or null) → String.
    /// `name` is only used in the error, for an array with mixed element types.
    pub fn parse(name: &str, text: &str) -> Result<ParamValue, RuntimeError> {
        let yaml = yaml_scalar_or_text(text);
        ParamValue::from_yaml(name, &yaml)
    }

    /// Converts a YAML value (a scalar or a list of scalars of one type; integers and
    /// doubles may mix in a double array). `name` is used in the error.
    pub fn from_yaml(name: &str, value: &Value) -> Result<ParamValue, RuntimeError> {
        value_from_yaml(value).map_err(|problem| RuntimeError::ParamValue {
            name: name.to_owned(),
            value: yaml_text(value),
            problem,
        })
    }

    /// The value as YAML text that [`ParamValue::parse`] reads back to the same value
    /// (strings that would read as another type are single-quoted; doubles keep a
    /// decimal point or exponent). Used for `-p name:=value` on a node's command line.
    pub fn to_arg_string(&self) -> String {
        fn list<T>(items: &[T], one: impl Fn(&T) -> String) -> String {
            let parts: Vec<String> = items.iter().map(one).collect();
            format!("[{}]", parts.join(", "))
        }
        match self {
            ParamValue::Bool(b) => b.to_string(),
            ParamValue::Integer(i) => i.to_string(),
            ParamValue::Double(d) => double_text(*d),
            ParamValue::String(s) => string_text(s),
            ParamValue::ByteArray(v) => list(v, |b| b.to_string()),
            ParamValue::BoolArray(v) => list(v, |b| b.to_string()),
            ParamValue::IntegerArray(v) => list(v, |i| i.to_string()),
            ParamValue::DoubleArray(v) => list(v, |d| double_text(*d)),
            ParamValue::StringArray(v) => list(v, |s| single_quoted(s)),
        }
    }
}

impl fmt::Display for ParamValue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.to_arg_string())
    }
}

fn double_text(d: f64) -> String {
    if d.is_nan() {
        ".nan".to_owned()
    } else if d.is_infinite() {
        if d > 0.0 { ".inf" } else { "-.inf" }.to_owned()
    } else {
        // `{:?}` always keeps a `.0` or an exponent, so the text reads back as a double.
        format!("{d:?}")
    }
}

/// Characters that must be escaped inside a YAML double-quoted scalar to read back as
/// themselves: control characters, and what YAML 1.1 (serde_yaml's libyaml) also takes
/// for a line break or a byte-order mark, U+2028, U+2029 and U+FEFF (a space before an
/// unescaped U+2028 was folded away; found by fuzz/params_yaml).
fn needs_escape(c: char) -> bool {
    c.is_control() || matches!(c, '\u{2028}' | '\u{2029}' | '\u{feff}')
}

/// YAML-quotes `s` so that it reads back unchanged: single quotes, or double quotes with
/// escapes when `s` holds a character of `needs_escape` (YAML folds a line break inside
/// single quotes into a space; found by fuzz/params_yaml).
fn single_quoted(s: &str) -> String {
    if !s.chars().any(needs_escape) {
        return format!("'{}'", s.replace('\'', "''"));
    }
    let mut out = String::with_capacity(s.len() + 2);
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\r' => out.push_str("\\r"),
            '\t' => out.push_str("\\t"),
            c if needs_escape(c) => out.push_str(&format!("\\u{:04x}", u32::from(c))),
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

fn string_text(s: &str) -> String {
    let plain_reads_back = !s.is_empty()
        && s.trim() == s
        && matches!(yaml_scalar_or_text(s), Value::String(ref back) if back == s);
    if plain_reads_back {
        s.to_owned()
    } else {
        single_quoted(s)
    }
}

/// YAML-reads `text`; a result that is not a scalar or a list (a map, null, a tag, a
/// syntax error) means the text was meant as text.
pub(crate) fn yaml_scalar_or_text(text: &str) -> Value {
    match serde_yaml::from_str::<Value>(text) {
        Ok(v @ (Value::Bool(_) | Value::Number(_) | Value::String(_) | Value::Sequence(_))) => v,
        _ => Value::String(text.to_owned()),
    }
}

/// A short one-line rendering of a YAML value for error messages.
pub(crate) fn yaml_text(value: &Value) -> String {
    match value {
        Value::Null => "null".to_owned(),
        Value::Bool(b) => b.to_string(),
        Value::Number(n) => n.to_string(),
        Value::String(s) => format!("'{s}'"),
        other => serde_yaml::to_string(other)
            .map(|s| s.trim_end().replace('\n', " "))
            .unwrap_or_else(|_| "<unprintable>".to_owned()),
    }
}

fn value_from_yaml(value: &Value) -> Result<ParamValue, String> {
    match value {
        Value::Bool(b) => Ok(ParamValue::Bool(*b)),
        Value::Number(n) => {
            if let Some(i) = n.as_i64() {
                Ok(ParamValue::Integer(i))
            } else if n.is_u64() {
                Err("integer does not fit a 64-bit signed integer".to_owned())
            } else {
                n.as_f64()
                    .map(ParamValue::Double)
                    .ok_or_else(|| "number is neither an integer nor a double".to_owned())
            }
        }
        Value::String(s) => Ok(ParamValue::String(s.clone())),
        Value::Sequence(items) => array_from_yaml(items),
        Value::Null => Err("no value (YAML null); write a value or remove the line".to_owned()),
        Value::Mapping(_) => Err("a map is not a parameter value".to_owned()),
        Value::Tagged(t) => Err(format!("YAML tag {} is not supported", t.tag)),
    }
}

fn array_from_yaml(items: &[Value]) -> Result<ParamValue, String> {
    let Some(first) = items.first() else {
        return Ok(ParamValue::StringArray(Vec::new()));
    };
    let mixed = |i: usize, v: &Value| {
        format!(
            "array element {i} ({}) does not have the type of element 0 ({})",
            yaml_text(v),
            yaml_text(first)
        )
    };
    match first {
        Value::Bool(_) => items
            .iter()
            .enumerate()
            .map(|(i, v)| v.as_bool().ok_or_else(|| mixed(i, v)))
            .collect::<Result<_, _>>()
            .map(ParamValue::BoolArray),
        Value::String(_) => items
            .iter()
            .enumerate()
            .map(|(i, v)| v.as_str().map(str::to_owned).ok_or_else(|| mixed(i, v)))
            .collect::<Result<_, _>>()
            .map(ParamValue::StringArray),
        Value::Number(_) => {
            let all_integers = items.iter().all(|v| v.as_i64().is_some());
            if all_integers {
                Ok(ParamValue::IntegerArray(
                    items.iter().filter_map(Value::as_i64).collect(),
                ))
            } else {
                items
                    .iter()
                    .enumerate()
                    .map(|(i, v)| match v {
                        Value::Number(n) => n.as_f64().ok_or_else(|| mixed(i, v)),
                        _ => Err(mixed(i, v)),
                    })
                    .collect::<Result<_, _>>()
                    .map(ParamValue::DoubleArray)
            }
        }
        other => Err(format!(
            "array elements must be booleans, numbers or strings, element 0 is {}",
            yaml_text(other)
        )),
    }
}

// ---------------------------------------------------------------------------------
// ParamSet
// ---------------------------------------------------------------------------------

/// The parameters one node was given, by name (dotted for nested maps), in name order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ParamSet {
    values: BTreeMap<String, ParamValue>,
}

impl ParamSet {
    /// An empty set.
    pub fn new() -> Self {
        Self::default()
    }

    /// Sets `name`, returning the value it replaces.
    pub fn insert(&mut self, name: impl Into<String>, value: ParamValue) -> Option<ParamValue> {
        self.values.insert(name.into(), value)
    }

    /// The value of `name`, if given.
    pub fn get(&self, name: &str) -> Option<&ParamValue> {
        self.values.get(name)
    }

    /// All parameters in name order.
    pub fn iter(&self) -> impl Iterator<Item = (&str, &ParamValue)> {
        self.values.iter().map(|(k, v)| (k.as_str(), v))
    }

    /// How many parameters are set.
    pub fn len(&self) -> usize {
        self.values.len()
    }

    /// Whether no parameter is set.
    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }

    /// Copies every parameter of `overrides` into `self`; `overrides` wins.
    pub fn merge_from(&mut self, overrides: &ParamSet) {
        for (k, v) in &overrides.values {
            self.values.insert(k.clone(), v.clone());
        }
    }

    /// Starts taking parameters for the node `node` (its name, for messages).
    pub fn reader(&self, node: &str) -> ParamReader<'_> {
        ParamReader {
            node: node.to_owned(),
            given: self,
            taken: BTreeSet::new(),
            declared: Vec::new(),
            pending_doc: None,
        }
    }

    /// Adds the parameters of a YAML map, nested maps flattened to dotted names
    /// (`{ring: {delay_ms: 55}}` → `ring.delay_ms`). `prefix` is prepended (with a dot)
    /// unless empty; `context` names the source in errors.
    pub fn insert_yaml_map(
        &mut self,
        prefix: &str,
        map: &serde_yaml::Mapping,
        context: &str,
    ) -> Result<(), RuntimeError> {
        for (key, value) in map {
            let key = key_text(key).ok_or_else(|| RuntimeError::ParamValue {
                name: format!("{context}: {prefix}"),
                value: yaml_text(key),
                problem: "parameter names must be strings or numbers".to_owned(),
            })?;
            let name = if prefix.is_empty() {
                key
            } else {
                format!("{prefix}.{key}")
            };
            match value {
                Value::Mapping(inner) => self.insert_yaml_map(&name, inner, context)?,
                other => {
                    let value =
                        value_from_yaml(other).map_err(|problem| RuntimeError::ParamValue {
                            name: format!("{context}: {name}"),
                            value: yaml_text(other),
                            problem,
                        })?;
                    self.values.insert(name, value);
                }
            }
        }
        Ok(())
    }
}

impl FromIterator<(String, ParamValue)> for ParamSet {
    fn from_iter<I: IntoIterator<Item = (String, ParamValue)>>(iter: I) -> Self {
        ParamSet {
            values: iter.into_iter().collect(),
        }
    }
}

fn key_text(key: &Value) -> Option<String> {
    match key {
        Value::String(s) => Some(s.clone()),
        Value::Number(n) => Some(n.to_string()),
        Value::Bool(b) => Some(b.to_string()),
        _ => None,
    }
}

// ---------------------------------------------------------------------------------
// Parameter files
// ---------------------------------------------------------------------------------

/// A parsed ROS 2 parameter file: one section per node key, in file order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ParamsFile {
    /// Where it was read from (for messages).
    pub path: PathBuf,
    /// `(node key as written, normalised to a leading '/', parameters)`.
    pub sections: Vec<(String, ParamSet)>,
}

impl ParamsFile {
    /// Reads and parses the file at `path`.
    pub fn load(path: &Path) -> Result<ParamsFile, RuntimeError> {
        let text = std::fs::read_to_string(path).map_err(|e| RuntimeError::io(path, e))?;
        ParamsFile::parse(&text, path)
    }

    /// Parses parameter-file text; `path` is only used in messages.
    pub fn parse(text: &str, path: &Path) -> Result<ParamsFile, RuntimeError> {
        let bad = |key: &str, problem: String| RuntimeError::ParamsFile {
            file: path.to_path_buf(),
            key: key.to_owned(),
            problem,
        };
        let root: Value = serde_yaml::from_str(text).map_err(|e| bad("", e.to_string()))?;
        let mut file = ParamsFile {
            path: path.to_path_buf(),
            sections: Vec::new(),
        };
        match root {
            Value::Null => return Ok(file),
            Value::Mapping(map) => {
                for (key, value) in &map {
                    let key = key_text(key).ok_or_else(|| {
                        bad(&yaml_text(key), "node names must be strings".to_owned())
                    })?;
                    collect_sections(&mut file, &key, value, path)?;
                }
            }
            other => {
                return Err(bad(
                    "",
                    format!(
                        "expected a map of node names to `{ROS_PARAMETERS_KEY}`, found {}",
                        yaml_text(&other)
                    ),
                ))
            }
        }
        Ok(file)
    }

    /// The parameters for the node with fully qualified name `node_fqn`
    /// (e.g. `/left/marker_detector`): matching wildcard sections, then exact ones.
    pub fn params_for(&self, node_fqn: &str) -> ParamSet {
        let node_tokens: Vec<&str> = node_fqn.split('/').filter(|t| !t.is_empty()).collect();
        let mut out = ParamSet::new();
        for wildcard_pass in [true, false] {
            for (key, params) in &self.sections {
                if key.contains('*') != wildcard_pass {
                    continue;
                }
                let key_tokens: Vec<&str> = key.split('/').filter(|t| !t.is_empty()).collect();
                if tokens_match(&key_tokens, &node_tokens) {
                    out.merge_from(params);
                }
            }
        }
        out
    }
}

fn collect_sections(
    file: &mut ParamsFile,
    key: &str,
    value: &Value,
    path: &Path,
) -> Result<(), RuntimeError> {
    let bad = |problem: String| RuntimeError::ParamsFile {
        file: path.to_path_buf(),
        key: key.to_owned(),
        problem,
    };
    let Value::Mapping(map) = value else {
        return Err(bad(format!(
            "expected `{ROS_PARAMETERS_KEY}:` (or a nested node name) under the node name, found {}",
            yaml_text(value)
        )));
    };
    for (child_key, child) in map {
        let child_key = key_text(child_key)
            .ok_or_else(|| bad(format!("key {} is not a string", yaml_text(child_key))))?;
        if child_key == ROS_PARAMETERS_KEY {
            let normalised = format!("/{}", key.trim_start_matches('/'));
            let mut params = ParamSet::new();
            match child {
                Value::Mapping(p) => {
                    params.insert_yaml_map("", p, &format!("{} [{normalised}]", path.display()))?
                }
                Value::Null => {}
                other => {
                    return Err(bad(format!(
                        "`{ROS_PARAMETERS_KEY}` must be a map of parameters, found {}",
                        yaml_text(other)
                    )))
                }
            }
            file.sections.push((normalised, params));
        } else {
            let nested = format!("{}/{}", key.trim_end_matches('/'), child_key);
            collect_sections(file, &nested, child, path)?;
        }
    }
    Ok(())
}

/// Matches name tokens against a key's tokens: `**` = any number of tokens, a token
/// with `*` = a glob within one token.
fn tokens_match(key: &[&str], name: &[&str]) -> bool {
    wildcard_match(key, name, |k| *k == "**", |k, n| glob_match(k, n))
}

/// A glob within one token: `*` = any run of characters.
fn glob_match(pattern: &str, text: &str) -> bool {
    let pattern: Vec<char> = pattern.chars().collect();
    let text: Vec<char> = text.chars().collect();
    wildcard_match(&pattern, &text, |c| *c == '*', |p, t| p == t)
}

/// Whether `text` matches `pattern`, whose star elements match any run of elements (none
/// included) and whose other elements match one element each (`matches`). The greedy
/// scan that backs up to the last star: O(pattern × text) steps at worst, where the
/// recursive search it replaces took exponential time on patterns with many stars (a
/// 122-byte parameter file with 90 of them ran for minutes: fuzz target params_yaml).
fn wildcard_match<P, T>(
    pattern: &[P],
    text: &[T],
    is_star: impl Fn(&P) -> bool,
    matches: impl Fn(&P, &T) -> bool,
) -> bool {
    let (mut p, mut t) = (0, 0);
    // After the last star seen: the pattern position behind it and the text position its
    // run currently ends at.
    let mut backtrack: Option<(usize, usize)> = None;
    while t < text.len() {
        if p < pattern.len() && is_star(&pattern[p]) {
            p += 1;
            backtrack = Some((p, t));
        } else if p < pattern.len() && matches(&pattern[p], &text[t]) {
            p += 1;
            t += 1;
        } else if let Some((after_star, run_end)) = backtrack {
            // Let the last star take one more element and try again behind it.
            p = after_star;
            t = run_end + 1;
            backtrack = Some((after_star, run_end + 1));
        } else {
            return false;
        }
    }
    pattern[p..].iter().all(is_star)
}

// ---------------------------------------------------------------------------------
// Declarations and the taking API
// ---------------------------------------------------------------------------------

/// One parameter a node declared by taking it: what `--help` and READMEs print.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamDecl {
    pub name: String,
    pub kind: ParamKind,
    /// `None` for a required parameter.
    pub default: Option<ParamValue>,
    /// Allowed values, as text (`[0.01, 100]`, `one of: a, b`), if restricted.
    pub allowed: Option<String>,
    /// The unit read from the name's suffix (`window_ms` → `ms`), if any.
    pub unit: Option<&'static str>,
    pub doc: Option<String>,
}

/// Everything a node declared, in declaration order.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamTable {
    pub node: String,
    pub params: Vec<ParamDecl>,
}

impl ParamTable {
    /// A Markdown table: name, type, default, allowed, unit, description.
    pub fn to_markdown(&self) -> String {
        let mut out = String::from(
            "| name | type | default | allowed | unit | description |\n|---|---|---|---|---|---|\n",
        );
        for d in &self.params {
            let cell = |s: &str| s.replace('|', "\\|");
            out.push_str(&format!(
                "| `{}` | {} | {} | {} | {} | {} |\n",
                d.name,
                d.kind,
                d.default
                    .as_ref()
                    .map_or("(required)".to_owned(), |v| cell(&format!("`{v}`"))),
                cell(d.allowed.as_deref().unwrap_or("")),
                d.unit.unwrap_or(""),
                cell(d.doc.as_deref().unwrap_or("")),
            ));
        }
        out
    }
}

/// Name suffixes that carry a unit, longest first.
const UNIT_SUFFIXES: &[(&str, &str)] = &[
    ("_m_per_s", "m/s"),
    ("_per_s", "1/s"),
    ("_ms", "ms"),
    ("_us", "µs"),
    ("_ns", "ns"),
    ("_mm", "mm"),
    ("_cm", "cm"),
    ("_px", "px"),
    ("_hz", "Hz"),
    ("_deg", "deg"),
    ("_rad", "rad"),
    ("_s", "s"),
    ("_m", "m"),
];

/// The unit a parameter name carries in its suffix (`radius_m` → `m`), if any.
pub fn unit_from_name(name: &str) -> Option<&'static str> {
    UNIT_SUFFIXES
        .iter()
        .find(|(suffix, _)| name.ends_with(suffix) && name.len() > suffix.len())
        .map(|(_, unit)| *unit)
}

/// Takes a node's parameters one by one (see the module docs). Every getter marks the
/// parameter as known; [`ParamReader::finish`] rejects the rest.
#[derive(Debug)]
pub struct ParamReader<'a> {
    node: String,
    given: &'a ParamSet,
    taken: BTreeSet<String>,
    declared: Vec<ParamDecl>,
    pending_doc: Option<String>,
}

fn range_text<T: fmt::Display>(range: &RangeInclusive<T>) -> String {
    format!("[{}, {}]", range.start(), range.end())
}

impl<'a> ParamReader<'a> {
    /// Sets the description recorded with the next parameter taken.
    pub fn doc(&mut self, text: &str) -> &mut Self {
        self.pending_doc = Some(text.to_owned());
        self
    }

    /// The declarations so far (also available when a getter failed).
    pub fn declarations(&self) -> &[ParamDecl] {
        &self.declared
    }

    fn declare(
        &mut self,
        name: &str,
        kind: ParamKind,
        default: Option<ParamValue>,
        allowed: Option<String>,
    ) -> Option<&'a ParamValue> {
        self.taken.insert(name.to_owned());
        self.declared.retain(|d| d.name != name);
        self.declared.push(ParamDecl {
            name: name.to_owned(),
            kind,
            default,
            allowed,
            unit: unit_from_name(name),
            doc: self.pending_doc.take(),
        });
        self.given.get(name)
    }

    fn wrong_type(&self, name: &str, value: &ParamValue, expected: &str) -> RuntimeError {
        RuntimeError::ParamWrongType {
            node: self.node.clone(),
            name: name.to_owned(),
            value: value.to_arg_string(),
            found: value.kind(),
            expected: expected.to_owned(),
        }
    }

    fn out_of_range(&self, name: &str, value: String, allowed: String) -> RuntimeError {
        RuntimeError::ParamOutOfRange {
            node: self.node.clone(),
            name: name.to_owned(),
            value,
            allowed,
            unit: unit_from_name(name).map_or(String::new(), |u| format!(" {u}")),
        }
    }

    fn missing(&self, name: &str, kind: ParamKind) -> RuntimeError {
        RuntimeError::ParamMissing {
            node: self.node.clone(),
            name: name.to_owned(),
            kind,
        }
    }

    fn as_f64(&self, name: &str, value: &ParamValue) -> Result<f64, RuntimeError> {
        match value {
            ParamValue::Double(d) => Ok(*d),
            // Accepted on purpose (see module docs); exact below 2^53.
            ParamValue::Integer(i) => Ok(*i as f64),
            other => Err(self.wrong_type(name, other, "double (an integer is accepted)")),
        }
    }

    fn as_i64(&self, name: &str, value: &ParamValue) -> Result<i64, RuntimeError> {
        match value {
            ParamValue::Integer(i) => Ok(*i),
            other => Err(self.wrong_type(name, other, "integer")),
        }
    }

    /// A boolean, `default` if not given.
    pub fn bool_or(&mut self, name: &str, default: bool) -> Result<bool, RuntimeError> {
        match self.declare(name, ParamKind::Bool, Some(ParamValue::Bool(default)), None) {
            None => Ok(default),
            Some(ParamValue::Bool(b)) => Ok(*b),
            Some(other) => Err(self.wrong_type(name, other, "bool")),
        }
    }

    /// A double (or an integer), `default` if not given.
    pub fn f64_or(&mut self, name: &str, default: f64) -> Result<f64, RuntimeError> {
        match self.declare(
            name,
            ParamKind::Double,
            Some(ParamValue::Double(default)),
            None,
        ) {
            None => Ok(default),
            Some(v) => self.as_f64(name, v),
        }
    }

    /// A double (or an integer) within `range`, `default` if not given. NaN is never
    /// within a range.
    pub fn f64_in(
        &mut self,
        name: &str,
        default: f64,
        range: RangeInclusive<f64>,
    ) -> Result<f64, RuntimeError> {
        let allowed = range_text(&range);
        let given = self.declare(
            name,
            ParamKind::Double,
            Some(ParamValue::Double(default)),
            Some(allowed.clone()),
        );
        let value = match given {
            None => default,
            Some(v) => self.as_f64(name, v)?,
        };
        if range.contains(&value) {
            Ok(value)
        } else {
            Err(self.out_of_range(name, double_text(value), allowed))
        }
    }

    /// A required double (or integer) within `range`.
    pub fn f64_required_in(
        &mut self,
        name: &str,
        range: RangeInclusive<f64>,
    ) -> Result<f64, RuntimeError> {
        let allowed = range_text(&range);
        let given = self.declare(name, ParamKind::Double, None, Some(allowed.clone()));
        let value = match given {
            None => return Err(self.missing(name, ParamKind::Double)),
            Some(v) => self.as_f64(name, v)?,
        };
        if range.contains(&value) {
            Ok(value)
        } else {
            Err(self.out_of_range(name, double_text(value), allowed))
        }
    }

    /// An integer, `default` if not given.
    pub fn i64_or(&mut self, name: &str, default: i64) -> Result<i64, RuntimeError> {
        self.i64_in(name, default, i64::MIN..=i64::MAX)
    }

    /// An integer within `range`, `default` if not given.
    pub fn i64_in(
        &mut self,
        name: &str,
        default: i64,
        range: RangeInclusive<i64>,
    ) -> Result<i64, RuntimeError> {
        let unrestricted = range == (i64::MIN..=i64::MAX);
        let allowed = range_text(&range);
        let given = self.declare(
            name,
            ParamKind::Integer,
            Some(ParamValue::Integer(default)),
            (!unrestricted).then(|| allowed.clone()),
        );
        let value = match given {
            None => default,
            Some(v) => self.as_i64(name, v)?,
        };
        if range.contains(&value) {
            Ok(value)
        } else {
            Err(self.out_of_range(name, value.to_string(), allowed))
        }
    }

    /// An integer within `range` (a subrange of `u32`), `default` if not given.
    pub fn u32_in(
        &mut self,
        name: &str,
        default: u32,
        range: RangeInclusive<u32>,
    ) -> Result<u32, RuntimeError> {
        let wide = i64::from(*range.start())..=i64::from(*range.end());
        let value = self.i64_in(name, i64::from(default), wide)?;
        u32::try_from(value)
            .map_err(|_| self.out_of_range(name, value.to_string(), range_text(&range)))
    }

    /// A non-negative integer that fits `u32`, `default` if not given.
    pub fn u32_or(&mut self, name: &str, default: u32) -> Result<u32, RuntimeError> {
        self.u32_in(name, default, 0..=u32::MAX)
    }

    /// An integer within `range` (a subrange of `usize`), `default` if not given.
    pub fn usize_in(
        &mut self,
        name: &str,
        default: usize,
        range: RangeInclusive<usize>,
    ) -> Result<usize, RuntimeError> {
        let to_i64 = |v: usize| i64::try_from(v).unwrap_or(i64::MAX);
        let wide = to_i64(*range.start())..=to_i64(*range.end());
        let value = self.i64_in(name, to_i64(default), wide)?;
        usize::try_from(value)
            .map_err(|_| self.out_of_range(name, value.to_string(), range_text(&range)))
    }

    /// A string, `default` if not given.
    pub fn string_or(&mut self, name: &str, default: &str) -> Result<String, RuntimeError> {
        let given = self.declare(
            name,
            ParamKind::String,
            Some(ParamValue::String(default.to_owned())),
            None,
        );
        match given {
            None => Ok(default.to_owned()),
            Some(ParamValue::String(s)) => Ok(s.clone()),
            Some(other) => Err(self.wrong_type(name, other, "string")),
        }
    }

    /// A required string.
    pub fn string_required(&mut self, name: &str) -> Result<String, RuntimeError> {
        match self.declare(name, ParamKind::String, None, None) {
            None => Err(self.missing(name, ParamKind::String)),
            Some(ParamValue::String(s)) => Ok(s.clone()),
            Some(other) => Err(self.wrong_type(name, other, "string")),
        }
    }

    /// A string that must be one of `choices`, `default` if not given.
    pub fn string_one_of(
        &mut self,
        name: &str,
        default: &str,
        choices: &[&str],
    ) -> Result<String, RuntimeError> {
        let allowed = format!("one of: {}", choices.join(", "));
        let given = self.declare(
            name,
            ParamKind::String,
            Some(ParamValue::String(default.to_owned())),
            Some(allowed.clone()),
        );
        let value = match given {
            None => default.to_owned(),
            Some(ParamValue::String(s)) => s.clone(),
            Some(other) => return Err(self.wrong_type(name, other, "string")),
        };
        if choices.contains(&value.as_str()) {
            Ok(value)
        } else {
            Err(self.out_of_range(name, single_quoted(&value), allowed))
        }
    }

    /// A list of doubles (integers accepted), `default` if not given.
    pub fn f64_array_or(&mut self, name: &str, default: &[f64]) -> Result<Vec<f64>, RuntimeError> {
        let given = self.declare(
            name,
            ParamKind::DoubleArray,
            Some(ParamValue::DoubleArray(default.to_vec())),
            None,
        );
        match given {
            None => Ok(default.to_vec()),
            Some(ParamValue::DoubleArray(v)) => Ok(v.clone()),
            Some(ParamValue::IntegerArray(v)) => Ok(v.iter().map(|i| *i as f64).collect()),
            Some(ParamValue::StringArray(v)) if v.is_empty() => Ok(Vec::new()),
            Some(other) => {
                Err(self.wrong_type(name, other, "double_array (integers are accepted)"))
            }
        }
    }

    /// A list of integers, `default` if not given.
    pub fn i64_array_or(&mut self, name: &str, default: &[i64]) -> Result<Vec<i64>, RuntimeError> {
        let given = self.declare(
            name,
            ParamKind::IntegerArray,
            Some(ParamValue::IntegerArray(default.to_vec())),
            None,
        );
        match given {
            None => Ok(default.to_vec()),
            Some(ParamValue::IntegerArray(v)) => Ok(v.clone()),
            Some(ParamValue::StringArray(v)) if v.is_empty() => Ok(Vec::new()),
            Some(other) => Err(self.wrong_type(name, other, "integer_array")),
        }
    }

    /// A list of booleans, `default` if not given.
    pub fn bool_array_or(
        &mut self,
        name: &str,
        default: &[bool],
    ) -> Result<Vec<bool>, RuntimeError> {
        let given = self.declare(
            name,
            ParamKind::BoolArray,
            Some(ParamValue::BoolArray(default.to_vec())),
            None,
        );
        match given {
            None => Ok(default.to_vec()),
            Some(ParamValue::BoolArray(v)) => Ok(v.clone()),
            Some(ParamValue::StringArray(v)) if v.is_empty() => Ok(Vec::new()),
            Some(other) => Err(self.wrong_type(name, other, "bool_array")),
        }
    }

    /// A list of strings, `default` if not given.
    pub fn string_array_or(
        &mut self,
        name: &str,
        default: &[&str],
    ) -> Result<Vec<String>, RuntimeError> {
        let default: Vec<String> = default.iter().map(|s| (*s).to_owned()).collect();
        let given = self.declare(
            name,
            ParamKind::StringArray,
            Some(ParamValue::StringArray(default.clone())),
            None,
        );
        match given {
            None => Ok(default),
            Some(ParamValue::StringArray(v)) => Ok(v.clone()),
            Some(other) => Err(self.wrong_type(name, other, "string_array")),
        }
    }

    /// Ends taking: an error for the first (in name order) parameter that was given but
    /// never taken, with the known names and the closest one; else the declarations.
    pub fn finish(self) -> Result<ParamTable, RuntimeError> {
        let unknown = self
            .given
            .iter()
            .find(|(name, _)| !self.taken.contains(*name));
        if let Some((name, value)) = unknown {
            let known: Vec<&str> = self.declared.iter().map(|d| d.name.as_str()).collect();
            let closest = known
                .iter()
                .map(|k| (edit_distance(name, k), *k))
                .filter(|(d, k)| *d <= (k.len() / 3).max(2))
                .min()
                .map_or(String::new(), |(_, k)| format!(" (did you mean `{k}`?)"))
                .into_boxed_str();
            return Err(RuntimeError::ParamUnknown {
                node: self.node,
                name: name.to_owned(),
                value: value.to_arg_string(),
                known: if known.is_empty() {
                    "(none)".to_owned()
                } else {
                    known.join(", ")
                },
                closest,
            });
        }
        Ok(ParamTable {
            node: self.node,
            params: self.declared,
        })
    }
}

/// Levenshtein distance, for "did you mean" hints.
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut diagonal = row[0];
        row[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let above = row[j + 1];
            row[j + 1] = (diagonal + usize::from(ca != *cb))
                .min(above + 1)
                .min(row[j] + 1);
            diagonal = above;
        }
    }
    row[b.len()]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn many_wildcards_match_in_polynomial_time() {
        // The fuzz input that hung the recursive matcher: a node name key with 90 stars.
        let key = format!("/*//**r{}g*)#n", "*".repeat(90));
        let file = format!("{key}:\n  ros__parameters:\n    a: 1\n");
        let parsed = ParamsFile::parse(&file, Path::new("params.yaml")).unwrap();
        assert!(parsed.params_for("/left/marker_detector").is_empty());
        // And globs with many stars still match what they should.
        let long = "ab".repeat(200);
        assert!(glob_match(&format!("{}b", "*a*".repeat(40)), &long));
        assert!(!glob_match(&format!("{}c", "*a*".repeat(40)), &long));
        let name: Vec<&str> = std::iter::repeat_n("x", 60).collect();
        let mut key: Vec<&str> = std::iter::repeat_n("**", 30).collect();
        key.push("y");
        assert!(!tokens_match(&key, &name));
        key.pop();
        key.push("x");
        assert!(tokens_match(&key, &name));
    }

    #[test]
    fn glob_and_token_matching_follow_ros_wildcards() {
        assert!(tokens_match(&["**"], &[]));
        assert!(tokens_match(&["**", "det"], &["left", "det"]));
        assert!(tokens_match(&["**", "det"], &["det"]));
        assert!(!tokens_match(&["*", "det"], &["det"]));
        assert!(tokens_match(&["*", "det"], &["right", "det"]));
        assert!(glob_match("marker_*", "marker_detector"));
        assert!(!glob_match("marker_*", "segmentation"));
    }

    #[test]
    fn edit_distance_counts_single_edits() {
        assert_eq!(edit_distance("window_ms", "window_ms"), 0);
        assert_eq!(edit_distance("windw_ms", "window_ms"), 1);
        assert_eq!(edit_distance("", "abc"), 3);
    }
}
