//! `ca-daemon report` end to end: a short lockstep session with a hand reaching for the arm
//! is recorded, then reported; the PNGs are decoded with the `png` crate (an independent
//! reader) and must be the right size and not blank, and summary.md must carry the numbers.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn daemon(args: &[&std::ffi::OsStr]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_ca-daemon"))
        .current_dir(root())
        .args(args)
        .output()
        .unwrap()
}

fn ok(run: &Output) {
    assert!(
        run.status.success(),
        "exit {:?}: {}",
        run.status.code(),
        String::from_utf8_lossy(&run.stderr)
    );
}

fn record(path: &Path) {
    let args = [
        "config/lab.toml",
        "--clock",
        "lockstep",
        "--duration-s",
        "3",
        "--set",
        "human.enter_time_s=0",
        "--set",
        "human.hand.start_s=1.0",
        "-q",
        "--record",
    ];
    let mut a: Vec<&std::ffi::OsStr> = args.iter().map(|s| s.as_ref()).collect();
    a.push(path.as_os_str());
    ok(&daemon(&a));
}

fn report(file: &Path, out: &Path) -> Output {
    daemon(&[
        "report".as_ref(),
        file.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
    ])
}

/// (width, height, RGB(A) pixels) of a PNG, via the `png` crate.
fn decode(path: &Path) -> (u32, u32, usize, Vec<u8>) {
    let decoder = png::Decoder::new(std::fs::File::open(path).unwrap());
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    buf.truncate(info.buffer_size());
    (info.width, info.height, info.color_type.samples(), buf)
}

/// Variance of the grey level and the share of pixels that are not the background white.
fn variance_and_ink(samples: usize, pixels: &[u8]) -> (f64, f64) {
    let grey: Vec<f64> = pixels
        .chunks_exact(samples)
        .map(|p| (f64::from(p[0]) + f64::from(p[1]) + f64::from(p[2])) / 3.0)
        .collect();
    let n = grey.len() as f64;
    let mean = grey.iter().sum::<f64>() / n;
    let var = grey.iter().map(|g| (g - mean).powi(2)).sum::<f64>() / n;
    let ink = grey.iter().filter(|&&g| g < 250.0).count() as f64 / n;
    (var, ink)
}

#[test]
fn report_of_a_reaching_hand_has_four_pictures_and_the_numbers() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("reach.mcap");
    record(&file);
    let out = dir.path().join("report");
    let run = report(&file, &out);
    ok(&run);

    for (name, min_w, min_h, min_ink) in [
        ("distance.png", 1000, 500, 0.01),
        ("repulsion.png", 1000, 500, 0.01),
        ("joints.png", 1000, 700, 0.02),
        // The depth image fills most of this picture.
        ("closest.png", 640, 480, 0.5),
    ] {
        let (w, h, samples, pixels) = decode(&out.join(name));
        assert!(w >= min_w && h >= min_h, "{name}: {w}×{h}");
        assert_eq!(pixels.len(), (w * h) as usize * samples, "{name}");
        let (var, ink) = variance_and_ink(samples, &pixels);
        assert!(var > 100.0, "{name} looks blank (grey variance {var:.1})");
        assert!(
            ink > min_ink,
            "{name}: only {:.1} % of pixels drawn",
            100.0 * ink
        );
    }

    // Labels are drawn with the embedded font: the title band of distance.png and the band
    // of the x-axis description carry ink (a missing font draws no text, or fails).
    let (w, _, samples, pixels) = decode(&out.join("distance.png"));
    for (rows, what) in [(8..52, "title"), (640..690, "x-axis description")] {
        let band: Vec<u8> = rows
            .flat_map(|y| {
                let row = (y * w as usize + 300) * samples;
                pixels[row..row + 800 * samples].to_vec()
            })
            .collect();
        let (_, ink) = variance_and_ink(samples, &band);
        assert!(ink > 0.01, "distance.png: no {what} text ({ink})");
    }

    let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
    for needle in [
        "| duration | 3.00 s |",
        "| depth frames | 89 |", // captures at k/30 s, k = 1..=89
        "| control cycles (recorded) | 3000 |",
        "surveillance distance ρ | 0.40 m",
        "min perceived control-point distance",
        "ground-truth min robot–obstacle distance",
        "collisions (ground truth)",
        "faults raised",
        "max tool displacement",
        "final tool displacement",
        "`distance.png`",
        "`repulsion.png`",
        "`joints.png`",
        "`closest.png`",
    ] {
        assert!(
            summary.contains(needle),
            "summary.md lacks {needle:?}:\n{summary}"
        );
    }
    // The hand comes within ρ: the perceived minimum is a number, not "none".
    let line = summary
        .lines()
        .find(|l| l.starts_with("| min perceived"))
        .unwrap();
    let value: f64 = line
        .split('|')
        .nth(2)
        .and_then(|v| v.trim().split(' ').next())
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no number in {line:?}"));
    assert!(value < 0.4, "{line}");

    // A truncated copy still reports, with a warning in summary.md.
    let bytes = std::fs::read(&file).unwrap();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let out_cut = dir.path().join("report_cut");
    ok(&report(&cut, &out_cut));
    let summary = std::fs::read_to_string(out_cut.join("summary.md")).unwrap();
    assert!(summary.contains("truncated"), "{summary}");
    assert!(out_cut.join("closest.png").exists());
}

#[test]
fn bad_input_is_a_one_line_error_with_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let text = dir.path().join("notes.mcap");
    std::fs::write(&text, "not a recording\n").unwrap();
    let missing = dir.path().join("missing.mcap");
    // A valid recording without depth frames (joint states only).
    let no_depth = dir.path().join("joints_only.mcap");
    let recorder = ca_record::Recorder::start(ca_record::RecorderConfig::new(&no_depth)).unwrap();
    for k in 0..10u64 {
        recorder
            .sender()
            .send_blocking(ca_record::Record::JointState(ca_record::JointStateRecord {
                topic: ca_record::JointTopic::Measured,
                stamp_ns: k * 1_000_000,
                position_rad: [0.1; 7],
                velocity_rad_s: [0.0; 7],
                effort_nm: None,
            }));
    }
    recorder.finish().unwrap();
    for (file, needle) in [
        (&text, "not an MCAP file"),
        (&missing, "missing.mcap"),
        (&no_depth, "no depth frames"),
    ] {
        let run = report(file, &out);
        assert_eq!(run.status.code(), Some(2), "{}", file.display());
        let err = String::from_utf8_lossy(&run.stderr);
        let last = err.lines().last().unwrap_or_default();
        assert!(
            last.starts_with("ca-daemon: error:") && last.contains(needle),
            "{err}"
        );
        assert_eq!(
            err.lines().filter(|l| l.contains("error")).count(),
            1,
            "{err}"
        );
    }
}

/// The binary links no system font library (the report's font is embedded): `ldd` lists
/// neither fontconfig nor freetype.
#[test]
fn binary_links_no_font_library() {
    let out = Command::new("ldd")
        .arg(env!("CARGO_BIN_EXE_ca-daemon"))
        .output()
        .expect("ldd (Debian: libc-bin) must be installed");
    let text = String::from_utf8_lossy(&out.stdout).to_lowercase();
    assert!(text.contains("libc"), "unexpected ldd output: {text}");
    for lib in ["fontconfig", "freetype"] {
        assert!(!text.contains(lib), "ca-daemon links {lib}:\n{text}");
    }
}
