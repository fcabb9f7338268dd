//! Slicing recordings into prediction samples (docs/design.md section 2, paper section 4.2): at
//! step t and interval d, the history is the map tokens of steps t - (H-1) d, ..., t in the robot
//! frame at t; the targets are, for k = 1..F, the tokens of step t + k d at their coords in
//! that frame (Q of them, as queries, with a mask: see [`QuerySampling`]) and the robot's pose
//! at t + k d as `(dx, dy, dtheta)` in that frame. A sample never crosses its recording's ends.

use std::path::{Path, PathBuf};

use nalgebra::Point3;
use rayon::prelude::*;

use crate::model::{Sample, Targets};
use crate::tokens::{lattice, nearest_in_frame, query_coord, FreshVoxels, StepTokens};

use super::pack::{Packer, RecordingInfo, SliceOutcome};
use super::slicing::{QuerySampling, Reveal, SliceConfig, SlicedSample};
use super::{DataError, Recording};
use crate::nav::MapConfig;
use crate::sim::{SimConfig, Simulator};

/// The most recordings read at once.
const MAX_READ_WINDOW: usize = 4;
/// Everything in a recording's scene as its perception fuses it ([`MapConfig::full_map`],
/// with the simulator's default cameras, as `oracle-map` sees it): what [`samples`] takes
/// with [`Reveal::Scene`], made once per recording (it renders the scene from every metre of
/// its free floor).
pub fn scene_map(rec: &Recording) -> Result<StepTokens, DataError> {
    use crate::robot::Environment;
    let mut sim = Simulator::new(SimConfig::default());
    sim.reset(&rec.episode)
        .map_err(|e| DataError::file(&rec.path, format!("its episode {}: {e}", rec.episode.id)))?;
    MapConfig {
        features: rec.features.clone(),
        ..MapConfig::new(rec.d_f, rec.token_size, sim.config.rig.max_depth)
    }
    .full_map(&sim)
    .map_err(|e| DataError::file(&rec.path, format!("its episode's whole scene: {e}")))
}

/// The samples of one recording at `interval`: one per step t with t - (H-1) d >= 0 and
/// t + F d within the recording, t a multiple of [`SliceConfig::stride`]. `scene` is the recording's [`scene_map`], which frontier
/// queries with [`Reveal::Scene`] need and nothing else reads.
pub fn samples(
    rec: &Recording,
    cfg: &SliceConfig,
    interval: usize,
    goal_ids: &[i64],
    scene: Option<&StepTokens>,
) -> Result<Vec<SlicedSample>, DataError> {
    if rec.d_f != cfg.d_f {
        return Err(DataError::file(
            &rec.path,
            format!(
                "its map features have D_f = {}, the model {}",
                rec.d_f, cfg.d_f
            ),
        ));
    }
    let (h, f, q, d) = (cfg.h, cfg.f, cfg.q, cfg.d_f);
    let len = rec.steps.len();
    let first = (h - 1) * interval;
    // For unseen queries, each step's token centres with their indices, sorted, so that which
    // of a future step's tokens a step lacks is one merge of the two.
    let sorted: Vec<Vec<([u32; 3], usize)>> = match cfg.queries {
        QuerySampling::Nearest => vec![],
        QuerySampling::Unseen | QuerySampling::Frontier => rec
            .steps
            .par_iter()
            .map(|s| {
                let mut bits: Vec<([u32; 3], usize)> = s
                    .tokens
                    .centers
                    .iter()
                    .enumerate()
                    .map(|(i, c)| (c.map(f32::to_bits), i))
                    .collect();
                bits.sort_unstable();
                bits
            })
            .collect(),
    };
    let unseen = |t: usize, u: usize| {
        let (now, later) = (&sorted[t], &sorted[u]);
        let mut new = vec![true; later.len()];
        let mut j = 0;
        for &(key, i) in later {
            while j < now.len() && now[j].0 < key {
                j += 1;
            }
            new[i] = now.get(j).is_none_or(|n| n.0 != key);
        }
        new
    };
    let scene = match (cfg.needs_scene(), scene) {
        (true, None) => {
            return Err(DataError::file(
                &rec.path,
                "--reveal scene: its scene's map (data::scene_map) was not given",
            ))
        }
        (true, scene) => scene,
        (false, _) => None,
    };
    // The steps cut in parallel (a step's sample reads the recording only), kept in order.
    let last = len.saturating_sub(f * interval);
    let stride = cfg.stride.max(1);
    (first.div_ceil(stride) * stride..last.max(first))
        .into_par_iter()
        .step_by(stride)
        .map(|t| {
            let now = rec.steps[t].pose;
            let to_world = now.robot_to_world();
            let to_robot = to_world.inverse();
            let steps: Vec<&StepTokens> = (0..h)
                .rev()
                .map(|k| &rec.steps[t - k * interval].tokens)
                .collect();
            // Step t's frontier targets, nearest first, at most Q, or the lattice around them.
            let targets_now: Vec<[f32; 2]> = {
                let mut v = rec.steps[t].frontier_targets.clone();
                let d2 = |p: &[f32; 2]| (p[0] - now.x).powi(2) + (p[1] - now.y).powi(2);
                v.sort_by(|a, b| {
                    d2(a)
                        .total_cmp(&d2(b))
                        .then(a.map(f32::to_bits).cmp(&b.map(f32::to_bits)))
                });
                v.truncate(q);
                if cfg.place_spacing > 0.0 {
                    let from = [now.x, now.y];
                    v = lattice(&v, from, cfg.place_spacing, cfg.place_reach, q);
                }
                v
            };
            let mut inputs = cfg
                .policy
                .assemble(&steps, h, cfg.n, rec.token_size, d, &to_world);
            inputs.drop_beyond(cfg.max_abs_coord);
            let mut queries = vec![[0i32; 3]; f * q];
            let mut target_map = vec![0.0f32; f * q * d];
            let mut target_mask = vec![false; f * q];
            let mut waypoints = vec![[0.0f32; 3]; f];
            let mut waypoint_mask = vec![true; f];
            for (k, waypoint) in waypoints.iter_mut().enumerate() {
                let future = &rec.steps[t + (k + 1) * interval];
                let centers = &future.tokens.centers;
                let inside = |c: [i32; 3]| {
                    c.iter()
                        .all(|v| v.unsigned_abs() <= cfg.max_abs_coord.unsigned_abs())
                };
                let nearest = |keep: &dyn Fn(usize) -> bool, limit: usize| {
                    nearest_in_frame(centers, &to_robot, rec.token_size, limit, keep, inside)
                };
                let chosen = match cfg.queries {
                    QuerySampling::Nearest => nearest(&|_| true, q),
                    QuerySampling::Unseen => {
                        let new = unseen(t, t + (k + 1) * interval);
                        let mut chosen = nearest(&|i| new[i], q);
                        chosen.extend(nearest(&|i| !new[i], q - chosen.len()));
                        chosen
                    }
                    QuerySampling::Frontier => {
                        let last = k + 1 == f;
                        let fresh = match (&scene, last) {
                            (Some(full), true) => {
                                let held = &rec.steps[t].tokens;
                                FreshVoxels::unheld(
                                    full,
                                    held,
                                    (d, rec.token_size),
                                    cfg.query_radius,
                                )
                            }
                            _ => {
                                let u = if last && cfg.reveal == Reveal::End {
                                    len - 1
                                } else {
                                    t + (k + 1) * interval
                                };
                                let new = unseen(t, u);
                                FreshVoxels::new(&rec.steps[u].tokens, d, cfg.query_radius, |i| {
                                    new[i]
                                })
                            }
                        };
                        for (slot, &p) in targets_now.iter().enumerate() {
                            let at = k * q + slot;
                            queries[at] =
                                query_coord(p, &to_robot, rec.token_size, cfg.max_abs_coord);
                            let near = fresh.within(p, cfg.query_radius);
                            let revealed =
                                cfg.query_target
                                    .feature(near, &rec.goal_feature, cfg.query_decay);
                            if let Some(mut feature) = revealed {
                                if cfg.unit_targets {
                                    crate::nav::unit(&mut feature);
                                }
                                target_mask[at] = true;
                                target_map[at * d..(at + 1) * d].copy_from_slice(&feature);
                            } else if last && scene.is_some() && cfg.zero_where_nothing {
                                // The slot's target is already zero.
                                target_mask[at] = true;
                            }
                        }
                        vec![]
                    }
                };
                for (slot, &(i, c)) in chosen.iter().enumerate() {
                    let at = k * q + slot;
                    queries[at] = c;
                    target_mask[at] = true;
                    target_map[at * d..(at + 1) * d]
                        .copy_from_slice(&future.tokens.features[i * d..(i + 1) * d]);
                }
                // The pose reached after (k + 1) intervals: the recording's own, or, in a
                // relabelled one, the expert's from this step's pose.
                let ahead = (k + 1) * interval;
                let p = match &rec.steps[t].expert {
                    None => future.pose,
                    Some(walk) if walk.is_empty() => {
                        waypoint_mask[k] = false;
                        continue;
                    }
                    Some(walk) => *walk.get(ahead - 1).ok_or_else(|| {
                        DataError::file(
                            &rec.path,
                            format!(
                                "step {t}: its expert walk covers {} actions, interval {interval} \
                             needs {ahead}",
                                walk.len()
                            ),
                        )
                    })?,
                };
                let rel = to_robot * Point3::new(p.x, p.y, 0.0);
                *waypoint = [rel.x, rel.y, crate::sim::wrap(p.yaw - now.yaw)];
            }
            Ok((
                Sample {
                    map_features: inputs.features,
                    map_coords: inputs.coords,
                    map_mask: inputs.mask,
                    map_cells: inputs.cells,
                    goal_mask: vec![true; goal_ids.len()],
                    goal_ids: goal_ids.to_vec(),
                    pose: [now.x, now.y, now.yaw.sin(), now.yaw.cos()],
                },
                queries,
                Targets {
                    target_map,
                    target_mask,
                    target_waypoints: waypoints,
                    waypoint_mask,
                },
            ))
        })
        .collect()
}

/// What the manifest counts of `rec` ([`Packer::begin`]).
pub(crate) fn recording_info(rec: &Recording) -> RecordingInfo {
    RecordingInfo {
        recording: rec.path.clone(),
        split: rec.episode.split.name().into(),
        scene_seed: rec.episode.scene_seed,
        steps: rec.steps.len(),
        relabelled: rec.steps.iter().any(|s| s.expert.is_some()),
        token_size: rec.token_size,
    }
}

/// A recording read, or why it could not be.
pub(crate) type ReadRecording = Result<Recording, DataError>;

/// Reads `recordings` and hands each to `each` in order, a recording's error as its `Err`.
/// Reading rebuilds each step's map from the frames, the costly part: a window of recordings is
/// read in parallel, then handed on in order. A recording read holds every step's map (a long
/// one, gigabytes), so the window stays small however many cores.
pub(crate) fn each_recording(
    recordings: &[PathBuf],
    progress: &dyn Fn(usize, usize),
    each: &mut dyn FnMut(&Path, ReadRecording) -> Result<(), DataError>,
) -> Result<(), DataError> {
    let window = rayon::current_num_threads().clamp(1, MAX_READ_WINDOW);
    for (w, paths) in recordings.chunks(window).enumerate() {
        progress(w * window, recordings.len());
        let read: Vec<_> = paths.par_iter().map(|p| Recording::read(p)).collect();
        for (path, rec) in paths.iter().zip(read) {
            each(path, rec)?;
        }
    }
    progress(recordings.len(), recordings.len());
    Ok(())
}

/// Slices every recording into shards under `out/<split>/interval-<d>/` and writes
/// `out/manifest.json` ([`Packer`]). A recording that cannot be read is skipped and listed as
/// failed; the rest is sliced. The recordings of one run are all expert-made or all relabelled
/// (`glam record --relabel`), and the manifest says which.
pub fn slice(
    recordings: &[PathBuf],
    cfg: &SliceConfig,
    tokenize: &dyn Fn(&str) -> Result<Vec<i64>, DataError>,
    out: &Path,
    progress: &dyn Fn(usize, usize),
) -> Result<SliceOutcome, DataError> {
    let mut packer = Packer::new(cfg, out);
    each_recording(recordings, progress, &mut |path, rec| {
        let rec = match rec {
            Ok(r) => r,
            Err(e) => {
                packer.fail(path.to_path_buf(), e.to_string());
                return Ok(());
            }
        };
        let info = recording_info(&rec);
        packer.begin(&info)?;
        for_each_interval(&rec, cfg, tokenize, &mut |interval, s| {
            packer.add(&info, interval, s)
        })
    })?;
    packer.finish()
}

/// The samples of `rec` at each of the run's intervals in turn.
pub(crate) fn for_each_interval(
    rec: &Recording,
    cfg: &SliceConfig,
    tokenize: &dyn Fn(&str) -> Result<Vec<i64>, DataError>,
    each: &mut dyn FnMut(usize, Vec<SlicedSample>) -> Result<(), DataError>,
) -> Result<(), DataError> {
    let goal = tokenize(&rec.episode.goal)?;
    let scene = cfg.needs_scene().then(|| scene_map(rec)).transpose()?;
    for &interval in &cfg.intervals {
        each(
            interval,
            samples(rec, cfg, interval, &goal, scene.as_ref())?,
        )?;
    }
    Ok(())
}
