// A retaining allocator: the forward allocates large activations per layer, and the system
// allocator hands them back to the kernel each time (page faults cost up to 15% of a forward).
#[global_allocator]
static ALLOC: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() -> std::process::ExitCode {
    glam_engine::cli::main()
}
