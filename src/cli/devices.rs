//! `glam devices`: the GPU adapters this machine offers.

use std::error::Error;

use crate::backend::gpu::adapters;

pub fn run() -> Result<(), Box<dyn Error>> {
    let list = adapters();
    if list.is_empty() {
        println!(
            "no GPU adapter (on Linux, install a Vulkan driver; Mesa's llvmpipe is a software one)"
        );
        return Ok(());
    }
    println!("| # | adapter | backend | type | driver | f16 shaders | timestamps | subgroups | f16 matrix tiles | max storage binding | workgroup memory |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    for (i, a) in list.iter().enumerate() {
        println!(
            "| {i} | {} | {} | {} | {} | {} | {} | {} | {} | {} MiB | {} KiB |",
            a.name,
            a.backend,
            a.device_type,
            a.driver,
            a.shader_f16,
            a.timestamps,
            match a.subgroup_sizes {
                Some((lo, hi)) if lo == hi => format!("{lo}"),
                Some((lo, hi)) => format!("{lo}-{hi}"),
                None => "no".into(),
            },
            if a.f16_matrix_tiles.is_empty() {
                "no".into()
            } else {
                a.f16_matrix_tiles
                    .iter()
                    .map(|(m, n, k)| format!("{m}x{n}x{k}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            },
            a.max_storage_binding >> 20,
            a.max_workgroup_storage >> 10
        );
    }
    Ok(())
}
