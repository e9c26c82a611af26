//! Hazards: salient blobs placed in metres. Disparity at the blob, 3D position in the camera
//! (and world) frame, rock size from the box and Golombek's height/diameter ratio, and the
//! filters that decide which are hazards to the rover (size, range, and height: `min_height_m`).
//! With the ground stage (`crate::ground`) the pipeline replaces the Golombek height and the
//! face-plus-dome position with the measured ones, and places rocks without disparity on the
//! fitted ground. `ground.rs` here is the one-camera case: a CAHVOR ray onto a flat ground.

pub mod ground;
pub mod localise;
pub mod rock;

pub use ground::{MonoCamera, place_on_ground};
pub use localise::{DepthSource, Hazard, HazardStatus, HeightSource, localise, sample_disparity};
pub use rock::HazardParams;
