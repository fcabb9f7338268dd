// The forward allocates large activations per layer; src/alloc.rs says why freed pages are kept.
#[global_allocator]
static ALLOC: glam_engine::alloc::MiMalloc = glam_engine::alloc::MiMalloc;

fn main() -> std::process::ExitCode {
    glam_engine::alloc::keep_freed_pages();
    glam_engine::cli::main()
}
