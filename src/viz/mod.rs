//! Viewers of the engine's results. The engine itself knows no screen: these read `FrameResult`s.

#[cfg(feature = "rerun")]
pub mod rerun;
