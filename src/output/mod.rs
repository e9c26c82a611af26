//! What `cairn run` writes: one JSON line per frame ([`jsonl`]), the maps as PNG files
//! ([`maps`]), and everything as an MCAP file for Foxglove and Rerun ([`mcap`]).

pub mod jsonl;
pub mod maps;
pub mod mcap;

pub use jsonl::{FrameRecord, JsonlWriter};
pub use maps::{save_binary_png, save_height_png, save_instances_png, save_map_png, save_overlay_png};
