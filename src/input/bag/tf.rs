//! The transform tree of a bag: static transforms (`/tf_static`) and dynamic ones (`/tf`,
//! odometry) as time series per (parent, child) link, looked up at a stamp by interpolation
//! (linear in translation, spherical in rotation) between the two nearest samples.

use std::collections::HashMap;

use nalgebra::{Isometry3, Translation3};

use super::ros::Transform;

/// How far from its nearest sample a dynamic link may be looked up outside its samples' span (ns).
pub const EXTRAPOLATION_NS: i64 = 200_000_000;

/// A dynamic link: the parent frame, and the child's pose in it by stamp (ns).
type Samples = (String, Vec<(i64, Isometry3<f64>)>);

/// The tree: each child frame's parent and its samples.
#[derive(Debug, Default)]
pub struct TfTree {
    /// child → (parent, static pose).
    statics: HashMap<String, (String, Isometry3<f64>)>,
    /// child → (parent, samples in stamp order once sorted).
    dynamics: HashMap<String, Samples>,
    sorted: bool,
}

impl TfTree {
    /// Adds a transform; a child with a static parent keeps the latest static pose.
    pub fn add(&mut self, t: Transform, is_static: bool) {
        if is_static {
            self.statics.insert(t.child, (t.parent, t.parent_from_child));
        } else {
            let e = self.dynamics.entry(t.child).or_insert_with(|| (t.parent.clone(), Vec::new()));
            if e.0 == t.parent {
                e.1.push((t.stamp_ns, t.parent_from_child));
            }
            self.sorted = false;
        }
    }

    /// Sorts the samples (once, after the walk).
    pub fn finish(&mut self) {
        for (_, s) in self.dynamics.values_mut() {
            s.sort_by_key(|x| x.0);
        }
        self.sorted = true;
    }

    /// True when no transform was read.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.statics.is_empty() && self.dynamics.is_empty()
    }

    /// The parent of `child` and its pose there at `stamp`.
    fn link(&self, child: &str, stamp: i64) -> Option<(&str, Option<Isometry3<f64>>)> {
        if let Some((p, iso)) = self.statics.get(child) {
            return Some((p, Some(*iso)));
        }
        let (p, s) = self.dynamics.get(child)?;
        Some((p, sample_at(s, stamp)))
    }

    /// `ancestor_from_frame` at `stamp`: the chain from `frame` up to `ancestor`. `None` when
    /// `ancestor` is not above `frame`, or a dynamic link has no sample near the stamp.
    #[must_use]
    pub fn lookup(&self, ancestor: &str, frame: &str, stamp: i64) -> Option<Isometry3<f64>> {
        debug_assert!(self.sorted || self.dynamics.is_empty());
        let mut pose = Isometry3::identity();
        let mut at = frame.to_string();
        for _ in 0..64 {
            if at == ancestor {
                return Some(pose);
            }
            let (parent, iso) = self.link(&at, stamp)?;
            pose = iso? * pose;
            at = parent.to_string();
        }
        None
    }

    /// The root of the tree above `frame` (itself when it has no parent).
    #[must_use]
    pub fn root_of(&self, frame: &str) -> String {
        let mut at = frame.to_string();
        for _ in 0..64 {
            match self.statics.get(&at).map(|x| &x.0).or_else(|| self.dynamics.get(&at).map(|x| &x.0)) {
                Some(p) => at = p.clone(),
                None => break,
            }
        }
        at
    }

    /// True when a link on the way from `frame` up to `ancestor` changes with time.
    #[must_use]
    pub fn moves(&self, ancestor: &str, frame: &str) -> bool {
        let mut at = frame.to_string();
        for _ in 0..64 {
            if at == ancestor {
                return false;
            }
            if let Some((p, _)) = self.statics.get(&at) {
                at = p.clone();
            } else {
                return self.dynamics.contains_key(&at);
            }
        }
        false
    }
}

/// The pose at `t` from samples in stamp order.
fn sample_at(s: &[(i64, Isometry3<f64>)], t: i64) -> Option<Isometry3<f64>> {
    let i = s.partition_point(|x| x.0 < t);
    match (i.checked_sub(1).and_then(|j| s.get(j)), s.get(i)) {
        (_, Some(b)) if b.0 == t => Some(b.1),
        (Some(a), Some(b)) => {
            let f = (t - a.0) as f64 / (b.0 - a.0) as f64;
            let tr = a.1.translation.vector.lerp(&b.1.translation.vector, f);
            let rot = a.1.rotation.slerp(&b.1.rotation, f);
            Some(Isometry3::from_parts(Translation3::from(tr), rot))
        }
        (Some(a), None) if t - a.0 <= EXTRAPOLATION_NS => Some(a.1),
        (None, Some(b)) if b.0 - t <= EXTRAPOLATION_NS => Some(b.1),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{UnitQuaternion, Vector3};

    fn t(parent: &str, child: &str, stamp: i64, x: f64, yaw: f64) -> Transform {
        Transform {
            stamp_ns: stamp,
            parent: parent.into(),
            child: child.into(),
            parent_from_child: Isometry3::from_parts(
                Translation3::new(x, 0.0, 0.0),
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
            ),
        }
    }

    #[test]
    fn chains_interpolate_and_refuse_far_stamps() {
        let mut tree = TfTree::default();
        tree.add(t("base_link", "cam", 0, 0.5, 0.0), true);
        tree.add(t("odom", "base_link", 0, 0.0, 0.0), false);
        tree.add(t("odom", "base_link", 1_000_000_000, 1.0, 0.2), false);
        tree.finish();
        let mid = tree.lookup("odom", "cam", 500_000_000).unwrap();
        // Halfway: the rover at x 0.5 turned 0.1 rad, the camera 0.5 m ahead of it.
        let expect = Isometry3::from_parts(
            Translation3::new(0.5, 0.0, 0.0),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.1),
        ) * Isometry3::translation(0.5, 0.0, 0.0);
        assert!((mid.to_homogeneous() - expect.to_homogeneous()).norm() < 1e-9);
        assert!(tree.lookup("odom", "cam", 1_100_000_000).is_some(), "within the extrapolation limit");
        assert!(tree.lookup("odom", "cam", 2_000_000_000).is_none(), "too far from any sample");
        assert!(tree.lookup("map", "cam", 0).is_none(), "no such ancestor");
        assert_eq!(tree.root_of("cam"), "odom");
        assert!(tree.moves("odom", "cam"));
        assert!(!tree.moves("base_link", "cam"));
        assert_eq!(tree.lookup("base_link", "cam", 123).unwrap().translation.vector.x, 0.5);
    }
}
