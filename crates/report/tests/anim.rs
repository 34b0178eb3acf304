use image::AnimationDecoder;
use magevo_report::anim::*;
use std::path::Path;

fn frame(k: usize, n: usize) -> AnimFrame {
    let t = k as f64 / n as f64 * 0.2;
    let segs = 9;
    let mut particles = Vec::new();
    let mut seg_of = Vec::new();
    let mut centres = Vec::new();
    let mut mags = Vec::new();
    let s = std::f64::consts::FRAC_1_SQRT_2;
    let human = [
        [s, s],
        [0.0, 1.0],
        [-s, s],
        [-1.0, 0.0],
        [-s, -s],
        [0.0, -1.0],
        [s, -s],
        [1.0, 0.0],
        [s, s],
    ];
    let arch = (t * 10.0 * std::f64::consts::TAU).sin().max(0.0) * 0.5;
    for (i, h) in human.iter().enumerate().take(segs) {
        let u = (i as f64 + 0.5) / segs as f64;
        let (cy, cz) = (
            3.855 + 3.7 * u + t * 5.0,
            0.0925 + arch * (u * std::f64::consts::PI).sin(),
        );
        centres.push([cy, cz]);
        mags.push(*h);
        for a in 0..9 {
            for b in 0..4 {
                particles.push([
                    (cy - 0.2 + a as f64 * 0.046) as f32,
                    (cz - 0.09 + b as f64 * 0.046) as f32,
                ]);
                seg_of.push(i as u16);
            }
        }
    }
    AnimFrame {
        t_s: t,
        particles_mm: particles,
        particle_segment: seg_of,
        segment_magnetization: mags,
        segment_centre_mm: centres,
        field_mt: [-5.0 * (k % 5) as f64 / 4.0, -3.0],
    }
}

fn gif_frames(p: &Path) -> Vec<image::RgbaImage> {
    let f = std::io::BufReader::new(std::fs::File::open(p).unwrap());
    let dec = image::codecs::gif::GifDecoder::new(f).unwrap();
    dec.into_frames()
        .collect_frames()
        .unwrap()
        .into_iter()
        .map(|f| f.into_buffer())
        .collect()
}

#[test]
fn gif_has_every_frame() {
    let dir = tempfile::tempdir().unwrap();
    let frames: Vec<AnimFrame> = (0..12).map(|k| frame(k, 12)).collect();
    let opts = AnimOptions {
        width: 480,
        height: 240,
        ..AnimOptions::default()
    };
    let gif = dir.path().join("walk.gif");
    let out = write_animation(&frames, &opts, &gif).unwrap();
    assert_eq!(out.frames, 12);
    assert_eq!(out.gif, gif);
    let decoded = gif_frames(&gif);
    assert_eq!(decoded.len(), 12);
    assert_eq!(decoded[0].dimensions(), (480, 240));
    let first = *decoded[0].get_pixel(0, 0);
    assert!(decoded[0].pixels().filter(|p| **p != first).count() > 1000);
    if let Some(keep) = std::env::var_os("MAGEVO_KEEP_PLOTS") {
        decoded[5]
            .save(Path::new(&keep).join("anim_frame5.png"))
            .unwrap();
    }
    // Only the GIF (and an MP4 when ffmpeg exists): no temp files left behind.
    for e in std::fs::read_dir(dir.path()).unwrap() {
        let name = e.unwrap().file_name().into_string().unwrap();
        assert!(name == "walk.gif" || name == "walk.mp4", "{name}");
    }
    if out.mp4.is_none() {
        assert!(out.mp4_note.is_some());
    }
}

#[test]
fn streaming_writer_with_fixed_view() {
    let dir = tempfile::tempdir().unwrap();
    let opts = AnimOptions {
        width: 320,
        height: 160,
        view_mm: ([2.0, -0.5], [12.0, 4.5]),
        fps: 10,
        floor_mm: 0.25,
    };
    let gif = dir.path().join("s.gif");
    let mut w = AnimWriter::with_ffmpeg(&gif, &opts, None).unwrap();
    for k in 0..5 {
        w.push(&frame(k, 5)).unwrap();
    }
    assert!(!gif.exists(), "GIF appears only on finish");
    let out = w.finish().unwrap();
    let frames = gif_frames(&gif);
    assert_eq!(frames.len(), 5);
    assert!(out.mp4.is_none() && out.mp4_note.unwrap().contains("ffmpeg"));
    // The floor is drawn at floor_mm = 0.25, i.e. row 160 - (0.25 + 0.5) * 32 = 136, not at z = 0
    // (row 144): row 140 is floor, row 130 background (left edge, away from the robot).
    let px = |y: u32| frames[0].get_pixel(5, y).0;
    assert_eq!(px(140), [225, 222, 215, 255]);
    assert_eq!(px(130), [255, 255, 255, 255]);
}

#[cfg(unix)]
#[test]
fn ffmpeg_failure_is_recorded_not_fatal() {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("ffmpeg-bad");
    std::fs::write(
        &bad,
        "#!/bin/sh\ncat >/dev/null\necho 'no encoder' >&2\nexit 3\n",
    )
    .unwrap();
    std::fs::set_permissions(&bad, std::fs::Permissions::from_mode(0o755)).unwrap();
    let good = dir.path().join("ffmpeg-good");
    // writes the piped bytes to the last argument
    std::fs::write(
        &good,
        "#!/bin/sh\nfor a; do last=$a; done\ncat > \"$last\"\n",
    )
    .unwrap();
    std::fs::set_permissions(&good, std::fs::Permissions::from_mode(0o755)).unwrap();
    let opts = AnimOptions {
        width: 64,
        height: 32,
        ..AnimOptions::default()
    };

    let gif = dir.path().join("a.gif");
    let mut w = AnimWriter::with_ffmpeg(&gif, &opts, Some(&bad)).unwrap();
    w.push(&frame(0, 2)).unwrap();
    w.push(&frame(1, 2)).unwrap();
    let out = w.finish().unwrap();
    assert_eq!(gif_frames(&gif).len(), 2);
    assert!(out.mp4.is_none());
    let note = out.mp4_note.unwrap();
    assert!(note.contains("no encoder"), "{note}");
    assert!(!dir.path().join("a.mp4").exists());

    let gif = dir.path().join("b.gif");
    let mut w = AnimWriter::with_ffmpeg(&gif, &opts, Some(&good)).unwrap();
    w.push(&frame(0, 2)).unwrap();
    w.push(&frame(1, 2)).unwrap();
    let out = w.finish().unwrap();
    let mp4 = out.mp4.unwrap();
    assert_eq!(mp4, dir.path().join("b.mp4"));
    assert_eq!(std::fs::metadata(&mp4).unwrap().len(), 2 * 64 * 32 * 3);
}
