//! The tracker.
//!
//! Each track holds a position estimate x with an isotropic variance P. Per frame: predict
//! (P += q²; in the camera frame, where the rover's motion is unknown, x also moves by the
//! median displacement of last frame's matches, since static rocks all move with the camera),
//! gate each track–hazard pair by distance ≤ `gate_m` + `gate_diameters` · diameter, assign
//! globally ([`super::assign`]) in two rounds (a matching cascade: the tracks with two hits or
//! more first, then the tracks born on the last frame from the hazards left), a track left
//! unmatched costing its gate (so one more match never moves its neighbours' detections along
//! to neighbouring tracks), update matched
//! tracks with the Kalman gain K = P / (P + R), R = (`measurement_noise_rel` · range)², start a
//! tentative track for each unmatched hazard, confirm a track after `confirm_hits` hits and end it
//! after more than `max_misses` misses in a row (a tentative track ends at its first miss).

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::assign::{FORBIDDEN, assign};
use crate::hazard::{Hazard, HazardStatus};

/// Tracking parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrackParams {
    /// Hits before a track is confirmed (and its id reported).
    pub confirm_hits: u32,
    /// Misses in a row after which a confirmed track ends.
    pub max_misses: u32,
    /// Fixed part of the gate (m).
    pub gate_m: f64,
    /// Size-relative part of the gate, in rock diameters.
    pub gate_diameters: f64,
    /// How far a rock's estimate may drift per frame, standard deviation (m).
    pub process_noise_m: f64,
    /// Position noise of a hazard, standard deviation as a fraction of its range.
    pub measurement_noise_rel: f64,
    /// A confirmed track moving more than this between frames counts as a jump (m).
    pub jump_m: f64,
}

impl Default for TrackParams {
    fn default() -> Self {
        Self {
            confirm_hits: 3,
            max_misses: 3,
            gate_m: 0.4,
            gate_diameters: 1.0,
            process_noise_m: 0.05,
            measurement_noise_rel: 0.05,
            jump_m: 0.5,
        }
    }
}

impl TrackParams {
    /// Checks every value; the error names the field.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        if self.confirm_hits == 0 {
            return Err(("confirm_hits", "confirm_hits must be at least 1".into()));
        }
        for (key, v) in [
            ("gate_m", self.gate_m),
            ("gate_diameters", self.gate_diameters),
            ("process_noise_m", self.process_noise_m),
            ("measurement_noise_rel", self.measurement_noise_rel),
            ("jump_m", self.jump_m),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err((key, format!("{key} must be a finite number >= 0, got {v}")));
            }
        }
        if self.gate_m == 0.0 && self.gate_diameters == 0.0 {
            return Err(("gate_m", "gate_m and gate_diameters are both 0: nothing could match".into()));
        }
        Ok(())
    }

    /// How far a detection may lie from a track of a rock `size` m wide and still match it (m);
    /// also what leaving that track unmatched costs in the assignment.
    fn gate(&self, size: f64) -> f64 {
        self.gate_m + self.gate_diameters * size
    }
}

#[derive(Clone, Debug)]
struct Track {
    id: u64,
    confirmed: bool,
    x: Vector3<f64>,
    var: f64,
    diameter: f64,
    hits: u32,
    misses: u32,
    trail: Vec<[f64; 3]>,
}

/// What one frame did to the tracks.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct FrameTrackStats {
    /// Hazards with a position offered to the tracker.
    pub detections: usize,
    /// Of those, in confirmed tracks after this frame.
    pub in_confirmed: usize,
    /// Confirmed tracks alive after this frame.
    pub confirmed_tracks: usize,
    /// Confirmed tracks that moved more than `jump_m`.
    pub jumps: usize,
    /// Confirmed tracks found again after a miss.
    pub flickers: usize,
    /// Confirmed tracks that ended.
    pub ended: usize,
}

/// The figures of a whole run.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct TrackStats {
    /// Frames seen.
    pub frames: usize,
    /// Detections offered.
    pub detections: usize,
    /// Detections in confirmed tracks.
    pub in_confirmed: usize,
    /// Jumps.
    pub jumps: usize,
    /// Flickers.
    pub flickers: usize,
    /// Sum over frames of confirmed tracks alive.
    pub track_frames: usize,
    /// Lengths (hits) of the confirmed tracks, ended or still running at the end.
    pub lengths: Vec<u32>,
}

impl TrackStats {
    /// Share of detections that belong to confirmed tracks.
    #[must_use]
    pub fn confirmed_share(&self) -> f64 {
        if self.detections == 0 { 0.0 } else { self.in_confirmed as f64 / self.detections as f64 }
    }

    /// Mean confirmed tracks per frame.
    #[must_use]
    pub fn tracks_per_frame(&self) -> f64 {
        if self.frames == 0 { 0.0 } else { self.track_frames as f64 / self.frames as f64 }
    }

    /// Mean and longest confirmed track length (frames with a hit).
    #[must_use]
    pub fn length_mean_max(&self) -> (f64, u32) {
        if self.lengths.is_empty() {
            return (0.0, 0);
        }
        let sum: u64 = self.lengths.iter().map(|&l| u64::from(l)).sum();
        (sum as f64 / self.lengths.len() as f64, self.lengths.iter().copied().max().unwrap_or(0))
    }
}

/// Tracks hazards over a sequence.
#[derive(Clone, Debug, Default)]
pub struct Tracker {
    /// The parameters.
    pub params: TrackParams,
    tracks: Vec<Track>,
    next_id: u64,
    /// In the camera frame: the last frame's median displacement of matched tracks.
    ego_shift: Vector3<f64>,
    /// The run's figures so far.
    pub stats: TrackStats,
}

/// The position a hazard is tracked at: world when it has one, else camera.
fn position(h: &Hazard) -> Option<Vector3<f64>> {
    h.position_world_m.or(h.position_cam_m).map(Vector3::from)
}

impl Tracker {
    /// A tracker with `params`.
    #[must_use]
    pub fn new(params: TrackParams) -> Self {
        Self { params, next_id: 1, ..Self::default() }
    }

    /// The smoothed position and trail of confirmed track `id`.
    #[must_use]
    pub fn track(&self, id: u64) -> Option<([f64; 3], &[[f64; 3]])> {
        self.tracks.iter().find(|t| t.id == id && t.confirmed).map(|t| ([t.x.x, t.x.y, t.x.z], t.trail.as_slice()))
    }

    /// Folds in one frame's hazards, setting `track_id` on those in confirmed tracks.
    pub fn update(&mut self, hazards: &mut [Hazard]) -> FrameTrackStats {
        let p = self.params.clone();
        let mut fs = FrameTrackStats::default();
        let dets: Vec<usize> = (0..hazards.len())
            .filter(|&i| hazards[i].status == HazardStatus::Kept && position(&hazards[i]).is_some())
            .collect();
        for h in hazards.iter_mut() {
            h.track_id = None;
        }
        fs.detections = dets.len();
        let world = dets.iter().any(|&i| hazards[i].position_world_m.is_some());
        // Predict.
        for t in &mut self.tracks {
            t.var += p.process_noise_m * p.process_noise_m;
            if !world {
                t.x += self.ego_shift;
            }
        }
        // Gate and assign.
        let cost: Vec<Vec<f64>> = self
            .tracks
            .iter()
            .map(|t| {
                dets.iter()
                    .map(|&i| {
                        let h = &hazards[i];
                        let z = position(h).unwrap_or_default();
                        let d = (z - t.x).norm();
                        let size = t.diameter.max(h.diameter_m.unwrap_or(0.0));
                        if d <= p.gate(size) { d } else { FORBIDDEN }
                    })
                    .collect()
            })
            .collect();
        // A matching cascade: the tracks seen twice or more take their detections first, then
        // the tracks born on the last frame share what is left, so a spurious track born beside a
        // rock (a second piece of it, a shadow) does not take the rock's detection from its track.
        let (old, young): (Vec<usize>, Vec<usize>) = (0..self.tracks.len()).partition(|&t| self.tracks[t].hits >= 2);
        let mut matched = vec![None; self.tracks.len()];
        let mut taken = vec![false; dets.len()];
        // Leaving a track unmatched costs its gate (a column of its own at that cost): the
        // assignment does not take a far pair, and move every other track's detection to a
        // neighbour's, only to match one more track.
        for round in [old, young] {
            let k = round.len();
            let rows: Vec<Vec<f64>> = round
                .iter()
                .enumerate()
                .map(|(r, &t)| {
                    let miss = p.gate(self.tracks[t].diameter);
                    let mut row: Vec<f64> =
                        cost[t].iter().zip(&taken).map(|(&c, &used)| if used { FORBIDDEN } else { c }).collect();
                    row.extend((0..k).map(|j| if j == r { miss } else { FORBIDDEN }));
                    row
                })
                .collect();
            for (&t, m) in round.iter().zip(assign(&rows)) {
                let m = m.filter(|&d| d < dets.len());
                if let Some(d) = m {
                    taken[d] = true;
                }
                matched[t] = m;
            }
        }
        let mut det_used = vec![false; dets.len()];
        let mut shifts: Vec<Vector3<f64>> = Vec::new();
        let mut keep = vec![true; self.tracks.len()];
        for (ti, m) in matched.iter().enumerate() {
            let t = &mut self.tracks[ti];
            #[allow(clippy::single_match_else)] // the two arms are the two halves of the update
            match m {
                Some(di) => {
                    let di = *di;
                    det_used[di] = true;
                    let h = &mut hazards[dets[di]];
                    let z = position(h).unwrap_or_default();
                    let range = h.range_m.unwrap_or(1.0);
                    let r = (p.measurement_noise_rel * range).powi(2).max(1e-6);
                    let k = t.var / (t.var + r);
                    let before = t.x;
                    shifts.push(z - t.x);
                    t.x += (z - t.x) * k;
                    t.var *= 1.0 - k;
                    if let Some(d) = h.diameter_m {
                        t.diameter = if t.hits == 0 { d } else { 0.7 * t.diameter + 0.3 * d };
                    }
                    if t.confirmed {
                        if t.misses > 0 {
                            fs.flickers += 1;
                        }
                        if (t.x - before).norm() > p.jump_m {
                            fs.jumps += 1;
                        }
                    }
                    t.hits += 1;
                    t.misses = 0;
                    if !t.confirmed && t.hits >= p.confirm_hits {
                        t.confirmed = true;
                    }
                    t.trail.push([t.x.x, t.x.y, t.x.z]);
                    if t.trail.len() > 200 {
                        t.trail.remove(0);
                    }
                    if t.confirmed {
                        h.track_id = Some(t.id);
                        fs.in_confirmed += 1;
                    }
                }
                None => {
                    t.misses += 1;
                    if !t.confirmed {
                        keep[ti] = false;
                    } else if t.misses > p.max_misses {
                        keep[ti] = false;
                        fs.ended += 1;
                        self.stats.lengths.push(t.hits);
                    }
                }
            }
        }
        let mut idx = 0;
        self.tracks.retain(|_| {
            idx += 1;
            keep[idx - 1]
        });
        for (di, used) in det_used.iter().enumerate() {
            if *used {
                continue;
            }
            let h = &mut hazards[dets[di]];
            let z = position(h).unwrap_or_default();
            let range = h.range_m.unwrap_or(1.0);
            let confirmed = p.confirm_hits <= 1;
            let id = self.next_id;
            self.next_id += 1;
            if confirmed {
                h.track_id = Some(id);
                fs.in_confirmed += 1;
            }
            self.tracks.push(Track {
                id,
                confirmed,
                x: z,
                var: (p.measurement_noise_rel * range).powi(2).max(1e-6),
                diameter: h.diameter_m.unwrap_or(0.0),
                hits: 1,
                misses: 0,
                trail: vec![[z.x, z.y, z.z]],
            });
        }
        self.ego_shift = if world || shifts.is_empty() {
            Vector3::zeros()
        } else {
            let mut m = Vector3::zeros();
            for k in 0..3 {
                let mut v: Vec<f64> = shifts.iter().map(|s| s[k]).collect();
                v.sort_by(f64::total_cmp);
                m[k] = v[v.len() / 2];
            }
            m
        };
        fs.confirmed_tracks = self.tracks.iter().filter(|t| t.confirmed).count();
        let s = &mut self.stats;
        s.frames += 1;
        s.detections += fs.detections;
        s.in_confirmed += fs.in_confirmed;
        s.jumps += fs.jumps;
        s.flickers += fs.flickers;
        s.track_frames += fs.confirmed_tracks;
        fs
    }

    /// The run's figures, counting the confirmed tracks still running.
    #[must_use]
    pub fn finish(&self) -> TrackStats {
        let mut s = self.stats.clone();
        s.lengths.extend(self.tracks.iter().filter(|t| t.confirmed).map(|t| t.hits));
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hazard::DepthSource;

    fn hz(x: f64, y: f64, d: f64) -> Hazard {
        Hazard {
            blob: 0,
            bbox: [0, 0, 10, 10],
            disparity_px: Some(10.0),
            depth_source: DepthSource::Centre,
            position_cam_m: Some([y, 0.0, x]),
            position_world_m: Some([x, y, 0.1]),
            range_m: Some(x.hypot(y)),
            diameter_m: Some(d),
            height_m: Some(d / 2.0),
            height_source: crate::hazard::HeightSource::Golombek,
            status: HazardStatus::Kept,
            track_id: None,
        }
    }

    #[test]
    fn an_established_track_keeps_its_rock_from_a_track_born_beside_it() {
        let p = TrackParams { confirm_hits: 1, gate_m: 0.5, gate_diameters: 0.0, ..TrackParams::default() };
        let mut t = Tracker::new(p);
        // A rock seen three times at x = 3.0.
        let mut first = None;
        for _ in 0..3 {
            let mut hs = vec![hz(3.0, 0.0, 0.2)];
            t.update(&mut hs);
            first = first.or(hs[0].track_id);
            assert_eq!(hs[0].track_id, first);
        }
        // A spurious detection beside it (a second piece of it) starts a track of its own.
        let mut hs = vec![hz(3.0, 0.0, 0.2), hz(3.25, 0.0, 0.2)];
        t.update(&mut hs);
        let young = hs[1].track_id;
        assert!(young.is_some() && young != first);
        // Next frame the rock is measured nearer the young track than its own: without the
        // cascade the nearest-total assignment would give it to the young track.
        let mut hs = vec![hz(3.2, 0.0, 0.2)];
        t.update(&mut hs);
        assert_eq!(hs[0].track_id, first);
    }

    #[test]
    fn a_rock_missed_for_a_frame_does_not_pull_its_neighbours_detections_along() {
        // Rocks A, B (0.5 m apart) seen twice; C, 0.5 m from A on the other side, once. Then
        // B is missed: matching every old track (A to C's detection, B to A's) would cost
        // 1.0 m against A's 0.0 and B left unmatched at its gate (0.6 m), so each keeps its own.
        let p = TrackParams { confirm_hits: 1, gate_m: 0.6, gate_diameters: 0.0, ..TrackParams::default() };
        let mut t = Tracker::new(p);
        let (a, b, c) = ((3.0, 0.0), (3.0, -0.5), (3.0, 0.5));
        let mut ids = Vec::new();
        for frame in 0..2 {
            let mut hs = vec![hz(a.0, a.1, 0.1), hz(b.0, b.1, 0.1)];
            if frame == 1 {
                hs.push(hz(c.0, c.1, 0.1));
            }
            t.update(&mut hs);
            ids = hs.iter().map(|h| h.track_id).collect();
        }
        let mut hs = vec![hz(a.0, a.1, 0.1), hz(c.0, c.1, 0.1)];
        t.update(&mut hs);
        assert_eq!(hs[0].track_id, ids[0], "A keeps its track");
        assert_eq!(hs[1].track_id, ids[2], "C keeps its track");
    }

    #[test]
    fn static_rocks_with_dropouts_and_clutter_keep_their_ids() {
        let mut t = Tracker::new(TrackParams::default());
        let rocks = [(3.0, 0.0), (4.0, 1.5), (5.0, -1.0)];
        let mut ids: Vec<Option<u64>> = vec![None; 3];
        let mut noise = 7u64;
        let mut n = || {
            noise = noise.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            ((noise >> 33) as f64 / f64::from(u32::MAX) - 0.5) * 0.1
        };
        for f in 0..30 {
            let mut hs: Vec<Hazard> = Vec::new();
            let mut which = Vec::new();
            for (k, &(x, y)) in rocks.iter().enumerate() {
                // Rock 1 drops out for two frames; rock 2 every fifth frame.
                if (k == 1 && (10..12).contains(&f)) || (k == 2 && f % 5 == 4) {
                    continue;
                }
                hs.push(hz(x + n(), y + n(), 0.3));
                which.push(k);
            }
            // Clutter: a one-frame false detection somewhere new.
            if f % 7 == 3 {
                hs.push(hz(2.0 + f as f64 * 0.1, 3.0, 0.2));
                which.push(99);
            }
            t.update(&mut hs);
            for (h, &k) in hs.iter().zip(&which) {
                if k == 99 {
                    assert_eq!(h.track_id, None, "clutter must not be confirmed");
                    continue;
                }
                if let Some(id) = h.track_id {
                    match ids[k] {
                        None => ids[k] = Some(id),
                        Some(prev) => assert_eq!(prev, id, "rock {k} changed id at frame {f}"),
                    }
                }
            }
        }
        assert!(ids.iter().all(Option::is_some));
        let s = t.finish();
        assert_eq!(s.jumps, 0);
        assert!(s.flickers >= 2, "{s:?}");
        assert!(s.confirmed_share() > 0.85, "{s:?}");
    }

    #[test]
    fn two_crossing_rocks_do_not_swap() {
        // Camera frame (no world positions): rock A moves right, rock B left, 0.4 m apart in depth.
        let mut t = Tracker::new(TrackParams::default());
        let (mut id_a, mut id_b) = (None, None);
        for f in 0..20 {
            let s = -1.0 + 0.1 * f as f64;
            let mut a = hz(3.0, s, 0.3);
            let mut b = hz(3.4, -s, 0.3);
            for h in [&mut a, &mut b] {
                h.position_world_m = None;
            }
            let mut hs = vec![a, b];
            t.update(&mut hs);
            if let (Some(x), Some(y)) = (hs[0].track_id, hs[1].track_id) {
                assert_ne!(x, y);
                assert_eq!(*id_a.get_or_insert(x), x, "A swapped at frame {f}");
                assert_eq!(*id_b.get_or_insert(y), y, "B swapped at frame {f}");
            }
        }
        assert!(id_a.is_some() && id_b.is_some());
    }

    #[test]
    fn a_rock_leaving_the_view_ends_its_track() {
        let p = TrackParams::default();
        let mut t = Tracker::new(p.clone());
        for _ in 0..5 {
            t.update(&mut [hz(3.0, 0.0, 0.3)]);
        }
        assert!(t.track(1).is_some());
        let mut ended = 0;
        for _ in 0..=p.max_misses {
            ended += t.update(&mut []).ended;
        }
        assert_eq!(ended, 1);
        assert!(t.track(1).is_none());
        assert_eq!(t.finish().lengths, vec![5]);
        // A new rock in the same place later gets a new id.
        for _ in 0..3 {
            let mut hs = [hz(3.0, 0.0, 0.3)];
            t.update(&mut hs);
            if let Some(id) = hs[0].track_id {
                assert_ne!(id, 1);
            }
        }
    }
}
