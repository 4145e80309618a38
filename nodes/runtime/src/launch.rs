//! ROS 2 launch files in YAML, ROS names, and `--ros-args`.
//!
//! # Launch files
//! [`LaunchPlan::load`] reads the YAML frontend of `ros2 launch` and flattens it into
//! the nodes to start, each with its resolved name, namespace, parameters and remaps.
//! Nothing is started here; the live and replay shells take the plan.
//! ```yaml
//! launch:
//! - arg: {name: side, default: left, description: which camera}
//! - let: {name: frame, value: "$(var side)_optical"}
//! - include: {file: sensors.launch.yaml, arg: [{name: rate_hz, value: "30"}]}
//! - group:                                    # or {scoped: false, children: [...]}
//!   - push-ros-namespace: {namespace: "$(var side)"}   # or push_ros_namespace
//!   - set_remap: {from: events, to: /raw/events}       # for the nodes in this group
//!   - set_parameter: {name: frame_id, value: "$(var frame)"}
//!   - node:
//!       pkg: beeline_marker_detector
//!       exec: marker_detector
//!       name: marker_detector                 # default: the exec name
//!       namespace: cams                       # relative: under the pushed namespace
//!       param:
//!       - {from: "$(dirname)/params/detector.yaml"}
//!       - {name: window_ms, value: 0.5}
//!       - {name: ring, param: [{name: delay_ms, value: 55}]}  # → ring.delay_ms
//!       remap: [{from: markers, to: /left/markers}]
//!       args: "--verbose"                     # or a list
//!       output: screen
//! ```
//! Rules, as in `ros2 launch` unless marked *ours*:
//! - `arg` takes its value from the command line (`name:=value`), else from an
//!   enclosing `include`'s `arg`, else its `default`; with none of these it is an error
//!   naming the file and the arg. *Ours:* a command-line arg that no file declares is
//!   an error too (it is usually a typo).
//! - String values go through substitutions, then parameter values are read as YAML
//!   (`"3"` becomes the integer 3, as in launch_ros).
//! - Substitutions: `$(var name)`, `$(env NAME)` (an error if unset), `$(env NAME
//!   default)`, `$(optenv NAME [default])` (empty if unset), `$(dirname)` and
//!   `$(filename)` of the current launch file, `$(find-pkg-share pkg)`. They nest
//!   (`$(var $(var which))`). Any other `$(...)` is an error listing these.
//! - `$(find-pkg-share pkg)`: the caller's [`LaunchEnvironment::package_share`] first;
//!   [`LaunchPlan::load`] passes a lookup of `AMENT_PREFIX_PATH` (each prefix holding
//!   `share/ament_index/resource_index/packages/<pkg>`, like ament_index); otherwise
//!   an error naming the package.
//! - *Ours:* relative `include` files and params files (`from:`) are taken relative to
//!   the directory of the file that names them, not to the working directory.
//! - Groups are scoped by default: namespaces, `let`, `set_remap` and `set_parameter`
//!   made inside do not leak out; `scoped: false` lets them leak. An `include` sees the
//!   including scope (namespace, args) plus its own `arg`s; *ours:* nothing the
//!   included file sets leaks back.
//! - A node's parameters: its params files in order, then `set_parameter`s in scope,
//!   then its inline `param`s (*ours:* inline always wins, whatever the list order).
//!   Params-file sections are chosen for the node's fully qualified name (see
//!   [`crate::params::ParamsFile::params_for`]).
//! - A node's remaps: the `set_remap`s in scope, then its own; the first rule whose
//!   resolved `from` equals the resolved name applies (rcl's rule).
//! - Unknown actions and unknown fields are errors naming the file, the place
//!   (`launch[2].group[0].node`) and what is supported.
//!
//! # ROS names
//! [`resolve_topic`] applies the ROS 2 topic-name rules: `/x` is absolute, `x` becomes
//! `<namespace>/x`, `~/x` becomes `<namespace>/<node>/x`, `{node}` and `{ns}` are
//! replaced; tokens hold `[A-Za-z0-9_]` and do not start with a digit; no `//`, no
//! trailing `/`. Remaps are then applied to the resolved name. [`dds_topic_name`],
//! [`dds_type_name`] and [`dds_service_names`] give the DDS spellings that ROS 2 uses
//! on the wire (`rt/…`, `pkg::msg::dds_::Name_`, `rq/…Request`, `rr/…Reply`).
//!
//! # `--ros-args`
//! [`parse_ros_args`] reads a node's command line (`-p`/`--param`, `-r`/`--remap`,
//! `__node`, `__ns`, `--params-file`, `--log-level`), and [`NodeSpec::to_ros_args`]
//! writes one, so the live launcher and the node agree on the same format.

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Component, Path, PathBuf};

use serde_yaml::{Mapping, Value};

use crate::error::RuntimeError;
use crate::params::{yaml_scalar_or_text, yaml_text, ParamSet, ParamValue, ParamsFile};

// ---------------------------------------------------------------------------------
// The plan
// ---------------------------------------------------------------------------------

/// A topic (or service) remapping rule: names as written, resolved when applied.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Remap {
    pub from: String,
    pub to: String,
}

/// Where a node was declared: the launch file and its 1-based position among the
/// file's `node` actions in document order, plus the YAML path of the action.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NodeOrigin {
    pub file: PathBuf,
    pub index: usize,
    pub path: String,
}

impl fmt::Display for NodeOrigin {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}: node #{} ({})",
            self.file.display(),
            self.index,
            self.path
        )
    }
}

/// One node to start.
#[derive(Debug, Clone, PartialEq)]
pub struct NodeSpec {
    pub pkg: String,
    pub exec: String,
    /// The node name (defaults to `exec`).
    pub name: String,
    /// Absolute namespace, `/` for the root.
    pub namespace: String,
    pub params: ParamSet,
    pub remaps: Vec<Remap>,
    /// Extra non-ROS command-line arguments (`args:`), split at whitespace.
    pub args: Vec<String>,
    /// `output:` as written (`screen`, `log`, `both`), if given.
    pub output: Option<String>,
    pub origin: NodeOrigin,
}

impl NodeSpec {
    /// `/namespace/name`.
    pub fn fully_qualified_name(&self) -> String {
        join_namespace(&self.namespace, &self.name)
    }

    /// The node's command line after its own `args`: `--ros-args -r __node:=… -r
    /// __ns:=… -p name:=value … -r from:=to …`, readable by [`parse_ros_args`].
    pub fn to_ros_args(&self) -> Vec<String> {
        let mut out = vec![
            "--ros-args".to_owned(),
            "-r".to_owned(),
            format!("__node:={}", self.name),
            "-r".to_owned(),
            format!("__ns:={}", self.namespace),
        ];
        for (name, value) in self.params.iter() {
            out.push("-p".to_owned());
            out.push(format!("{name}:={}", value.to_arg_string()));
        }
        for remap in &self.remaps {
            out.push("-r".to_owned());
            out.push(format!("{}:={}", remap.from, remap.to));
        }
        out
    }
}

/// A launch argument as declared, with the value it took.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DeclaredArg {
    pub name: String,
    pub default: Option<String>,
    pub description: Option<String>,
    pub value: String,
    pub file: PathBuf,
}

/// Everything a launch file (with its includes) asks to start.
#[derive(Debug, Clone, PartialEq)]
pub struct LaunchPlan {
    pub nodes: Vec<NodeSpec>,
    /// Every `arg` met, in document order (an arg declared twice appears twice).
    pub args: Vec<DeclaredArg>,
}

/// What [`LaunchPlan::load_with`] may look at: command-line args, environment
/// variables, package share directories, and file contents.
pub struct LaunchEnvironment<'a> {
    /// `name:=value` pairs from the command line.
    pub args: &'a [(String, String)],
    pub env: &'a dyn Fn(&str) -> Option<String>,
    /// The share directory of a package, for `$(find-pkg-share pkg)`.
    pub package_share: &'a dyn Fn(&str) -> Option<PathBuf>,
    pub read_file: &'a dyn Fn(&Path) -> std::io::Result<String>,
}

impl LaunchPlan {
    /// Loads the launch file at `path` from the file system, with command-line `args`
    /// and the environment lookup `env` (the CLI passes `std::env::var`);
    /// `$(find-pkg-share)` searches `AMENT_PREFIX_PATH` from `env`.
    pub fn load(
        path: &Path,
        args: &[(String, String)],
        env: &dyn Fn(&str) -> Option<String>,
    ) -> Result<LaunchPlan, RuntimeError> {
        let package_share = |pkg: &str| ament_package_share(pkg, env);
        let read_file = |p: &Path| std::fs::read_to_string(p);
        // `$(dirname)` is an absolute directory in ROS 2; a relative launch path would
        // make it relative, and includes resolved against it would be joined twice.
        let absolute = std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf());
        LaunchPlan::load_with(
            &absolute,
            &LaunchEnvironment {
                args,
                env,
                package_share: &package_share,
                read_file: &read_file,
            },
        )
    }

    /// Loads the launch file at `path` with everything it may look at passed in.
    pub fn load_with(
        path: &Path,
        world: &LaunchEnvironment<'_>,
    ) -> Result<LaunchPlan, RuntimeError> {
        let mut loader = Loader {
            world,
            nodes: Vec::new(),
            declared: Vec::new(),
            include_stack: Vec::new(),
        };
        let mut scope = Scope {
            vars: world.args.iter().cloned().collect(),
            namespace: "/".to_owned(),
            remaps: Vec::new(),
            params: ParamSet::new(),
        };
        let top = normalize_path(path);
        let text = (world.read_file)(&top).map_err(|e| RuntimeError::io(&top, e))?;
        loader.load_text(&top, &text, &mut scope)?;
        for (name, _) in world.args {
            if !loader.declared.iter().any(|d| &d.name == name) {
                let mut declared: Vec<&str> =
                    loader.declared.iter().map(|d| d.name.as_str()).collect();
                declared.sort_unstable();
                declared.dedup();
                return Err(RuntimeError::LaunchUnknownArg {
                    file: top,
                    arg: name.clone(),
                    declared: if declared.is_empty() {
                        "(none)".to_owned()
                    } else {
                        declared.join(", ")
                    },
                });
            }
        }
        Ok(LaunchPlan {
            nodes: loader.nodes,
            args: loader.declared,
        })
    }
}

/// `$(find-pkg-share pkg)` the ament_index way: the first prefix of
/// `AMENT_PREFIX_PATH` that registers `pkg`, joined with `share/<pkg>`.
fn ament_package_share(pkg: &str, env: &dyn Fn(&str) -> Option<String>) -> Option<PathBuf> {
    let prefixes = env("AMENT_PREFIX_PATH")?;
    std::env::split_paths(&prefixes).find_map(|prefix| {
        let marker = prefix
            .join("share/ament_index/resource_index/packages")
            .join(pkg);
        marker.exists().then(|| prefix.join("share").join(pkg))
    })
}

/// Lexically removes `.` and `a/..` so include cycles are recognised.
fn normalize_path(path: &Path) -> PathBuf {
    let mut out = PathBuf::new();
    for c in path.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => {
                if !out.pop() {
                    out.push("..");
                }
            }
            other => out.push(other.as_os_str()),
        }
    }
    out
}

// ---------------------------------------------------------------------------------
// The loader
// ---------------------------------------------------------------------------------

#[derive(Clone)]
struct Scope {
    vars: BTreeMap<String, String>,
    namespace: String,
    remaps: Vec<Remap>,
    params: ParamSet,
}

struct FileCtx {
    path: PathBuf,
    dir: PathBuf,
    node_count: usize,
}

struct Loader<'w, 'a> {
    world: &'w LaunchEnvironment<'a>,
    nodes: Vec<NodeSpec>,
    declared: Vec<DeclaredArg>,
    include_stack: Vec<PathBuf>,
}

const ACTIONS: &str = "arg, let, node, include, group, push-ros-namespace (push_ros_namespace), set_remap (set-remap), set_parameter (set-parameter)";
const NODE_FIELDS: &[&str] = &[
    "pkg",
    "exec",
    "name",
    "namespace",
    "param",
    "remap",
    "args",
    "output",
];
const SUBSTITUTIONS: &str = "var, env, optenv, dirname, filename, find-pkg-share";

fn field_error(file: &FileCtx, at: &str, field: &str, problem: String) -> RuntimeError {
    RuntimeError::LaunchField {
        file: file.path.clone(),
        at: at.to_owned(),
        field: field.to_owned(),
        problem,
    }
}

/// The mapping of an action, checked against its allowed fields.
fn action_fields<'v>(
    file: &FileCtx,
    at: &str,
    value: &'v Value,
    allowed: &[&str],
) -> Result<&'v Mapping, RuntimeError> {
    let Value::Mapping(map) = value else {
        return Err(field_error(
            file,
            at,
            "",
            format!(
                "expected a map of fields ({}), found {}",
                allowed.join(", "),
                yaml_text(value)
            ),
        ));
    };
    for key in map.keys() {
        let known = key.as_str().is_some_and(|k| allowed.contains(&k));
        if !known {
            return Err(field_error(
                file,
                at,
                yaml_text(key).trim_matches('\''),
                format!("unknown field; supported: {}", allowed.join(", ")),
            ));
        }
    }
    Ok(map)
}

impl<'w, 'a> Loader<'w, 'a> {
    fn load_text(
        &mut self,
        path: &Path,
        text: &str,
        scope: &mut Scope,
    ) -> Result<(), RuntimeError> {
        let parse_error = |message: String| RuntimeError::LaunchParse {
            file: path.to_path_buf(),
            message,
        };
        let root: Value = serde_yaml::from_str(text).map_err(|e| parse_error(e.to_string()))?;
        let actions = match root.get("launch") {
            Some(Value::Sequence(actions)) => actions.clone(),
            Some(Value::Null) => Vec::new(),
            Some(other) => {
                return Err(parse_error(format!(
                    "`launch:` must be a list of actions, found {}",
                    yaml_text(other)
                )))
            }
            None => {
                return Err(parse_error(
                    "the file has no top-level `launch:` list".to_owned(),
                ))
            }
        };
        if let Value::Mapping(map) = &root {
            if map.len() != 1 {
                return Err(parse_error(
                    "only `launch:` may be at the top level".to_owned(),
                ));
            }
        }
        let mut file = FileCtx {
            path: path.to_path_buf(),
            dir: path.parent().map(Path::to_path_buf).unwrap_or_default(),
            node_count: 0,
        };
        self.include_stack.push(path.to_path_buf());
        let result = self.actions(&actions, "launch", scope, &mut file);
        self.include_stack.pop();
        result
    }

    fn actions(
        &mut self,
        actions: &[Value],
        at: &str,
        scope: &mut Scope,
        file: &mut FileCtx,
    ) -> Result<(), RuntimeError> {
        for (i, item) in actions.iter().enumerate() {
            let item_at = format!("{at}[{i}]");
            let (kind, body) = match item {
                Value::Mapping(m) if m.len() == 1 => match m.iter().next() {
                    Some((Value::String(k), v)) => (k.as_str(), v),
                    _ => return Err(self.unknown_action(file, &item_at, &yaml_text(item))),
                },
                other => return Err(self.unknown_action(file, &item_at, &yaml_text(other))),
            };
            let here = format!("{item_at}.{kind}");
            // `if:` / `unless:` on node, include and group, as in ROS 2 launch: the
            // action is taken when the condition is true (`true`/`1`) or false
            // (`false`/`0`) respectively.
            let conditional;
            let body = match (kind, body) {
                ("node" | "include" | "group", Value::Mapping(map))
                    if map.contains_key("if") || map.contains_key("unless") =>
                {
                    let mut rest = map.clone();
                    let mut take = true;
                    for (key, wanted) in [("if", true), ("unless", false)] {
                        if rest.contains_key(key) {
                            let text = self.required_string(map, key, &here, scope, file)?;
                            let value = match text.trim().to_ascii_lowercase().as_str() {
                                "true" | "1" => true,
                                "false" | "0" => false,
                                _ => {
                                    return Err(field_error(
                                        file,
                                        &here,
                                        key,
                                        format!("condition {text:?} is neither true/1 nor false/0"),
                                    ))
                                }
                            };
                            take &= value == wanted;
                            rest.remove(key);
                        }
                    }
                    if !take {
                        continue;
                    }
                    conditional = Value::Mapping(rest);
                    &conditional
                }
                _ => body,
            };
            match kind {
                "arg" => self.arg(body, &here, scope, file)?,
                "let" => {
                    let map = action_fields(file, &here, body, &["name", "value"])?;
                    let name = self.required_string(map, "name", &here, scope, file)?;
                    let value = self.required_string(map, "value", &here, scope, file)?;
                    scope.vars.insert(name, value);
                }
                "node" => self.node(body, &here, scope, file)?,
                "include" => self.include(body, &here, scope, file)?,
                "group" => self.group(body, &here, scope, file)?,
                "push-ros-namespace" | "push_ros_namespace" => {
                    let map = action_fields(file, &here, body, &["namespace"])?;
                    let ns = self.required_string(map, "namespace", &here, scope, file)?;
                    let joined = push_namespace(&scope.namespace, &ns);
                    validate_namespace(&joined)
                        .map_err(|e| field_error(file, &here, "namespace", e.to_string()))?;
                    scope.namespace = joined;
                }
                "set_remap" | "set-remap" => {
                    let map = action_fields(file, &here, body, &["from", "to"])?;
                    let remap = self.remap(map, &here, "", scope, file)?;
                    scope.remaps.push(remap);
                }
                "set_parameter" | "set-parameter" => {
                    let map = action_fields(file, &here, body, &["name", "value"])?;
                    let name = self.required_string(map, "name", &here, scope, file)?;
                    let value = self.param_value(map, &name, &here, scope, file)?;
                    scope.params.insert(name, value);
                }
                other => return Err(self.unknown_action(file, &item_at, other)),
            }
        }
        Ok(())
    }

    fn unknown_action(&self, file: &FileCtx, at: &str, action: &str) -> RuntimeError {
        RuntimeError::LaunchUnknownAction {
            file: file.path.clone(),
            at: at.to_owned(),
            action: action.to_owned(),
            known: ACTIONS.to_owned(),
        }
    }

    fn arg(
        &mut self,
        body: &Value,
        at: &str,
        scope: &mut Scope,
        file: &FileCtx,
    ) -> Result<(), RuntimeError> {
        let map = action_fields(file, at, body, &["name", "default", "description"])?;
        let name = self.required_string(map, "name", at, scope, file)?;
        let default = self.optional_string(map, "default", at, scope, file)?;
        let description = self.optional_string(map, "description", at, scope, file)?;
        let value = match scope.vars.get(&name).cloned().or_else(|| default.clone()) {
            Some(v) => v,
            None => {
                return Err(RuntimeError::LaunchMissingArg {
                    file: file.path.clone(),
                    arg: name,
                    description: description.map_or(String::new(), |d| format!(" ({d})")),
                })
            }
        };
        scope.vars.insert(name.clone(), value.clone());
        self.declared.push(DeclaredArg {
            name,
            default,
            description,
            value,
            file: file.path.clone(),
        });
        Ok(())
    }

    fn group(
        &mut self,
        body: &Value,
        at: &str,
        scope: &mut Scope,
        file: &mut FileCtx,
    ) -> Result<(), RuntimeError> {
        let (children, scoped) = match body {
            Value::Sequence(children) => (children.clone(), true),
            Value::Mapping(_) => {
                let map = action_fields(file, at, body, &["scoped", "children"])?;
                let scoped = match map.get("scoped") {
                    None => true,
                    Some(Value::Bool(b)) => *b,
                    Some(Value::String(s)) => match self.substitute(s, at, scope, file)?.as_str() {
                        "true" | "True" => true,
                        "false" | "False" => false,
                        other => {
                            return Err(field_error(
                                file,
                                at,
                                "scoped",
                                format!("expected true or false, found '{other}'"),
                            ))
                        }
                    },
                    Some(other) => {
                        return Err(field_error(
                            file,
                            at,
                            "scoped",
                            format!("expected true or false, found {}", yaml_text(other)),
                        ))
                    }
                };
                match map.get("children") {
                    Some(Value::Sequence(c)) => (c.clone(), scoped),
                    Some(other) => {
                        return Err(field_error(
                            file,
                            at,
                            "children",
                            format!("expected a list of actions, found {}", yaml_text(other)),
                        ))
                    }
                    None => {
                        return Err(field_error(
                            file,
                            at,
                            "children",
                            "missing: a group needs a list of actions".to_owned(),
                        ))
                    }
                }
            }
            other => {
                return Err(field_error(
                    file,
                    at,
                    "",
                    format!(
                        "expected a list of actions or {{scoped, children}}, found {}",
                        yaml_text(other)
                    ),
                ))
            }
        };
        if scoped {
            let mut inner = scope.clone();
            self.actions(&children, at, &mut inner, file)
        } else {
            self.actions(&children, at, scope, file)
        }
    }

    fn include(
        &mut self,
        body: &Value,
        at: &str,
        scope: &mut Scope,
        file: &FileCtx,
    ) -> Result<(), RuntimeError> {
        let map = action_fields(file, at, body, &["file", "arg"])?;
        let target = self.required_string(map, "file", at, scope, file)?;
        let target = normalize_path(&file.dir.join(target));
        let mut inner = scope.clone();
        match map.get("arg") {
            None => {}
            Some(Value::Sequence(args)) => {
                for (i, a) in args.iter().enumerate() {
                    let arg_at = format!("{at}.arg[{i}]");
                    let Value::Mapping(_) = a else {
                        return Err(field_error(
                            file,
                            &arg_at,
                            "",
                            format!("expected {{name, value}}, found {}", yaml_text(a)),
                        ));
                    };
                    let amap = action_fields(file, &arg_at, a, &["name", "value"])?;
                    let name = self.required_string(amap, "name", &arg_at, scope, file)?;
                    // An empty value is a value (ROS 2 launch passes it on): the pipeline
                    // gives a camera include `raw: ""` when its events come from a bag.
                    let value = self
                        .optional_string(amap, "value", &arg_at, scope, file)?
                        .ok_or_else(|| {
                            field_error(file, &arg_at, "value", "missing (required)".to_owned())
                        })?;
                    inner.vars.insert(name, value);
                }
            }
            Some(other) => {
                return Err(field_error(
                    file,
                    at,
                    "arg",
                    format!(
                        "expected a list of {{name, value}}, found {}",
                        yaml_text(other)
                    ),
                ))
            }
        }
        if self.include_stack.contains(&target) {
            let mut chain: Vec<String> = self
                .include_stack
                .iter()
                .map(|p| p.display().to_string())
                .collect();
            chain.push(target.display().to_string());
            return Err(RuntimeError::LaunchIncludeCycle {
                chain: chain.join(" -> "),
            });
        }
        let text =
            (self.world.read_file)(&target).map_err(|source| RuntimeError::LaunchFileMissing {
                file: file.path.clone(),
                at: at.to_owned(),
                what: "included launch file",
                missing: target.clone(),
                source,
            })?;
        self.load_text(&target, &text, &mut inner)
    }

    fn node(
        &mut self,
        body: &Value,
        at: &str,
        scope: &Scope,
        file: &mut FileCtx,
    ) -> Result<(), RuntimeError> {
        file.node_count += 1;
        let index = file.node_count;
        let node_at = format!("node #{index} ({at})");
        let map = action_fields(file, &node_at, body, NODE_FIELDS)?;
        let pkg = self.required_string(map, "pkg", &node_at, scope, file)?;
        let exec = self.required_string(map, "exec", &node_at, scope, file)?;
        let name = self
            .optional_string(map, "name", &node_at, scope, file)?
            .unwrap_or_else(|| exec.clone());
        let node_at = format!("node #{index} `{name}` ({at})");
        validate_node_name(&name)
            .map_err(|e| field_error(file, &node_at, "name", e.to_string()))?;
        let namespace = match self.optional_string(map, "namespace", &node_at, scope, file)? {
            Some(ns) => push_namespace(&scope.namespace, &ns),
            None => scope.namespace.clone(),
        };
        validate_namespace(&namespace)
            .map_err(|e| field_error(file, &node_at, "namespace", e.to_string()))?;
        let fqn = join_namespace(&namespace, &name);

        let mut remaps = scope.remaps.clone();
        match map.get("remap") {
            None => {}
            Some(Value::Sequence(rules)) => {
                for (i, rule) in rules.iter().enumerate() {
                    let rule_map =
                        action_fields(file, &node_at, rule, &["from", "to"]).map_err(|_| {
                            field_error(
                                file,
                                &node_at,
                                &format!("remap[{i}]"),
                                format!("expected {{from, to}}, found {}", yaml_text(rule)),
                            )
                        })?;
                    remaps.push(self.remap(
                        rule_map,
                        &node_at,
                        &format!("remap[{i}]."),
                        scope,
                        file,
                    )?);
                }
            }
            Some(other) => {
                return Err(field_error(
                    file,
                    &node_at,
                    "remap",
                    format!(
                        "expected a list of {{from, to}}, found {}",
                        yaml_text(other)
                    ),
                ))
            }
        }

        let mut file_params = ParamSet::new();
        let mut inline = ParamSet::new();
        match map.get("param") {
            None => {}
            Some(Value::Sequence(entries)) => self.node_params(
                entries,
                "",
                &node_at,
                "param",
                &fqn,
                scope,
                file,
                &mut file_params,
                &mut inline,
            )?,
            Some(other) => {
                return Err(field_error(
                    file,
                    &node_at,
                    "param",
                    format!(
                        "expected a list of {{name, value}} or {{from}}, found {}",
                        yaml_text(other)
                    ),
                ))
            }
        }
        let mut params = file_params;
        params.merge_from(&scope.params);
        params.merge_from(&inline);

        let args = match map.get("args") {
            None => Vec::new(),
            Some(Value::String(s)) => self
                .substitute(s, &node_at, scope, file)?
                .split_whitespace()
                .map(str::to_owned)
                .collect(),
            Some(Value::Sequence(items)) => {
                let mut out = Vec::new();
                for item in items {
                    let text = scalar_text(item).ok_or_else(|| {
                        field_error(
                            file,
                            &node_at,
                            "args",
                            format!("expected text, found {}", yaml_text(item)),
                        )
                    })?;
                    out.push(self.substitute(&text, &node_at, scope, file)?);
                }
                out
            }
            Some(other) => {
                return Err(field_error(
                    file,
                    &node_at,
                    "args",
                    format!("expected text or a list, found {}", yaml_text(other)),
                ))
            }
        };
        let output = self.optional_string(map, "output", &node_at, scope, file)?;
        self.nodes.push(NodeSpec {
            pkg,
            exec,
            name,
            namespace,
            params,
            remaps,
            args,
            output,
            origin: NodeOrigin {
                file: file.path.clone(),
                index,
                path: at.to_owned(),
            },
        });
        Ok(())
    }

    #[allow(clippy::too_many_arguments)]
    fn node_params(
        &mut self,
        entries: &[Value],
        prefix: &str,
        node_at: &str,
        field: &str,
        fqn: &str,
        scope: &Scope,
        file: &FileCtx,
        file_params: &mut ParamSet,
        inline: &mut ParamSet,
    ) -> Result<(), RuntimeError> {
        for (i, entry) in entries.iter().enumerate() {
            let entry_field = format!("{field}[{i}]");
            let Value::Mapping(map) = entry else {
                return Err(field_error(
                    file,
                    node_at,
                    &entry_field,
                    format!(
                        "expected {{name, value}} or {{from}}, found {}",
                        yaml_text(entry)
                    ),
                ));
            };
            if map.contains_key("from") {
                let map = action_fields(file, node_at, entry, &["from"]).map_err(|_| {
                    field_error(
                        file,
                        node_at,
                        &entry_field,
                        "`from` stands alone: {from: params.yaml}".to_owned(),
                    )
                })?;
                let from = self.required_string(map, "from", node_at, scope, file)?;
                let path = normalize_path(&file.dir.join(from));
                let text = (self.world.read_file)(&path).map_err(|source| {
                    RuntimeError::LaunchFileMissing {
                        file: file.path.clone(),
                        at: format!("{node_at} {entry_field}.from"),
                        what: "params file",
                        missing: path.clone(),
                        source,
                    }
                })?;
                let params_file = ParamsFile::parse(&text, &path)?;
                file_params.merge_from(&params_file.params_for(fqn));
                continue;
            }
            let name = match map.get("name") {
                Some(v) => {
                    let text = scalar_text(v).ok_or_else(|| {
                        field_error(
                            file,
                            node_at,
                            &format!("{entry_field}.name"),
                            format!("expected text, found {}", yaml_text(v)),
                        )
                    })?;
                    self.substitute(&text, node_at, scope, file)?
                }
                None => {
                    return Err(field_error(
                        file,
                        node_at,
                        &format!("{entry_field}.name"),
                        "missing".to_owned(),
                    ))
                }
            };
            let full = if prefix.is_empty() {
                name.clone()
            } else {
                format!("{prefix}.{name}")
            };
            if name.is_empty() {
                return Err(field_error(
                    file,
                    node_at,
                    &format!("{entry_field}.name"),
                    "empty parameter name".to_owned(),
                ));
            }
            match (map.get("value"), map.get("param")) {
                (Some(_), None) => {
                    action_fields(file, node_at, entry, &["name", "value"])
                        .map_err(|e| field_error(file, node_at, &entry_field, e.to_string()))?;
                    let value = self.param_value(map, &full, node_at, scope, file)?;
                    inline.insert(full, value);
                }
                (None, Some(Value::Sequence(nested))) => self.node_params(
                    nested,
                    &full,
                    node_at,
                    &format!("{entry_field}.param"),
                    fqn,
                    scope,
                    file,
                    file_params,
                    inline,
                )?,
                _ => {
                    return Err(field_error(
                        file,
                        node_at,
                        &entry_field,
                        "needs exactly one of `value` or a nested `param` list".to_owned(),
                    ))
                }
            }
        }
        Ok(())
    }

    fn param_value(
        &self,
        map: &Mapping,
        name: &str,
        at: &str,
        scope: &Scope,
        file: &FileCtx,
    ) -> Result<ParamValue, RuntimeError> {
        let raw = map.get("value").unwrap_or(&Value::Null);
        let substituted = match raw {
            Value::String(s) => yaml_scalar_or_text(&self.substitute(s, at, scope, file)?),
            Value::Sequence(items) => {
                let mut out = Vec::with_capacity(items.len());
                for item in items {
                    out.push(match item {
                        Value::String(s) => {
                            yaml_scalar_or_text(&self.substitute(s, at, scope, file)?)
                        }
                        other => other.clone(),
                    });
                }
                Value::Sequence(out)
            }
            other => other.clone(),
        };
        ParamValue::from_yaml(name, &substituted)
            .map_err(|e| field_error(file, at, &format!("param `{name}`"), e.to_string()))
    }

    fn remap(
        &self,
        map: &Mapping,
        at: &str,
        field_prefix: &str,
        scope: &Scope,
        file: &FileCtx,
    ) -> Result<Remap, RuntimeError> {
        let mut ends = Vec::with_capacity(2);
        for end in ["from", "to"] {
            let field = format!("{field_prefix}{end}");
            let value = self
                .optional_string(map, end, at, scope, file)?
                .unwrap_or_default();
            validate_topic_name(&value)
                .map_err(|e| field_error(file, at, &field, format!("bad remap: {e}")))?;
            ends.push(value);
        }
        let to = ends.pop().unwrap_or_default();
        let from = ends.pop().unwrap_or_default();
        Ok(Remap { from, to })
    }

    fn optional_string(
        &self,
        map: &Mapping,
        key: &str,
        at: &str,
        scope: &Scope,
        file: &FileCtx,
    ) -> Result<Option<String>, RuntimeError> {
        match map.get(key) {
            None | Some(Value::Null) => Ok(None),
            Some(v) => {
                let text = scalar_text(v).ok_or_else(|| {
                    field_error(
                        file,
                        at,
                        key,
                        format!("expected text, found {}", yaml_text(v)),
                    )
                })?;
                self.substitute(&text, at, scope, file).map(Some)
            }
        }
    }

    fn required_string(
        &self,
        map: &Mapping,
        key: &str,
        at: &str,
        scope: &Scope,
        file: &FileCtx,
    ) -> Result<String, RuntimeError> {
        match self.optional_string(map, key, at, scope, file)? {
            Some(s) if !s.is_empty() => Ok(s),
            Some(_) => Err(field_error(file, at, key, "is empty".to_owned())),
            None => Err(field_error(file, at, key, "missing (required)".to_owned())),
        }
    }

    /// Replaces every `$(...)` in `text`, innermost first.
    fn substitute(
        &self,
        text: &str,
        at: &str,
        scope: &Scope,
        file: &FileCtx,
    ) -> Result<String, RuntimeError> {
        let error = |problem: String| RuntimeError::LaunchSubstitution {
            file: file.path.clone(),
            at: at.to_owned(),
            text: text.to_owned(),
            problem,
        };
        let mut out = String::with_capacity(text.len());
        let mut rest = text;
        while let Some(start) = rest.find("$(") {
            out.push_str(&rest[..start]);
            let body_start = start + 2;
            let mut depth = 1usize;
            let mut end = None;
            let bytes = rest.as_bytes();
            let mut i = body_start;
            while i < bytes.len() {
                if bytes[i] == b'$' && bytes.get(i + 1) == Some(&b'(') {
                    depth += 1;
                    i += 2;
                    continue;
                }
                if bytes[i] == b')' {
                    depth -= 1;
                    if depth == 0 {
                        end = Some(i);
                        break;
                    }
                }
                i += 1;
            }
            let end = end.ok_or_else(|| error("`$(` without a closing `)`".to_owned()))?;
            let body = self.substitute(&rest[body_start..end], at, scope, file)?;
            out.push_str(
                &self
                    .one_substitution(body.trim(), scope, file)
                    .map_err(error)?,
            );
            rest = &rest[end + 1..];
        }
        out.push_str(rest);
        Ok(out)
    }

    fn one_substitution(
        &self,
        body: &str,
        scope: &Scope,
        file: &FileCtx,
    ) -> Result<String, String> {
        let (kind, args) = body
            .split_once(char::is_whitespace)
            .map_or((body, ""), |(k, a)| (k, a.trim()));
        let (first, default) = match args.split_once(char::is_whitespace) {
            Some((first, default)) => (first, Some(unquote(default.trim()))),
            None => (args, None),
        };
        let need_one = |what: &str| -> Result<(), String> {
            if first.is_empty() || default.is_some() {
                Err(format!("`$({kind} ...)` takes exactly one {what}"))
            } else {
                Ok(())
            }
        };
        match kind {
            "var" => {
                need_one("launch argument name")?;
                scope.vars.get(first).cloned().ok_or_else(|| {
                    let known: Vec<&str> = scope.vars.keys().map(String::as_str).collect();
                    format!(
                        "launch argument `{first}` is not defined here (defined: {})",
                        if known.is_empty() {
                            "none".to_owned()
                        } else {
                            known.join(", ")
                        }
                    )
                })
            }
            "env" | "optenv" => {
                if first.is_empty() {
                    return Err(format!("`$({kind} NAME [default])` needs a variable name"));
                }
                match ((self.world.env)(first), default, kind) {
                    (Some(v), _, _) => Ok(v),
                    (None, Some(d), _) => Ok(d),
                    (None, None, "optenv") => Ok(String::new()),
                    (None, None, _) => Err(format!(
                        "environment variable `{first}` is not set (give a default: `$(env {first} value)`)"
                    )),
                }
            }
            "dirname" | "filename" if args.is_empty() => Ok(if kind == "dirname" {
                file.dir.display().to_string()
            } else {
                file.path.display().to_string()
            }),
            "dirname" | "filename" => Err(format!("`$({kind})` takes no arguments")),
            "find-pkg-share" => {
                need_one("package name")?;
                (self.world.package_share)(first)
                    .map(|p| p.display().to_string())
                    .ok_or_else(|| format!("package `{first}` not found (not given by the launcher, not in AMENT_PREFIX_PATH)"))
            }
            other => Err(format!(
                "unknown substitution `{other}`; supported: {SUBSTITUTIONS}"
            )),
        }
    }
}

fn unquote(s: &str) -> String {
    for q in ['\'', '"'] {
        if let Some(inner) = s.strip_prefix(q).and_then(|r| r.strip_suffix(q)) {
            return inner.to_owned();
        }
    }
    s.to_owned()
}

/// Text of a scalar YAML value (numbers and booleans as written), `None` otherwise.
fn scalar_text(value: &Value) -> Option<String> {
    match value {
        Value::String(s) => Some(s.clone()),
        Value::Number(n) => Some(n.to_string()),
        Value::Bool(b) => Some(b.to_string()),
        _ => None,
    }
}

// ---------------------------------------------------------------------------------
// ROS names
// ---------------------------------------------------------------------------------

fn name_error(name: &str, kind: &'static str, problem: impl Into<String>) -> RuntimeError {
    RuntimeError::RosName {
        name: name.to_owned(),
        kind,
        problem: problem.into(),
    }
}

fn check_token(name: &str, kind: &'static str, token: &str) -> Result<(), RuntimeError> {
    if token.is_empty() {
        return Err(name_error(
            name,
            kind,
            "contains an empty token (`//` or a trailing `/`)",
        ));
    }
    if token.starts_with(|c: char| c.is_ascii_digit()) {
        return Err(name_error(
            name,
            kind,
            format!("token `{token}` starts with a digit"),
        ));
    }
    if let Some(c) = token
        .chars()
        .find(|c| !(c.is_ascii_alphanumeric() || *c == '_'))
    {
        return Err(name_error(
            name,
            kind,
            format!("character `{c}` is not allowed (only A-Z, a-z, 0-9, _ and /)"),
        ));
    }
    Ok(())
}

/// A node name: `[A-Za-z_][A-Za-z0-9_]*`.
pub fn validate_node_name(name: &str) -> Result<(), RuntimeError> {
    if name.is_empty() {
        return Err(name_error(name, "node name", "is empty"));
    }
    if name.contains('/') {
        return Err(name_error(
            name,
            "node name",
            "must not contain `/` (use a namespace)",
        ));
    }
    check_token(name, "node name", name)
}

/// An absolute namespace: `/` or `/a/b` with valid tokens.
pub fn validate_namespace(namespace: &str) -> Result<(), RuntimeError> {
    if namespace == "/" {
        return Ok(());
    }
    let Some(rest) = namespace.strip_prefix('/') else {
        return Err(name_error(
            namespace,
            "namespace",
            "must be absolute (start with `/`)",
        ));
    };
    rest.split('/')
        .try_for_each(|t| check_token(namespace, "namespace", t))
}

/// A topic or service name as written (before resolution): absolute, relative, or
/// private (`~`, `~/x`), with optional `{node}` / `{ns}` / `{namespace}` substitutions.
pub fn validate_topic_name(name: &str) -> Result<(), RuntimeError> {
    const KIND: &str = "topic name";
    if name.is_empty() {
        return Err(name_error(name, KIND, "is empty"));
    }
    if name == "~" {
        return Ok(());
    }
    let body = if let Some(rest) = name.strip_prefix('~') {
        rest.strip_prefix('/')
            .ok_or_else(|| name_error(name, KIND, "`~` must be followed by `/`"))?
    } else {
        name.strip_prefix('/').unwrap_or(name)
    };
    if name.len() > 1 && name.ends_with('/') {
        return Err(name_error(name, KIND, "must not end with `/`"));
    }
    if name == "/" {
        return Err(name_error(
            name,
            KIND,
            "`/` alone is a namespace, not a topic",
        ));
    }
    for token in body.split('/') {
        let plain = match token.strip_prefix('{').and_then(|t| t.strip_suffix('}')) {
            Some(sub @ ("node" | "ns" | "namespace")) => sub,
            Some(other) => {
                return Err(name_error(
                    name,
                    KIND,
                    format!(
                    "unknown substitution `{{{other}}}` (known: {{node}}, {{ns}}, {{namespace}})"
                ),
                ))
            }
            None => token,
        };
        if plain.contains('~') {
            return Err(name_error(
                name,
                KIND,
                "`~` is only allowed as the first character",
            ));
        }
        check_token(name, KIND, plain)?;
    }
    Ok(())
}

/// `base` joined with `name` (`/` + `x` → `/x`, `/a` + `x` → `/a/x`).
pub fn join_namespace(base: &str, name: &str) -> String {
    if base.ends_with('/') {
        format!("{base}{name}")
    } else {
        format!("{base}/{name}")
    }
}

/// A namespace pushed inside `current`: absolute replaces, relative appends, empty
/// keeps `current`. Trailing slashes are dropped.
fn push_namespace(current: &str, pushed: &str) -> String {
    let pushed = pushed.trim_end_matches('/');
    if pushed.is_empty() {
        current.to_owned()
    } else if pushed.starts_with('/') {
        pushed.to_owned()
    } else {
        join_namespace(current, pushed)
    }
}

fn expand_name(name: &str, namespace: &str, node_name: &str) -> Result<String, RuntimeError> {
    validate_topic_name(name)?;
    let node_fqn = join_namespace(namespace, node_name);
    let substituted = name
        .replace("{node}", node_name)
        .replace("{namespace}", namespace.trim_start_matches('/'))
        .replace("{ns}", namespace.trim_start_matches('/'));
    let resolved = if substituted == "~" {
        node_fqn
    } else if let Some(private) = substituted.strip_prefix("~/") {
        join_namespace(&node_fqn, private)
    } else if substituted.starts_with('/') {
        substituted
    } else {
        join_namespace(namespace, &substituted)
    };
    // `{ns}` in the root namespace leaves an empty token behind; squash it.
    let mut cleaned = String::with_capacity(resolved.len());
    for c in resolved.chars() {
        if !(c == '/' && cleaned.ends_with('/')) {
            cleaned.push(c);
        }
    }
    validate_topic_name(&cleaned)?;
    Ok(cleaned)
}

/// The fully qualified name of topic `name` for the node `node_name` in `namespace`,
/// after `remaps` (the first rule whose resolved `from` equals the resolved name wins;
/// rules for `__node` / `__ns` are skipped).
pub fn resolve_topic(
    name: &str,
    namespace: &str,
    node_name: &str,
    remaps: &[Remap],
) -> Result<String, RuntimeError> {
    validate_namespace(namespace)?;
    validate_node_name(node_name)?;
    let resolved = expand_name(name, namespace, node_name)?;
    for remap in remaps.iter().filter(|r| !r.from.starts_with("__")) {
        if expand_name(&remap.from, namespace, node_name)? == resolved {
            return expand_name(&remap.to, namespace, node_name);
        }
    }
    Ok(resolved)
}

/// The DDS topic of a resolved ROS topic: `/left/events` → `rt/left/events`.
pub fn dds_topic_name(resolved_topic: &str) -> Result<String, RuntimeError> {
    if !resolved_topic.starts_with('/') {
        return Err(name_error(
            resolved_topic,
            "topic name",
            "must be resolved (absolute) first",
        ));
    }
    validate_topic_name(resolved_topic)?;
    Ok(format!("rt{resolved_topic}"))
}

fn split_interface_type<'t>(
    ros_type: &'t str,
    expected_kind: &str,
) -> Result<(&'t str, &'t str), RuntimeError> {
    let parts: Vec<&str> = ros_type.split('/').collect();
    let [pkg, kind, name] = parts.as_slice() else {
        return Err(name_error(
            ros_type,
            "type name",
            format!("expected `package/{expected_kind}/Name`"),
        ));
    };
    if *kind != expected_kind {
        return Err(name_error(
            ros_type,
            "type name",
            format!("expected `package/{expected_kind}/Name`, found `{kind}`"),
        ));
    }
    check_token(ros_type, "type name", pkg)?;
    check_token(ros_type, "type name", name)?;
    Ok((pkg, name))
}

/// The DDS type name of a ROS message type: `sensor_msgs/msg/CameraInfo` →
/// `sensor_msgs::msg::dds_::CameraInfo_`.
pub fn dds_type_name(ros_type: &str) -> Result<String, RuntimeError> {
    let (pkg, name) = split_interface_type(ros_type, "msg")?;
    Ok(format!("{pkg}::msg::dds_::{name}_"))
}

/// DDS topics and types of a ROS 2 service.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DdsServiceNames {
    /// `rq/<service>Request`
    pub request_topic: String,
    /// `rr/<service>Reply`
    pub reply_topic: String,
    /// `pkg::srv::dds_::Name_Request_`
    pub request_type: String,
    /// `pkg::srv::dds_::Name_Response_`
    pub response_type: String,
}

/// The DDS names of the resolved service `resolved_service` of type `pkg/srv/Name`.
pub fn dds_service_names(
    resolved_service: &str,
    srv_type: &str,
) -> Result<DdsServiceNames, RuntimeError> {
    if !resolved_service.starts_with('/') {
        return Err(name_error(
            resolved_service,
            "service name",
            "must be resolved (absolute) first",
        ));
    }
    validate_topic_name(resolved_service)?;
    let (pkg, name) = split_interface_type(srv_type, "srv")?;
    Ok(DdsServiceNames {
        request_topic: format!("rq{resolved_service}Request"),
        reply_topic: format!("rr{resolved_service}Reply"),
        request_type: format!("{pkg}::srv::dds_::{name}_Request_"),
        response_type: format!("{pkg}::srv::dds_::{name}_Response_"),
    })
}

// ---------------------------------------------------------------------------------
// --ros-args
// ---------------------------------------------------------------------------------

/// What a node's `--ros-args` said.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RosArgs {
    /// `-p name:=value`, later wins.
    pub params: ParamSet,
    /// `-r from:=to`, in order (without `__node` / `__ns`).
    pub remaps: Vec<Remap>,
    /// `-r __node:=name`
    pub node_name: Option<String>,
    /// `-r __ns:=/namespace`
    pub namespace: Option<String>,
    /// `--params-file F`, in order.
    pub params_files: Vec<PathBuf>,
    /// `--log-level L` values, in order.
    pub log_levels: Vec<String>,
    /// Arguments outside `--ros-args` sections, for the program itself.
    pub user_args: Vec<String>,
    /// Accepted ROS options that only concern rcl logging or security, kept verbatim.
    pub ignored: Vec<String>,
}

impl RosArgs {
    /// The parameters for node `node_fqn`: every `--params-file` (read with
    /// `read_file`, sections chosen for `node_fqn`) in order, then the `-p` values.
    pub fn node_params(
        &self,
        node_fqn: &str,
        read_file: &dyn Fn(&Path) -> std::io::Result<String>,
    ) -> Result<ParamSet, RuntimeError> {
        let mut out = ParamSet::new();
        for path in &self.params_files {
            let text = read_file(path).map_err(|e| RuntimeError::io(path, e))?;
            out.merge_from(&ParamsFile::parse(&text, path)?.params_for(node_fqn));
        }
        out.merge_from(&self.params);
        Ok(out)
    }
}

const FLAG_ONLY_OPTIONS: &[&str] = &[
    "--enable-rosout-logs",
    "--disable-rosout-logs",
    "--enable-stdout-logs",
    "--disable-stdout-logs",
    "--enable-external-lib-logs",
    "--disable-external-lib-logs",
];
const VALUE_OPTIONS: &[&str] = &["--log-config-file", "--log-file-name", "-e", "--enclave"];

/// Parses a node's command line (without the program name). A `--ros-args` starts a
/// ROS section, `--` ends it; another `--ros-args` starts a new one.
pub fn parse_ros_args(args: &[String]) -> Result<RosArgs, RuntimeError> {
    let mut out = RosArgs::default();
    let mut in_ros = false;
    let mut i = 0;
    let bad = |index: usize, problem: String| RuntimeError::RosArgs {
        index,
        arg: args.get(index).cloned().unwrap_or_default(),
        problem,
    };
    while i < args.len() {
        let arg = args[i].as_str();
        if arg == "--ros-args" {
            in_ros = true;
            i += 1;
            continue;
        }
        if !in_ros {
            out.user_args.push(arg.to_owned());
            i += 1;
            continue;
        }
        if arg == "--" {
            in_ros = false;
            i += 1;
            continue;
        }
        let value_of = |i: usize| -> Result<&String, RuntimeError> {
            args.get(i + 1)
                .filter(|v| !v.starts_with("--"))
                .ok_or_else(|| bad(i, "expects a value after it".to_owned()))
        };
        match arg {
            "-p" | "--param" => {
                let rule = value_of(i)?;
                let (name, value) = rule
                    .split_once(":=")
                    .ok_or_else(|| bad(i + 1, "expected `name:=value`".to_owned()))?;
                if name.is_empty() || name.contains(':') {
                    return Err(bad(i + 1, format!("bad parameter name `{name}` (node-targeted `node:name:=value` is not supported)")));
                }
                let value = ParamValue::parse(name, value)?;
                out.params.insert(name, value);
                i += 2;
            }
            "-r" | "--remap" => {
                let rule = value_of(i)?;
                let (from, to) = rule
                    .split_once(":=")
                    .ok_or_else(|| bad(i + 1, "expected `from:=to`".to_owned()))?;
                match from {
                    "__node" | "__name" => {
                        validate_node_name(to).map_err(|e| bad(i + 1, e.to_string()))?;
                        out.node_name = Some(to.to_owned());
                    }
                    "__ns" => {
                        validate_namespace(to).map_err(|e| bad(i + 1, e.to_string()))?;
                        out.namespace = Some(to.to_owned());
                    }
                    _ => {
                        if from.contains(':') {
                            return Err(bad(i + 1, "node-targeted remaps (`node:from:=to`) are not supported".to_owned()));
                        }
                        for end in [from, to] {
                            validate_topic_name(end).map_err(|e| bad(i + 1, format!("bad remap: {e}")))?;
                        }
                        out.remaps.push(Remap {
                            from: from.to_owned(),
                            to: to.to_owned(),
                        });
                    }
                }
                i += 2;
            }
            "--params-file" => {
                out.params_files.push(PathBuf::from(value_of(i)?));
                i += 2;
            }
            "--log-level" => {
                out.log_levels.push(value_of(i)?.clone());
                i += 2;
            }
            flag if FLAG_ONLY_OPTIONS.contains(&flag) => {
                out.ignored.push(flag.to_owned());
                i += 1;
            }
            option if VALUE_OPTIONS.contains(&option) => {
                out.ignored.push(option.to_owned());
                out.ignored.push(value_of(i)?.clone());
                i += 2;
            }
            other => {
                return Err(bad(
                    i,
                    format!("unknown ROS argument `{other}`; supported: -p/--param, -r/--remap, --params-file, --log-level, --, and rcl logging flags"),
                ))
            }
        }
    }
    Ok(out)
}
