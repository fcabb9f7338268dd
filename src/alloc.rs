//! The allocator of the `glam` binary and the benchmarks: mimalloc, told to keep freed pages.
//!
//! A forward allocates its large activations afresh in every layer. Handed back to the kernel
//! when freed, their pages come back zeroed at the next touch: the kernel's page zeroing was 6%
//! of a steady-state profile of Qwen3-0.6B at T = 1024, and `cargo bench --bench backbone` of
//! that model (four forwards and the setup) took 142,323 page faults with mimalloc's default
//! against 1,576 with this. Kept, the process stays at the size of its largest forward, which
//! the next forward reaches again anyway.

pub use mimalloc::MiMalloc;

/// `mi_option_purge_delay` in mimalloc v3's header (libmimalloc-sys names no constant for it).
const PURGE_DELAY: libmimalloc_sys::mi_option_t = 15;

/// Never return freed pages to the kernel. Call once, first thing in `main`.
pub fn keep_freed_pages() {
    // SAFETY: mimalloc's options may be set at any time; this one is read at each purge.
    unsafe { libmimalloc_sys::mi_option_set(PURGE_DELAY, -1) }
}

#[cfg(test)]
#[global_allocator]
static ALLOC: MiMalloc = MiMalloc;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_purge_delay_option_is_the_one_set() {
        // The index is checked by the option's documented default in v3 (1000 ms): another
        // option there would read otherwise.
        assert_eq!(unsafe { libmimalloc_sys::mi_option_get(PURGE_DELAY) }, 1000);
        keep_freed_pages();
        assert_eq!(unsafe { libmimalloc_sys::mi_option_get(PURGE_DELAY) }, -1);
    }
}
