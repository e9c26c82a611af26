//! `cairn._cairn`: the Python binding of the cairn engine (imported through `cairn`).
//!
//! What is here: [`Preset`] and [`Rig`] (loaded, parsed and checked by the engine, so the messages
//! are the CLI's), [`Detector`] (one engine pipeline: `detect` on an image array, `detect_pair`
//! on a rectified pair, `detect_file` through the engine's own decoder), `load_image`,
//! `decode_image`, `load_disparity`, and `run` (what `cairn run` does to a path, JSONL
//! included). Records are the JSONL's, built by the engine's `FrameRecord` and handed to Python
//! as dicts; maps leave as numpy arrays that take over the engine's buffers (no copy). Every
//! engine call runs with the GIL released. Every failure is a `cairn.CairnError` (a
//! `ValueError`) with the engine's one-line message; a panic in the engine is caught and
//! reported the same way, never taken down with the interpreter.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use cairn::batch::{Notice, RunOptions, run_source};
use cairn::image::{LoadLimits, LoadedImage, Pixels, Plane, RgbBytes, RgbPlanes, decode_rgb, load_rgb};
use cairn::input::frames::FrameSource;
use cairn::output::{FrameRecord, JsonlWriter};
use cairn::pipeline::StereoInput;
use cairn::stereo::rig::isometry_from_parts;
use cairn::stereo::{DisparityMap, Rig as EngineRig};
use cairn::{FrameResult, Pipeline, Preset as EnginePreset};
use numpy::{IntoPyArray, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArray, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList};

/// The command line's allocator (mimalloc), so the binding's frames cost what the CLI's do.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

pyo3::create_exception!(
    _cairn,
    CairnError,
    PyValueError,
    "A cairn error: bad input, a bad preset, a file that cannot be read or written. The message is the CLI's one line."
);

/// The error as Python sees it.
fn err(message: impl std::fmt::Display) -> PyErr {
    CairnError::new_err(cairn::error::one_line(&message.to_string()))
}

fn engine<T>(r: cairn::Result<T>) -> PyResult<T> {
    r.map_err(err)
}

/// Runs `f` with the GIL released; a panic becomes a `CairnError`.
fn without_gil<T: Send>(py: Python<'_>, what: &str, f: impl FnOnce() -> PyResult<T> + Send) -> PyResult<T> {
    py.detach(|| {
        catch_unwind(AssertUnwindSafe(f)).unwrap_or_else(|panic| {
            let why = cairn::error::panic_message(panic.as_ref());
            Err(err(format!("internal error in {what} (please report it): {why}")))
        })
    })
}

/// JSON text to Python objects, through the `json` module.
fn from_json<'py>(py: Python<'py>, text: &str) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (text,))
}

/// A Python object to JSON, through the `json` module (so anything `json.dumps` takes works).
fn to_json(value: &Bound<'_, PyAny>) -> PyResult<serde_json::Value> {
    let text: String = value.py().import("json")?.call_method1("dumps", (value,))?.extract()?;
    serde_json::from_str(&text).map_err(err)
}

fn json_text(v: &impl serde::Serialize) -> PyResult<String> {
    serde_json::to_string(v).map_err(err)
}

/// A section of a preset or rig, read with attributes (`preset.rudinac.w_i`).
#[pyclass(frozen, module = "cairn")]
struct Section {
    name: String,
    value: serde_json::Value,
}

fn attribute<'py>(py: Python<'py>, owner: &str, value: &serde_json::Value, key: &str) -> PyResult<Bound<'py, PyAny>> {
    let serde_json::Value::Object(map) = value else {
        return Err(pyo3::exceptions::PyAttributeError::new_err(format!("{owner} has no fields")));
    };
    match map.get(key) {
        Some(v @ serde_json::Value::Object(_)) => {
            let name = if owner.is_empty() { key.to_string() } else { format!("{owner}.{key}") };
            Ok(Bound::new(py, Section { name, value: v.clone() })?.into_any())
        }
        Some(v) => from_json(py, &v.to_string()),
        None => Err(pyo3::exceptions::PyAttributeError::new_err(format!(
            "{} has no field `{key}` (fields: {})",
            if owner.is_empty() { "the preset" } else { owner },
            map.keys().cloned().collect::<Vec<_>>().join(", ")
        ))),
    }
}

fn field_names(value: &serde_json::Value) -> Vec<String> {
    match value {
        serde_json::Value::Object(map) => map.keys().cloned().collect(),
        _ => Vec::new(),
    }
}

#[pymethods]
impl Section {
    fn __getattr__<'py>(&self, py: Python<'py>, key: &str) -> PyResult<Bound<'py, PyAny>> {
        attribute(py, &self.name, &self.value, key)
    }

    fn __dir__(&self) -> Vec<String> {
        field_names(&self.value)
    }

    /// The section as plain Python data.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        from_json(py, &self.value.to_string())
    }

    fn __repr__(&self) -> String {
        format!("<cairn section {}: {}>", self.name, self.value)
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other.cast::<Section>().is_ok_and(|o| o.get().value == self.value)
    }
}

/// Every parameter of the detector, checked as `cairn run --preset` checks it.
#[pyclass(frozen, module = "cairn")]
#[derive(Clone)]
struct Preset {
    inner: EnginePreset,
}

impl Preset {
    /// The preset as a JSON tree, through text so that f32 fields keep their short form (0.05,
    /// not 0.05000000074505806).
    fn json(&self) -> PyResult<serde_json::Value> {
        serde_json::from_str(&json_text(&self.inner)?).map_err(err)
    }
}

/// Sets `value` at the dotted `key` of `tree`; the key must already be there.
fn set_dotted(tree: &mut serde_json::Value, key: &str, value: serde_json::Value) -> PyResult<()> {
    let mut node = tree;
    let parts: Vec<&str> = key.split('.').collect();
    for (i, part) in parts.iter().enumerate() {
        let serde_json::Value::Object(map) = node else {
            return Err(err(format!("preset: `{}` is not a section", parts[..i].join("."))));
        };
        if !map.contains_key(*part) {
            return Err(err(format!(
                "preset: no field `{key}` (the section has: {})",
                map.keys().cloned().collect::<Vec<_>>().join(", ")
            )));
        }
        let Some(next) = map.get_mut(*part) else {
            return Err(err(format!("preset: no field `{key}`")));
        };
        node = next;
    }
    *node = value;
    Ok(())
}

fn checked(preset: EnginePreset, source: &str) -> PyResult<Preset> {
    preset.validate().map_err(|inv| {
        let key = inv.section.map_or_else(|| inv.key.to_string(), |s| format!("{s}.{}", inv.key));
        err(format!("{source}: invalid preset: {key}: {}", inv.message))
    })?;
    Ok(Preset { inner: preset })
}

fn preset_from_json(value: serde_json::Value, source: &str) -> PyResult<Preset> {
    let preset: EnginePreset =
        serde_json::from_value(value).map_err(|e| err(format!("{source}: invalid preset: {e}")))?;
    checked(preset, source)
}

#[pymethods]
impl Preset {
    /// The built-in default preset (what `cairn run` uses without `--preset`).
    #[new]
    fn py_new() -> Self {
        Self { inner: EnginePreset::builtin() }
    }

    /// Loads and checks a preset file (RON).
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Self> {
        Ok(Self { inner: engine(EnginePreset::load(&path))? })
    }

    /// Parses and checks RON text.
    #[staticmethod]
    #[pyo3(signature = (text, source = "<string>"))]
    fn from_ron(text: &str, source: &str) -> PyResult<Self> {
        Ok(Self { inner: engine(EnginePreset::from_ron(text, Path::new(source)))? })
    }

    /// A preset from the plain data `to_dict` gives (missing fields take their defaults).
    #[staticmethod]
    fn from_dict(data: &Bound<'_, PyAny>) -> PyResult<Self> {
        preset_from_json(to_json(data)?, "<dict>")
    }

    /// The preset as RON text, as `cairn` saves it.
    fn to_ron(&self) -> String {
        self.inner.to_ron()
    }

    /// The preset as plain Python data (dicts, lists, numbers, strings).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        from_json(py, &json_text(&self.inner)?)
    }

    /// A copy with the given fields changed, keyed by their dotted path
    /// (`{"rudinac.w_i": 0.5, "equalise": False}`), checked like a loaded preset.
    fn replace(&self, changes: &Bound<'_, PyDict>) -> PyResult<Self> {
        let base = self.json()?;
        let mut tree = base.clone();
        for (k, v) in changes.iter() {
            let key: String = k.extract()?;
            let value = to_json(&v)?;
            // Each value checked for its type on its own, so the message can name its key.
            let mut alone = base.clone();
            set_dotted(&mut alone, &key, value.clone())?;
            if let Err(e) = serde_json::from_value::<EnginePreset>(alone) {
                return Err(err(format!("replace: {key} = {value}: {e}")));
            }
            set_dotted(&mut tree, &key, value)?;
        }
        preset_from_json(tree, "replace")
    }

    /// Writes the preset atomically; an existing file is kept unless `overwrite`.
    #[pyo3(signature = (path, overwrite = false))]
    fn save(&self, py: Python<'_>, path: PathBuf, overwrite: bool) -> PyResult<()> {
        let o = if overwrite { cairn::Overwrite::Yes } else { cairn::Overwrite::No };
        without_gil(py, "save", || engine(self.inner.save(&path, o)))
    }

    fn __getattr__<'py>(&self, py: Python<'py>, key: &str) -> PyResult<Bound<'py, PyAny>> {
        attribute(py, "", &self.json()?, key)
    }

    fn __dir__(&self) -> PyResult<Vec<String>> {
        let mut names = field_names(&self.json()?);
        names.extend(["load", "from_ron", "from_dict", "to_ron", "to_dict", "replace", "save"].map(String::from));
        Ok(names)
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other.cast::<Preset>().is_ok_and(|o| o.get().inner == self.inner)
    }

    fn __repr__(&self) -> String {
        format!("<cairn.Preset model={}>", self.inner.model.id())
    }
}

/// A rectified stereo rig: intrinsics, baseline, the mount on the rover.
#[pyclass(frozen, module = "cairn")]
#[derive(Clone)]
struct Rig {
    inner: EngineRig,
}

#[pymethods]
impl Rig {
    /// Loads and checks a rig file (RON, as a sequence's `rig.ron`).
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Self> {
        Ok(Self { inner: engine(EngineRig::load(&path))? })
    }

    /// Parses and checks RON text.
    #[staticmethod]
    #[pyo3(signature = (text, source = "<string>"))]
    fn from_ron(text: &str, source: &str) -> PyResult<Self> {
        Ok(Self { inner: engine(EngineRig::from_ron(text, Path::new(source)))? })
    }

    /// A pinhole rig with square pixels and no mount (no world positions).
    #[staticmethod]
    fn pinhole(width: u32, height: u32, fx: f64, cx: f64, cy: f64, baseline_m: f64) -> PyResult<Self> {
        let text = EngineRig::pinhole(width, height, fx, cx, cy, baseline_m).to_ron();
        Self::from_ron(&text, "<pinhole>")
    }

    /// The rig as RON text.
    fn to_ron(&self) -> String {
        self.inner.to_ron()
    }

    #[getter]
    fn width(&self) -> u32 {
        self.inner.width
    }
    #[getter]
    fn height(&self) -> u32 {
        self.inner.height
    }
    #[getter]
    fn fx(&self) -> f64 {
        self.inner.fx
    }
    #[getter]
    fn fy(&self) -> f64 {
        self.inner.fy
    }
    #[getter]
    fn cx(&self) -> f64 {
        self.inner.cx
    }
    #[getter]
    fn cy(&self) -> f64 {
        self.inner.cy
    }
    #[getter]
    fn baseline_m(&self) -> f64 {
        self.inner.baseline_m
    }

    fn __repr__(&self) -> String {
        let r = &self.inner;
        format!("<cairn.Rig {}x{} fx={} baseline={} m>", r.width, r.height, r.fx, r.baseline_m)
    }
}

/// An image array converted to what the engine reads, and whether it has colour.
fn image_from_array(arr: &Bound<'_, PyAny>, what: &str) -> PyResult<LoadedImage> {
    let Ok(untyped) = arr.cast::<PyUntypedArray>() else {
        return Err(err(format!(
            "{what}: expected a numpy array, got {}",
            arr.get_type().name().map_or_else(|_| "?".into(), |n| n.to_string())
        )));
    };
    let shape = untyped.shape().to_vec();
    let dtype = untyped.dtype().str()?.to_string();
    let (h, w, c) = match shape[..] {
        [h, w] => (h, w, 1),
        [h, w, c @ (1 | 3 | 4)] => (h, w, c),
        _ => {
            return Err(err(format!(
                "{what}: shape {shape:?} is not an image: expected H×W (grey) or H×W×3 (RGB; ×1 and ×4 with alpha are taken too)"
            )));
        }
    };
    if h == 0 || w == 0 {
        return Err(err(format!("{what}: the image is empty ({w}x{h})")));
    }
    let limits = LoadLimits::default();
    let side = |v: usize| u32::try_from(v).unwrap_or(u32::MAX);
    if !limits.admits(side(w), side(h)) {
        return Err(err(format!(
            "{what}: {w}x{h} pixels is over the limit of {} px a side / {} megapixels",
            limits.max_side_px,
            limits.max_pixels / 1_000_000
        )));
    }
    if !untyped.is_c_contiguous() {
        return Err(err(format!(
            "{what}: the array is not C-contiguous (a slice or a transpose?): pass np.ascontiguousarray(a)"
        )));
    }
    // Pixel (x, y), channel k of the interleaved array; grey arrays repeat their one channel.
    let chan = |k: usize| if c == 1 { 0 } else { k };
    if let Ok(a) = arr.extract::<PyReadonlyArrayDyn<'_, u8>>() {
        let s = a.as_slice().map_err(err)?;
        let planes: [Vec<u8>; 3] = std::array::from_fn(|k| s.iter().skip(chan(k)).step_by(c).copied().collect());
        let is_grey = planes[0] == planes[1] && planes[1] == planes[2];
        let rgb = RgbBytes::from_planes(w, h, planes).ok_or_else(|| err(format!("{what}: bad array size")))?;
        return Ok(LoadedImage { rgb: Pixels::Bytes(rgb), is_grey, damaged: None });
    }
    let to_planes = |vals: &dyn Fn(usize) -> f32| -> RgbPlanes {
        RgbPlanes::from_fn(w, h, |x, y| {
            let i = (y * w + x) * c;
            [vals(i + chan(0)), vals(i + chan(1)), vals(i + chan(2))]
        })
    };
    let planes = if let Ok(a) = arr.extract::<PyReadonlyArrayDyn<'_, u16>>() {
        let s = a.as_slice().map_err(err)?;
        // As the file loader scales 16-bit images: level k is k / 65535.
        to_planes(&|i| f32::from(s[i]) / 65535.0)
    } else if let Ok(a) = arr.extract::<PyReadonlyArrayDyn<'_, f32>>() {
        let s = a.as_slice().map_err(err)?;
        let bad = s.iter().filter(|v| !v.is_finite()).count();
        if bad > 0 {
            return Err(err(format!("{what}: {bad} of {} values are NaN or infinite", s.len())));
        }
        let out = s.iter().filter(|v| !(0.0..=1.0).contains(*v)).count();
        if out > 0 {
            return Err(err(format!(
                "{what}: {out} of {} float32 values are outside [0, 1] (float images are read as 0 = black, 1 = white)",
                s.len()
            )));
        }
        to_planes(&|i| s[i])
    } else {
        return Err(err(format!(
            "{what}: dtype {dtype} is not supported: pass uint8, uint16 or float32 in [0, 1] (e.g. a.astype(np.float32))"
        )));
    };
    let is_grey = c == 1 || (planes.r == planes.g && planes.g == planes.b);
    Ok(LoadedImage { rgb: Pixels::Float(planes), is_grey, damaged: None })
}

fn disparity_from_array(arr: &Bound<'_, PyAny>) -> PyResult<DisparityMap> {
    let a: PyReadonlyArrayDyn<'_, f32> = arr
        .extract()
        .map_err(|_| err("disparity: expected an H×W float32 array (pixels; 0, negative or NaN for no match)"))?;
    let shape = a.shape().to_vec();
    let [h, w] = shape[..] else {
        return Err(err(format!("disparity: shape {shape:?} is not H×W")));
    };
    let s = a.as_slice().map_err(|_| err("disparity: the array is not C-contiguous: pass np.ascontiguousarray(d)"))?;
    DisparityMap::from_vec(w, h, s.to_vec()).ok_or_else(|| err("disparity: bad array size"))
}

/// The maps a caller can ask for.
const MAP_NAMES: [&str; 6] = ["saliency", "binary", "disparity", "instances", "height", "features"];

fn wanted_maps(maps: Option<&Bound<'_, PyAny>>, stereo: bool) -> PyResult<Vec<String>> {
    let Some(maps) = maps else {
        let mut v = vec!["saliency".to_string(), "binary".to_string()];
        if stereo {
            v.push("disparity".into());
        }
        return Ok(v);
    };
    let names: Vec<String> = maps.extract()?;
    if let Some(bad) = names.iter().find(|n| !MAP_NAMES.contains(&n.as_str())) {
        return Err(err(format!("maps: no map called '{bad}' (maps: {})", MAP_NAMES.join(", "))));
    }
    Ok(names)
}

/// `(h, w)` data as a numpy array that owns the vector (no copy).
fn array2<T: numpy::Element>(py: Python<'_>, data: Vec<T>, w: usize, h: usize) -> PyResult<Bound<'_, PyAny>> {
    Ok(data.into_pyarray(py).reshape([h, w])?.into_any())
}

/// The record of `result` as a dict, with the maps asked for under `"maps"`.
fn result_dict<'py>(
    py: Python<'py>,
    record: &FrameRecord,
    result: &mut FrameResult,
    maps: &[String],
) -> PyResult<Bound<'py, PyAny>> {
    let dict = from_json(py, &json_text(record)?)?;
    let out = PyDict::new(py);
    let (w, h) = (result.width, result.height);
    for name in maps {
        let value = match name.as_str() {
            "saliency" => array2(py, std::mem::take(&mut result.saliency).into_vec(), w, h)?,
            "binary" => array2(py, std::mem::take(&mut result.binary).into_vec(), w, h)?,
            "disparity" if !result.disparity.is_empty() => {
                array2(py, std::mem::take(&mut result.disparity).into_vec(), w, h)?
            }
            "instances" if !result.instance_ids.is_empty() => {
                array2(py, std::mem::take(&mut result.instance_ids), w, h)?
            }
            "height" if !result.height_above_ground.is_empty() => {
                let p = std::mem::take(&mut result.height_above_ground);
                let (pw, ph) = (p.width(), p.height());
                array2(py, p.into_vec(), pw, ph)?
            }
            "features" => {
                let f = PyDict::new(py);
                for m in &result.features {
                    f.set_item(&m.name, array2(py, m.map.data().to_vec(), m.map.width(), m.map.height())?)?;
                }
                f.into_any()
            }
            _ => py.None().into_bound(py),
        };
        out.set_item(name, value)?;
    }
    dict.set_item("maps", out)?;
    Ok(dict)
}

/// The pose argument: `((x, y, z), (qw, qx, qy, qz))`, the rover in the world.
fn pose_from(pose: Option<&Bound<'_, PyAny>>) -> PyResult<Option<cairn::nalgebra::Isometry3<f64>>> {
    let Some(pose) = pose else { return Ok(None) };
    let (t, q): ([f64; 3], [f64; 4]) = pose
        .extract()
        .map_err(|_| err("pose: expected ((x, y, z), (qw, qx, qy, qz)): the rover's pose in the world, in metres"))?;
    isometry_from_parts(t, q).map(Some).map_err(|m| err(format!("pose: {m}")))
}

/// The engine's pipeline and the result buffers it reuses.
struct Engine {
    pipeline: Pipeline,
    result: FrameResult,
}

/// The detector: a preset and the engine state it reuses from call to call. Calls on one
/// detector take turns; detectors on different threads run at once (the GIL is released).
#[pyclass(frozen, module = "cairn")]
struct Detector {
    preset: EnginePreset,
    engine: Mutex<Engine>,
}

impl Detector {
    fn with_engine<T>(&self, f: impl FnOnce(&mut Engine) -> T) -> T {
        let mut guard = self.engine.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        f(&mut guard)
    }

    /// Runs one frame and returns its record and result (the record names `name`).
    fn finish<'py>(
        &self,
        py: Python<'py>,
        name: &str,
        image: &LoadedImage,
        maps: &[String],
        run: impl FnOnce(&mut Pipeline, &mut FrameResult) -> Result<(), String> + Send,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (record, mut result) = without_gil(py, "detect", || {
            self.with_engine(|e| {
                e.pipeline.set_lost_rows(image.damaged.as_ref().map(|d| d.rows_from));
                run(&mut e.pipeline, &mut e.result).map_err(|m| err(format!("{name}: {m}")))?;
                let record = FrameRecord::new(0, name, &e.result).with_damage(image.damaged.clone());
                // The maps leave with the result; the next frame allocates its own.
                Ok((record, std::mem::take(&mut e.result)))
            })
        })?;
        result_dict(py, &record, &mut result, maps)
    }
}

#[pymethods]
impl Detector {
    /// A detector running `preset` (the default preset when omitted).
    #[new]
    #[pyo3(signature = (preset = None))]
    fn py_new(preset: Option<&Preset>) -> Self {
        let preset = preset.map_or_else(EnginePreset::builtin, |p| p.inner.clone());
        let pipeline = Pipeline::new(preset.clone());
        Self { preset, engine: Mutex::new(Engine { pipeline, result: FrameResult::default() }) }
    }

    /// The preset it runs.
    #[getter]
    fn preset(&self) -> Preset {
        Preset { inner: self.preset.clone() }
    }

    /// Detects hazards in one image: H×W×3 (RGB) or H×W (grey), uint8, uint16 or float32 in
    /// [0, 1]. Returns the frame's JSONL record as a dict, with `"maps"` (numpy arrays).
    #[pyo3(signature = (image, *, maps = None, name = ""))]
    fn detect<'py>(
        &self,
        py: Python<'py>,
        image: &Bound<'py, PyAny>,
        maps: Option<&Bound<'py, PyAny>>,
        name: &str,
    ) -> PyResult<Bound<'py, PyAny>> {
        let img = image_from_array(image, "image")?;
        let maps = wanted_maps(maps, false)?;
        self.finish(py, name, &img, &maps, |p, out| p.run(&img.rgb, img.is_grey, out))
    }

    /// Detects hazards in a rectified pair and places them in metres: `pose` is the rover's
    /// pose in the world `((x, y, z), (qw, qx, qy, qz))`, `disparity` an H×W float32 map to use
    /// instead of matching.
    #[pyo3(signature = (left, right, rig, *, pose = None, disparity = None, maps = None, name = ""))]
    #[allow(clippy::too_many_arguments)]
    fn detect_pair<'py>(
        &self,
        py: Python<'py>,
        left: &Bound<'py, PyAny>,
        right: &Bound<'py, PyAny>,
        rig: &Rig,
        pose: Option<&Bound<'py, PyAny>>,
        disparity: Option<&Bound<'py, PyAny>>,
        maps: Option<&Bound<'py, PyAny>>,
        name: &str,
    ) -> PyResult<Bound<'py, PyAny>> {
        let l = image_from_array(left, "left")?;
        let r = image_from_array(right, "right")?;
        let world_from_rover = pose_from(pose)?;
        let precomputed = disparity.map(disparity_from_array).transpose()?;
        let maps = wanted_maps(maps, true)?;
        let rig = &rig.inner;
        self.finish(py, name, &l, &maps, |p, out| {
            let input = StereoInput { right: &r.rgb, rig, world_from_rover, precomputed: precomputed.as_ref() };
            p.run_stereo(&l.rgb, l.is_grey, &input, out)
        })
    }

    /// Detects hazards in an image file read by the engine's own decoder (what `cairn run`
    /// reads), or in its bytes when `data` is given (`path` then only names it).
    #[pyo3(signature = (path, *, data = None, maps = None, accept_damaged = false))]
    fn detect_file<'py>(
        &self,
        py: Python<'py>,
        path: PathBuf,
        data: Option<&Bound<'py, PyBytes>>,
        maps: Option<&Bound<'py, PyAny>>,
        accept_damaged: bool,
    ) -> PyResult<Bound<'py, PyAny>> {
        let limits = LoadLimits { accept_damaged, ..LoadLimits::default() };
        let bytes = data.map(PyBytesMethods::as_bytes);
        let img = without_gil(py, "decode", || {
            engine(match bytes {
                Some(b) => decode_rgb(&path, b, limits),
                None => load_rgb(&path, limits),
            })
        })?;
        let maps = wanted_maps(maps, false)?;
        let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        self.finish(py, &name, &img, &maps, |p, out| p.run(&img.rgb, img.is_grey, out))
    }

    fn __repr__(&self) -> String {
        format!("<cairn.Detector model={}>", self.preset.model.id())
    }
}

/// Three planes as one interleaved RGB buffer.
fn interleave<T: Copy>(planes: [&[T]; 3]) -> Vec<T> {
    let [r, g, b] = planes;
    r.iter().zip(g).zip(b).flat_map(|((&r, &g), &b)| [r, g, b]).collect()
}

/// The decoded image as an H×W×3 array: uint8 for 8-bit files, float32 in [0, 1] for deeper.
fn image_array(py: Python<'_>, img: LoadedImage) -> PyResult<Bound<'_, PyAny>> {
    let (w, h) = (img.rgb.width(), img.rgb.height());
    let data = match img.rgb {
        Pixels::Bytes(b) => interleave(b.planes.each_ref().map(Vec::as_slice)).into_pyarray(py).into_any(),
        Pixels::Float(p) => interleave(p.planes().map(Plane::data)).into_pyarray(py).into_any(),
    };
    data.call_method1("reshape", ((h, w, 3),))
}

/// Reads an image file with the engine's decoder (the pixels `cairn run` sees).
#[pyfunction]
#[pyo3(signature = (path, *, accept_damaged = false))]
fn load_image(py: Python<'_>, path: PathBuf, accept_damaged: bool) -> PyResult<Bound<'_, PyAny>> {
    let limits = LoadLimits { accept_damaged, ..LoadLimits::default() };
    let img = without_gil(py, "load_image", || engine(load_rgb(&path, limits)))?;
    image_array(py, img)
}

/// Decodes image bytes with the engine's decoder; `name` names them in errors.
#[pyfunction]
#[pyo3(signature = (data, name = "<bytes>"))]
fn decode_image<'py>(py: Python<'py>, data: &Bound<'py, PyBytes>, name: &str) -> PyResult<Bound<'py, PyAny>> {
    let bytes = data.as_bytes();
    let img = without_gil(py, "decode_image", || engine(decode_rgb(Path::new(name), bytes, LoadLimits::default())))?;
    image_array(py, img)
}

/// Reads a disparity file (16-bit PNG in 1/256 px, PFM, float TIFF) as H×W float32, 0 where
/// there is no match.
#[pyfunction]
fn load_disparity(py: Python<'_>, path: PathBuf) -> PyResult<Bound<'_, PyAny>> {
    let d = without_gil(py, "load_disparity", || engine(DisparityMap::load(&path, LoadLimits::default())))?;
    let (w, h) = (d.width(), d.height());
    array2(py, d.into_vec(), w, h)
}

/// Runs a preset over anything `cairn run --input` reads (an image, a folder, a stereo
/// sequence), with tracking, as the CLI does. Returns the frame records (dicts, the JSONL's);
/// `out` also writes them as JSONL (through `<out>.partial`, as the CLI). Bad frames are
/// skipped and reported as warnings. The GIL is released for the whole run.
#[pyfunction]
#[pyo3(signature = (path, preset = None, *, out = None, jobs = 0, accept_damaged = false, overwrite = false))]
fn run<'py>(
    py: Python<'py>,
    path: PathBuf,
    preset: Option<&Preset>,
    out: Option<PathBuf>,
    jobs: usize,
    accept_damaged: bool,
    overwrite: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let preset = preset.map_or_else(EnginePreset::builtin, |p| p.inner.clone());
    if let Some(o) = &out
        && o.exists()
        && !overwrite
    {
        return Err(err(format!("{}: exists; pass overwrite=True to replace it", o.display())));
    }
    let jobs = if jobs == 0 { std::thread::available_parallelism().map_or(1, usize::from) } else { jobs };
    let (lines, notices, summary) = without_gil(py, "run", || {
        // A bag cut short is read up to the cut when damaged input is accepted, as `cairn run` does.
        let source = engine(FrameSource::open_with(&path, &cairn::input::bag::BagOptions::default(), accept_damaged))?;
        let mut writer = out.as_deref().map(JsonlWriter::create).transpose().map_err(err)?;
        let mut lines = Vec::new();
        // What the bag says of itself (unpaired images, missing transforms, damage) comes first.
        let mut notices: Vec<String> = source
            .bag()
            .map(|b| b.notes.iter().map(|n| format!("{}: {n}", b.path.display())).collect())
            .unwrap_or_default();
        let opts = RunOptions {
            limits: LoadLimits { accept_damaged, ..LoadLimits::default() },
            jobs,
            ..RunOptions::default()
        };
        let summary = run_source(
            &source,
            &preset,
            &opts,
            &mut |frame, result, _| {
                let record = FrameRecord::of_frame(frame, result);
                if let Some(w) = writer.as_mut() {
                    w.write(&record)?;
                }
                lines.push(serde_json::to_string(&record).unwrap_or_default());
                Ok(())
            },
            &mut |n: Notice| notices.push(n.to_string()),
        );
        if let Some((_, why)) = &summary.stopped {
            let kept = writer.map(JsonlWriter::keep_partial);
            let at = kept.map(|p| format!(" (the finished frames are in {})", p.display())).unwrap_or_default();
            return Err(err(format!("{why}{at}")));
        }
        if let Some(w) = writer {
            w.finish().map_err(err)?;
        }
        Ok((lines, notices, summary))
    })?;
    let warnings = py.import("warnings")?;
    for n in &notices {
        warnings.call_method1("warn", (n.as_str(), py.get_type::<CairnWarning>()))?;
    }
    let records = PyList::empty(py);
    for line in &lines {
        records.append(from_json(py, line)?)?;
    }
    if summary.frames > 0 && summary.failed == summary.frames {
        return Err(err(format!("{}: every one of its {} frames failed", path.display(), summary.frames)));
    }
    Ok(records.into_any())
}

pyo3::create_exception!(
    _cairn,
    CairnWarning,
    pyo3::exceptions::PyUserWarning,
    "A frame skipped or a notice from a run."
);

#[pymodule]
fn _cairn(m: &Bound<'_, PyModule>) -> PyResult<()> {
    // As the CLI does: freed frame buffers are kept, not returned to the system and faulted in
    // again every frame.
    cairn::allocator::keep_freed_memory();
    m.add("CairnError", m.py().get_type::<CairnError>())?;
    m.add("CairnWarning", m.py().get_type::<CairnWarning>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("MAP_NAMES", MAP_NAMES.to_vec())?;
    m.add_class::<Preset>()?;
    m.add_class::<Section>()?;
    m.add_class::<Rig>()?;
    m.add_class::<Detector>()?;
    m.add_function(wrap_pyfunction!(load_image, m)?)?;
    m.add_function(wrap_pyfunction!(decode_image, m)?)?;
    m.add_function(wrap_pyfunction!(load_disparity, m)?)?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    Ok(())
}
