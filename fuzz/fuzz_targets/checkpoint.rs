//! The checkpoint reader given any bytes: it loads them or refuses them with a sentence, and
//! never panics, aborts or runs out of memory.
#![no_main]

use std::path::Path;

use iterdiayn_gpu::backend::CpuBackend;
use iterdiayn_gpu::run::checkpoint::{load_from, CheckpointBytes};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    // The first four bytes say where checkpoint.json ends and checkpoint.safetensors begins.
    let Some((head, rest)) = data.split_first_chunk::<4>() else { return };
    let split = (u32::from_le_bytes(*head) as usize).min(rest.len());
    let (json, weights) = rest.split_at(split);
    let files = CheckpointBytes { json: json.to_vec(), pending: None, weights: weights.to_vec() };
    let _ = load_from(&CpuBackend::<f32>::new(), &files, Path::new("fuzzed"), &["envs.actions"]);
});
