fn main() -> std::process::ExitCode {
    glam::cli::main()
}
