//! Hazards: salient blobs placed in metres. Disparity at the blob, 3D position in the camera
//! (and world) frame, rock size from the box and Golombek's height/diameter ratio, and the
//! filters that decide which are hazards to the rover.

pub mod ground;
pub mod localise;
pub mod rock;

pub use ground::{MonoCamera, place_on_ground};
pub use localise::{DepthSource, Hazard, HazardStatus, HeightSource, localise, sample_disparity};
pub use rock::HazardParams;
