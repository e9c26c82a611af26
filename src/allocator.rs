//! How the programs that link cairn set up mimalloc, their global allocator: the `cairn` binary
//! (the CLI and the workbench) and the workbench's latency bench, which must measure what the
//! binary does. A library never chooses the global allocator; each program declares
//! `#[global_allocator] static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;` and calls
//! [`keep_freed_memory`] first thing.

/// How long mimalloc keeps freed memory before it returns it to the system (ms; −1: until the
/// process ends). Each frame frees and allocates again the same multi-megabyte buffers; at
/// mimalloc's default of 10 ms they went back to the system between frames and were faulted in
/// and zeroed again each time (8 frames of 1024×768 under the default preset: 39 000 page faults,
/// 475 at 1 s; task clock 1 249 → 1 018 ms, medians of five alternated runs). A delay does not
/// stop it on a long run: mimalloc purges what is free when the delay runs out, and between two
/// frames half the buffers are free, so `cairn bench`'s `frame_total_hazcam` at 1024×768 still
/// faulted about 200 pages a frame at 1 s (7 148 over 33 frames) and at 10 s once the run passed
/// ten seconds (4 637 over 253 frames), against none kept until exit (512, all at start-up);
/// the instance stage's split 0.5-1.5 ms lower, alternated three times. What the process holds is
/// then its peak, which a run over a sequence needs again every frame anyway.
pub const FREED_MEMORY_KEPT_MS: i64 = -1;

/// `mi_option_purge_delay` in mimalloc.h (the same in its v2 and v3).
const MI_OPTION_PURGE_DELAY: core::ffi::c_int = 15;

#[allow(unsafe_code)]
mod ffi {
    unsafe extern "C" {
        /// mimalloc's option setter (the library linked with the `mimalloc` crate).
        pub fn mi_option_set(option: core::ffi::c_int, value: core::ffi::c_long);
    }

    /// Sets a mimalloc option.
    pub fn set(option: core::ffi::c_int, value: i64) {
        // SAFETY: `mi_option_set` takes an option id and a value, and only stores the value in
        // mimalloc's option table (read atomically where it is used); any value is valid for the
        // options set here. The symbol is mimalloc's own, linked by the `mimalloc` crate.
        unsafe { mi_option_set(option, value as core::ffi::c_long) }
    }
}

/// Sets mimalloc's purge delay to [`FREED_MEMORY_KEPT_MS`] (never purge), unless `MIMALLOC_PURGE_DELAY` in the
/// environment says otherwise (mimalloc read it at start-up). Without mimalloc as the global
/// allocator it changes nothing.
pub fn keep_freed_memory() {
    if std::env::var_os("MIMALLOC_PURGE_DELAY").is_none() {
        ffi::set(MI_OPTION_PURGE_DELAY, FREED_MEMORY_KEPT_MS);
    }
}
