//! The agents a command runs: their settings from the command line, the model and the GPU they
//! run with, and each agent built for an episode.

use std::error::Error;
use std::sync::Arc;

use super::backend::BackendChoice;
use super::parse::{finite, metres, non_negative, per_metre};
use crate::model::{FeatureSource, Glam, SharedEncoder};
use crate::nav::{
    build_agent, memory_sizes, AgentConfig, AgentKind, NavAgent, NavError, PlaceScore,
};
use crate::sim::{SimConfig, Simulator, SyntheticFeatures};

/// Settings of the agents that a run changes from their defaults (`nav::AgentConfig`).
#[derive(clap::Args, Clone, Debug, Default)]
pub struct Tuning {
    /// Map tokens into GLaM's history every this many steps.
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
    history_every: Option<u32>,
    /// GLaM Nav's choice (docs/nav.md): a retrieved candidate scores its retrieval score plus
    /// this.
    #[arg(long, value_parser = finite, allow_hyphen_values = true)]
    candidate_margin: Option<f32>,
    /// GLaM Nav's choice: a frontier's score less this per metre from the last predicted
    /// waypoint.
    #[arg(long, value_parser = per_metre)]
    waypoint_weight: Option<f32>,
    /// GLaM Nav's choice: every score less this per metre of path.
    #[arg(long, value_parser = per_metre)]
    path_weight: Option<f32>,
    /// GLaM Nav's choice: another option must beat the subgoal chosen last by this to replace
    /// it.
    #[arg(long, value_parser = non_negative)]
    switch_margin: Option<f32>,
    /// How far from a frontier's target (m) what going there reveals is taken (`oracle-map`).
    #[arg(long, value_parser = metres)]
    query_radius: Option<f32>,
    /// In choosing the revealed voxel most like the goal (`oracle-map-best`): what a voxel's
    /// match loses per metre from the frontier's target.
    #[arg(long, value_parser = per_metre)]
    query_decay: Option<f32>,
    /// GLaM Nav's choice: asked at the places of a lattice of this many metres within
    /// --place-reach of the frontiers' targets, each frontier owning those within reach.
    #[arg(long, value_parser = metres)]
    place_spacing: Option<f32>,
    /// Metres from a frontier's target within which the lattice's places are its (8).
    #[arg(long, value_parser = metres)]
    place_reach: Option<f32>,
    /// GLaM Nav's choice: a place's score less this per metre from the frontier's target.
    #[arg(long, value_parser = per_metre)]
    place_weight: Option<f32>,
    /// GLaM Nav's choice: a place's feature scores its cosine with the goal's text, or its dot
    /// product with the goal's unit text feature, 0 where there is nothing to reveal.
    #[arg(long, value_enum)]
    place_score: Option<PlaceScore>,
    /// Any agent setting by its name in the run's `settings.json`, KEY=VALUE with a JSON value
    /// (a dotted KEY for a nested one), after the flags above; repeatable:
    /// `--set look_alike_votes=3 --set stop_radius=0.9`.
    #[arg(long = "set", value_name = "KEY=VALUE", value_parser = setting)]
    set: Vec<(String, serde_json::Value)>,
}

/// `--set KEY=VALUE`: the key, and the value as JSON.
fn setting(s: &str) -> Result<(String, serde_json::Value), String> {
    let (key, value) = s
        .split_once('=')
        .ok_or_else(|| format!("{s:?}: expected KEY=VALUE"))?;
    let value = serde_json::from_str(value.trim())
        .map_err(|e| format!("{s:?}: the value is not JSON ({e})"))?;
    Ok((key.trim().to_string(), value))
}

impl Tuning {
    /// The settings with this run's changes; an error names a `--set` key that is not a
    /// setting, or a value of the wrong kind.
    pub(super) fn apply(&self, c: &mut AgentConfig) -> Result<(), NavError> {
        if let Some(v) = self.history_every {
            c.history_every = v;
        }
        if let Some(v) = self.candidate_margin {
            c.candidate_margin = v;
        }
        if let Some(v) = self.waypoint_weight {
            c.waypoint_weight = v;
        }
        if let Some(v) = self.path_weight {
            c.path_weight = v;
        }
        if let Some(v) = self.switch_margin {
            c.switch_margin = v;
        }
        if let Some(v) = self.query_radius {
            c.query_radius = v;
        }
        if let Some(v) = self.query_decay {
            c.query_decay = v;
        }
        if let Some(v) = self.place_spacing {
            c.place_spacing = v;
        }
        if let Some(v) = self.place_reach {
            c.place_reach = v;
        }
        if let Some(v) = self.place_weight {
            c.place_weight = v;
        }
        if let Some(v) = self.place_score {
            c.place_score = v;
        }
        if self.set.is_empty() {
            return Ok(());
        }
        let bad = |m: String| NavError::Agent(m);
        let mut all = serde_json::to_value(*c).map_err(|e| bad(e.to_string()))?;
        for (key, value) in &self.set {
            let mut at = &mut all;
            for part in key.split('.') {
                let names = at
                    .as_object()
                    .map(|o| o.keys().cloned().collect::<Vec<_>>().join(", "))
                    .unwrap_or_default();
                at = at.get_mut(part).ok_or_else(|| {
                    bad(format!(
                        "--set {key}: no setting {part:?}; there are {names}"
                    ))
                })?;
            }
            *at = value.clone();
        }
        *c = serde_json::from_value(all).map_err(|e| bad(format!("--set: {e}")))?;
        Ok(())
    }
}

/// The agent `kind` for the episode `sim` was just reset to, with `tuning`'s settings and the
/// command's feature service: its encoder, or the synthetic features of the episode's scene.
pub(crate) fn make_agent(
    kind: AgentKind,
    loaded: &Loaded,
    config: &SimConfig,
    sim: &Simulator,
    tuning: &Tuning,
) -> Result<NavAgent, NavError> {
    let glam = &loaded.glam;
    let service = match &loaded.encoder {
        Some(encoder) => encoder.service(),
        None => {
            let (d_f, ..) = memory_sizes(glam.as_deref());
            let mut service = SyntheticFeatures::new(d_f, 1);
            if let Some(scene) = sim.scene() {
                service.set_scene(scene);
            }
            Box::new(service)
        }
    };
    let mut agent = build_agent(
        kind,
        glam,
        service,
        config.rig.max_depth,
        Some(sim),
        loaded.fusion.clone(),
    )?;
    tuning.apply(&mut agent.config)?;
    Ok(agent)
}

/// What the agents of a command run with: the model when one of them needs it, on the chosen
/// backend, and under `--backend gpu` the GPU their memories fuse on.
pub(crate) struct Loaded {
    pub glam: Option<Arc<Glam>>,
    pub fusion: Option<Arc<crate::backend::gpu::Gpu>>,
    /// The encoder of `--features`, where one is chosen.
    pub encoder: Option<SharedEncoder>,
    backend: Option<super::backend::Selected>,
}

impl Loaded {
    /// No model and no GPU (the expert, the baselines on the CPU).
    pub fn nothing() -> Self {
        Self {
            glam: None,
            fusion: None,
            encoder: None,
            backend: None,
        }
    }

    /// With `--profile`, the GPU time per op of everything the command ran there.
    pub fn report(&self) {
        if let Some(b) = &self.backend {
            b.report();
        }
    }
}

/// The model, loaded onto the chosen backend, when one of `kinds` needs it; the GPU for the
/// memories' fusion when the backend is `gpu` (under `auto` the memories stay on the CPU: a
/// failure there could not fall back).
pub(crate) fn load_model(
    kinds: &[AgentKind],
    model: &std::path::Path,
    choice: BackendChoice,
    features: &FeatureSource,
) -> Result<Loaded, Box<dyn Error>> {
    let oracle_map = [AgentKind::OracleMap, AgentKind::OracleMapBest];
    if let Some(k) = kinds.iter().find(|k| oracle_map.contains(k)) {
        if *features != FeatureSource::Synthetic {
            return Err(format!(
                "agent {k} takes the simulator's synthetic features (its truth is the scene's, \
                 fused from them): not --features {features}"
            )
            .into());
        }
    }
    let needs = kinds.iter().any(|k| k.needs_model());
    if !needs && !matches!(choice, BackendChoice::Gpu) && *features == FeatureSource::Synthetic {
        return Ok(Loaded::nothing());
    }
    let backend = super::backend::select_backend(choice)?;
    let glam = if needs {
        let mut g = Glam::load(model)?;
        backend.place(&mut g, choice);
        Some(Arc::new(g))
    } else {
        None
    };
    let fusion = match (&backend, choice) {
        (super::backend::Selected::Gpu(g), BackendChoice::Gpu) => Some(g.clone()),
        _ => None,
    };
    let encoder = super::features::load(features, &backend)?;
    if let (Some(e), Some(g)) = (&encoder, &glam) {
        if e.config().embed_dim != g.config.d_f {
            return Err(format!(
                "--features gives D_f = {}, but {} takes D_f = {} (a model trained on these \
                 features is needed; the baselines take any D_f)",
                e.config().embed_dim,
                model.display(),
                g.config.d_f
            )
            .into());
        }
    }
    Ok(Loaded {
        glam,
        fusion,
        encoder,
        backend: Some(backend),
    })
}
