//! The heuristic controller's whole episodes on BipedalWalker over a range of seeds, on the rapier
//! walker and (with `--features box2d`) on the Box2D walker, side by side:
//!
//!     cargo run --release -p iterdiayn-envs --features box2d --example walker_heuristic -- 0 20
//!
//! Prints each seed's return, length and final hull x, then the means.
use iterdiayn_envs::bipedal_walker::{self, Heuristic, OBS_DIM};
use iterdiayn_envs::{Env, TimeLimit};

/// A maker of one copy of the walker on one engine.
type Make = fn() -> Box<dyn Env>;

fn episode(env: Box<dyn Env>, seed: u64) -> (f64, usize, f64) {
    let mut env = TimeLimit::new(env, None);
    let mut obs = [0.0f32; OBS_DIM];
    env.reset(seed, &mut obs);
    let (mut h, mut ret) = (Heuristic::default(), 0.0);
    loop {
        let s = env.step(&h.act(&obs), &mut obs);
        ret += s.reward;
        if s.terminated || s.truncated {
            return (ret, env.elapsed(), env.forward_position());
        }
    }
}

fn main() {
    let args: Vec<u64> = std::env::args().skip(1).map(|a| a.parse().expect("seeds: FIRST COUNT")).collect();
    let (first, count) = (args.first().copied().unwrap_or(0), args.get(1).copied().unwrap_or(20));
    #[cfg_attr(not(feature = "box2d"), allow(unused_mut))]
    let mut engines: Vec<(&str, Make)> = vec![("rapier2d", || Box::new(bipedal_walker::BipedalWalker::new(false)))];
    #[cfg(feature = "box2d")]
    engines.push(("Box2D", || Box::new(iterdiayn_envs::bipedal_walker::box2d::BipedalWalker::new(false))));
    for (name, make) in engines {
        let runs: Vec<_> = (first..first + count).map(|s| (s, episode(make(), s))).collect();
        for (seed, (ret, len, x)) in &runs {
            println!("{name:>8} seed {seed:>3}: return {ret:>8.2}  length {len:>5}  x {x:>6.2}");
        }
        let n = runs.len() as f64;
        let mean = |f: fn(&(f64, usize, f64)) -> f64| runs.iter().map(|(_, r)| f(r)).sum::<f64>() / n;
        println!(
            "{name:>8} mean over {count} seeds: return {:.2}, length {:.1}, x {:.2}",
            mean(|r| r.0),
            mean(|r| r.1 as f64),
            mean(|r| r.2)
        );
    }
}
