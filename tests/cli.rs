//! The `glam` binary end to end: the README's default run, a fixture through the CLI, and a bad
//! model directory.

mod common;

use std::collections::BTreeMap;
use std::process::Command;

use common::{case, model_dir, rel_err};
use glam_engine::tensor::{read_tensors, FileTensor};

/// A path in the temporary folder, unique to this test process.
fn temp(name: &str) -> std::path::PathBuf {
    std::env::temp_dir().join(format!("glam-cli-{}-{name}", std::process::id()))
}

/// Runs `cmd`, which must succeed, and returns its stdout.
fn run_ok(cmd: &mut Command) -> String {
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).to_string()
}

fn glam() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_glam"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

#[test]
fn default_run_uses_the_shipped_model() {
    let out_file = temp("default.safetensors");
    let stdout = run_ok(glam().args(["backbone", "--output"]).arg(&out_file));
    assert!(
        stdout.contains("models/qwen3_5-tiny") && stdout.contains("tokens/s"),
        "{stdout}"
    );
    let t = read_tensors(&out_file).unwrap();
    assert_eq!(t["last_hidden_state"].shape, vec![1, 64, 128]);
}

/// `glam backbone` with `GLAM_PRECISION=precision` on the qwen3_5-tiny `embeds_mrope` case: its
/// outputs, and transformers' f32 ones.
fn embeds_case_through_the_cli(
    precision: &str,
) -> (BTreeMap<String, FileTensor>, BTreeMap<String, FileTensor>) {
    let out_file = temp(&format!("fixture-{precision}.safetensors"));
    run_ok(
        glam()
            .env("GLAM_PRECISION", precision)
            .args([
                "--threads",
                "2",
                "backbone",
                "--backend",
                "cpu",
                "--all-layers",
                "--model",
            ])
            .arg(model_dir("qwen3_5-tiny"))
            .arg("--input")
            .arg(case("qwen3_5-tiny", "embeds_mrope", "in"))
            .arg("--output")
            .arg(&out_file),
    );
    (
        read_tensors(&out_file).unwrap(),
        read_tensors(&case("qwen3_5-tiny", "embeds_mrope", "ref")).unwrap(),
    )
}

#[test]
fn fixture_through_the_cli_matches_transformers() {
    let (got, want) = embeds_case_through_the_cli("f32");
    for k in 0..=4 {
        let name = format!("hidden_states.{k}");
        let err = rel_err(
            &got[&name].to_f32().unwrap().data,
            &want[&name].to_f32().unwrap().data,
            64,
            None,
        );
        assert!(err < 1e-5, "{name}: rel err {err:.2e}");
    }
    assert!(!got.contains_key("logits"), "logits were not asked for");
}

#[test]
fn bad_model_dir_fails_with_a_message() {
    let out = glam()
        .args(["backbone", "--model", "no/such/model"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("no/such/model/config.json"), "{stderr}");
}

#[test]
fn slice_refuses_query_settings_it_would_ignore_or_cannot_fit() {
    let refused = |extra: &[&str], says: &str| {
        let out = glam()
            .args(["slice", "--recordings", "no/such/recordings", "--out"])
            .arg(temp("refused-slice"))
            .args(extra)
            .output()
            .unwrap();
        assert!(!out.status.success(), "{extra:?}");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(stderr.contains(says), "{extra:?}: {stderr}");
    };
    // The mean takes every revealed voxel; the decay only chooses Best's.
    refused(
        &["--queries", "frontier", "--query-decay", "0.05"],
        "--query-decay 0.05",
    );
    // A lattice around frontiers needs frontier queries, and a spacing.
    refused(
        &["--place-spacing", "2"],
        "--place-spacing 2: a lattice around frontiers",
    );
    refused(
        &["--queries", "frontier", "--place-spacing", "0"],
        "--place-spacing",
    );
    refused(
        &["--reveal", "end"],
        "--reveal: targets of what the episode reveals",
    );
    refused(
        &[
            "--queries",
            "frontier",
            "--reveal",
            "end",
            "--zero-where-nothing",
        ],
        "--zero-where-nothing: only the scene says",
    );
    refused(&["--unit-targets"], "--unit-targets: frontier targets");
}

#[test]
fn predict_default_run_and_goal_text() {
    let out_file = temp("predict.safetensors");
    let stdout = run_ok(
        glam()
            .args(["predict", "--goal", "find a chair", "--output"])
            .arg(&out_file),
    );
    assert!(
        stdout.contains("models/glam-tiny") && stdout.contains("loss_waypoint"),
        "{stdout}"
    );
    let t = read_tensors(&out_file).unwrap();
    // The shipped example: four held-out val samples (scripts/train_glam.py).
    assert_eq!(t["future_map"].shape, vec![4, 4, 16, 32]);
    assert_eq!(t["waypoints"].shape, vec![4, 4, 3]);
    assert_eq!(t["has_map_target"].shape, vec![4]);
    // On the GPU (any adapter) the same predictions: to f32 rounding with f32 weights, to f16
    // rounding with the default storage; or a clear refusal without an adapter.
    for (weights, tol) in [("f32", 1e-5), ("default", 5e-3)] {
        let gpu_file = temp(&format!("predict-gpu-{weights}.safetensors"));
        let mut cmd = glam();
        if weights == "f32" {
            cmd.env("GLAM_GPU_WEIGHTS", "f32");
        }
        let gpu = cmd
            .args([
                "predict",
                "--goal",
                "find a chair",
                "--backend",
                "gpu",
                "--output",
            ])
            .arg(&gpu_file)
            .output()
            .unwrap();
        if gpu.status.success() {
            let g = read_tensors(&gpu_file).unwrap();
            let err = rel_err(
                &g["future_map"].to_f32().unwrap().data,
                &t["future_map"].to_f32().unwrap().data,
                32,
                None,
            );
            assert!(
                err < tol,
                "{weights} weights: gpu and cpu differ by {err:.2e}"
            );
        } else {
            assert!(String::from_utf8_lossy(&gpu.stderr).contains("no GPU adapter"));
        }
    }
}

/// `GLAM_PRECISION=bf16` reaches the backbone: its layers differ from transformers' f32 ones, but
/// by no more than 1.5 times transformers' own bf16 forward does. The GPU refuses it by name.
#[test]
fn precision_bf16_through_the_environment() {
    let (got, want) = embeds_case_through_the_cli("bf16");
    let errors_file = case("qwen3_5-tiny", "embeds_mrope", "in")
        .with_file_name("qwen3_5-tiny.embeds_mrope.bf16.json");
    let torch: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(errors_file).unwrap()).unwrap();
    let name = "hidden_states.4";
    let err = rel_err(
        &got[name].to_f32().unwrap().data,
        &want[name].to_f32().unwrap().data,
        64,
        None,
    );
    let bound = 1.5 * torch["rel_err"][name].as_f64().unwrap();
    assert!(
        err > 1e-5 && err <= bound,
        "{name}: rel err {err:.2e}, bound {bound:.2e}"
    );

    let out = glam()
        .args(["--precision", "bf16", "backbone", "--backend", "gpu"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("--precision bf16 is a CPU path"),
        "{stderr}"
    );
}

#[test]
fn bench_and_devices_run() {
    let json = temp("bench.json");
    run_ok(
        glam()
            .args([
                "bench",
                "--model",
                "models/glam-tiny",
                "--tokens",
                "70",
                "--queries",
                "5",
                "--runs",
                "3",
                "--warmup",
                "1",
                "--backend",
                "cpu",
                "--json",
            ])
            .arg(&json),
    );
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let (p50, p99) = (j["p50_ms"].as_f64().unwrap(), j["p99_ms"].as_f64().unwrap());
    assert!(p50 > 0.0 && p99 >= p50, "{j}");
    // As on a server or cluster node: no display and no runtime directory. Looking for a GPU
    // must print nothing but its answer (Mesa's device-select layer complained here twice).
    let devices = glam()
        .arg("devices")
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .env_remove("XDG_RUNTIME_DIR")
        .env_remove("NODEVICE_SELECT")
        .output()
        .unwrap();
    assert!(devices.status.success());
    let text = String::from_utf8_lossy(&devices.stdout);
    assert!(
        text.contains("| adapter |") || text.contains("no GPU adapter"),
        "{text}"
    );
    let stderr = String::from_utf8_lossy(&devices.stderr);
    assert!(!stderr.contains("XDG_RUNTIME_DIR"), "{stderr}");
}

#[test]
fn memory_files_render_answer_and_summarise() {
    use glam_engine::memory::{Memory, MemoryConfig};
    use glam_engine::perception::Detection;
    let mut memory = Memory::new(&MemoryConfig::default(), 1);
    let det = |c: &str, x: f32| Detection {
        category: c.into(),
        points: vec![[x, 0.0, 0.0]],
        feature: vec![1.0],
        confidence: 0.9,
    };
    memory
        .landmarks
        .observe(&[det("plant", 0.0), det("chair", 2.0)], |_| true, 1);
    let dir = temp("memory");
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("memory.bin");
    memory.save(&file).unwrap();
    let run = |args: &[&str]| run_ok(glam().arg("memory").args(args));
    let f = file.to_str().unwrap();
    let ask = |args: &[&str]| run_ok(glam().arg("ask").args(args));
    assert!(ask(&["--memory", f, "What is next to the plant?"])
        .contains("Next to the plant: a chair (2.0 m)."));
    assert!(
        ask(&["--memory", f, "--from", "2,3,0", "where did I see a chair"]).contains("3.0 m away")
    );
    let out = glam()
        .args(["ask", "--memory", f, "where is the piano?"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("it knows: chair, plant"),
        "{err}"
    );
    assert!(run(&["summary", "--memory", f]).contains("| landmarks | 2 |"));
    let png = dir.join("m.png");
    run(&["render", "--memory", f, "--output", png.to_str().unwrap()]);
    assert!(std::fs::read(&png).unwrap().starts_with(b"\x89PNG"));
    std::fs::write(&file, b"junk").unwrap();
    let bad = glam()
        .args(["memory", "summary", "--memory", f])
        .output()
        .unwrap();
    assert!(!bad.status.success() && String::from_utf8_lossy(&bad.stderr).contains("bad magic"));
}

#[test]
fn sim_makes_episodes_runs_the_expert_and_draws_an_episode() {
    let set = temp("val3.json");
    run_ok(
        glam()
            .args([
                "sim", "episodes", "--split", "val", "--count", "3", "--seed", "4", "--out",
            ])
            .arg(&set),
    );
    let dir = temp("expert");
    let table = run_ok(
        glam()
            .args(["sim", "expert", "--episodes"])
            .arg(&set)
            .arg("--out")
            .arg(&dir),
    );
    assert!(
        table.contains("| expert | 3 | 1.000 [1.000, 1.000] |"),
        "{table}"
    );
    let lines = std::fs::read_to_string(dir.join("episodes.jsonl")).unwrap();
    assert_eq!(lines.lines().count(), 3);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["success_rate"], 1.0);
    for key in [
        "episodes",
        "success_rate",
        "spl",
        "collision_rate",
        "timeout_rate",
        "false_stop_rate",
        "path_to_first_target_m",
        "ms_per_step",
    ] {
        assert!(summary[key].is_number(), "{key}: {summary}");
        if key != "episodes" {
            assert!(summary[format!("{key}_ci95")][1].is_number(), "{key}_ci95");
        }
    }
    let show = temp("show");
    run_ok(
        glam()
            .args(["sim", "show", "--episodes"])
            .arg(&set)
            .args(["--episode", "1", "--step", "2", "--out"])
            .arg(&show),
    );
    for png in ["episode.png", "views_step2.png"] {
        let bytes = std::fs::read(show.join(png)).unwrap();
        assert_eq!(&bytes[1..4], b"PNG", "{png}");
    }
    // A truncated set is an error that names the file.
    let text = std::fs::read_to_string(&set).unwrap();
    std::fs::write(&set, &text[..text.len() / 2]).unwrap();
    let out = glam()
        .args(["sim", "expert", "--episodes"])
        .arg(&set)
        .arg("--out")
        .arg(&dir)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("val3.json") && err.contains("EOF"),
        "{err}"
    );
}

#[test]
fn eval_default_run_prints_the_metrics_table_and_writes_results() {
    // The README's main command, with its defaults: GLaM Nav on 4 val episodes.
    let out = temp("eval");
    let table = run_ok(glam().args(["eval", "--backend", "cpu", "--out"]).arg(&out));
    assert!(table.contains("| glam | 4 |"), "{table}");
    assert!(table.contains(&format!("results and pictures in {}", out.display())));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("glam/summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["episodes"], 4);
    assert!(
        summary["predictor_ms"].as_f64().unwrap() > 0.0,
        "GLaM was asked"
    );
    let lines = std::fs::read_to_string(out.join("glam/episodes.jsonl")).unwrap();
    assert_eq!(lines.lines().count(), 4);
    assert!(out.join("glam/val-0-0.png").exists() && out.join("glam/val-0-0_memory.png").exists());
    // Two agents: a paired comparison; an unknown agent is an error that lists the agents.
    let two = run_ok(
        glam()
            .args([
                "eval",
                "--agent",
                "frontier,oracle",
                "--count",
                "2",
                "--out",
            ])
            .arg(&out),
    );
    assert!(
        two.contains("| a vs b | both succeed | only a | only b | neither | McNemar p |")
            && two.contains("| frontier vs oracle | "),
        "{two}"
    );
    let pairs: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("paired.json")).unwrap()).unwrap();
    let p = &pairs[0];
    let counts = ["both_succeed", "only_a", "only_b", "neither"].map(|k| p[k].as_u64().unwrap());
    assert_eq!(counts.iter().sum::<u64>(), 2);
    assert!((0.0..=1.0).contains(&p["mcnemar_p"].as_f64().unwrap()));
    let bad = glam()
        .args(["eval", "--agent", "random", "--count", "1", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(
        !bad.status.success()
            && err.contains("invalid value 'random' for '--agent")
            && err.contains("frontier"),
        "{err}"
    );
}

#[test]
fn eval_set_changes_a_setting_by_its_name_and_names_the_settings_on_a_wrong_one() {
    let out = temp("eval-set");
    let run = |set: &str| {
        glam()
            .args([
                "eval",
                "--agent",
                "frontier",
                "--count",
                "1",
                "--pictures",
                "0",
            ])
            .args(["--backend", "cpu", "--set", set, "--out"])
            .arg(&out)
            .output()
            .unwrap()
    };
    assert!(run("look_alike_votes=5").status.success());
    let settings: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("frontier/settings.json")).unwrap())
            .unwrap();
    assert_eq!(settings["look_alike_votes"], 5);
    let unknown = run("look_alike=5");
    let err = String::from_utf8_lossy(&unknown.stderr);
    assert!(
        !unknown.status.success() && err.contains("look_alike") && err.contains("look_alike_votes"),
        "{err}"
    );
    let wrong = run("look_alike_votes=\"five\"");
    let err = String::from_utf8_lossy(&wrong.stderr);
    assert!(!wrong.status.success() && err.contains("u32"), "{err}");
}

/// The lines of an `episodes.jsonl` without their wall-time fields, which differ run to run.
fn results_without_times(path: &std::path::Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| {
            let mut v: serde_json::Value = serde_json::from_str(l).unwrap();
            v.as_object_mut()
                .unwrap()
                .retain(|k, _| !k.ends_with("ms_per_step"));
            v
        })
        .collect()
}

#[test]
fn an_interrupted_eval_resumes_to_the_results_of_an_uninterrupted_one() {
    let args = [
        "eval", "--agent", "frontier", "--count", "5", "--seed", "3", "--out",
    ];
    let whole = temp("eval-whole");
    run_ok(glam().args(args).arg(&whole));
    // The interrupted run: two episodes finished and a third half written when it stopped.
    let cut = temp("eval-cut");
    std::fs::create_dir_all(cut.join("frontier")).unwrap();
    let log = std::fs::read_to_string(whole.join("frontier/progress.jsonl")).unwrap();
    let lines: Vec<&str> = log.lines().collect();
    assert_eq!(lines.len(), 5);
    let torn = format!(
        "{}\n{}\n{}",
        lines[0],
        lines[1],
        &lines[2][..lines[2].len() / 2]
    );
    std::fs::write(cut.join("frontier/progress.jsonl"), torn).unwrap();
    run_ok(glam().args(args).arg(&cut).arg("--resume"));
    let resumed = std::fs::read_to_string(cut.join("frontier/progress.jsonl")).unwrap();
    assert_eq!(
        resumed.lines().count(),
        5,
        "the two kept, three run: {resumed}"
    );
    assert_eq!(&resumed.lines().take(2).collect::<Vec<_>>(), &lines[..2]);
    assert_eq!(
        results_without_times(&cut.join("frontier/episodes.jsonl")),
        results_without_times(&whole.join("frontier/episodes.jsonl"))
    );
    // A log of other episodes is an error naming the file and the episode, not a silent mix.
    let other = temp("eval-other");
    std::fs::create_dir_all(other.join("frontier")).unwrap();
    std::fs::copy(
        whole.join("frontier/progress.jsonl"),
        other.join("frontier/progress.jsonl"),
    )
    .unwrap();
    let bad = glam()
        .args([
            "eval", "--agent", "frontier", "--count", "5", "--seed", "4", "--out",
        ])
        .arg(&other)
        .arg("--resume")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(
        !bad.status.success()
            && err.contains("progress.jsonl: line 1: episode val-3-")
            && err.contains("is not in this run's episodes"),
        "{err}"
    );
    // A settings file from before a setting existed (here the grid's cell) resumes: the
    // missing setting is its default, which the run had.
    let path = whole.join("frontier/settings.json");
    let mut older: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    assert!(older.as_object_mut().unwrap().remove("cell").is_some());
    std::fs::write(&path, older.to_string()).unwrap();
    let again = glam()
        .args(args)
        .arg(&whole)
        .arg("--resume")
        .output()
        .unwrap();
    assert!(
        again.status.success(),
        "{}",
        String::from_utf8_lossy(&again.stderr)
    );
    // Resuming with other agent settings is an error naming the settings file.
    let tuned = glam()
        .args(args)
        .arg(&whole)
        .args(["--resume", "--path-weight", "0.5"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&tuned.stderr);
    assert!(
        !tuned.status.success()
            && err.contains("frontier/settings.json: --resume with other settings")
            && err.contains("\"path_weight\": 0.5"),
        "{err}"
    );
}

/// `glam record --agent` records the agent as `glam eval` runs it: each episode's recording
/// holds as many actions as the evaluation took steps (the agent sees the episode's scene from
/// its first step), and a rerun with `--resume` records nothing again.
#[test]
fn an_agent_recorded_takes_the_steps_it_takes_in_eval() {
    let dir = temp("record-agent");
    std::fs::create_dir_all(&dir).unwrap();
    let episodes = dir.join("episodes.json");
    run_ok(
        glam()
            .args([
                "sim", "episodes", "--split", "val", "--count", "2", "--seed", "22", "--out",
            ])
            .arg(&episodes),
    );
    let rec = dir.join("recordings");
    run_ok(
        glam()
            .args(["record", "--agent", "frontier", "--episodes"])
            .arg(&episodes)
            .arg("--out")
            .arg(&rec),
    );
    let ev = dir.join("eval");
    run_ok(
        glam()
            .args([
                "eval",
                "--agent",
                "frontier",
                "--pictures",
                "0",
                "--episodes",
            ])
            .arg(&episodes)
            .arg("--out")
            .arg(&ev),
    );
    let log = std::fs::read_to_string(ev.join("frontier/progress.jsonl")).unwrap();
    for line in log.lines() {
        let r: serde_json::Value = serde_json::from_str(line).unwrap();
        let id = r["episode"].as_str().unwrap();
        let recorded = glam_engine::data::Recording::read(&rec.join(format!("{id}.mcap"))).unwrap();
        let actions = recorded.steps.iter().filter(|s| s.action.is_some()).count();
        assert_eq!(actions as u64, r["steps"].as_u64().unwrap(), "{id}");
    }
    let again = run_ok(
        glam()
            .args(["record", "--agent", "frontier", "--resume", "--episodes"])
            .arg(&episodes)
            .arg("--out")
            .arg(&rec),
    );
    assert!(
        again.contains("recorded 0 episodes") && again.contains("2 were there already"),
        "{again}"
    );
}

#[test]
fn compare_pairs_finished_runs_as_eval_pairs_its_agents() {
    let out = temp("compare");
    run_ok(
        glam()
            .args([
                "eval",
                "--agent",
                "frontier,oracle",
                "--count",
                "4",
                "--seed",
                "3",
                "--pictures",
                "0",
                "--out",
            ])
            .arg(&out),
    );
    let pairs = out.join("pairs.json");
    run_ok(
        glam()
            .arg("compare")
            .arg(out.join("frontier"))
            .arg(out.join("oracle"))
            .arg("--out")
            .arg(&pairs),
    );
    let read = |p: &std::path::Path| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
    };
    let (ours, eval) = (
        read(&pairs)[0].clone(),
        read(&out.join("paired.json"))[0].clone(),
    );
    for key in [
        "episodes",
        "both_succeed",
        "only_a",
        "only_b",
        "neither",
        "mcnemar_p",
        "spl_difference",
        "spl_difference_common",
    ] {
        assert_eq!(ours[key], eval[key], "{key}");
    }
    // A run not finished is paired on the episodes it holds, and says so.
    let part = out.join("part");
    std::fs::create_dir_all(&part).unwrap();
    let log = std::fs::read_to_string(out.join("oracle/progress.jsonl")).unwrap();
    std::fs::write(
        part.join("progress.jsonl"),
        log.lines()
            .take(2)
            .map(|l| format!("{l}\n"))
            .collect::<String>(),
    )
    .unwrap();
    let shown = run_ok(glam().arg("compare").arg(out.join("frontier")).arg(&part));
    assert!(
        shown.contains("2 of its 4 episodes are in every run"),
        "{shown}"
    );
    // A folder without results is an error that names it.
    let bad = glam()
        .arg("compare")
        .arg(out.join("frontier"))
        .arg(out.join("nothing"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(
        !bad.status.success() && err.contains("nothing: holds neither episodes.jsonl"),
        "{err}"
    );
}

#[test]
fn sim_check_prints_the_feature_checks_rates_beside_the_detectors() {
    let table = run_ok(glam().args(["sim", "check", "--homes", "hard", "--scenes", "40"]));
    // | goal | object | instances | detector reports the goal | check passes it |
    let row = |goal: &str, object: &str| -> (f64, f64) {
        let line = table
            .lines()
            .find(|l| l.starts_with(&format!("| {goal} | {object} |")))
            .unwrap_or_else(|| panic!("no {goal} / {object} row in\n{table}"));
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        (cells[4].parse().unwrap(), cells[5].parse().unwrap())
    };
    let rate = |from: &str, to: &str| {
        glam_engine::sim::CONFUSIONS
            .iter()
            .find(|c| (c.0, c.1) == (from, to))
            .unwrap()
            .2 as f64
    };
    // The detector's column is its documented confusion rate; the check, of the features the
    // look-alikes share, passes the goal's own instances and few of its look-alikes.
    let (detector, check) = row("chair", "sofa");
    assert!((detector - rate("sofa", "chair")).abs() < 1e-3, "{table}");
    assert!(check < 0.15, "{table}");
    let (detector, check) = row("tv", "monitor");
    assert!((detector - rate("monitor", "tv")).abs() < 1e-3, "{table}");
    assert!(check < 0.15, "{table}");
    let (detector, check) = row("chair", "chair");
    assert!(
        (detector - (1.0 - rate("chair", "sofa"))).abs() < 1e-3,
        "{table}"
    );
    assert!(check > 0.85, "{table}");
}
