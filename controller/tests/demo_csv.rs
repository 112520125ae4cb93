//! CSV joint logs: columns, time base, resampling of uneven logs, cycles.

use std::f64::consts::PI;
use std::path::Path;
use synergait::demo::{load, load_csv_str, LoadOptions};

#[test]
fn uneven_log_is_resampled_and_cycles_found() {
    // 6 s of a 1.2 s gait-like signal with jittered time stamps around 100 Hz
    let mut s = String::from("# a comment\nt, l_hip, l_knee\n");
    let mut t = 0.0;
    let mut k = 0u64;
    while t < 6.0 {
        let ph = 2.0 * PI * t / 1.2;
        s += &format!("{t}, {}, {}\n", 0.4 * ph.cos(), 0.6 * (2.0 * ph).cos() + 0.2 * ph.sin());
        k = k.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        t += 0.01 * (0.5 + (k >> 40) as f64 / (1u64 << 24) as f64);
    }
    let d = load_csv_str(&s, Path::new("log.csv"), &LoadOptions::default()).unwrap();
    assert_eq!(d.clip.channel_names, ["l_hip", "l_knee"]);
    assert_eq!(d.clip.rate_hz, 120.0);
    assert!((d.info.source_rate_hz - 100.0).abs() < 5.0, "{}", d.info.source_rate_hz);
    // resampled values follow the signal
    for c in (0..d.clip.frames()).step_by(37) {
        let tt = c as f64 / 120.0;
        let want = 0.4 * (2.0 * PI * tt / 1.2).cos();
        assert!((d.clip.data[(0, c)] - want).abs() < 2e-3, "t={tt}: {} vs {want}", d.clip.data[(0, c)]);
    }
    let p = d.cycles.period_s.unwrap();
    assert!((p - 1.2).abs() < 0.01, "{p}");
    assert_eq!(d.cycles.reference_channel.as_deref(), Some("l_hip"));
    assert!(d.cycles.count() >= 3, "{}", d.cycles.count());
    let avg = d.average_cycle(50).unwrap();
    assert_eq!(avg.frames(), 50);
    assert!((avg.rate_hz - 50.0 / avg.period_s.unwrap()).abs() < 1e-12);
    // boundaries at l_hip maxima: phase 0 of the average is the cosine peak
    assert!((avg.data[(0, 0)] - 0.4).abs() < 0.01, "{}", avg.data[(0, 0)]);
}

#[test]
fn selected_columns_and_file_loading() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("j.CSV");
    std::fs::write(&p, "time,a,b,c\n0,1,2,3\n0.5,1,2,3\n1.0,1,2,3\n").unwrap();
    let o = LoadOptions { csv_columns: Some(vec!["c".into(), "a".into()]), rate_hz: 10.0, ..LoadOptions::default() };
    let d = load(&p, &o).unwrap();
    assert_eq!(d.clip.channel_names, ["c", "a"]);
    assert_eq!(d.clip.frames(), 11);
    assert!(d.clip.data.row(0).iter().all(|v| *v == 3.0));
    assert!(d.cycles.period_s.is_none());
    assert!(d.root_translation_m.is_none());
    let e = d.average_cycle(100).unwrap_err().to_string();
    assert!(e.contains("j.CSV") && e.contains("whole gait cycle"), "{e}");
}
