//! `--features`: the agents' visual features, synthetic or a vision-language encoder's
//! (`model::FeatureSource`), the encoder loaded once on the command's backend.

use std::error::Error;

use crate::backend::Cpu;
use crate::model::{FeatureSource, SharedEncoder};

use super::backend::Selected;

/// The encoder of `source` (None for the synthetic features) on `backend`.
pub fn load(
    source: &FeatureSource,
    backend: &Selected,
) -> Result<Option<SharedEncoder>, Box<dyn Error>> {
    let FeatureSource::Encoder { family, dir } = source else {
        return Ok(None);
    };
    let gpu = match backend {
        Selected::Gpu(g) => Some(g.clone()),
        Selected::Cpu => None,
    };
    let encoder = SharedEncoder::load(
        Some(*family),
        dir,
        gpu,
        Cpu::new(super::backend::precision()),
    )?;
    let c = encoder.config();
    eprintln!(
        "features: {} ({family:?}, D_f = {}, {} x {} input)",
        dir.display(),
        c.embed_dim,
        c.vision.image_size,
        c.vision.image_size
    );
    Ok(Some(encoder))
}
