//! `stride render` end to end: a trained policy drawn headless by MuJoCo (EGL, Mesa's software
//! rasteriser), encoded by ffmpeg, decoded again and looked at. Needs Debian's ffmpeg and Mesa EGL
//! (scripts/setup-test-tools.sh installs them).

mod common;

use std::path::Path;
use std::process::Command;

use common::{assert_success, fails_with, stride};

/// The final policy of a default `stride run` (offline proposer, seed 0): it shuffles forward and
/// falls once in 4 s, so its base moves.
const POLICY: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/tests/fixtures/default-run-policy"
);

const W: usize = 320;
const H: usize = 240;

fn tool(name: &str) -> Command {
    let probe = Command::new(name).arg("-version").output();
    assert!(
        probe.is_ok_and(|o| o.status.success()),
        "`{name}` is missing: run scripts/setup-test-tools.sh"
    );
    Command::new(name)
}

/// Renders `seconds` of `policy` into `out` and returns the clip's statistics.
fn render(
    policy: &Path,
    seconds: &str,
    out: &Path,
    camera: &str,
    extra: &[&str],
) -> serde_json::Value {
    let mut args = vec![
        "render",
        "--policy",
        policy.to_str().unwrap(),
        "--seconds",
        seconds,
        "--width",
        "320",
        "--height",
        "240",
        "--camera",
        camera,
        "--json",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let o = stride(&args);
    assert_success(&o);
    serde_json::from_slice(&o.stdout).unwrap()
}

/// Frames of a video as decoded by ffmpeg (RGB, rows top to bottom).
fn decode(video: &Path) -> Vec<Vec<u8>> {
    let o = tool("ffmpeg")
        .args(["-v", "error", "-i"])
        .arg(video)
        .args(["-f", "rawvideo", "-pix_fmt", "rgb24", "-"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(o.stdout.len() % (W * H * 3), 0);
    o.stdout.chunks(W * H * 3).map(<[u8]>::to_vec).collect()
}

/// The model paints the robot orange; ground and sky are grey-blue.
fn robot_centroid(rgb: &[u8]) -> Option<(f64, f64)> {
    let px: Vec<(usize, usize)> = rgb
        .chunks(3)
        .enumerate()
        .filter(|(_, p)| p[0] as i32 - p[2] as i32 > 60)
        .map(|(i, _)| (i % W, i / W))
        .collect();
    (px.len() > 100).then(|| {
        let n = px.len() as f64;
        (
            px.iter().map(|p| p.0 as f64).sum::<f64>() / n,
            px.iter().map(|p| p.1 as f64).sum::<f64>() / n,
        )
    })
}

fn correlation(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len() as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let cov: f64 = a.iter().zip(b).map(|(x, y)| (x - ma) * (y - mb)).sum();
    let va: f64 = a.iter().map(|x| (x - ma).powi(2)).sum();
    let vb: f64 = b.iter().map(|y| (y - mb).powi(2)).sum();
    cov / (va * vb).sqrt()
}

fn stddev(v: &[u8]) -> f64 {
    let n = v.len() as f64;
    let m = v.iter().map(|&x| x as f64).sum::<f64>() / n;
    (v.iter().map(|&x| (x as f64 - m).powi(2)).sum::<f64>() / n).sqrt()
}

#[test]
fn renders_two_seconds_of_a_trained_policy() {
    let dir = tempfile::tempdir().unwrap();
    let policy = Path::new(POLICY);

    // Tracking camera, VP9 WebM and the pose strip in one pass.
    let clip = dir.path().join("clip.webm");
    let poses = dir.path().join("poses.png");
    let stats = render(
        policy,
        "2",
        &clip,
        "track",
        &["--snapshots", "1,1.5,2", "--poses", poses.to_str().unwrap()],
    );
    // 2 s at 50 Hz control, one frame every 2 steps.
    assert_eq!(stats["frames"], 50, "{stats}");
    assert_eq!(stats["fps"], 25.0);

    let probe = tool("ffprobe")
        .args(["-v", "error", "-count_frames", "-select_streams", "v:0"])
        .args([
            "-show_entries",
            "stream=codec_name,width,height,nb_read_frames",
            "-of",
            "csv=p=0",
        ])
        .arg(&clip)
        .output()
        .unwrap();
    assert_eq!(
        String::from_utf8_lossy(&probe.stdout).trim(),
        "vp9,320,240,50"
    );

    let frames = decode(&clip);
    assert_eq!(frames.len(), 50);
    for (i, f) in frames.iter().enumerate() {
        assert!(
            stddev(f) > 15.0,
            "frame {i} is blank (stddev {:.1})",
            stddev(f)
        );
        let (cx, _) = robot_centroid(f).unwrap_or_else(|| panic!("no robot in frame {i}"));
        assert!(
            (cx - W as f64 / 2.0).abs() < 40.0,
            "tracked robot at x = {cx:.0} px in frame {i}"
        );
    }
    let changed = frames.windows(2).filter(|p| p[0] != p[1]).count();
    assert!(
        changed >= 45,
        "only {changed} of 49 frames differ from the one before"
    );

    // The pose strip: three 320 × 240 poses with 6-px gaps.
    let o = tool("ffprobe")
        .args([
            "-v",
            "error",
            "-show_entries",
            "stream=width,height",
            "-of",
            "csv=p=0",
        ])
        .arg(&poses)
        .output()
        .unwrap();
    assert_eq!(
        String::from_utf8_lossy(&o.stdout).trim(),
        format!("{},{H}", 3 * W + 12)
    );

    // A fixed camera: the robot's pixels follow its base across the image. 4 s, so that the
    // policy falls once and is reset to the start.
    let fixed = dir.path().join("fixed.mp4");
    let stats = render(policy, "4", &fixed, "fixed", &["--fps", "12.5"]);
    let base: Vec<[f64; 3]> = serde_json::from_value(stats["base"].clone()).unwrap();
    assert_eq!(stats["falls"], 1, "{stats}");
    let frames = decode(&fixed);
    assert_eq!(frames.len(), base.len());
    let (bx, px): (Vec<f64>, Vec<f64>) = frames
        .iter()
        .zip(&base)
        .map(|(f, b)| (b[0], robot_centroid(f).expect("robot in view").0))
        .unzip();
    let r = correlation(&bx, &px);
    assert!(
        r > 0.9,
        "robot pixels do not follow the base: correlation {r:.2}"
    );
    // Least-squares pixels per metre: a 320-px image at 3.5 m with a 45° field of view spans
    // about 2.9 m, ~110 px/m at the base.
    let n = bx.len() as f64;
    let (mx, mp) = (bx.iter().sum::<f64>() / n, px.iter().sum::<f64>() / n);
    let slope = bx
        .iter()
        .zip(&px)
        .map(|(x, p)| (x - mx) * (p - mp))
        .sum::<f64>()
        / bx.iter().map(|x| (x - mx).powi(2)).sum::<f64>();
    assert!(
        (70.0..150.0).contains(&slope),
        "{slope:.0} px per metre of base motion"
    );
}

#[test]
fn render_input_errors_are_clear() {
    let dir = tempfile::tempdir().unwrap();
    let p = POLICY;
    fails_with(
        &["render", "--policy", p, "--out", "x.gif"],
        "must end in .webm, .mp4",
    );
    fails_with(&["render", "--policy", p, "--out", "x.png"], "--snapshots");
    fails_with(
        &["render", "--policy", p, "--out", "x.webm", "--width", "321"],
        "width: 321 must be even",
    );
    fails_with(
        &["render", "--policy", p, "--out", "x.webm", "--seconds", "0"],
        "seconds",
    );
    fails_with(
        &[
            "render",
            "--policy",
            p,
            "--out",
            "x.png",
            "--snapshots",
            "1,9",
            "--seconds",
            "2",
        ],
        "9 s is outside the clip",
    );
    fails_with(
        &[
            "render", "--policy", p, "--out", "x.webm", "--camera", "drone",
        ],
        "unknown camera",
    );
    fails_with(
        &[
            "render",
            "--policy",
            dir.path().join("none").to_str().unwrap(),
            "--out",
            "x.webm",
        ],
        "none",
    );
}

#[test]
fn play_opens_the_viewer_on_a_display_and_keeps_real_time() {
    // Xvfb: a real X server with Mesa's GLX, no screen.
    let probe = Command::new("xvfb-run").arg("--help").output();
    assert!(
        probe.is_ok(),
        "`xvfb-run` is missing: run scripts/setup-test-tools.sh"
    );
    let o = Command::new("xvfb-run")
        .args([
            "-a",
            env!("CARGO_BIN_EXE_stride"),
            "play",
            "--policy",
            POLICY,
        ])
        .args(["--seconds", "2", "--json"])
        .output()
        .unwrap();
    assert_success(&o);
    let stats: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let (steps, frames) = (
        stats["steps"].as_u64().unwrap(),
        stats["frames"].as_u64().unwrap(),
    );
    // 2 s at 50 Hz after the first frame: never ahead of the wall clock, and between 1 and 10
    // control steps for every frame after the first (a loaded machine draws fewer frames and
    // catches up by up to 10 steps a frame, so how many it draws depends on the machine).
    assert!(steps <= 101, "ahead of real time: {stats}");
    assert!(frames >= 2, "{stats}");
    assert!(
        (frames - 1..=10 * (frames - 1)).contains(&steps),
        "steps per frame: {stats}"
    );

    let o = Command::new(env!("CARGO_BIN_EXE_stride"))
        .args(["play", "--policy", POLICY, "--seconds", "1"])
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("the viewer needs a display"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}
