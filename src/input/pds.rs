//! PDS3 labels (ODL text): the camera model and the rover's pose of a Mars rover image.
//!
//! MSL's frames are x forward, y right, z down (ROVER_NAV_FRAME) and x north, y east, z down
//! (SITE_FRAME); cairn's rover frame is x forward, y left, z up, so both are turned by
//! F = diag(1, −1, −1) on the way in: the world frame is then x north, y west, z up.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Matrix3, Quaternion, Rotation3, Translation3, UnitQuaternion, Vector3};

use crate::error::{Error, Result};
use crate::stereo::cahvor::Cahvor;

/// Keys of a label, `GROUP.KEY` inside a group (`OBJECT.KEY` inside an object), with their raw
/// values and lines.
#[derive(Clone, Debug, Default)]
pub struct Odl {
    values: HashMap<String, (String, usize)>,
}

impl Odl {
    /// Parses ODL text; the error names the line.
    pub fn parse(text: &str) -> std::result::Result<Self, (usize, String)> {
        let mut values = HashMap::new();
        let mut stack: Vec<String> = Vec::new();
        let mut lines = text.lines().enumerate().peekable();
        while let Some((i, raw)) = lines.next() {
            let line = strip_comment(raw).trim().to_string();
            if line.is_empty() {
                continue;
            }
            if line == "END" {
                break;
            }
            let Some((key, value)) = line.split_once('=') else {
                return Err((i + 1, format!("expected KEY = VALUE, found '{}'", truncate(&line))));
            };
            let key = key.trim().to_string();
            let mut value = value.trim().to_string();
            // A parenthesised or quoted value may run over several lines.
            while !balanced(&value) {
                let Some((_, more)) = lines.next() else {
                    return Err((i + 1, format!("{key}: the value never closes its brackets or quotes")));
                };
                value.push(' ');
                value.push_str(strip_comment(more).trim());
            }
            match key.as_str() {
                "GROUP" | "OBJECT" => stack.push(value.trim_matches('"').to_string()),
                "END_GROUP" | "END_OBJECT" => {
                    stack.pop();
                }
                _ => {
                    let path = if stack.is_empty() { key } else { format!("{}.{key}", stack.join(".")) };
                    values.entry(path).or_insert((value, i + 1));
                }
            }
        }
        Ok(Self { values })
    }

    /// The raw value at `path` and its line.
    #[must_use]
    pub fn get(&self, path: &str) -> Option<(&str, usize)> {
        self.values.get(path).map(|(v, l)| (v.as_str(), *l))
    }

    /// A `(a, b, c)` value as numbers (units such as `<m>` are dropped).
    pub fn numbers(&self, path: &str) -> std::result::Result<Vec<f64>, (usize, String)> {
        let (v, line) = self.get(path).ok_or((0, format!("{path} is missing")))?;
        let inner = v.trim().trim_start_matches('(').trim_end_matches(')');
        inner
            .split(',')
            .map(|s| {
                let s = s.split('<').next().unwrap_or_default().trim();
                s.parse::<f64>()
                    .ok()
                    .filter(|x| x.is_finite())
                    .ok_or_else(|| (line, format!("{path}: '{s}' is not a finite number")))
            })
            .collect()
    }

    /// A string value without its quotes.
    #[must_use]
    pub fn text(&self, path: &str) -> Option<&str> {
        self.get(path).map(|(v, _)| v.trim().trim_matches('"'))
    }
}

fn strip_comment(s: &str) -> &str {
    match s.find("/*") {
        Some(i) => &s[..i],
        None => s,
    }
}

fn balanced(v: &str) -> bool {
    let opens = v.matches('(').count() + v.matches('{').count();
    let closes = v.matches(')').count() + v.matches('}').count();
    opens <= closes && v.matches('"').count().is_multiple_of(2)
}

fn truncate(s: &str) -> String {
    s.chars().take(60).collect()
}

/// What a label says of its image's geometry, in cairn's frames.
#[derive(Clone, Debug)]
pub struct LabelGeometry {
    /// Image width the model is for (px).
    pub width: u32,
    /// Image height (px).
    pub height: u32,
    /// The camera model in cairn's rover frame (x forward, y left, z up).
    pub camera: Cahvor,
    /// The rover's pose in the world (the label's site frame turned to z up), when given.
    pub world_from_rover: Option<Isometry3<f64>>,
    /// The image's start time, when given.
    pub start_time: Option<String>,
}

/// F = diag(1, −1, −1): MSL's z-down frames to cairn's z-up ones.
fn flip() -> Matrix3<f64> {
    Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0))
}

impl LabelGeometry {
    /// Reads a label file.
    pub fn load(path: &Path) -> Result<Self> {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, "cannot read label", e))?;
        // Labels are ASCII; an attached label is followed by binary image data.
        let text = String::from_utf8_lossy(&bytes[..bytes.len().min(1 << 20)]);
        Self::from_text(&text, path)
    }

    /// Parses label text; `path` names it in errors.
    pub fn from_text(text: &str, path: &Path) -> Result<Self> {
        let bad = |(line, m): (usize, String)| Error::content(path, (line > 0).then_some((line, 1)), m);
        let odl = Odl::parse(text).map_err(bad)?;
        let g = "GEOMETRIC_CAMERA_MODEL_PARMS";
        let model = odl.text(&format!("{g}.MODEL_TYPE")).unwrap_or_default();
        if !model.eq_ignore_ascii_case("CAHVOR") && !model.eq_ignore_ascii_case("CAHV") {
            return Err(Error::content(
                path,
                None,
                format!("no CAHV or CAHVOR camera model ({g}.MODEL_TYPE is '{model}')"),
            ));
        }
        let vec3 = |k: usize| -> Result<Vector3<f64>> {
            let key = format!("{g}.MODEL_COMPONENT_{k}");
            let v = odl.numbers(&key).map_err(bad)?;
            if v.len() != 3 {
                return Err(Error::content(path, odl.get(&key).map(|(_, l)| (l, 1)), format!("{key} needs 3 numbers")));
            }
            Ok(Vector3::new(v[0], v[1], v[2]))
        };
        let (c, a, h, v) = (vec3(1)?, vec3(2)?, vec3(3)?, vec3(4)?);
        let (o, r) = if model.eq_ignore_ascii_case("CAHVOR") {
            let o = vec3(5)?;
            let r = vec3(6)?;
            (o, [r.x, r.y, r.z])
        } else {
            (a, [0.0; 3])
        };
        if (a.norm() - 1.0).abs() > 1e-3 || (o.norm() - 1.0).abs() > 1e-3 {
            return Err(Error::content(path, None, "camera model: A and O must be unit vectors"));
        }
        let frame = odl.text(&format!("{g}.REFERENCE_COORD_SYSTEM_NAME")).unwrap_or("ROVER_NAV_FRAME");
        if frame != "ROVER_NAV_FRAME" {
            return Err(Error::content(
                path,
                None,
                format!("the camera model is in {frame}; cairn reads models in ROVER_NAV_FRAME"),
            ));
        }
        let f = flip();
        let camera = Cahvor { c, a, h, v, o, r }.transformed(&f);
        let dims = |k: &str| odl.numbers(&format!("IMAGE.{k}")).ok().and_then(|v| v.first().copied());
        let (width, height) = match (dims("LINE_SAMPLES"), dims("LINES")) {
            (Some(w), Some(hh)) if w >= 1.0 && hh >= 1.0 => (w as u32, hh as u32),
            _ => return Err(Error::content(path, None, "IMAGE.LINES and IMAGE.LINE_SAMPLES are missing")),
        };
        let rc = "ROVER_COORD_SYSTEM_PARMS";
        let world_from_rover = match (
            odl.numbers(&format!("{rc}.ORIGIN_OFFSET_VECTOR")),
            odl.numbers(&format!("{rc}.ORIGIN_ROTATION_QUATERNION")),
        ) {
            (Ok(t), Ok(q)) if t.len() == 3 && q.len() == 4 => {
                let quat = Quaternion::new(q[0], q[1], q[2], q[3]);
                if (quat.norm() - 1.0).abs() > 1e-3 {
                    return Err(Error::content(
                        path,
                        odl.get(&format!("{rc}.ORIGIN_ROTATION_QUATERNION")).map(|(_, l)| (l, 1)),
                        format!("ORIGIN_ROTATION_QUATERNION has norm {:.6}, not 1", quat.norm()),
                    ));
                }
                // site_from_rover in MSL's frames, turned by F on both sides.
                let r = UnitQuaternion::from_quaternion(quat).to_rotation_matrix();
                let r = Rotation3::from_matrix_unchecked(f * r.matrix() * f);
                let tv = f * Vector3::new(t[0], t[1], t[2]);
                Some(Isometry3::from_parts(Translation3::from(tv), UnitQuaternion::from_rotation_matrix(&r)))
            }
            _ => None,
        };
        Ok(Self { width, height, camera, world_from_rover, start_time: odl.text("START_TIME").map(str::to_string) })
    }
}

impl LabelGeometry {
    /// The image's start time in seconds since 1970-01-01 UTC, when the label gives one.
    #[must_use]
    pub fn start_time_secs(&self) -> Option<f64> {
        self.start_time.as_deref().and_then(iso_utc_secs)
    }
}

/// Seconds since the Unix epoch of an ISO-8601 UTC time `YYYY-MM-DDThh:mm:ss[.fff][Z]`.
#[must_use]
pub fn iso_utc_secs(s: &str) -> Option<f64> {
    let s = s.trim().trim_end_matches('Z');
    let (date, time) = s.split_once('T')?;
    let mut d = date.split('-').map(str::parse::<i64>);
    let (y, m, day) = (d.next()?.ok()?, d.next()?.ok()?, d.next()?.ok()?);
    let mut t = time.split(':');
    let (hh, mm) = (t.next()?.parse::<i64>().ok()?, t.next()?.parse::<i64>().ok()?);
    let ss: f64 = t.next()?.parse().ok()?;
    if !(1..=12).contains(&m) || !(1..=31).contains(&day) || !(0..24).contains(&hh) || !(0..60).contains(&mm) {
        return None;
    }
    // Days from the civil date (Hinnant's algorithm).
    let (y, m) = if m <= 2 { (y - 1, m + 9) } else { (y, m - 3) };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let doy = (153 * m + 2) / 5 + day - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    let days = era * 146_097 + doe - 719_468;
    Some((days * 86_400 + hh * 3600 + mm * 60) as f64 + ss)
}

/// The label of an image: `<stem>.LBL` (or `.lbl`) beside it, or a label whose stem differs from
/// the image's in the last character only (PDS EDRs: `…M_.jpg` with `…M1.LBL`). Reads the
/// image's folder; a source of many images lists it once and uses [`label_among`].
#[must_use]
pub fn label_for(image: &Path) -> Option<PathBuf> {
    label_among(image, &labels_in(image.parent()?))
}

/// The PDS label files (`.LBL`, `.lbl`) in `dir`.
#[must_use]
pub fn labels_in(dir: &Path) -> Vec<PathBuf> {
    let Ok(rd) = std::fs::read_dir(dir) else { return Vec::new() };
    rd.filter_map(std::result::Result::ok).map(|e| e.path()).filter(|p| is_label_path(p)).collect()
}

/// True for a `.LBL` / `.lbl` file name.
#[must_use]
pub fn is_label_path(p: &Path) -> bool {
    p.extension().is_some_and(|e| e.eq_ignore_ascii_case("lbl"))
}

/// [`label_for`] among the label files `labels` of the image's folder.
#[must_use]
pub fn label_among(image: &Path, labels: &[PathBuf]) -> Option<PathBuf> {
    let stem = image.file_stem()?.to_string_lossy().into_owned();
    let dir = image.parent()?;
    for ext in ["LBL", "lbl"] {
        let p = dir.join(format!("{stem}.{ext}"));
        if labels.contains(&p) {
            return Some(p);
        }
    }
    let base: String = stem.chars().take(stem.chars().count().saturating_sub(1)).collect();
    if base.len() < 8 {
        return None;
    }
    let mut found: Vec<&PathBuf> = labels
        .iter()
        .filter(|p| {
            p.parent() == Some(dir)
                && p.file_stem().is_some_and(|s| {
                    let s = s.to_string_lossy();
                    s.len() == stem.len() && s.starts_with(&base)
                })
        })
        .collect();
    found.sort();
    found.into_iter().next().cloned()
}

#[cfg(test)]
#[allow(clippy::unreadable_literal)] // numbers as the PDS label writes them
mod tests {
    use super::*;

    const LABEL: &str = r#"PDS_VERSION_ID = PDS3
START_TIME = 2014-11-02T23:52:40.988
/* CAMERA_MODEL DATA ELEMENTS */
GROUP                             = GEOMETRIC_CAMERA_MODEL_PARMS
  MODEL_TYPE                      = CAHVOR
  MODEL_COMPONENT_NAME            = ("CENTER","AXIS","HORIZONTAL",
                                     "VERTICAL","OPTICAL","RADIAL")
  MODEL_COMPONENT_1               = (0.919793,0.344649,-1.8811)
  MODEL_COMPONENT_2               = (0.880724,-0.00568853,0.473577)
  MODEL_COMPONENT_3               = (113.326,305.454,59.8235)
  MODEL_COMPONENT_4               = (-34.7634,0.256212,328.976)
  MODEL_COMPONENT_5               = (0.880724,-0.00569088,0.473578)
  MODEL_COMPONENT_6               = (0.0,0.000116412,0.00639452)
  REFERENCE_COORD_SYSTEM_NAME     = "ROVER_NAV_FRAME"
END_GROUP                         = GEOMETRIC_CAMERA_MODEL_PARMS
GROUP                             = ROVER_COORD_SYSTEM_PARMS
  ORIGIN_OFFSET_VECTOR            = (-32.7561,-3.02973,-5.24775)
  ORIGIN_ROTATION_QUATERNION      = (0.404372,-0.0931542,-0.046992,0.908624)
END_GROUP                         = ROVER_COORD_SYSTEM_PARMS
INSTRUMENT_IDLE_TIMEOUT           = 300 <s>
OBJECT                            = IMAGE
  LINES                           = 256
  LINE_SAMPLES                    = 256
END_OBJECT                        = IMAGE
END
"#;

    #[test]
    fn a_navcam_label_gives_the_camera_above_the_ground_looking_forward_and_down() {
        let g = LabelGeometry::from_text(LABEL, Path::new("a.LBL")).unwrap();
        assert_eq!((g.width, g.height), (256, 256));
        // 1.88 m up, 0.92 m ahead, 0.34 m right (so y = −0.34 in cairn's frame).
        assert!((g.camera.c - Vector3::new(0.919793, -0.344649, 1.8811)).norm() < 1e-9);
        let axis = g.camera.a;
        assert!(axis.x > 0.8 && axis.z < -0.4, "looks forward and down: {axis}");
        let w = g.world_from_rover.unwrap();
        assert!((w.translation.vector - Vector3::new(-32.7561, 3.02973, 5.24775)).norm() < 1e-9);
        // The rover's up stays (nearly) up in the world.
        assert!((w.rotation * Vector3::z()).z > 0.95);
        assert_eq!(g.start_time.as_deref(), Some("2014-11-02T23:52:40.988"));
        // 2014-11-02 is day 16 376 after 1970-01-01.
        let t = g.start_time_secs().unwrap();
        assert!((t - (16_376.0 * 86_400.0 + 23.0 * 3600.0 + 52.0 * 60.0 + 40.988)).abs() < 1e-6, "{t}");
        assert_eq!(iso_utc_secs("1970-01-01T00:00:00Z"), Some(0.0));
        assert_eq!(iso_utc_secs("2000-03-01T00:00:00"), Some(951_868_800.0));
        assert_eq!(iso_utc_secs("not a time"), None);
    }

    #[test]
    fn malformed_labels_name_the_line_or_the_missing_part() {
        let cases = [
            (
                LABEL.replace("MODEL_TYPE                      = CAHVOR", "MODEL_TYPE = PSPH"),
                "no CAHV or CAHVOR camera model",
            ),
            (
                LABEL.replace("(113.326,305.454,59.8235)", "(113.326,x,59.8235)"),
                "a.LBL:10:1: GEOMETRIC_CAMERA_MODEL_PARMS.MODEL_COMPONENT_3: 'x' is not a finite number",
            ),
            (
                LABEL.replace("  MODEL_COMPONENT_4               = (-34.7634,0.256212,328.976)\n", ""),
                "MODEL_COMPONENT_4 is missing",
            ),
            (LABEL.replace("0.404372,-0.0931542", "0.9,-0.9"), "ORIGIN_ROTATION_QUATERNION has norm"),
            (
                LABEL.replace("  LINES                           = 256\n", ""),
                "IMAGE.LINES and IMAGE.LINE_SAMPLES are missing",
            ),
            (LABEL.replace("= (0.919793,0.344649,-1.8811)", "= (0.919793,0.344649"), "never closes"),
            ("this is not a label".to_string(), "a.LBL:1:1: expected KEY = VALUE"),
        ];
        for (text, want) in cases {
            let e = LabelGeometry::from_text(&text, Path::new("a.LBL")).unwrap_err().to_string();
            assert!(e.contains(want), "{e}\n  want {want}");
        }
    }

    #[test]
    fn labels_are_found_beside_their_images() {
        let dir = tempfile::tempdir().unwrap();
        let img = dir.path().join("NLB_468243567EDR_D0440568TRAV00293M_.jpg");
        std::fs::write(&img, b"x").unwrap();
        std::fs::write(dir.path().join("NLB_468243567EDR_D0440568TRAV00293M1.LBL"), b"x").unwrap();
        assert_eq!(label_for(&img).unwrap().file_name().unwrap(), "NLB_468243567EDR_D0440568TRAV00293M1.LBL");
        let other = dir.path().join("plain.png");
        std::fs::write(&other, b"x").unwrap();
        assert!(label_for(&other).is_none());
    }
}
