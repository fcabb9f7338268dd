//! How recordings are sliced into samples: the settings of `glam slice`, with their defaults
//! from a model's config, and what a sample is.

use crate::model::{GlamConfig, Sample, Targets};
use crate::nav::{Revealed, QUERY_RADIUS};
use crate::tokens::TokenPolicy;

#[derive(Clone, Debug, PartialEq)]
pub struct SliceConfig {
    pub h: usize,
    pub n: usize,
    pub f: usize,
    pub q: usize,
    pub d_f: usize,
    /// Prediction intervals in steps.
    pub intervals: Vec<usize>,
    pub max_abs_coord: i32,
    /// Samples per shard.
    pub shard_size: usize,
    /// One sample every `stride` steps (the steps t that are multiples of it): a step's
    /// sample nearly repeats its neighbour's, and a long search's every step would not fit
    /// a training run's memory.
    pub stride: usize,
    pub queries: QuerySampling,
    /// The model's map tokens.
    pub policy: TokenPolicy,
    /// [`QuerySampling::Frontier`]: how far from a frontier target (m, in the floor plane) the
    /// newly seen token voxels make its target.
    pub query_radius: f32,
    /// [`QuerySampling::Frontier`]: how those voxels become the target.
    pub query_target: Revealed,
    /// [`QuerySampling::Frontier`]: the cosine a voxel's match to the goal loses per metre from
    /// the frontier's target ([`Revealed::feature`]).
    pub query_decay: f32,
    /// [`QuerySampling::Frontier`], above 0: the query slots are instead the places of a
    /// lattice of this spacing (m) within `place_reach` of the frontier targets
    /// (`tokens::lattice`), Q of them spread evenly from the nearest the robot to the
    /// farthest: the places `glam eval --place-spacing` asks about, all of them.
    pub place_spacing: f32,
    pub place_reach: f32,
    /// [`QuerySampling::Frontier`]: what the last horizon step's targets are taken from.
    pub reveal: Reveal,
    /// With [`Reveal::Scene`]: a last-step place with nothing left to reveal gets a zero
    /// target instead of none, what `--place-score dot` scores 0 (docs/nav.md).
    pub zero_where_nothing: bool,
    /// [`QuerySampling::Frontier`]: each frontier target scaled to unit length, what
    /// `--place-score expected` reads as something to reveal.
    pub unit_targets: bool,
}

/// What a sample's last horizon step reveals, for frontier targets: the places an explorer
/// asks about lie farther than a horizon of F d steps reveals.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Reveal {
    /// What step t + F d holds and step t does not.
    #[default]
    Horizon,
    /// What the recording's last step holds and step t does not: what the episode will have
    /// seen.
    End,
    /// What the episode's whole scene holds ([`MapConfig::full_map`]) and step t does not:
    /// what going anywhere reveals, `oracle-map`'s truth.
    Scene,
}

/// Which of a future step's tokens become a sample's Q queries. The explorer asks about
/// space the robot has not seen, at the frontiers; the nearest tokens are mostly what the
/// history already holds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum QuerySampling {
    /// The tokens of step t + k d nearest the robot at t.
    #[default]
    Nearest,
    /// The tokens of step t + k d that step t's map does not hold, nearest first; then, for
    /// the slots left, the nearest of those it holds.
    Unseen,
    /// Step t's frontier targets, nearest first, where an explorer sends the robot and asks
    /// GLaM (at [`query_coord`]); each one's target the feature ([`SliceConfig::query_target`])
    /// of the token voxels that step t + k d holds and step t does not within `query_radius`
    /// of it, masked where there are none.
    Frontier,
}

impl SliceConfig {
    /// Whether [`samples`] reads the recording's [`scene_map`].
    pub fn needs_scene(&self) -> bool {
        self.queries == QuerySampling::Frontier && self.reveal == Reveal::Scene
    }

    pub fn from_model(cfg: &GlamConfig, intervals: Vec<usize>) -> Self {
        Self {
            h: cfg.h,
            n: cfg.n,
            f: cfg.f,
            q: cfg.q,
            d_f: cfg.d_f,
            intervals,
            max_abs_coord: cfg.max_abs_coord,
            shard_size: 256,
            stride: 1,
            queries: QuerySampling::default(),
            policy: cfg.token_policy(),
            query_radius: QUERY_RADIUS,
            query_target: Revealed::default(),
            query_decay: 0.0,
            place_spacing: 0.0,
            place_reach: 8.0,
            reveal: Reveal::Horizon,
            zero_where_nothing: false,
            unit_targets: false,
        }
    }
}

/// A sample with its query coords `[F*Q]` and targets.
pub type SlicedSample = (Sample, Vec<[i32; 3]>, Targets);
