//! What `cairn run` writes: one JSON line per frame, and the maps as PNG files.

pub mod jsonl;
pub mod maps;

pub use jsonl::{FrameRecord, JsonlWriter};
pub use maps::{save_binary_png, save_height_png, save_instances_png, save_map_png, save_overlay_png};
