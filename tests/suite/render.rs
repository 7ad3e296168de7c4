//! Videos of skills: a GIF of an episode decodes with one frame per drawn step, frames change as
//! the body moves, the hull is drawn where the simulation has it, the heuristic walker's video
//! moves right, and `render` plays every skill of a checkpoint into a GIF and a contact sheet.

use std::path::Path;

use iterdiayn_envs::bipedal_walker::BipedalWalker;
use iterdiayn_envs::{Env, Part, Shape, TimeLimit};
use iterdiayn_gpu::commands::render::play;
use iterdiayn_gpu::results::render::{self, FRAME};

use crate::common::{ok, run, tiny};

/// The frames of a GIF as palette indices, and the palette.
fn frames(path: &Path) -> (Vec<Vec<u8>>, Vec<u8>, (u16, u16)) {
    let mut options = gif::DecodeOptions::new();
    options.set_color_output(gif::ColorOutput::Indexed);
    let mut decoder = options.read_info(std::fs::File::open(path).unwrap()).unwrap();
    let size = (decoder.width(), decoder.height());
    let palette = decoder.global_palette().unwrap().to_vec();
    let mut out = Vec::new();
    while let Some(frame) = decoder.read_next_frame().unwrap() {
        assert_eq!((frame.width, frame.height), size);
        out.push(frame.buffer.to_vec());
    }
    (out, palette, size)
}

/// The area centroid of a polygon.
fn centroid(p: &[[f64; 2]]) -> [f64; 2] {
    let (mut a, mut cx, mut cy) = (0.0, 0.0, 0.0);
    for i in 0..p.len() {
        let (q, r) = (p[i], p[(i + 1) % p.len()]);
        let cross = q[0] * r[1] - r[0] * q[1];
        a += cross;
        cx += (q[0] + r[0]) * cross;
        cy += (q[1] + r[1]) * cross;
    }
    [cx / (3.0 * a), cy / (3.0 * a)]
}

#[test]
fn a_rollout_video_has_a_frame_per_drawn_step_and_its_frames_follow_the_car() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("video");
    let o = run(&["rollout", "--env", "mountain-car", "--render", dir.to_str().unwrap()]);
    ok(&o);
    let text = String::from_utf8_lossy(&o.stdout);
    let length: usize = text.split("length").nth(1).unwrap().split_whitespace().next().unwrap().parse().unwrap();
    let (frames, _, size) = frames(&dir.join("episode-0.gif"));
    assert_eq!(size, (FRAME.0 as u16, FRAME.1 as u16));
    // Mountain-car's steps are drawn at 30 a second, each one: the states before each step and
    // the final one.
    assert_eq!(frames.len(), length + 1, "{text}");
    assert_ne!(frames[0], frames[frames.len() - 1], "the car moved, the frames did not");
    // A second video into the same folder is refused rather than written over.
    let again = run(&["rollout", "--env", "mountain-car", "--render", dir.to_str().unwrap()]);
    assert!(!again.status.success() && String::from_utf8_lossy(&again.stderr).contains("already exists"));
}

#[test]
fn the_hull_is_drawn_where_the_simulation_has_it_and_the_heuristic_walks_right() {
    let tmp = tempfile::tempdir().unwrap();
    let mut walker = BipedalWalker::new(false);
    let mut controller = iterdiayn_envs::heuristic("bipedal-walker").unwrap();
    let mut obs = vec![0.0f32; 24];
    let mut a = [0.0f32; 4];
    walker.reset(3, &mut obs);
    let body = render::colour(Part::Body);
    let mut offsets = Vec::new();
    for step in 0..300 {
        controller.act(&obs, &mut a);
        walker.step(&a, &mut obs);
        if step % 30 != 0 {
            continue;
        }
        let scene = walker.scene();
        let (rgb, cam) = render::draw(&scene, FRAME).unwrap();
        // The hull's pixels: their mean column against the drawn polygon's centroid.
        let (mut sum, mut count) = (0.0, 0.0);
        for (i, p) in rgb.chunks_exact(3).enumerate() {
            if (p[0], p[1], p[2]) == (body.0, body.1, body.2) {
                sum += (i % FRAME.0 as usize) as f64 + 0.5;
                count += 1.0;
            }
        }
        let hull = scene.shapes.iter().find_map(|(part, s)| match (part, s) {
            (Part::Body, Shape::Polygon(p)) => Some(p.clone()),
            _ => None,
        });
        let c = centroid(&hull.unwrap());
        assert!((sum / count - cam.px(c).0).abs() <= 1.0, "step {step}: drawn at {} not {}", sum / count, cam.px(c).0);
        // And that centroid rides with the simulated hull: a fixed offset from its x.
        offsets.push(sum / count - cam.px([walker.hull_position().x as f64, 0.0]).0);
    }
    let mean = offsets.iter().sum::<f64>() / offsets.len() as f64;
    assert!(offsets.iter().all(|o| (o - mean).abs() <= 1.0), "the hull's column strays from hull x: {offsets:?}");
    // The heuristic's video: the view scrolls right with the walker, which stays in frame.
    let mut env = TimeLimit::new(Box::new(BipedalWalker::new(false)), Some(400));
    let mut controller = iterdiayn_envs::heuristic("bipedal-walker").unwrap();
    let played = play(&mut env, 0, &tmp.path().join("walk.gif"), |o, a| controller.act(o, a)).unwrap();
    let cams = &played.video.cameras;
    assert!(
        cams[cams.len() - 1].left - cams[0].left > 5.0,
        "the view moved {} m",
        cams[cams.len() - 1].left - cams[0].left
    );
    assert!(played.x > 5.0, "the walker got to {}", played.x);
    // Each frame knows where the body stood: the walker's hull x, ahead frame by frame as it
    // walks, the last where the episode ended; y is 0 on a planar body.
    let at = &played.video.positions;
    assert_eq!(at.len(), played.video.frames);
    assert!((at[at.len() - 1][0] - played.x).abs() < 1e-9 && at.iter().all(|p| p[1] == 0.0), "{at:?}");
    assert!(at[at.len() / 2][0] > at[0][0] + 1.0, "{at:?}");
    let (frames, _, _) = frames(&played.video.path);
    assert_eq!(frames.len(), played.video.frames);
    // BipedalWalker runs at 50 steps a second, drawn every second step.
    assert_eq!(frames.len(), played.length.div_ceil(2) + 1);
}

#[test]
fn render_plays_every_skill_of_a_checkpoint_into_videos_and_a_contact_sheet() {
    let tmp = tempfile::tempdir().unwrap();
    let run_dir = tmp.path().join("run");
    ok(&tiny(&run_dir, &[]));
    let out = tmp.path().join("videos");
    let o = run(&["render", run_dir.to_str().unwrap(), "--all-skills", "--out", out.to_str().unwrap()]);
    ok(&o);
    // The tiny run trains 3 skills.
    for k in 0..3 {
        let (frames, _, size) = frames(&out.join(format!("skill-{k}.gif")));
        assert!(frames.len() >= 2 && size == (FRAME.0 as u16, FRAME.1 as u16), "skill {k}");
    }
    let sheet = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(out.join("contact-sheet.png")).unwrap()));
    let mut sheet = sheet.read_info().unwrap();
    let info = sheet.info().clone();
    assert_eq!((info.width, info.height), (150 + 8 * (160 + 4), 3 * (106 + 4)));
    // Each frame's top left corner carries where the body stood ("x 0.1"): dark text on the sky,
    // where the frames themselves draw nothing darker than the far limbs.
    let mut rgb = vec![0; sheet.output_buffer_size().unwrap()];
    sheet.next_frame(&mut rgb).unwrap();
    let (w, ch) = (info.width as usize, info.color_type.samples());
    for (row, column) in [(0, 0), (2, 7)] {
        let (x0, y0) = (150 + column * (160 + 4) + 2, row * (106 + 4) + 2);
        let text = (y0..y0 + 14)
            .flat_map(|y| (x0..x0 + 40).map(move |x| (y * w + x) * ch))
            .filter(|&at| rgb[at..at + 3].iter().all(|&v| v < 60))
            .count();
        assert!(text > 10, "row {row} column {column}: {text} text pixels");
    }
    let bad = run(&["render", run_dir.to_str().unwrap(), "--skill", "7", "--out", out.to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--skill 7 is not a skill of the run in"), "{bad:?}");
    assert!(String::from_utf8_lossy(&bad.stderr).contains(", which ended with 3 (0 to 2)"));
    let neither = run(&["render", run_dir.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&neither.stderr).contains("give --skill K or --all-skills"));
}
