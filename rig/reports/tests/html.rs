//! report.html: one self-contained page. Checked as text here, and rendered in headless
//! Chromium (Debian's `chromium`; without it those tests are ignored, or fail under CI: see
//! `build.rs`): no console errors, the expected elements in the DOM after the scripts ran, and
//! a screenshot.
mod support;

use std::path::{Path, PathBuf};
use std::process::Command;

use rig_reports::html;
use support::seed_dir;
use support::tools::CHROMIUM;

#[test]
fn the_page_holds_every_section() {
    let (dir, _) = seed_dir();
    let path = html::write(dir.path()).unwrap();
    assert_eq!(path, dir.path().join("report.html"));
    let page = std::fs::read_to_string(&path).unwrap();
    assert!(page.starts_with("<!DOCTYPE html>"));
    assert!(page.contains("<span class=\"verdict\" id=\"verdict\">FAILED</span>"));
    // One row per expectation, failed ones marked, measured value and limit shown.
    assert_eq!(page.matches("<tr class=\"assertion pass\">").count(), 5);
    assert_eq!(page.matches("<tr class=\"assertion fail\">").count(), 2);
    assert!(page.contains("servo 17 reaches 512 in 5 ms ± 5 %</td><td class=\"num\">5.61 ms</td><td class=\"num\">[4.75, 5.25] ms</td>"), "{page}");
    assert!(
        page.contains("servo &lt;x&gt; &amp; &quot;quotes&quot;"),
        "names are escaped"
    );
    // Servo plots: one per servo of servos.csv, targets of the order and the arrival.
    for id in [10, 12, 17] {
        assert!(page.contains(&format!("id=\"servo-{id}\"")), "servo {id}");
    }
    assert!(
        page.contains("<title>target 12546 from the order at"),
        "{page}"
    );
    assert!(page.contains("<title>arrived 5.61 ms after the order</title>"));
    // Latency: the report's figures with their clock, histograms per node, budget line.
    assert!(
        page.contains("<td>mf1</td><td>on the wire (virtual clock)</td><td class=\"num\">6</td>"),
        "{page}"
    );
    assert!(
        page.contains("<td>mf1</td><td>by its own timer (guest clock)</td><td class=\"num\">6</td><td class=\"num\">17</td>"),
        "{page}"
    );
    assert!(page.contains("mf3: 6 answers by its own timer (guest clock)"));
    assert!(page.contains("mf1: 6 answers on the wire (virtual clock)"));
    // Logs, with levels.
    assert!(page
        .contains("<span class=\"ln lv-warn\">   0.002600 WARN  servo 12: slow PWM frame</span>"));
    // The timeline's data: frames of the bus, bursts of the AX-12 bus and the I/O link.
    let data = embedded_data(&page);
    let lanes: Vec<(String, String)> = serde_json::from_value(data["lanes"].clone()).unwrap();
    assert_eq!(lanes[0], ("bus".into(), "ia".into()));
    assert!(
        lanes.contains(&("ax12:mf1".into(), "ax12".into())),
        "{lanes:?}"
    );
    assert!(
        lanes.contains(&("link:mf1".into(), "mf1".into())),
        "{lanes:?}"
    );
    assert_eq!(
        data["frames"].as_array().unwrap().len(),
        26 + 3,
        "26 frames, 3 bursts"
    );
    assert_eq!(
        data["marks"].as_array().unwrap().len(),
        12,
        "12 answered polls"
    );
}

/// The page opens with the summary `rig run` prints: the same sentences, the same names.
#[test]
fn the_page_says_what_the_terminal_says() {
    let (dir, _) = seed_dir();
    let page = std::fs::read_to_string(html::write(dir.path()).unwrap()).unwrap();
    let report = rig_reports::run_dir::read_report(dir.path()).unwrap();
    let summary = rig_reports::summary::summarise(&report);
    let esc = html::esc;
    assert!(
        page.contains(&esc(&summary.headline)),
        "{}",
        summary.headline
    );
    let mut checked = 0;
    for section in &summary.sections {
        if section.title == rig_reports::summary::EXPECTATIONS {
            // The table: each expectation's name, measured value and limit with their unit.
            for a in &report.assertions {
                let cells = format!(
                    "<td>{}</td><td class=\"num\">{}</td><td class=\"num\">{}</td>",
                    esc(&a.name),
                    esc(&rig_reports::summary::measured_text(a)),
                    esc(&rig_reports::summary::limit_text(a))
                );
                assert!(page.contains(&cells), "{cells}");
                checked += 1;
            }
            continue;
        }
        assert!(page.contains(&esc(&section.title)), "{}", section.title);
        for line in &section.lines {
            assert!(page.contains(&esc(line)), "{line}");
            checked += 1;
        }
    }
    let titles: Vec<&str> = summary.sections.iter().map(|s| s.title.as_str()).collect();
    use rig_reports::summary::*;
    assert_eq!(
        titles,
        [
            WARNINGS,
            EXPECTATIONS,
            &arrivals_title("virtual clock"),
            LATENCY,
            BUS,
            CLOCK
        ]
    );
    assert!(checked > 15, "{checked} lines");
}

#[test]
fn a_long_run_stays_one_page_of_reasonable_size() {
    // 2000 poll cycles: 8000 frames, about 36 000 wire bytes (a 2 s seed run has ~800 frames).
    let dir = tempfile::tempdir().unwrap();
    support::SampleRun::polling(2000).write(dir.path());
    let started = std::time::Instant::now();
    let page = html::render(dir.path()).unwrap();
    eprintln!("{} bytes in {:?}", page.len(), started.elapsed());
    let data = embedded_data(&page);
    assert_eq!(data["frames"].as_array().unwrap().len(), 8000 + 2 + 3);
    assert!(page.len() < 4_000_000, "{} bytes", page.len());
}

#[test]
fn the_page_is_self_contained() {
    let (dir, _) = seed_dir();
    let page = html::render(dir.path()).unwrap();
    // The only URL is the SVG namespace, which is a name, not a fetch.
    let without_ns = page.replace("http://www.w3.org/2000/svg", "");
    for needle in ["http://", "https://", "<link", " src=", "@import", "url("] {
        assert!(!without_ns.contains(needle), "{needle} in the page");
    }
}

#[test]
fn a_run_directory_with_only_a_report_still_renders() {
    let (dir, _) = seed_dir();
    for f in ["trace.jsonl", "frames.jsonl", "servos.csv"] {
        std::fs::remove_file(dir.path().join(f)).unwrap();
    }
    std::fs::remove_dir_all(dir.path().join("logs")).unwrap();
    let page = html::render(dir.path()).unwrap();
    assert!(page.contains("No servo positions were recorded"));
    assert!(page.contains("No firmware logs"));
}

#[test]
fn a_missing_report_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let e = html::render(dir.path()).unwrap_err().to_string();
    assert!(
        e.starts_with(&format!(
            "cannot read {}",
            dir.path().join("report.json").display()
        )),
        "{e}"
    );
}

fn embedded_data(page: &str) -> serde_json::Value {
    let start = page
        .find("<script type=\"application/json\" id=\"run-data\">")
        .unwrap();
    let rest = &page[start..];
    let json = &rest[rest.find('>').unwrap() + 1..rest.find("</script>").unwrap()];
    serde_json::from_str(&json.replace("<\\/", "</")).unwrap()
}

// --- Headless Chromium -----------------------------------------------------------------

/// Runs headless Chromium on `page` with `extra` arguments; returns (stdout, stderr).
fn run_chromium(page: &Path, extra: &[String]) -> (String, String) {
    run_chromium_url(&format!("file://{}", page.display()), extra)
}

/// Runs headless Chromium on `url`.
fn run_chromium_url(url: &str, extra: &[String]) -> (String, String) {
    let profile = tempfile::tempdir().unwrap();
    let out = Command::new("timeout")
        .arg("120")
        .arg(support::tool(&CHROMIUM))
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--disable-dev-shm-usage",
            "--host-resolver-rules=MAP * ~NOTFOUND",
            "--enable-logging=stderr",
            "--v=0",
        ])
        .arg(format!("--user-data-dir={}", profile.path().display()))
        .args(extra)
        .arg(url)
        .output()
        .expect("chromium runs");
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(
        out.status.success(),
        "chromium failed ({:?}): {stderr}",
        out.status
    );
    (stdout, stderr)
}

/// Console errors and script errors of a rendered page: what the page's error hook recorded
/// in the DOM and what Chromium logged from the console.
fn page_errors(dom: &str, stderr: &str) -> Vec<String> {
    let mut errors: Vec<String> = stderr
        .lines()
        .filter(|l| l.contains("CONSOLE") || l.contains("Uncaught"))
        .map(str::to_string)
        .collect();
    if let Some(at) = dom.find("data-report-errors=\"") {
        errors.push(dom[at..].split('>').next().unwrap_or("").to_string());
    }
    if !dom.contains("data-rendered=\"ok\"") {
        errors.push("the report's script did not finish".into());
    }
    errors
}

#[test]
#[cfg_attr(
    missing_chromium,
    ignore = "chromium is not installed: scripts/setup installs it (Debian package chromium)"
)]
fn chromium_renders_the_page_without_errors_and_takes_a_screenshot() {
    support::tool(&CHROMIUM);
    let (dir, _) = seed_dir();
    let page = html::write(dir.path()).unwrap();
    let (dom, stderr) = run_chromium(
        &page,
        &["--dump-dom".into(), "--virtual-time-budget=3000".into()],
    );
    let errors = page_errors(&dom, &stderr);
    assert!(errors.is_empty(), "{errors:#?}");
    // The scripts drew the timeline: frame bars with their decoded text, latency marks.
    assert!(dom.matches("class=\"frame\"").count() >= 20, "frame bars");
    assert!(
        dom.matches("class=\"frame error\"").count() == 1,
        "the decode error"
    );
    assert!(
        dom.contains("Status ok uptime=3"),
        "decoded text in the timeline"
    );
    assert!(dom.contains("<option value=\"0\">order at"), "jump list");
    assert!(
        dom.contains("ms (virtual clock), 29 frames"),
        "range display"
    );

    let shot = dir.path().join("report.png");
    run_chromium(
        &page,
        &[
            format!("--screenshot={}", shot.display()),
            "--window-size=1400,2400".into(),
            "--hide-scrollbars".into(),
            "--virtual-time-budget=3000".into(),
        ],
    );
    let png = std::fs::read(&shot).expect("a screenshot");
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    assert!(
        png.len() > 20_000,
        "a page, not a blank: {} bytes",
        png.len()
    );
    eprintln!("screenshot: {}", shot.display());
    if let Some(keep) = std::env::var_os("RIG_REPORTS_KEEP") {
        let keep = PathBuf::from(keep);
        std::fs::create_dir_all(&keep).unwrap();
        std::fs::copy(&shot, keep.join("report.png")).unwrap();
        std::fs::copy(&page, keep.join("report.html")).unwrap();
    }
}

#[test]
#[cfg_attr(
    missing_chromium,
    ignore = "chromium is not installed: scripts/setup installs it (Debian package chromium)"
)]
fn the_console_check_catches_a_broken_page() {
    support::tool(&CHROMIUM);
    let dir = tempfile::tempdir().unwrap();
    let page = dir.path().join("broken.html");
    std::fs::write(
        &page,
        "<!DOCTYPE html><html><body><p>x</p><script>console.error('boom'); noSuchFunction();</script></body></html>",
    )
    .unwrap();
    let (dom, stderr) = run_chromium(&page, &["--dump-dom".into()]);
    let errors = page_errors(&dom, &stderr);
    assert!(
        errors
            .iter()
            .any(|e| e.contains("boom") || e.contains("noSuchFunction")),
        "{errors:#?}\n{stderr}"
    );
}

#[test]
#[cfg_attr(
    missing_chromium,
    ignore = "chromium is not installed: scripts/setup installs it (Debian package chromium)"
)]
fn a_link_opens_the_timeline_on_its_window_with_labels() {
    support::tool(&CHROMIUM);
    let (dir, _) = seed_dir();
    let page = html::write(dir.path()).unwrap();
    let url = format!("file://{}#t=4.9,5.4", page.display());
    let (dom, stderr) = run_chromium_url(
        &url,
        &["--dump-dom".into(), "--window-size=1400,1000".into()],
    );
    let errors = page_errors(&dom, &stderr);
    assert!(errors.is_empty(), "{errors:#?}");
    assert!(
        dom.contains("4.900 – 5.400 ms (virtual clock)"),
        "the window of the link"
    );
    // Zoomed in, the order's bar is wide enough to carry its decoded text.
    assert!(
        dom.contains("<text class=\"flabel\"") && dom.contains(">0x00→0xff MoveServos 5ms"),
        "labelled bar"
    );
    // Only frames inside the window are drawn.
    assert!(
        dom.matches("class=\"frame\"").count() < 10,
        "frames outside the window are not drawn"
    );
    // Around the first polls, each answer has its latency mark.
    let url = format!("file://{}#t=1.9,3.1", page.display());
    let (dom, _) = run_chromium_url(
        &url,
        &["--dump-dom".into(), "--window-size=1400,1000".into()],
    );
    let marks = dom.matches("<line class=\"mark\"").count();
    assert!(
        marks >= 2 * 3,
        "two answers with their mark (line and two ticks each): {marks}"
    );
    assert!(
        dom.contains("mf1: answer 19.0 µs after the question's end (wire, virtual clock)"),
        "mark title"
    );
    if let Some(keep) = std::env::var_os("RIG_REPORTS_KEEP") {
        let shot = PathBuf::from(keep).join("zoomed.png");
        run_chromium_url(
            &url,
            &[
                format!("--screenshot={}", shot.display()),
                "--window-size=1400,1000".into(),
            ],
        );
    }
}

#[test]
#[cfg_attr(
    missing_chromium,
    ignore = "chromium is not installed: scripts/setup installs it (Debian package chromium)"
)]
fn chromium_draws_a_long_run_without_errors() {
    support::tool(&CHROMIUM);
    let dir = tempfile::tempdir().unwrap();
    support::SampleRun::polling(2000).write(dir.path());
    let page = html::write(dir.path()).unwrap();
    let (dom, stderr) = run_chromium(&page, &["--dump-dom".into()]);
    let errors = page_errors(&dom, &stderr);
    assert!(errors.is_empty(), "{errors:#?}");
    assert!(
        dom.matches("class=\"frame\"").count() > 4000,
        "bars of the whole run"
    );
    if let Some(keep) = std::env::var_os("RIG_REPORTS_KEEP") {
        let shot = PathBuf::from(keep).join("long.png");
        run_chromium(
            &page,
            &[
                format!("--screenshot={}", shot.display()),
                "--window-size=1400,1800".into(),
            ],
        );
    }
}

/// A match's report (`report.json`'s `match`): a robot track, an opponent's, targets.
fn with_a_match(dir: &Path) {
    use run_format::game::{ActionLine, Match, Pose, TableView, Track};
    let mut report = run_format::dir::read_report(dir).expect("the sample's report");
    let pose = |t_ms: u64, x: f64, y: f64| Pose {
        t_ns: t_ms * 1_000_000,
        x_mm: x,
        y_mm: y,
    };
    report.r#match = Some(Match {
        rules: "2015 Robomovies".into(),
        colour: "yellow".into(),
        jack_pulled_ns: Some(1_000_000_000),
        score: 10,
        ia_score: Some(14),
        table: TableView {
            size_mm: [3000.0, 2000.0],
            start_zone: [0.0, 800.0, 400.0, 1200.0],
            obstacles: vec![[967.0, 1420.0, 2033.0, 2000.0]],
        },
        robot: vec![pose(0, 200.0, 1000.0), pose(2000, 700.0, 900.0)],
        odometry: vec![pose(100, 200.0, 1000.0), pose(2000, 698.0, 901.0)],
        targets: vec![pose(1100, 700.0, 900.0)],
        opponents: vec![Track {
            name: "opponent".into(),
            radius_mm: 150.0,
            points: vec![pose(0, 2800.0, 1000.0), pose(2000, 2500.0, 800.0)],
        }],
        actions: vec![ActionLine {
            t_ns: 1_000_000_000,
            action: Some("cup".into()),
            event: "selected".into(),
            detail: "value=1".into(),
        }],
        ..Match::default()
    });
    run_format::dir::write_report(dir, &report).unwrap();
}

#[test]
fn a_match_gets_its_replay_and_a_run_without_one_does_not() {
    let (dir, _) = seed_dir();
    let page = std::fs::read_to_string(html::write(dir.path()).unwrap()).unwrap();
    assert!(!page.contains("id=\"match\""));
    with_a_match(dir.path());
    let page = std::fs::read_to_string(html::write(dir.path()).unwrap()).unwrap();
    assert!(page.contains("<section id=\"match\">"), "{page}");
    assert!(page.contains("<a href=\"#match\">Match</a>"));
    assert!(page.contains("class=\"rp-truth\" points=\"200,1000 700,900\""));
    assert!(page.contains("class=\"rp-odometry\" points=\"200,1000 698,901\""));
    assert!(page.contains("class=\"rp-planned\" points=\"700,900\""));
    assert!(page.contains("<td>cup</td><td>selected</td>"));
    assert!(page.contains("the IA's own score"));
}

#[test]
#[cfg_attr(
    missing_chromium,
    ignore = "chromium is not installed: scripts/setup installs it (Debian package chromium)"
)]
fn chromium_runs_the_match_replay_without_errors() {
    support::tool(&CHROMIUM);
    let (dir, _) = seed_dir();
    with_a_match(dir.path());
    let page = html::write(dir.path()).unwrap();
    let (dom, stderr) = run_chromium(
        &page,
        &["--dump-dom".into(), "--virtual-time-budget=3000".into()],
    );
    let errors = page_errors(&dom, &stderr);
    assert!(errors.is_empty(), "{errors:#?}");
    // The slider's script put the robots at their poses of time 0.
    let robot = dom
        .split("id=\"rp-robot\"")
        .nth(1)
        .and_then(|r| r.split('>').next())
        .unwrap_or_default()
        .to_string();
    assert!(
        robot.contains("cx=\"200\"") && robot.contains("cy=\"1000\""),
        "{robot}"
    );
    assert!(
        dom.contains("id=\"rp-t\" class=\"range\">0.00 s"),
        "the time label"
    );
}
