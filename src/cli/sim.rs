//! `glam sim`: the built-in ObjectNav simulator: make episode sets, run the expert on them, and
//! draw an episode and its views.

use std::error::Error;
use std::path::PathBuf;

use clap::Subcommand;

use crate::robot::Environment;
use crate::sim::{
    episode_png, expert_action, generate, views_png, write_results, EpisodeSet, Homes, Scene,
    SimConfig, Simulator, Split, Summary, SyntheticFeatures, CONFUSIONS, GOAL_CATEGORIES,
    ROOM_TYPES,
};

#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    command: SimCommand,
}

#[derive(Subcommand)]
enum SimCommand {
    /// Generate an episode set (JSON), reproducible from its seed.
    Episodes {
        #[arg(long, value_enum, default_value = "val")]
        split: Split,
        /// easy: the first benchmark's small homes; hard: 10 to 26 rooms off corridors.
        #[arg(long, value_enum, default_value = "easy")]
        homes: Homes,
        #[arg(long, default_value_t = 50)]
        count: usize,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        #[arg(long)]
        out: PathBuf,
    },
    /// Run the shortest-path expert on a set: prints the metrics and writes episodes.jsonl and
    /// summary.json into --out.
    Expert {
        #[arg(long)]
        episodes: PathBuf,
        #[arg(long)]
        out: PathBuf,
    },
    /// How the feature check (`nav::Check`) and the detector label the objects of generated
    /// homes: for each goal and each category it is confused with, the share of instances the
    /// detector reports as the goal, the share whose features pass the check for it, and how
    /// far a look-alike's text is nearer than the goal's where it is (the margins the
    /// look-alike rule weighs; its constants are chosen on `--split train`).
    Check {
        #[arg(long, value_enum, default_value = "hard")]
        homes: Homes,
        #[arg(long, value_enum, default_value = "val")]
        split: Split,
        /// Scenes of the split, from its first seed.
        #[arg(long, default_value_t = 200)]
        scenes: usize,
    },
    /// Draw one episode from above (with the expert's path) and its four views at a step.
    Show {
        #[arg(long)]
        episodes: PathBuf,
        /// The episode's id or its index in the set.
        #[arg(long, default_value = "0")]
        episode: String,
        /// The step (of the expert's run) whose views are drawn.
        #[arg(long, default_value_t = 0)]
        step: u32,
        #[arg(long, default_value = "sim-show")]
        out: PathBuf,
    },
}

pub fn run(args: Args) -> Result<(), Box<dyn Error>> {
    match args.command {
        SimCommand::Episodes {
            split,
            homes,
            count,
            seed,
            out,
        } => {
            let eye = SimConfig::default().rig.camera_height;
            let set = EpisodeSet {
                split,
                homes,
                seed,
                episodes: generate(split, homes, count, seed, eye),
            };
            set.save(&out)?;
            println!("wrote {} episodes to {}", set.episodes.len(), out.display());
            println!("{}", describe(&set));
        }
        SimCommand::Expert { episodes, out } => {
            let set = EpisodeSet::load(&episodes)?;
            let mut sim = Simulator::new(SimConfig {
                observe: false,
                ..SimConfig::default()
            });
            let mut results = vec![];
            for (i, ep) in set.episodes.iter().enumerate() {
                let t = std::time::Instant::now();
                let mut obs = sim.reset(ep)?;
                while !obs.done {
                    obs = sim.step(expert_action(&sim))?;
                }
                let mut m = sim.metrics();
                m.ms_per_step =
                    (t.elapsed().as_secs_f64() * 1e3 / f64::from(m.steps.max(1))) as f32;
                eprintln!(
                    "[{}/{}] {} {}: success {} spl {:.3} steps {}",
                    i + 1,
                    set.episodes.len(),
                    m.episode,
                    m.goal,
                    m.success,
                    m.spl,
                    m.steps
                );
                results.push(m);
            }
            let summary = Summary::of("expert", &results);
            println!("{}", summary.table());
            write_results(&out, &results, &summary.to_json())?;
            println!("wrote {}/episodes.jsonl and summary.json", out.display());
        }
        SimCommand::Check {
            homes,
            split,
            scenes,
        } => println!("{}", check_table(homes, split, scenes)?),
        SimCommand::Show {
            episodes,
            episode,
            step,
            out,
        } => {
            let set = EpisodeSet::load(&episodes)?;
            let ep = set
                .episodes
                .iter()
                .find(|e| e.id == episode)
                .or_else(|| {
                    episode
                        .parse::<usize>()
                        .ok()
                        .and_then(|i| set.episodes.get(i))
                })
                .ok_or_else(|| format!("{}: no episode {episode:?}", episodes.display()))?;
            let mut sim = Simulator::new(SimConfig::default());
            std::fs::create_dir_all(&out)?;
            let mut obs = sim.reset(ep)?;
            let views = out.join(format!("views_step{step}.png"));
            loop {
                if obs.step == step {
                    views_png(&views, sim.scene().expect("reset"), &obs.frames)?;
                    println!("wrote {}", views.display());
                }
                if obs.done {
                    break;
                }
                obs = sim.step(expert_action(&sim))?;
            }
            let top = out.join("episode.png");
            let (scene, grid, goal) = (sim.scene(), sim.grid(), sim.goal());
            let (Some(scene), Some(grid), Some(goal)) = (scene, grid, goal) else {
                return Err("the episode did not start".into());
            };
            episode_png(
                &top,
                scene,
                grid,
                Some((goal, &ep.goal_instances)),
                sim.path(),
                &[],
                60.0,
            )?;
            println!("wrote {}", top.display());
            println!("{}", Summary::of("expert", &[sim.metrics()]).table());
        }
    }
    Ok(())
}

/// The margins at which [`check_table`] counts instances.
const MARGINS: [f32; 7] = [0.02, 0.04, 0.06, 0.08, 0.1, 0.15, 0.2];

/// The check's and the detector's rates on the objects of `scenes` homes of `split` (the check
/// with the agent's default least similarity, against the text of every category the detector
/// names), and the margins of those nearest a look-alike's text.
fn check_table(homes: Homes, split: Split, scenes: usize) -> Result<String, Box<dyn Error>> {
    use crate::robot::FeatureService;
    let min = crate::nav::AgentConfig::default().check_similarity;
    let mut vocabulary: Vec<&str> = GOAL_CATEGORIES.to_vec();
    for c in CONFUSIONS.iter().flat_map(|&(from, to, _)| [from, to]) {
        if !vocabulary.contains(&c) {
            vocabulary.push(c);
        }
    }
    let mut features = SyntheticFeatures::new(32, 1);
    // (goal, object category) -> (instances, passes, margins of those nearest a look-alike)
    type Counts = (usize, usize, Vec<f32>);
    let mut counts: std::collections::BTreeMap<(&str, &str), Counts> = Default::default();
    for seed in split.scene_seeds().take(scenes) {
        let scene = Scene::generate(seed, homes);
        features.set_scene(&scene);
        let texts: Vec<(&str, Vec<f32>)> = vocabulary
            .iter()
            .map(|&c| Ok((c, features.text_feature(c)?)))
            .collect::<Result<_, crate::robot::FeatureError>>()?;
        for o in &scene.objects {
            let Some(feature) = features.instance_feature(o.id) else {
                continue;
            };
            for (goal, text) in texts.iter().filter(|(g, _)| GOAL_CATEGORIES.contains(g)) {
                let alike = crate::nav::look_alikes(goal);
                if o.category != *goal && !alike.contains(&o.category) {
                    continue;
                }
                let all = texts.iter().map(|(c, t)| (*c, t.as_slice()));
                let check = crate::nav::Check::of(feature, goal, text, all);
                let e = counts.entry((goal, o.category)).or_default();
                e.0 += 1;
                if check.passes(goal, min) {
                    e.1 += 1;
                } else if check.similarity + check.margin >= min
                    && alike.contains(&check.nearest.as_str())
                {
                    e.2.push(check.margin);
                }
            }
        }
    }
    let heads: String = MARGINS.iter().map(|m| format!(" <= {m} |")).collect();
    let mut out = format!(
        "{scenes} {} {} homes, every instance; the check at cosine {min} or more; the last \
         columns count those failing it with a look-alike's text nearest by at most the margin\n\n\
         | goal | object | instances | detector reports the goal | check passes it | nearest a \
         look-alike |{heads}\n|---|---|---|---|---|---|{}\n",
        homes.name(),
        split.name(),
        "---|".repeat(MARGINS.len())
    );
    for ((goal, category), (n, passes, margins)) in counts {
        let reported = if goal == category {
            1.0 - CONFUSIONS
                .iter()
                .filter(|c| c.0 == goal)
                .map(|c| c.2)
                .sum::<f32>()
        } else {
            CONFUSIONS
                .iter()
                .find(|c| (c.0, c.1) == (category, goal))
                .map_or(0.0, |c| c.2)
        };
        let within: String = MARGINS
            .iter()
            .map(|&m| format!(" {} |", margins.iter().filter(|&&x| x <= m).count()))
            .collect();
        out += &format!(
            "| {goal} | {category} | {n} | {:.3} | {:.3} | {} |{within}\n",
            reported,
            passes as f64 / n as f64,
            margins.len()
        );
    }
    Ok(out)
}

/// The set's d0 distribution (a table of bins, the median, the share beyond 12 m) and the size
/// of its homes (rooms and floor area over its distinct scenes).
fn describe(set: &EpisodeSet) -> String {
    let mut d0: Vec<f32> = set.episodes.iter().map(|e| e.geodesic_distance).collect();
    d0.sort_by(f32::total_cmp);
    let n = d0.len().max(1) as f32;
    let quantile = |q: f32| {
        d0.get(((d0.len() as f32 - 1.0) * q).round() as usize)
            .copied()
    };
    let mut out = String::from("| d0 (m) | episodes | share |\n|---|---|---|\n");
    let edges = [1.0, 3.0, 5.0, 7.0, 9.0, 12.0, 15.0, f32::INFINITY];
    for w in edges.windows(2) {
        let k = d0.iter().filter(|&&d| d >= w[0] && d < w[1]).count();
        let bin = if w[1].is_finite() {
            format!("{} to {}", w[0], w[1])
        } else {
            format!("{} and more", w[0])
        };
        out += &format!("| {bin} | {k} | {:.3} |\n", k as f32 / n);
    }
    let beyond = d0.iter().filter(|&&d| d > 12.0).count() as f32 / n;
    out += &format!(
        "d0: median {:.2} m, 10% {:.2} m, 90% {:.2} m, max {:.2} m; beyond 12 m: {beyond:.3}\n",
        quantile(0.5).unwrap_or(f32::NAN),
        quantile(0.1).unwrap_or(f32::NAN),
        quantile(0.9).unwrap_or(f32::NAN),
        d0.last().copied().unwrap_or(f32::NAN),
    );
    let mut seeds: Vec<u64> = set.episodes.iter().map(|e| e.scene_seed).collect();
    seeds.sort_unstable();
    seeds.dedup();
    let scenes: Vec<Scene> = seeds
        .iter()
        .map(|&s| Scene::generate(s, set.homes))
        .collect();
    let (mut rooms, mut areas): (Vec<usize>, Vec<f32>) = scenes
        .iter()
        .map(|s| (s.rooms.len(), s.size[0] * s.size[1]))
        .unzip();
    rooms.sort_unstable();
    areas.sort_by(f32::total_cmp);
    if let (Some(r0), Some(r1), Some(a0), Some(a1)) =
        (rooms.first(), rooms.last(), areas.first(), areas.last())
    {
        out += &format!(
            "{} {} homes: {r0} to {r1} rooms (median {}), {a0:.0} to {a1:.0} m² (median {:.0})",
            seeds.len(),
            set.homes.name(),
            rooms[rooms.len() / 2],
            areas[areas.len() / 2],
        );
    }
    out + &goal_rooms(&scenes)
}

/// Per room type, the share of rooms that hold each goal category, over `scenes`.
fn goal_rooms(scenes: &[Scene]) -> String {
    let mut out = format!(
        "\n| room type | rooms | {} |\n|---|---|",
        GOAL_CATEGORIES.join(" | ")
    );
    out += &"---|".repeat(GOAL_CATEGORIES.len());
    for kind in ROOM_TYPES {
        let (mut n, mut holds) = (0, [0usize; 6]);
        for scene in scenes {
            for (r, room) in scene.rooms.iter().enumerate() {
                if room.kind != kind {
                    continue;
                }
                n += 1;
                for (g, c) in GOAL_CATEGORIES.iter().enumerate() {
                    holds[g] += usize::from(
                        scene
                            .objects
                            .iter()
                            .any(|o| o.room == r && o.category == *c),
                    );
                }
            }
        }
        let shares: Vec<String> = holds
            .iter()
            .map(|&k| format!("{:.2}", k as f32 / n.max(1) as f32))
            .collect();
        out += &format!("\n| {} | {n} | {} |", kind.name(), shares.join(" | "));
    }
    out
}
