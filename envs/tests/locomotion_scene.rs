//! The MuJoCo suite's drawings are where MuJoCo's geoms are: a side view (x, z) of the planar
//! bodies, a top view (x, y) of the others with the path their root has taken.
#![cfg(feature = "mujoco")]

use iterdiayn_envs::locomotion::{Body, Locomotion, Options};
use iterdiayn_envs::{Env, Part, Shape, SplitMix64};

fn still(body: Body) -> (Locomotion, Vec<f32>) {
    let mut env = Locomotion::new(body, Options { reset_noise: Some(0.0), ..Default::default() });
    let mut obs = vec![0.0; env.spec().obs_dim()];
    env.reset(0, &mut obs);
    (env, obs)
}

fn torso(shapes: &[(Part, Shape)]) -> ([f64; 2], [f64; 2], f64) {
    let torsos: Vec<_> = shapes
        .iter()
        .filter_map(|(p, s)| match (p, s) {
            (Part::Body, Shape::Capsule { a, b, radius }) => Some((*a, *b, *radius)),
            _ => None,
        })
        .collect();
    assert!(!torsos.is_empty(), "a torso is drawn");
    torsos[0]
}

fn near(a: [f64; 2], b: [f64; 2]) -> bool {
    (a[0] - b[0]).abs() < 1e-9 && (a[1] - b[1]).abs() < 1e-9
}

#[test]
fn half_cheetahs_torso_is_drawn_from_the_side_where_its_model_puts_it() {
    let (env, _) = still(Body::HalfCheetah);
    let scene = env.scene();
    // The model: a capsule from x = -0.5 to 0.5, radius 0.046, on a body 0.7 m up.
    let (a, b, r) = torso(&scene.shapes);
    assert!(
        (near(a, [-0.5, 0.7]) && near(b, [0.5, 0.7])) || (near(a, [0.5, 0.7]) && near(b, [-0.5, 0.7])),
        "{a:?} {b:?}"
    );
    assert!((r - 0.046).abs() < 1e-12);
    assert!(scene.shapes.iter().any(|(p, _)| *p == Part::Ground));
    // Every limb is drawn, far limbs before near ones.
    let limbs: Vec<Part> =
        scene.shapes.iter().map(|(p, _)| *p).filter(|p| matches!(p, Part::Limb | Part::FarLimb)).collect();
    assert_eq!(limbs.len(), 6, "bthigh, bshin, bfoot, fthigh, fshin and ffoot");
    let body = scene.shapes.iter().filter(|(p, _)| *p == Part::Body).count();
    assert_eq!(body, 2, "the torso and its head");
    assert!(limbs.windows(2).all(|w| !(w[0] == Part::Limb && w[1] == Part::FarLimb)), "{limbs:?}");
    // The view follows the root.
    assert!(scene.view[0] < 0.0 && scene.view[0] + scene.view[2] > 0.0);
}

#[test]
fn the_ant_is_drawn_from_above_with_its_path() {
    let (mut env, mut obs) = still(Body::Ant);
    let (a, b, r) = torso(&env.scene().shapes);
    // The torso: a sphere of radius 0.25 at the origin.
    assert!(near(a, [0.0, 0.0]) && near(b, [0.0, 0.0]) && (r - 0.25).abs() < 1e-12, "{a:?} {b:?} {r}");
    let mut rng = SplitMix64::new(4);
    let mut steps = 0;
    for _ in 0..15 {
        let action: Vec<f32> = (0..8).map(|_| rng.uniform(-1.0, 1.0) as f32).collect();
        steps += 1;
        if env.step(&action, &mut obs).terminated {
            break;
        }
    }
    let scene = env.scene();
    let path: Vec<([f64; 2], [f64; 2])> = scene
        .shapes
        .iter()
        .filter_map(|(p, s)| match (p, s) {
            (Part::Flag, Shape::Line { a, b }) => Some((*a, *b)),
            _ => None,
        })
        .collect();
    assert_eq!(path.len(), steps, "a segment per step");
    assert!(near(path[0].0, [0.0, 0.0]) && near(path.last().unwrap().1, env.ground_position()));
    // The torso is drawn where MuJoCo has its geom: at the free joint's x, y, as of the start of
    // the step's last physics substep (MuJoCo places the geoms before it integrates), which is
    // within a millimetre of where the step ended.
    let (a, _, _) = torso(&scene.shapes);
    let q = env.qpos();
    assert!((a[0] - q[0]).abs() < 1e-3 && (a[1] - q[1]).abs() < 1e-3, "{a:?} against {:?}", &q[..2]);
    // The view holds the whole path, with the frame's 3 : 2.
    let v = scene.view;
    assert!((v[2] / v[3] - 1.5).abs() < 1e-9);
    for (p, _) in &path {
        assert!(v[0] < p[0] && p[0] < v[0] + v[2] && v[1] < p[1] && p[1] < v[1] + v[3]);
    }
    // A new episode starts a new path.
    env.reset(1, &mut obs);
    assert!(!env.scene().shapes.iter().any(|(p, _)| *p == Part::Flag));
}
