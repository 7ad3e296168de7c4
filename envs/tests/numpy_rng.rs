//! NumPy's default generator in Rust against NumPy's own outputs (`scripts/numpy_rng_golden.py`,
//! NumPy 2.2): SeedSequence's states, PCG64's 64-bit words, and a mixed stream of
//! `random`, `uniform` and `integers` draws, bit for bit, for seeds of one to four 32-bit words.

use iterdiayn_envs::numpy_rng::{Pcg64, SeedSequence};

fn cases() -> Vec<serde_json::Value> {
    let v: serde_json::Value = serde_json::from_str(include_str!("data/numpy_rng.json")).expect("golden data parses");
    v["cases"].as_array().unwrap().clone()
}

fn num<T: std::str::FromStr>(v: &serde_json::Value) -> T
where
    T::Err: std::fmt::Debug,
{
    v.as_str().unwrap().parse().unwrap()
}

fn nums<T: std::str::FromStr>(v: &serde_json::Value) -> Vec<T>
where
    T::Err: std::fmt::Debug,
{
    v.as_array().unwrap().iter().map(num).collect()
}

#[test]
fn seed_sequences_and_pcg64_words_are_numpys() {
    let cases = cases();
    assert_eq!(cases.len(), 8);
    for case in &cases {
        let seed: u128 = num(&case["seed"]);
        let seq = SeedSequence::new(seed);
        assert_eq!(seq.generate_u64(4), nums::<u64>(&case["state_u64"]), "seed {seed}: generate_state(4, uint64)");
        assert_eq!(seq.generate_u32(5), nums::<u32>(&case["state_u32"]), "seed {seed}: generate_state(5, uint32)");
        let mut rng = Pcg64::from_seed(seed);
        let raw: Vec<u64> = (0..6).map(|_| rng.next_u64()).collect();
        assert_eq!(raw, nums::<u64>(&case["raw"]), "seed {seed}: random_raw");
    }
}

#[test]
fn generator_draws_are_numpys_bit_for_bit() {
    for case in &cases() {
        let seed: u128 = num(&case["seed"]);
        let mut rng = Pcg64::from_seed(seed);
        for (i, draw) in case["stream"].as_array().unwrap().iter().enumerate() {
            let d = draw.as_array().unwrap();
            let f = |v: &serde_json::Value| f64::from_bits(num(v));
            let at = format!("seed {seed}, draw {i} ({})", d[0]);
            match d[0].as_str().unwrap() {
                "random" => assert_eq!(rng.random().to_bits(), num::<u64>(&d[3]), "{at}"),
                "uniform" => assert_eq!(rng.uniform(f(&d[1]), f(&d[2])).to_bits(), num::<u64>(&d[3]), "{at}"),
                "integers" => assert_eq!(rng.integers(num(&d[1]), num(&d[2])), num::<i64>(&d[3]), "{at}"),
                other => panic!("unknown draw {other}"),
            }
        }
    }
}
