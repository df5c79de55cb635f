//! `hydro.Scenario`: a [`Scenario`] shared between the Python object and
//! every view taken from it, with attribute access mirroring the TOML tables
//! and keys.
//!
//! The scenario lives once, behind `Arc<Mutex<..>>`, as a [`Doc`]: the
//! typed [`Scenario`] and its parsed document (the `toml::Value` it
//! serialises to), kept side by side. `s.gains` is a [`PyScenarioTable`]
//! holding that root and the path `gains`.
//!
//! - A read (`s.gains.k1`, `s.sim.ts_s`) walks the document to the key and
//!   converts that one value: nothing is serialised or copied (the document
//!   is serialised once, at the first read after a change).
//! - An assignment (`s.gains.k1 = [6, 6]`) replaces the value at
//!   `gains.k1` in a copy of the document and deserialises it, so that it is
//!   type-checked by the scenario's own schema (serde) and an assignment
//!   through any chain of views changes the scenario itself; the document is
//!   then dropped and rebuilt from the new scenario at the next read, so a
//!   read always shows what the scenario holds (`s.gains.k1 = [6, 6]` reads
//!   back as floats, a default as its value).
//!
//! The document is TOML rather than JSON because TOML keeps NaN and
//! infinities (JSON turns them into `null`), so a non-finite number is
//! stored and rejected by validation naming its field, exactly as from a
//! file.
//!
//! What comes back from an attribute:
//!
//! | TOML | Python |
//! |---|---|
//! | table | `ScenarioTable` (a live view) |
//! | array of tables (`[[hydraulics.joints]]`) | `ScenarioTableList` (a live view) |
//! | array of numbers (per-joint values) | a new **read-only** float64 `ndarray` |
//! | float, integer, boolean, string | `float`, `int`, `bool`, `str` |
//!
//! Per-joint arrays are read-only copies so that `s.gains.k1[0] = 7` fails
//! loudly instead of changing a copy; assign the whole array
//! (`s.gains.k1 = [7, 5]`, a list or any array-like).
//!
//! Assignments are checked against the schema at once (types, unknown
//! keys, one value per joint: the joint count, the length of
//! `arm.link_length_m`, changes only with a whole document); the rules of
//! `validate()` are checked when the scenario is used (`simulate`,
//! `Controller`, `Plant`) or by `Scenario.validate()`, so that a change
//! spanning several fields (a smaller `mu0` and `mu_inf`) can be made step
//! by step. The keys are the scenario file's (docs/scenarios.md).

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};

use hydro_sim::scenario::{Scenario, ScenarioError, SHIPPED};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use toml::Value;

use crate::convert;
use crate::error::{Error, Result};

/// A scenario and its parsed document.
struct Doc {
    scenario: Scenario,
    /// `toml::Value::try_from(&scenario)`, built at the first read after a
    /// change (`None` until then).
    value: Option<Value>,
}

impl Doc {
    fn new(scenario: Scenario) -> Self {
        Self {
            scenario,
            value: None,
        }
    }

    /// The document of the scenario as it is now.
    fn value(&mut self) -> Result<&Value> {
        let v = match self.value.take() {
            Some(v) => v,
            None => to_value(&self.scenario)?,
        };
        Ok(self.value.insert(v))
    }
}

type Shared = Arc<Mutex<Doc>>;

/// One step of a path into the scenario.
#[derive(Debug, Clone, PartialEq)]
enum Key {
    Field(String),
    Index(usize),
}

fn path_str(path: &[Key]) -> String {
    let mut s = String::new();
    for k in path {
        match k {
            Key::Field(f) if s.is_empty() => s.push_str(f),
            Key::Field(f) => {
                s.push('.');
                s.push_str(f);
            }
            Key::Index(i) => s.push_str(&format!("[{i}]")),
        }
    }
    s
}

fn joined(path: &[Key], key: Key) -> Vec<Key> {
    let mut p = path.to_vec();
    p.push(key);
    p
}

fn lock(root: &Shared) -> MutexGuard<'_, Doc> {
    // Nothing panics while the lock is held; a poisoned lock still holds a
    // whole scenario (every change is a single assignment).
    root.lock().unwrap_or_else(PoisonError::into_inner)
}

fn to_value(s: &Scenario) -> Result<Value> {
    Value::try_from(s).map_err(|e| Error::Internal(format!("serialising the scenario: {e}")))
}

fn node<'a>(mut v: &'a Value, path: &[Key]) -> Option<&'a Value> {
    for k in path {
        v = match (v, k) {
            (Value::Table(t), Key::Field(f)) => t.get(f)?,
            (Value::Array(a), Key::Index(i)) => a.get(*i)?,
            _ => return None,
        };
    }
    Some(v)
}

fn node_mut<'a>(mut v: &'a mut Value, path: &[Key]) -> Option<&'a mut Value> {
    for k in path {
        v = match (v, k) {
            (Value::Table(t), Key::Field(f)) => t.get_mut(f)?,
            (Value::Array(a), Key::Index(i)) => a.get_mut(*i)?,
            _ => return None,
        };
    }
    Some(v)
}

fn gone(path: &[Key]) -> Error {
    Error::Attribute(format!(
        "`{}` is no longer part of its scenario (it was replaced or removed)",
        path_str(path)
    ))
}

/// The value at `path` (a copy of that value alone).
fn get_value(root: &Shared, path: &[Key]) -> Result<Value> {
    with_value(root, path, |v| Ok(v.clone()))
}

/// `f` of the value at `path`, read in place under the lock (no copy). `f`
/// must not create Python objects: a garbage collection they trigger could
/// run a finaliser that reads this scenario, and the lock is not reentrant.
fn with_value<R>(root: &Shared, path: &[Key], f: impl FnOnce(&Value) -> Result<R>) -> Result<R> {
    let mut guard = lock(root);
    let v = guard.value()?;
    f(node(v, path).ok_or_else(|| gone(path))?)
}

/// Replaces (or with `None` removes) the value at `path + key`, then
/// deserialises the scenario back, which type-checks the change.
fn set_value(root: &Shared, path: &[Key], key: Key, value: Option<Value>) -> Result<()> {
    let mut guard = lock(root);
    let mut v = guard.value()?.clone();
    let target = node_mut(&mut v, path).ok_or_else(|| gone(path))?;
    let full = path_str(&joined(path, key.clone()));
    match (target, &key, value) {
        (Value::Table(t), Key::Field(f), Some(value)) => {
            t.insert(f.clone(), value);
        }
        (Value::Table(t), Key::Field(f), None) => {
            if t.remove(f).is_none() {
                return Err(Error::Attribute(format!("no key `{full}` to delete")));
            }
        }
        (Value::Array(a), Key::Index(i), Some(value)) => match a.get_mut(*i) {
            Some(slot) => *slot = value,
            None => return Err(Error::Index(format!("`{full}`: index out of range"))),
        },
        _ => {
            return Err(Error::Value(format!(
                "`{full}` cannot be assigned or deleted"
            )))
        }
    }
    let new = Scenario::from_toml_value(v).map_err(|e| {
        // The key at fault: inside what was assigned (`gains.foo` when the
        // whole `gains` table was) or elsewhere, where the assignment made
        // it wrong (every other per-joint array after a new
        // `arm.link_length_m`): the reason says which assignment.
        let inside = e
            .field
            .strip_prefix(full.as_str())
            .is_some_and(|rest| rest.is_empty() || rest.starts_with('.') || rest.starts_with('['));
        let reason = if inside {
            e.reason
        } else {
            format!("{} (after the assignment to `{full}`)", e.reason)
        };
        Error::Scenario(ScenarioError {
            file: None,
            field: e.field,
            reason,
        })
    })?;
    // The document is rebuilt from `new` at the next read: it shows what
    // the scenario holds, not what was assigned (`6` reads back as `6.0`).
    *guard = Doc::new(new);
    Ok(())
}

/// A TOML value as Python: live views for tables, read-only arrays for
/// numeric arrays, plain scalars.
fn to_python(py: Python<'_>, root: &Shared, path: Vec<Key>, v: &Value) -> PyResult<Py<PyAny>> {
    Ok(match v {
        Value::Table(_) => Py::new(
            py,
            PyScenarioTable {
                root: root.clone(),
                path,
            },
        )?
        .into_any(),
        Value::Array(a) if !a.is_empty() && a.iter().all(Value::is_table) => Py::new(
            py,
            PyScenarioTableList {
                root: root.clone(),
                path,
            },
        )?
        .into_any(),
        Value::Array(a) if a.iter().all(|x| x.is_float() || x.is_integer()) => {
            let nums: Vec<f64> = a
                .iter()
                .map(|x| {
                    x.as_float()
                        .or_else(|| x.as_integer().map(|i| i as f64))
                        .unwrap_or(f64::NAN)
                })
                .collect();
            convert::read_only(convert::array1(py, &nums).into_any())?.unbind()
        }
        Value::Array(a) => {
            let items = a
                .iter()
                .enumerate()
                .map(|(i, x)| to_python(py, root, joined(&path, Key::Index(i)), x))
                .collect::<PyResult<Vec<_>>>()?;
            PyList::new(py, items)?.into_any().unbind()
        }
        other => plain(py, other)?,
    })
}

/// A TOML value as plain Python data (dicts, lists, scalars): no views.
fn plain(py: Python<'_>, v: &Value) -> PyResult<Py<PyAny>> {
    Ok(match v {
        Value::String(s) => s.into_pyobject(py)?.into_any().unbind(),
        Value::Integer(i) => i.into_pyobject(py)?.into_any().unbind(),
        Value::Float(f) => f.into_pyobject(py)?.into_any().unbind(),
        Value::Boolean(b) => PyBool::new(py, *b).to_owned().into_any().unbind(),
        Value::Datetime(d) => d.to_string().into_pyobject(py)?.into_any().unbind(),
        Value::Array(a) => {
            let items = a
                .iter()
                .map(|x| plain(py, x))
                .collect::<PyResult<Vec<_>>>()?;
            PyList::new(py, items)?.into_any().unbind()
        }
        Value::Table(t) => {
            let d = PyDict::new(py);
            for (k, x) in t {
                d.set_item(k, plain(py, x)?)?;
            }
            d.into_any().unbind()
        }
    })
}

/// Refuses an array longer than any scenario holds before it is converted
/// (a 1e7-element array took 1.4 s and 0.7 GB to be stored, and was
/// re-serialised by every later access, until validation refused it).
fn too_long(len: usize, what: &str) -> Result<()> {
    let max = hydro_sim::limits::MAX_ARRAY_LEN;
    if len > max {
        return Err(Error::Value(format!(
            "{what}: {len} elements, more than the limit of {max} for a scenario array"
        )));
    }
    Ok(())
}

/// A Python value as TOML; `None` means "remove the key".
fn from_python(obj: &Bound<'_, PyAny>, what: &str) -> Result<Option<Value>> {
    if obj.is_none() {
        return Ok(None);
    }
    if let Ok(t) = obj.cast::<PyScenarioTable>() {
        let t = t.get();
        return get_value(&t.root, &t.path).map(Some);
    }
    if let Ok(t) = obj.cast::<PyScenarioTableList>() {
        let t = t.get();
        return get_value(&t.root, &t.path).map(Some);
    }
    if let Ok(s) = obj.cast::<PyScenario>() {
        return get_value(&s.get().inner, &[]).map(Some);
    }
    if obj.is_instance_of::<PyBool>() {
        return Ok(Some(Value::Boolean(obj.extract()?)));
    }
    if obj.is_instance_of::<PyInt>() {
        let i: i64 = obj
            .extract()
            .map_err(|_| Error::Value(format!("{what}: integer out of range")))?;
        return Ok(Some(Value::Integer(i)));
    }
    if obj.is_instance_of::<PyFloat>() {
        return Ok(Some(Value::Float(obj.extract()?)));
    }
    if obj.is_instance_of::<PyString>() {
        return Ok(Some(Value::String(obj.extract()?)));
    }
    if let Ok(d) = obj.cast::<PyDict>() {
        let mut t = toml::Table::new();
        for (k, x) in d.iter() {
            let k: String = k
                .extract()
                .map_err(|_| Error::Value(format!("{what}: table keys must be strings")))?;
            if let Some(x) = from_python(&x, what)? {
                t.insert(k, x);
            }
        }
        return Ok(Some(Value::Table(t)));
    }
    // NumPy arrays and scalars: through their Python equivalents.
    if obj.hasattr("tolist")? && obj.hasattr("dtype")? {
        if let Ok(size) = obj.getattr("size").and_then(|n| n.extract::<usize>()) {
            too_long(size, what)?;
        }
        let kind: String = obj.getattr("dtype")?.getattr("kind")?.extract()?;
        if !matches!(kind.as_str(), "b" | "i" | "u" | "f") {
            return Err(Error::NotNumeric {
                arg: "value",
                got: format!("an array of dtype {}", obj.getattr("dtype")?.str()?),
            });
        }
        return from_python(&obj.call_method0("tolist")?, what);
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        too_long(obj.len()?, what)?;
        let items = obj
            .try_iter()?
            .map(|x| {
                from_python(&x?, what)?
                    .ok_or_else(|| Error::Value(format!("{what}: None inside an array")))
            })
            .collect::<Result<Vec<_>>>()?;
        return Ok(Some(Value::Array(items)));
    }
    Err(Error::Type(format!(
        "{what}: cannot store a {} in a scenario (expected a number, string, bool, list, \
         array, dict or scenario table)",
        obj.get_type().name()?
    )))
}

fn keys(root: &Shared, path: &[Key]) -> Result<Vec<String>> {
    with_value(root, path, |v| match v {
        Value::Table(t) => Ok(t.keys().cloned().collect()),
        _ => Ok(Vec::new()),
    })
}

/// `getattr` on the table at `path`: a copy of that one value (a number,
/// an array, a table), converted once the lock is released.
fn get_key(py: Python<'_>, root: &Shared, path: &[Key], name: &str) -> Result<Py<PyAny>> {
    let child = with_value(root, path, |v| match v {
        Value::Table(t) => Ok(t
            .get(name)
            .cloned()
            .ok_or_else(|| t.keys().cloned().collect::<Vec<_>>().join(", "))),
        _ => Ok(Err(String::new())),
    })?;
    match child {
        Ok(c) => Ok(to_python(
            py,
            root,
            joined(path, Key::Field(name.into())),
            &c,
        )?),
        Err(known) => {
            let where_ = if path.is_empty() {
                "the scenario".to_string()
            } else {
                format!("`{}`", path_str(path))
            };
            Err(Error::Attribute(format!(
                "{where_} has no key `{name}` (keys: {known})"
            )))
        }
    }
}

fn set_key(root: &Shared, path: &[Key], name: &str, value: &Bound<'_, PyAny>) -> Result<()> {
    let full = path_str(&joined(path, Key::Field(name.into())));
    let v = from_python(value, &full)?;
    set_value(root, path, Key::Field(name.into()), v)
}

fn del_key(root: &Shared, path: &[Key], name: &str) -> Result<()> {
    set_value(root, path, Key::Field(name.into()), None)
}

fn dir_of(root: &Shared, path: &[Key], methods: &[&str]) -> Result<Vec<String>> {
    let mut k = keys(root, path)?;
    k.extend(methods.iter().map(|m| (*m).to_string()));
    k.sort();
    k.dedup();
    Ok(k)
}

/// Reads, parses and validates the scenario file at `path`, with the GIL
/// released. A path that cannot be opened (missing, unreadable) or is a
/// directory is the OS's error (`FileNotFoundError`, `PermissionError`,
/// `IsADirectoryError`: an `OSError` with `errno` and `filename`); a file
/// that does not parse or validate is a `ConfigError`.
pub(crate) fn load(py: Python<'_>, path: &Path) -> Result<Scenario> {
    py.detach(|| {
        match std::fs::File::open(path).and_then(|f| f.metadata()) {
            Err(error) => return Err(Error::os(error, path)),
            Ok(m) if m.is_dir() => {
                let error = std::io::Error::from(std::io::ErrorKind::IsADirectory);
                return Err(Error::os(error, path));
            }
            Ok(_) => {}
        }
        Ok(Scenario::from_file(path)?)
    })
}

/// The scenario argument `arg` of a binding: a [`PyScenario`] (as it is
/// now) or the path of a scenario TOML file (`str` or `os.PathLike`,
/// loaded by [`load`]). The one conversion of every function that takes a
/// scenario (`Controller`, `Plant`, `simulate`, `simulate_many`,
/// `check_gains`).
///
/// # Errors
/// `TypeError` for anything else; [`load`]'s errors for a path.
pub(crate) fn scenario_arg(py: Python<'_>, obj: &Bound<'_, PyAny>, arg: &str) -> Result<Scenario> {
    if let Ok(s) = obj.cast::<PyScenario>() {
        return Ok(s.get().snapshot());
    }
    if let Ok(path) = obj.extract::<PathBuf>() {
        return load(py, &path);
    }
    Err(Error::Type(format!(
        "{arg}: expected a Scenario or the path of a scenario file (str or os.PathLike), got {}",
        obj.get_type()
            .name()
            .map(|n| n.to_string())
            .unwrap_or_else(|_| "?".into())
    )))
}

/// A closed-loop experiment: plant, nominal model, gains, PPF, network,
/// trajectory, disturbances, initial state and sampling.
///
/// Attributes mirror the TOML file's tables and keys (``s.gains.k1``,
/// ``s.ppf.mu_inf``, ``s.hydraulics.joints[0].valve_gain``); assignments
/// through any chain of attributes change this scenario (there are no
/// silent copies). Tables come back as live :class:`ScenarioTable` views,
/// arrays of tables as :class:`ScenarioTableList`, per-joint arrays as
/// read-only float64 NumPy arrays (assign a whole new list or array), and
/// numbers as ``float``/``int``.
///
/// Assignments are type-checked at once; the scenario's rules are checked by
/// :meth:`validate` and at the latest when the scenario is used, raising
/// :class:`ConfigError` naming the field.
///
/// Example:
///     >>> s = hydro.Scenario.paper()
///     >>> s.ppf.mu_inf = 0.05
///     >>> s.gains.k1 = [5, 5]
///     >>> s.validate()
#[pyclass(name = "Scenario", module = "hydro._hydro", frozen)]
pub struct PyScenario {
    inner: Shared,
}

impl PyScenario {
    /// A new Python scenario owning `s`.
    pub(crate) fn new(s: Scenario) -> Self {
        Self {
            inner: Arc::new(Mutex::new(Doc::new(s))),
        }
    }

    /// A copy of the scenario as it is now.
    pub(crate) fn snapshot(&self) -> Scenario {
        lock(&self.inner).scenario.clone()
    }
}

const SCENARIO_METHODS: [&str; 13] = [
    "copy",
    "excavator",
    "from_toml",
    "from_toml_str",
    "heavy",
    "keys",
    "n_joints",
    "paper",
    "shipped",
    "shipped_names",
    "to_dict",
    "to_toml",
    "validate",
];

#[pymethods]
impl PyScenario {
    /// A shipped scenario by name (one of :meth:`shipped_names`, the names
    /// ``hydro --scenario`` takes), embedded in the package.
    ///
    /// Args:
    ///     name: e.g. ``"paper"``, ``"heavy"``, ``"excavator"``.
    ///
    /// Returns:
    ///     Scenario: a new scenario.
    ///
    /// Raises:
    ///     ValueError: no shipped scenario has that name.
    #[staticmethod]
    fn shipped(name: &str) -> Result<Self> {
        Scenario::shipped(name).map(Self::new).ok_or_else(|| {
            Error::Value(format!(
                "no shipped scenario `{name}` (shipped: {})",
                Self::shipped_names().join(", ")
            ))
        })
    }

    /// The names of the shipped scenarios, in order.
    ///
    /// Returns:
    ///     list[str]: e.g. ``["paper", "heavy", "excavator"]``.
    #[staticmethod]
    fn shipped_names() -> Vec<&'static str> {
        SHIPPED.iter().map(|(n, _)| *n).collect()
    }

    /// The paper's Section V scenario (set L, the paper's gains verbatim),
    /// embedded in the package.
    ///
    /// Returns:
    ///     Scenario: a new scenario.
    #[staticmethod]
    fn paper() -> Self {
        Self::new(Scenario::paper())
    }

    /// The heavy-arm scenario (set H, torque-level gains scaled by 32),
    /// embedded in the package.
    ///
    /// Returns:
    ///     Scenario: a new scenario.
    #[staticmethod]
    fn heavy() -> Self {
        Self::new(Scenario::heavy())
    }

    /// The 3-DOF excavator scenario (boom, arm and bucket on cylinders),
    /// embedded in the package.
    ///
    /// Returns:
    ///     Scenario: a new scenario.
    #[staticmethod]
    fn excavator() -> Self {
        Self::new(Scenario::excavator())
    }

    /// Reads, parses and validates a scenario file.
    ///
    /// Args:
    ///     path (str | os.PathLike[str]): the TOML file.
    ///
    /// Returns:
    ///     Scenario: the scenario.
    ///
    /// Raises:
    ///     FileNotFoundError: no such file (``errno`` ENOENT, ``filename``
    ///         set); another ``OSError`` if it cannot be opened or is a
    ///         directory.
    ///     ConfigError: the file cannot be parsed or validated
    ///         (``.file``, ``.field`` and ``.reason`` say where and why).
    #[staticmethod]
    fn from_toml(py: Python<'_>, path: PathBuf) -> Result<Self> {
        Ok(Self::new(load(py, &path)?))
    }

    /// Parses TOML text against the schema (without the checks of
    /// :meth:`validate`).
    ///
    /// Args:
    ///     text (str): the scenario as TOML.
    ///
    /// Returns:
    ///     Scenario: the scenario.
    ///
    /// Raises:
    ///     ConfigError: a key is missing, unknown or of the wrong type.
    #[staticmethod]
    fn from_toml_str(text: &str) -> Result<Self> {
        Ok(Self::new(Scenario::from_toml_str(text)?))
    }

    /// The scenario as TOML text (without the shipped files' comments);
    /// ``Scenario.from_toml_str(s.to_toml()) == s``.
    ///
    /// Returns:
    ///     str: TOML text.
    fn to_toml(&self) -> String {
        lock(&self.inner).scenario.to_toml()
    }

    /// Checks every rule of the scenario, in the order the Rust
    /// ``Scenario::validate`` does (array lengths and finiteness, arm,
    /// hydraulics, gains, PPF, network, valve, sampling, initial state and
    /// Remark 1).
    ///
    /// Raises:
    ///     ConfigError: the first broken rule, naming the field.
    fn validate(&self, py: Python<'_>) -> Result<()> {
        let s = self.snapshot();
        py.detach(|| s.validate())?;
        Ok(())
    }

    /// The number of joints n (the length of ``arm.link_length_m``).
    #[getter]
    fn n_joints(&self) -> usize {
        lock(&self.inner).scenario.joints()
    }

    /// The scenario as plain Python data (nested dicts and lists).
    ///
    /// Returns:
    ///     dict[str, Any]: a copy; changing it does not change the scenario.
    fn to_dict(&self, py: Python<'_>) -> Result<Py<PyAny>> {
        Ok(plain(py, &get_value(&self.inner, &[])?)?)
    }

    /// The top-level keys (the TOML tables and keys).
    ///
    /// Returns:
    ///     list[str]: key names.
    fn keys(&self) -> Result<Vec<String>> {
        keys(&self.inner, &[])
    }

    /// An independent copy.
    ///
    /// Returns:
    ///     Scenario: a new scenario equal to this one.
    fn copy(&self) -> Self {
        Self::new(self.snapshot())
    }

    fn __copy__(&self) -> Self {
        self.copy()
    }

    fn __deepcopy__(&self, _memo: &Bound<'_, PyAny>) -> Self {
        self.copy()
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        let ctor = slf.get_type().getattr("from_toml_str")?;
        Ok((ctor, (slf.get().to_toml(),)))
    }

    fn __getattr__(&self, py: Python<'_>, name: &str) -> Result<Py<PyAny>> {
        get_key(py, &self.inner, &[], name)
    }

    fn __setattr__(&self, name: &str, value: &Bound<'_, PyAny>) -> Result<()> {
        set_key(&self.inner, &[], name, value)
    }

    fn __delattr__(&self, name: &str) -> Result<()> {
        del_key(&self.inner, &[], name)
    }

    fn __getitem__(&self, py: Python<'_>, key: &str) -> Result<Py<PyAny>> {
        get_key(py, &self.inner, &[], key)
    }

    fn __setitem__(&self, key: &str, value: &Bound<'_, PyAny>) -> Result<()> {
        set_key(&self.inner, &[], key, value)
    }

    fn __contains__(&self, key: &str) -> Result<bool> {
        Ok(keys(&self.inner, &[])?.iter().any(|k| k == key))
    }

    fn __dir__(&self) -> Result<Vec<String>> {
        dir_of(&self.inner, &[], &SCENARIO_METHODS)
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        match other.cast::<PyScenario>() {
            // Copy the other one first: it may share this lock (`s == s`).
            Ok(o) => {
                let other = o.get().snapshot();
                lock(&self.inner).scenario == other
            }
            Err(_) => false,
        }
    }

    fn __repr__(&self) -> String {
        let s = &lock(&self.inner).scenario;
        format!("<hydro.Scenario '{}': {} joints>", s.name(), s.joints())
    }
}

/// A live view of one table of a :class:`Scenario` (e.g. ``s.gains``).
///
/// Reading an attribute reads the scenario now; assigning one changes the
/// scenario. Keys are also reachable as items (``t["k1"]``), for names that
/// clash with a method.
#[pyclass(name = "ScenarioTable", module = "hydro._hydro", frozen)]
pub struct PyScenarioTable {
    root: Shared,
    path: Vec<Key>,
}

const TABLE_METHODS: [&str; 3] = ["keys", "path", "to_dict"];

#[pymethods]
impl PyScenarioTable {
    /// A live view cannot be pickled or copied on its own: it raises
    /// ``TypeError`` naming what to pickle instead.
    fn __reduce__(&self) -> Result<()> {
        Err(Error::Type(format!(
            "cannot pickle a ScenarioTable (`{}`): it is a live view of a Scenario; \
             pickle or copy the Scenario, or the view's to_dict()",
            path_str(&self.path)
        )))
    }

    /// The table's path in the scenario, e.g. ``"hydraulics.joints[0]"``.
    #[getter]
    fn path(&self) -> String {
        path_str(&self.path)
    }

    /// The table as plain Python data.
    ///
    /// Returns:
    ///     dict[str, Any]: a copy; changing it does not change the scenario.
    fn to_dict(&self, py: Python<'_>) -> Result<Py<PyAny>> {
        Ok(plain(py, &get_value(&self.root, &self.path)?)?)
    }

    /// The table's keys.
    ///
    /// Returns:
    ///     list[str]: key names.
    fn keys(&self) -> Result<Vec<String>> {
        keys(&self.root, &self.path)
    }

    fn __getattr__(&self, py: Python<'_>, name: &str) -> Result<Py<PyAny>> {
        get_key(py, &self.root, &self.path, name)
    }

    fn __setattr__(&self, name: &str, value: &Bound<'_, PyAny>) -> Result<()> {
        set_key(&self.root, &self.path, name, value)
    }

    fn __delattr__(&self, name: &str) -> Result<()> {
        del_key(&self.root, &self.path, name)
    }

    fn __getitem__(&self, py: Python<'_>, key: &str) -> Result<Py<PyAny>> {
        get_key(py, &self.root, &self.path, key)
    }

    fn __setitem__(&self, key: &str, value: &Bound<'_, PyAny>) -> Result<()> {
        set_key(&self.root, &self.path, key, value)
    }

    fn __delitem__(&self, key: &str) -> Result<()> {
        del_key(&self.root, &self.path, key)
    }

    fn __contains__(&self, key: &str) -> Result<bool> {
        Ok(keys(&self.root, &self.path)?.iter().any(|k| k == key))
    }

    fn __dir__(&self) -> Result<Vec<String>> {
        dir_of(&self.root, &self.path, &TABLE_METHODS)
    }

    fn __eq__(&self, py: Python<'_>, other: &Bound<'_, PyAny>) -> Result<bool> {
        let mine = get_value(&self.root, &self.path)?;
        if let Ok(o) = other.cast::<PyScenarioTable>() {
            let o = o.get();
            return Ok(mine == get_value(&o.root, &o.path)?);
        }
        if other.is_instance_of::<PyDict>() {
            return Ok(plain(py, &mine)?.bind(py).eq(other)?);
        }
        Ok(false)
    }

    fn __repr__(&self, py: Python<'_>) -> Result<String> {
        let d = plain(py, &get_value(&self.root, &self.path)?)?;
        Ok(format!(
            "ScenarioTable('{}', {})",
            path_str(&self.path),
            d.bind(py).repr()?
        ))
    }
}

/// A live view of an array of tables of a :class:`Scenario` (e.g.
/// ``s.hydraulics.joints``, one table per joint).
///
/// ``len(v)``, ``v[i]`` (a :class:`ScenarioTable`, negative indices count
/// from the end), iteration, and ``v[i] = {...}`` to replace a whole table.
/// Assign a list of dicts to the parent key to change the number of tables.
#[pyclass(name = "ScenarioTableList", module = "hydro._hydro", frozen)]
pub struct PyScenarioTableList {
    root: Shared,
    path: Vec<Key>,
}

impl PyScenarioTableList {
    fn len(&self) -> Result<usize> {
        with_value(&self.root, &self.path, |v| match v {
            Value::Array(a) => Ok(a.len()),
            _ => Err(gone(&self.path)),
        })
    }

    fn index(&self, i: isize) -> Result<usize> {
        let n = self.len()?;
        let j = if i < 0 { i + n as isize } else { i };
        if j < 0 || j as usize >= n {
            return Err(Error::Index(format!(
                "`{}`: index {i} out of range for {n} tables",
                path_str(&self.path)
            )));
        }
        Ok(j as usize)
    }
}

#[pymethods]
impl PyScenarioTableList {
    /// A live view cannot be pickled or copied on its own: it raises
    /// ``TypeError`` naming what to pickle instead.
    fn __reduce__(&self) -> Result<()> {
        Err(Error::Type(format!(
            "cannot pickle a ScenarioTableList (`{}`): it is a live view of a Scenario; \
             pickle or copy the Scenario, or the view's to_dict()",
            path_str(&self.path)
        )))
    }

    /// The array's path in the scenario, e.g. ``"hydraulics.joints"``.
    #[getter]
    fn path(&self) -> String {
        path_str(&self.path)
    }

    /// The tables as plain Python data.
    ///
    /// Returns:
    ///     list[dict[str, Any]]: a copy; changing it does not change the scenario.
    fn to_list(&self, py: Python<'_>) -> Result<Py<PyAny>> {
        Ok(plain(py, &get_value(&self.root, &self.path)?)?)
    }

    fn __len__(&self) -> Result<usize> {
        self.len()
    }

    fn __getitem__(&self, py: Python<'_>, i: isize) -> Result<Py<PyAny>> {
        let j = self.index(i)?;
        let path = joined(&self.path, Key::Index(j));
        let v = get_value(&self.root, &path)?;
        Ok(to_python(py, &self.root, path, &v)?)
    }

    fn __setitem__(&self, i: isize, value: &Bound<'_, PyAny>) -> Result<()> {
        let j = self.index(i)?;
        let full = path_str(&joined(&self.path, Key::Index(j)));
        let v = from_python(value, &full)?
            .ok_or_else(|| Error::Value(format!("`{full}`: cannot assign None")))?;
        set_value(&self.root, &self.path, Key::Index(j), Some(v))
    }

    fn __iter__<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyAny>> {
        let items = (0..self.len()?)
            .map(|j| self.__getitem__(py, j as isize))
            .collect::<Result<Vec<_>>>()?;
        Ok(PyList::new(py, items)?.into_any().try_iter()?.into_any())
    }

    fn __eq__(&self, py: Python<'_>, other: &Bound<'_, PyAny>) -> Result<bool> {
        let mine = get_value(&self.root, &self.path)?;
        if let Ok(o) = other.cast::<PyScenarioTableList>() {
            let o = o.get();
            return Ok(mine == get_value(&o.root, &o.path)?);
        }
        if other.is_instance_of::<PyList>() {
            return Ok(plain(py, &mine)?.bind(py).eq(other)?);
        }
        Ok(false)
    }

    fn __repr__(&self, py: Python<'_>) -> Result<String> {
        let d = plain(py, &get_value(&self.root, &self.path)?)?;
        Ok(format!(
            "ScenarioTableList('{}', {})",
            path_str(&self.path),
            d.bind(py).repr()?
        ))
    }
}
