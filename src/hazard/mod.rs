//! Hazards: salient blobs placed in metres. Disparity at the blob, 3D position in the camera
//! (and world) frame, rock size from the box (from its height when the frame's left or right
//! edge cuts it: `Hazard::widen_if_cut`) and Golombek's height/diameter ratio, and the filters
//! that decide which are hazards to the rover (size, with `size_margin_px` pixels allowed for
//! the box's measurement; range, with `range_margin_px` of disparity allowed for a stereo rock's;
//! and height: `min_height_m`).
//! With the ground stage (`crate::ground`) the pipeline replaces the Golombek height and the
//! face-plus-dome position with the measured ones, and places rocks without disparity on the
//! fitted ground. `ground.rs` here places a blob by its ground contact: one camera's CAHVOR ray onto
//! the flat ground under the rover, or a stereo blob without disparity onto the fitted plane; it
//! also makes one camera of a stereo rig's left camera and mount (`MonoCamera::of_rig`, for
//! `cairn run --left-only`) and excludes what lies beyond the ground's range from one camera's
//! view by the mount (`MonoCamera::beyond`: the sky and far terrain without disparity).

pub mod ground;
pub mod localise;
pub mod rock;

pub use ground::{MonoCamera, place_on_fitted_ground, place_on_ground};
pub use localise::{DepthSource, Hazard, HazardStatus, HeightSource, in_world, localise, sample_disparity};
pub use rock::HazardParams;
