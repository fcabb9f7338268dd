//! Map tokens for GLaM: the occupied voxels coarsened to the token voxel size (feature: the mean
//! of all points in the token voxel), kept for H history steps in the world frame and expressed
//! in the current robot frame when a sample is assembled, ordered and truncated to N by
//! [`select_tokens`] (docs/design.md section 2), padded with a validity mask.

mod fresh;
pub mod lod;
mod order;
pub mod reach;
mod step;

use std::collections::VecDeque;

use nalgebra::Isometry3;

pub use fresh::FreshVoxels;
pub use order::select_tokens;
pub use step::{
    frame_coords, lattice, map_tokens, nearest_in_frame, query_coord, MapInputs, StepTokens,
};

/// Which map tokens a model takes (its `token_order_version`, docs/glam-model.md).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum TokenPolicy {
    /// Version 1: each step's N nearest token voxels.
    #[default]
    Nearest,
    /// Version 2: the multi-resolution cut of each step's map ([`lod`]).
    Cut {
        levels: u8,
        layout: lod::HistoryLayout,
    },
}

impl TokenPolicy {
    /// Whether the steps' frontier cells are needed ([`StepTokens::frontier`]).
    pub fn needs_frontier(&self) -> bool {
        matches!(self, Self::Cut { .. })
    }

    /// The map inputs from the last of H steps' tokens (oldest first) in the frame of a robot
    /// at `robot_to_world`: [`assemble`] or [`lod::assemble_cut`].
    #[allow(clippy::too_many_arguments)]
    pub fn assemble(
        &self,
        steps: &[&StepTokens],
        h: usize,
        n: usize,
        token_size: f32,
        d: usize,
        robot_to_world: &Isometry3<f32>,
    ) -> MapInputs {
        match *self {
            Self::Nearest => assemble(steps, h, n, token_size, d, robot_to_world),
            Self::Cut { levels, layout } => {
                lod::assemble_cut(steps, h, n, levels, layout, token_size, d, robot_to_world)
            }
        }
    }
}

/// The last H steps of tokens, and their assembly into GLaM's map inputs.
#[derive(Clone, Debug)]
pub struct TokenHistory {
    pub h: usize,
    pub n: usize,
    pub token_size: f32,
    pub d_f: usize,
    pub policy: TokenPolicy,
    steps: VecDeque<StepTokens>,
}

impl TokenHistory {
    pub fn new(h: usize, n: usize, token_size: f32, d_f: usize, policy: TokenPolicy) -> Self {
        Self {
            h,
            n,
            token_size,
            d_f,
            policy,
            steps: VecDeque::new(),
        }
    }

    /// Adds the newest step, dropping the oldest beyond H.
    pub fn push(&mut self, step: StepTokens) {
        self.steps.push_back(step);
        while self.steps.len() > self.h {
            self.steps.pop_front();
        }
    }

    /// The map inputs in the frame of a robot at `robot_to_world` ([`TokenPolicy::assemble`]).
    pub fn assemble(&self, robot_to_world: &Isometry3<f32>) -> MapInputs {
        let steps: Vec<&StepTokens> = self.steps.iter().collect();
        self.policy.assemble(
            &steps,
            self.h,
            self.n,
            self.token_size,
            self.d_f,
            robot_to_world,
        )
    }
}

/// GLaM's map inputs from the last of H steps' tokens (oldest first; fewer than H when the
/// history is young), in the frame of a robot at `robot_to_world`: slot `h*N + i` is token i
/// of step h (h = 0 the oldest; steps not yet recorded are all padding), coords are token-voxel
/// indices in the robot frame, each step cut to its N nearest tokens.
pub fn assemble(
    steps: &[&StepTokens],
    h: usize,
    n: usize,
    token_size: f32,
    d: usize,
    robot_to_world: &Isometry3<f32>,
) -> MapInputs {
    let mut out = MapInputs::padding(h * n, d, false);
    let world_to_robot = robot_to_world.inverse();
    let first = h - steps.len();
    for (s, step) in steps.iter().enumerate() {
        let nearest = nearest_in_frame(
            &step.centers,
            &world_to_robot,
            token_size,
            n,
            |_| true,
            |_| true,
        );
        for (slot, &(t, c)) in nearest.iter().enumerate() {
            let at = (first + s) * n + slot;
            out.coords[at] = c;
            out.mask[at] = true;
            out.features[at * d..(at + 1) * d].copy_from_slice(&step.features[t * d..(t + 1) * d]);
        }
    }
    out
}
