//! Rock geometry and the hazard filters' parameters.

use serde::{Deserialize, Serialize};

/// Rock size model and the limits that make a rock a hazard.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HazardParams {
    /// Rock height / diameter. Golombek & Rapp (1997, JGR 102(E2)) find Martian rocks at the
    /// Viking and Pathfinder sites about half as high as they are wide; 0.5 is their ratio.
    pub height_ratio: f64,
    /// Rocks narrower than this are no hazard to the wheels (m).
    pub min_diameter_m: f64,
    /// The size rule's allowance for the measurement (px): a rock is too small only when it
    /// would be narrower than `min_diameter_m` with this many pixels more at its range. A box
    /// a pixel or two short of the rock (a faint edge, a face cut at the terminator) makes a rock
    /// just above the limit measure below it; near the limit, keeping a rock that may be a
    /// little small costs the rover a detour, missing one that is not costs a wheel. 0: the
    /// measured width alone.
    pub size_margin_px: f64,
    /// Wider than this is terrain (a ridge, a shadowed slope, the horizon), not a rock (m).
    pub max_diameter_m: f64,
    /// Hazards beyond this range are left to a later frame (m); the rover plans legs of 4-5 m.
    pub max_range_m: f64,
    /// The range rule's allowance for the measurement (disparity px): a rock placed by stereo is
    /// too far only when it would still be beyond `max_range_m` with this much more disparity.
    /// At the limit a rock's range rests on a disparity of a few pixels (12 px at 5 m for a
    /// 0.12 m baseline), where a quarter pixel is 2 % of the range: a rock just inside the limit
    /// measures just beyond it. 0: the measured range alone; hazards with no disparity (one
    /// camera, the ground plane) always have the measured range alone.
    pub range_margin_px: f64,
    /// Rocks lower than this are no hazard: the rover's clearance (m; 0 turns the rule off).
    /// Measured heights when the ground stage gives them, else the Golombek height.
    pub min_height_m: f64,
}

impl Default for HazardParams {
    fn default() -> Self {
        Self {
            height_ratio: 0.5,
            min_diameter_m: 0.1,
            size_margin_px: 0.0,
            max_diameter_m: 3.0,
            max_range_m: 5.0,
            range_margin_px: 0.0,
            min_height_m: 0.0,
        }
    }
}

impl HazardParams {
    /// Checks every value; the error names the field.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        if !(self.height_ratio.is_finite() && self.height_ratio > 0.0 && self.height_ratio <= 2.0) {
            return Err(("height_ratio", format!("height_ratio must be in (0, 2], got {}", self.height_ratio)));
        }
        for (key, v) in [
            ("min_diameter_m", self.min_diameter_m),
            ("max_diameter_m", self.max_diameter_m),
            ("max_range_m", self.max_range_m),
            ("min_height_m", self.min_height_m),
            ("size_margin_px", self.size_margin_px),
            ("range_margin_px", self.range_margin_px),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err((key, format!("{key} must be a finite number >= 0, got {v}")));
            }
        }
        if self.max_diameter_m < self.min_diameter_m {
            return Err((
                "max_diameter_m",
                format!(
                    "max_diameter_m ({}) is below min_diameter_m ({}): no rock could be kept",
                    self.max_diameter_m, self.min_diameter_m
                ),
            ));
        }
        if self.max_range_m == 0.0 {
            return Err(("max_range_m", "max_range_m of 0 m keeps no hazard".into()));
        }
        Ok(())
    }
}

/// Where a rock was measured: its range, and the disparity that range rests on (full-resolution
/// px; `None` without stereo), for `range_margin_px`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Range {
    /// Distance from the camera to the rock's centre (m).
    pub range_m: f64,
    /// The disparity it was measured at (px).
    pub disparity_px: Option<f64>,
}

impl Range {
    /// A range with no disparity behind it (no allowance).
    #[must_use]
    pub fn measured(range_m: f64) -> Self {
        Self { range_m, disparity_px: None }
    }

    /// The range the rock would have with `margin_px` more disparity: range · d / (d + margin)
    /// (depth is inversely proportional to disparity along the ray).
    #[must_use]
    pub fn nearest(&self, margin_px: f64) -> f64 {
        match self.disparity_px {
            Some(d) if d.is_finite() && d > 0.0 && margin_px > 0.0 => self.range_m * d / (d + margin_px),
            _ => self.range_m,
        }
    }
}

/// The verdict on a rock of this diameter and height at this range (with the disparity behind
/// it, for `range_margin_px`), `metres_per_px` the size of a pixel at the rock (for
/// `size_margin_px`).
#[must_use]
pub fn judge(
    diameter_m: f64,
    height_m: f64,
    range: Range,
    metres_per_px: f64,
    params: &HazardParams,
) -> super::HazardStatus {
    use super::HazardStatus;
    let margin_m = if metres_per_px.is_finite() { params.size_margin_px * metres_per_px } else { 0.0 };
    if diameter_m + margin_m < params.min_diameter_m {
        HazardStatus::TooSmall
    } else if range.nearest(params.range_margin_px) > params.max_range_m {
        HazardStatus::TooFar
    } else if diameter_m > params.max_diameter_m {
        HazardStatus::TooLarge
    } else if height_m < params.min_height_m {
        HazardStatus::TooLow
    } else {
        HazardStatus::Kept
    }
}

/// Distance (m) from the front face seen at the box centre to the rock's vertical axis, for a
/// rock of diameter `d`.
///
/// A rock is taken as a dome (half of an ellipsoid with horizontal radius D/2, the rest buried).
/// The box spans the visible dome, so its centre looks at half the dome's height, where the dome
/// is √(1 − ½²) · D/2 = (√3/4) · D ≈ 0.43 D in radius: that far behind the seen point along the
/// viewing ray lies the axis, which is taken as the rock's position. A fully exposed rock would
/// be D/2 deep; a flatter one, less: the dome sits between.
#[must_use]
pub fn centre_depth_behind_face(d: f64) -> f64 {
    (3f64.sqrt() / 4.0) * d
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rock_just_under_the_limit_is_kept_within_the_size_margin() {
        use crate::hazard::HazardStatus;
        // 0.095 m over 12 px: 7.9 mm a pixel. One pixel more makes it 0.103 m.
        let per_px = 0.095 / 12.0;
        let mut p = HazardParams::default();
        assert_eq!(judge(0.095, 0.05, Range::measured(3.0), per_px, &p), HazardStatus::TooSmall);
        p.size_margin_px = 1.0;
        assert_eq!(judge(0.095, 0.05, Range::measured(3.0), per_px, &p), HazardStatus::Kept);
        // Half a pixel is not enough, and a rock well under the limit stays too small.
        p.size_margin_px = 0.5;
        assert_eq!(judge(0.095, 0.05, Range::measured(3.0), per_px, &p), HazardStatus::TooSmall);
        p.size_margin_px = 1.0;
        assert_eq!(judge(0.06, 0.03, Range::measured(3.0), 0.06 / 8.0, &p), HazardStatus::TooSmall);
        // The margin is for the size rule only: the largest size stays as measured.
        p.max_diameter_m = 0.3;
        assert_eq!(judge(0.299, 0.1, Range::measured(3.0), 0.01, &p), HazardStatus::Kept);
        assert_eq!(judge(0.31, 0.1, Range::measured(3.0), 0.01, &p), HazardStatus::TooLarge);
        let bad = HazardParams { size_margin_px: f64::NAN, ..HazardParams::default() };
        assert_eq!(bad.validate().unwrap_err().0, "size_margin_px");
    }

    #[test]
    fn a_stereo_rock_just_beyond_the_limit_is_kept_within_the_range_margin() {
        use crate::hazard::HazardStatus;
        // 5.05 m measured at 12 px: with a quarter pixel more it would be 4.95 m.
        let at = Range { range_m: 5.05, disparity_px: Some(12.0) };
        let mut p = HazardParams::default();
        assert_eq!(judge(0.2, 0.1, at, 0.01, &p), HazardStatus::TooFar);
        p.range_margin_px = 0.25;
        assert!((at.nearest(0.25) - 5.05 * 12.0 / 12.25).abs() < 1e-12);
        assert_eq!(judge(0.2, 0.1, at, 0.01, &p), HazardStatus::Kept);
        // A rock well beyond stays too far, and one with no disparity has no allowance.
        assert_eq!(judge(0.2, 0.1, Range { range_m: 5.3, disparity_px: Some(12.0) }, 0.01, &p), HazardStatus::TooFar);
        assert_eq!(judge(0.2, 0.1, Range::measured(5.05), 0.01, &p), HazardStatus::TooFar);
        let bad = HazardParams { range_margin_px: -1.0, ..HazardParams::default() };
        assert_eq!(bad.validate().unwrap_err().0, "range_margin_px");
    }

    #[test]
    fn limits_that_keep_nothing_are_refused() {
        let mut p = HazardParams::default();
        assert_eq!(p.validate(), Ok(()));
        p.max_diameter_m = 0.05;
        assert_eq!(p.validate().unwrap_err().0, "max_diameter_m");
        let p = HazardParams { height_ratio: 0.0, ..HazardParams::default() };
        assert_eq!(p.validate().unwrap_err().0, "height_ratio");
        let p = HazardParams { max_range_m: f64::NAN, ..HazardParams::default() };
        assert_eq!(p.validate().unwrap_err().0, "max_range_m");
        let p = HazardParams { min_height_m: -0.1, ..HazardParams::default() };
        assert_eq!(p.validate().unwrap_err().0, "min_height_m");
    }

    #[test]
    fn a_rock_lower_than_the_clearance_is_too_low_and_the_range_rule_comes_first() {
        let p = HazardParams { min_height_m: 0.1, ..HazardParams::default() };
        assert_eq!(judge(0.4, 0.05, Range::measured(3.0), 0.01, &p), crate::hazard::HazardStatus::TooLow);
        assert_eq!(judge(0.4, 0.2, Range::measured(3.0), 0.01, &p), crate::hazard::HazardStatus::Kept);
        assert_eq!(judge(0.4, 0.05, Range::measured(9.0), 0.01, &p), crate::hazard::HazardStatus::TooFar);
    }

    #[test]
    fn the_dome_axis_is_between_a_third_and_a_half_diameter_behind_the_face() {
        let k = centre_depth_behind_face(1.0);
        assert!(k > 0.4 && k < 0.5, "{k}");
    }
}
