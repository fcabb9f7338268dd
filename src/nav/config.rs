//! The agent's settings, with their defaults in one place, and how a place's feature becomes
//! its score.

use crate::planner::GridConfig;

/// The query radius's default (m), `glam slice --query-radius` and `AgentConfig::query_radius`: about what the robot's cameras reveal beyond a
/// frontier on reaching it.
pub const QUERY_RADIUS: f32 = 1.0;

#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct AgentConfig {
    /// Ask the explorer for a new subgoal at least this often (steps).
    pub replan_every: u32,
    /// Record map tokens into the history every this many steps.
    pub history_every: u32,
    /// STOP within this distance (m) of the nearest point seen on the goal, with the goal in
    /// view: a point of the object, so the object itself is no farther.
    pub stop_radius: f32,
    /// A landmark of the goal category counts as verified from this confidence...
    pub verify_confidence: f32,
    /// ... and this many observations; it is not verified while the place is seen as
    /// something else from as many viewpoints as it is seen as the goal (`nav/votes.rs`), and
    /// STOP needs the goal's label from this many viewpoints within `confirm_range`.
    pub verify_observations: u32,
    /// The close range (m from the goal's nearest surface point) of the viewpoints that
    /// confirm it before STOP: the detector's errors depend on distance and viewpoint.
    pub confirm_range: f32,
    /// The second opinion beside the labels: a goal landmark's fused feature must have at
    /// least this cosine with the goal's text feature, and be nearer it than the text of any
    /// other category the detector has named or the goal's look-alikes (what a CLIP check of
    /// the crop against a fixed vocabulary gives; `nav/check.rs`)...
    pub check_similarity: f32,
    /// ... except where a look-alike's text is nearer by at most this margin (cosine): then
    /// the landmark is neither verified nor given up on until close viewpoints see it as the
    /// goal...
    pub look_alike_margin: f32,
    /// ... from this many sides of it (`nav/votes.rs`; 3: a detector calls a monitor a tv
    /// from one side in 5, and a home holds ten monitors for each tv)...
    pub look_alike_votes: u32,
    /// ... and one more per this much margin.
    pub look_alike_per_vote: f32,
    /// A verified landmark stays the target while its confidence is at least this.
    pub keep_confidence: f32,
    /// The planning grid's cell and the robot's body in it.
    #[serde(flatten)]
    pub grid: GridConfig,
    pub min_frontier_cells: usize,
    pub eye_height: f32,
    /// What a forward step collided with stays blocked for this many steps, then is tried
    /// again (a block inflated by the robot's radius can close the only way out); twice as
    /// long each time a collision comes back within half a metre of an earlier one.
    pub blocked_steps: u64,
    /// Turns in a row without a step forward after which the place the robot turns on is given
    /// up as a viewpoint and a subgoal, so that it moves.
    pub turn_limit: u32,
    /// With no frontier left, places at least this far (m) from everywhere the robot stood on
    /// are gone to, least recently observed first.
    pub revisit_distance: f32,
    /// The planning expert's one choice (`nav/expert.rs`, docs/nav.md): a retrieved
    /// candidate scores its retrieval score plus this...
    pub candidate_margin: f32,
    /// ... a frontier the predicted map's cosine with the goal there, less this much per metre
    /// from the last predicted waypoint...
    pub waypoint_weight: f32,
    /// ... and both this much per metre of path...
    pub path_weight: f32,
    /// ... and another option must beat the subgoal chosen last by this much to replace it.
    pub switch_margin: f32,
    /// How far from a frontier's target (m) what going there reveals is taken, where an
    /// explorer scores that (`oracle-map`); `glam slice --query-radius` for a model's targets.
    pub query_radius: f32,
    /// In choosing the revealed voxel most like the goal (`oracle-map-best`; the mean of
    /// `oracle-map` takes them all): what a voxel's match loses per metre from the target.
    pub query_decay: f32,
    /// Above 0, the planning expert asks about the places of a lattice of this spacing (m)
    /// within `place_reach` of the frontiers' targets (`tokens::lattice`) instead of the
    /// targets, each frontier owning those within reach...
    pub place_spacing: f32,
    pub place_reach: f32,
    /// ... and a place's score loses this per metre from the frontier's target.
    pub place_weight: f32,
    /// How a place's feature, predicted or true, becomes its score.
    pub place_score: PlaceScore,
}

/// How a place's feature (predicted, or `oracle-map`'s truth) becomes its score.
#[derive(
    Clone,
    Copy,
    Debug,
    Default,
    PartialEq,
    Eq,
    clap::ValueEnum,
    serde::Serialize,
    serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum PlaceScore {
    /// Its cosine with the goal's text feature; a place with nothing to reveal is no option.
    #[default]
    Cosine,
    /// Its dot product with the goal's unit text feature, and 0 where there is nothing to
    /// reveal (a zero feature): a model trained to predict zero there predicts, under a
    /// squared loss, the mean of what a place may reveal, whose dot with the goal is the
    /// expected match, which shrinks where nothing is likely.
    Dot,
    /// Its dot product with the goal's unit text feature less (1 - its norm), and -1 (the
    /// cosine's floor) where there is nothing to reveal: a unit feature scores its cosine, a
    /// zero one -1. Trained on unit targets where something is to reveal and zero ones where
    /// nothing is (`glam slice --unit-targets --zero-where-nothing`), a model predicts under a
    /// squared loss p E[u], whose score is at most the expected score with nothing at -1, and
    /// equal to it where what a place reveals is certain. The truth is scored as a unit
    /// feature ([`unit`]).
    Expected,
}

impl PlaceScore {
    /// The score of `feature` (None: nothing to reveal) for `goal`'s text feature.
    pub fn of(self, feature: Option<&[f32]>, goal: &[f32]) -> Option<f32> {
        let along = |f: &[f32]| {
            let g = norm(goal);
            let dot: f32 = f.iter().zip(goal).map(|(a, b)| a * b).sum();
            if g > 0.0 {
                dot / g
            } else {
                0.0
            }
        };
        match (self, feature) {
            (Self::Cosine, f) => f.map(|f| super::cosine(f, goal)),
            (Self::Dot, None) => Some(0.0),
            (Self::Dot, Some(f)) => Some(along(f)),
            (Self::Expected, None) => Some(-1.0),
            (Self::Expected, Some(f)) => Some(along(f) - (1.0 - norm(f))),
        }
    }

    /// The score of a place from a prediction at every horizon step (oldest first): the best
    /// of them under the cosine; the last step's alone under the scores with a value for
    /// nothing, since only the last step is trained to say nothing where nothing is left to
    /// reveal (`glam slice --reveal scene --zero-where-nothing`); the earlier steps' targets
    /// are what the horizon reveals, never nothing, and would outbid it.
    pub fn over_horizon<'a>(
        self,
        steps: impl Iterator<Item = &'a [f32]>,
        goal: &[f32],
    ) -> Option<f32> {
        match self {
            Self::Cosine => steps
                .filter_map(|f| self.of(Some(f), goal))
                .reduce(f32::max),
            Self::Dot | Self::Expected => steps.last().and_then(|f| self.of(Some(f), goal)),
        }
    }
}

/// `f` scaled to unit length (a zero feature stays zero): the targets of `glam slice
/// --unit-targets`, and `oracle-map`'s truth under [`PlaceScore::Expected`].
pub fn unit(f: &mut [f32]) {
    let n = norm(f);
    if n > 0.0 {
        f.iter_mut().for_each(|x| *x /= n);
    }
}

fn norm(v: &[f32]) -> f32 {
    v.iter().map(|x| x * x).sum::<f32>().sqrt()
}

impl Default for AgentConfig {
    fn default() -> Self {
        Self {
            replan_every: 10,
            history_every: 5,
            stop_radius: 0.95,
            verify_confidence: 0.5,
            verify_observations: 2,
            confirm_range: 2.0,
            check_similarity: 0.6,
            look_alike_margin: 0.15,
            look_alike_votes: 3,
            look_alike_per_vote: 0.15,
            keep_confidence: 0.25,
            grid: GridConfig::default(),
            min_frontier_cells: 4,
            eye_height: 0.88,
            blocked_steps: 40,
            turn_limit: 12,
            revisit_distance: 2.0,
            candidate_margin: 0.0,
            waypoint_weight: 0.25,
            path_weight: 0.0,
            switch_margin: 0.0,
            query_radius: QUERY_RADIUS,
            query_decay: 0.0,
            place_spacing: 0.0,
            place_reach: 8.0,
            place_weight: 0.0,
            place_score: PlaceScore::Cosine,
        }
    }
}
