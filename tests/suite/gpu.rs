//! The GPU backend: naga validates every shader and holds each kernel's parameter block to the
//! host's (no GPU needed); each kernel family matches the CPU backend on random inputs; ten whole
//! updates match; a short training run works on the GPU. A machine without an adapter fails the
//! tests that need one (Mesa's software adapter runs them where there is no GPU).
#![cfg(feature = "gpu")]

use std::sync::Arc;

use crate::common::fixture::{agent_config, update_fixture, update_fixture_of};
use crate::common::{assert_close, normals};
use iterdiayn_gpu::algo::{Agent, AgentConfig, Learner, SkillCount, Skills};
use iterdiayn_gpu::backend::gpu::{
    entry_bindings, param_layouts, shader_source, GpuBackend, GpuContext, COMMON, PARAMS_BYTES, SHADERS,
};
use iterdiayn_gpu::backend::prelude::*;
use iterdiayn_gpu::backend::{linear_backward_alone, Activation, AdamStep, CpuBackend, InputGrad, Pick};
use iterdiayn_gpu::config::{GpuProduct, TrainConfig};
use iterdiayn_gpu::rng::{AxisKey, RngKey, RowDraw, Seeds, Stream};
use iterdiayn_gpu::run::checkpoint::{self, CheckpointState};
use iterdiayn_gpu::train::Trainer;

#[test]
fn naga_parses_and_validates_every_shader() {
    for (name, _) in SHADERS {
        let src = shader_source(name).unwrap();
        let module =
            naga::front::wgsl::parse_str(&src).unwrap_or_else(|e| panic!("{name}.wgsl: {}", e.emit_to_string(&src)));
        naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::empty())
            .validate(&module)
            .unwrap_or_else(|e| panic!("{name}.wgsl does not validate: {e:?}"));
        assert!(!module.entry_points.is_empty(), "{name}.wgsl has kernels");
    }
}

#[test]
fn a_kernel_binds_only_the_buffers_its_entry_point_reaches() {
    // Reached directly, through a helper function, or not at all; two entry points may give the
    // same binding different names.
    let src = format!(
        "{COMMON}\n\
         struct Sizes {{ len: u32 }}\n\
         @group(0) @binding(0) var<uniform> sizes: Sizes;\n\
         @group(0) @binding(1) var<storage, read> x: array<f32>;\n\
         @group(0) @binding(2) var<storage, read> y: array<f32>;\n\
         @group(0) @binding(4) var<storage, read> z: array<f32>;\n\
         @group(0) @binding(5) var<storage, read_write> sum: array<f32>;\n\
         @group(0) @binding(5) var<storage, read_write> copy: array<f32>;\n\
         fn second(i: u32) -> f32 {{ return y[i]; }}\n\
         @compute @workgroup_size(64) fn both(@builtin(global_invocation_id) id: vec3<u32>) {{\n\
             if id.x < sizes.len {{ sum[id.x] = x[id.x] + second(id.x); }}\n}}\n\
         @compute @workgroup_size(64) fn alone(@builtin(global_invocation_id) id: vec3<u32>) {{\n\
             copy[id.x] = z[0];\n}}\n"
    );
    let uses = entry_bindings(&src).unwrap();
    assert_eq!(uses["both"], 0b0010_0111, "sizes, x, y and sum");
    assert_eq!(uses["alone"], 0b0011_0000, "z and copy");
    assert!(entry_bindings("fn broken(").is_err());
    // Every kernel of the project reads its parameter slot and writes at least one output.
    for (name, _) in SHADERS {
        for (entry, mask) in entry_bindings(&shader_source(name).unwrap()).unwrap() {
            assert!(mask & 1 != 0 && mask & 0b1110_0000 != 0, "{name}::{entry} binds {mask:#010b}");
        }
    }
}

/// Every kernel's parameter block as its shader declares it: field names, WGSL types, offsets.
#[test]
fn each_kernels_parameter_block_is_the_hosts() {
    let layouts = param_layouts();
    for (file, _) in SHADERS {
        let module = naga::front::wgsl::parse_str(&shader_source(file).unwrap()).unwrap();
        // Every uniform the shader declares is one of the host's blocks for that file.
        for (_, global) in module.global_variables.iter() {
            if global.space == naga::AddressSpace::Uniform {
                let name = module.types[global.ty].name.clone().unwrap_or_default();
                assert!(
                    layouts.iter().any(|l| l.file == *file && l.name == name),
                    "{file}.wgsl's uniform {name} has no host struct"
                );
            }
        }
    }
    for layout in &layouts {
        let module = naga::front::wgsl::parse_str(&shader_source(layout.file).unwrap()).unwrap();
        let (members, span) = module
            .types
            .iter()
            .find_map(|(_, t)| match &t.inner {
                naga::TypeInner::Struct { members, span } if t.name.as_deref() == Some(layout.name) => {
                    Some((members.clone(), *span))
                }
                _ => None,
            })
            .unwrap_or_else(|| panic!("{}.wgsl declares no struct {}", layout.file, layout.name));
        let shader: Vec<(String, String)> = members
            .iter()
            .map(|m| {
                let ty = match module.types[m.ty].inner {
                    naga::TypeInner::Scalar(naga::Scalar { kind: naga::ScalarKind::Uint, width: 4 }) => "u32",
                    naga::TypeInner::Scalar(naga::Scalar { kind: naga::ScalarKind::Float, width: 4 }) => "f32",
                    ref other => panic!("{}.{:?} is {other:?}", layout.name, m.name),
                };
                (m.name.clone().unwrap_or_default(), ty.to_string())
            })
            .collect();
        let host: Vec<(String, String)> = layout.fields.iter().map(|(n, t)| (n.to_string(), t.to_string())).collect();
        assert_eq!(shader, host, "{} in {}.wgsl", layout.name, layout.file);
        // Tightly packed, as the host writes it, and within a parameter slot.
        assert!(members.iter().enumerate().all(|(i, m)| m.offset == 4 * i as u32), "{} is packed", layout.name);
        assert!(span as u64 <= PARAMS_BYTES, "{} fits a slot", layout.name);
    }
}

/// The GPU. A machine without an adapter fails these tests rather than passing them unrun: on one
/// without a GPU, Mesa's software adapter (Debian's `mesa-vulkan-drivers`, which
/// `scripts/test.sh` installs) runs them.
pub(crate) fn gpu() -> GpuBackend {
    match GpuContext::new(false) {
        Ok(ctx) => {
            eprintln!("GPU tests on {:?}", ctx.info.name);
            GpuBackend::new(Arc::new(ctx))
        }
        Err(e) => panic!("no GPU adapter, so this GPU test cannot run (install mesa-vulkan-drivers): {e}"),
    }
}

/// Kernel results may differ from the CPU's by float rounding of different summation orders.
const TOL: f32 = 1e-4;

struct Pair {
    gpu: GpuBackend,
    cpu: CpuBackend<f32>,
}

impl Pair {
    fn up(
        &self,
        data: &[f32],
        shape: [usize; 3],
    ) -> (<GpuBackend as MemoryOps>::Tensor, <CpuBackend as MemoryOps>::Tensor) {
        (self.gpu.upload(data, shape), self.cpu.upload(data, shape))
    }
    fn same(&self, what: &str, g: &<GpuBackend as MemoryOps>::Tensor, c: &<CpuBackend as MemoryOps>::Tensor) {
        assert_close(what, &self.gpu.download(g), &self.cpu.download(c), TOL);
    }
    /// The critics' and the actor's losses and their gradients from log π `logp`, both critics'
    /// values `q` and `log_alpha`, each uploaded to both devices (a pair of [`Pair::up`]).
    fn same_losses(&self, logp: &Both, q: &Both, log_alpha: &Both) {
        let ((mlg, mdg), (mlc, mdc)) = (self.gpu.mse(&q.0, &logp.0), self.cpu.mse(&q.1, &logp.1));
        self.same("mse loss", &mlg, &mlc);
        self.same("mse dq", &mdg, &mdc);
        let (g3, c3) =
            (self.gpu.actor_loss(&logp.0, &q.0, &log_alpha.0), self.cpu.actor_loss(&logp.1, &q.1, &log_alpha.1));
        self.same("actor_loss", &g3.0, &c3.0);
        self.same("actor_loss dlogp", &g3.1, &c3.1);
        self.same("actor_loss dq", &g3.2, &c3.2);
    }
    /// The discriminator's cross-entropy and its gradient, as [`Pair::same_losses`].
    fn same_cross_entropy(&self, logits: &Both, z: &Both, skills: &Both) {
        let ((lg, dg), (lc, dc)) = (
            self.gpu.softmax_cross_entropy(&logits.0, &z.0, &skills.0),
            self.cpu.softmax_cross_entropy(&logits.1, &z.1, &skills.1),
        );
        self.same("cross entropy loss", &lg, &lc);
        self.same("cross entropy dlogits", &dg, &dc);
    }
}

/// One tensor on both devices.
type Both = (<GpuBackend as MemoryOps>::Tensor, <CpuBackend as MemoryOps>::Tensor);

/// The GPU beside the CPU backend.
fn pair() -> Pair {
    Pair { gpu: gpu(), cpu: CpuBackend::new() }
}

// One test per kernel family (`shaders/<family>.wgsl`), each against the CPU backend; the tensor
// family's operations one test each.

#[test]
fn linear_kernels_match_the_cpu() {
    let t = pair();
    // Thin products (the 16×16 kernel) and large ones with partial 64×64 tiles and a partial
    // last slice of the inner size (the tiled kernel).
    linear_layers_match(&t, &[(2, 37, 29, 21), (2, 70, 67, 130)]);
}

/// The tensor family's inputs on both devices: x `[2, 37, 29]`, dy `[2, 37, 21]` and labels z
/// `[2, 37, 1]` (`xg` on the GPU, `xc` on the CPU, and so on).
struct TensorInputs {
    p: usize,
    rows: usize,
    inp: usize,
    xg: <GpuBackend as MemoryOps>::Tensor,
    xc: <CpuBackend as MemoryOps>::Tensor,
    dyg: <GpuBackend as MemoryOps>::Tensor,
    dyc: <CpuBackend as MemoryOps>::Tensor,
    zg: <GpuBackend as MemoryOps>::Tensor,
    zc: <CpuBackend as MemoryOps>::Tensor,
}

impl TensorInputs {
    fn new(t: &Pair) -> Self {
        let (p, rows, inp, out) = (2, 37, 29, 21);
        let (xg, xc) = t.up(&normals(p * rows * inp, 1, 1.0), [p, rows, inp]);
        let (dyg, dyc) = t.up(&normals(p * rows * out, 4, 1.0), [p, rows, out]);
        let labels: Vec<f32> = (0..p * rows).map(|i| ((i * 7) % 5) as f32).collect();
        let (zg, zc) = t.up(&labels, [p, rows, 1]);
        Self { p, rows, inp, xg, xc, dyg, dyc, zg, zc }
    }
}

/// One test per operation of the tensor family (`shaders/tensor.wgsl`), each against the CPU
/// backend on the same [`TensorInputs`].
macro_rules! tensor_op_tests {
    ($($name:ident($t:ident, $i:ident) $body:block)*) => {
        $(
            #[test]
            fn $name() {
                let $t = pair();
                #[allow(unused_variables)]
                let $i = TensorInputs::new(&$t);
                $body
            }
        )*
    };
}

tensor_op_tests! {
    slice_cols_matches_the_cpu(t, i) {
        t.same("slice_cols", &t.gpu.slice_cols(&i.xg, 3, 7), &t.cpu.slice_cols(&i.xc, 3, 7));
    }
    concat_cols_matches_the_cpu(t, i) {
        t.same("concat_cols", &t.gpu.concat_cols(&[&i.xg, &i.dyg]), &t.cpu.concat_cols(&[&i.xc, &i.dyc]));
        // More parts than one dispatch binds.
        let five_g = t.gpu.concat_cols(&[&i.xg, &i.dyg, &i.xg, &i.dyg, &i.xg]);
        t.same("concat_cols of five", &five_g, &t.cpu.concat_cols(&[&i.xc, &i.dyc, &i.xc, &i.dyc, &i.xc]));
    }
    repeat_runs_matches_the_cpu(t, i) {
        t.same("repeat_runs", &t.gpu.repeat_runs(&i.xg, 2), &t.cpu.repeat_runs(&i.xc, 2));
    }
    concat_cols_repeated_matches_the_cpu(t, i) {
        // Concatenated and repeated in the same dispatches, against the two steps one after another.
        let (five_g, five_c) = (vec![&i.xg, &i.dyg, &i.xg, &i.dyg, &i.xg], vec![&i.xc, &i.dyc, &i.xc, &i.dyc, &i.xc]);
        t.same("concat_cols_repeated", &t.gpu.concat_cols_repeated(&five_g, 3), &t.cpu.concat_cols_repeated(&five_c, 3));
    }
    sum_runs_matches_the_cpu(t, i) {
        t.same("sum_runs", &t.gpu.sum_runs(&i.xg, 2), &t.cpu.sum_runs(&i.xc, 2));
    }
    sum_runs_cols_matches_the_cpu(t, i) {
        // Summed and sliced in one dispatch, against the two steps one after another.
        t.same("sum_runs_cols", &t.gpu.sum_runs_cols(&i.xg, 2, 5, 9), &t.cpu.sum_runs_cols(&i.xc, 2, 5, 9));
    }
    mean_matches_the_cpu(t, i) {
        t.same("mean", &t.gpu.mean(&i.xg), &t.cpu.mean(&i.xc));
    }
    add_scalar_matches_the_cpu(t, i) {
        t.same("add_scalar", &t.gpu.add_scalar(&i.xg, 0.7), &t.cpu.add_scalar(&i.xc, 0.7));
    }
    one_hot_matches_the_cpu(t, i) {
        t.same("one_hot", &t.gpu.one_hot(&i.zg, 6), &t.cpu.one_hot(&i.zc, 6));
    }
    concat_one_hot_matches_the_cpu(t, i) {
        // Inputs beside their one-hot labels, stacked along the runs: one stack, two, and more
        // than one dispatch takes; each stack is its input then one_hot.
        let (x2g, x2c) = t.up(&normals(i.p * i.rows * i.inp, 9, 1.0), [i.p, i.rows, i.inp]);
        for n in [1, 2, 4] {
            let (stacks_g, stacks_c): (Vec<_>, Vec<_>) = [(&i.xg, &i.xc), (&x2g, &x2c)].into_iter().cycle().take(n).unzip();
            let (g, c) = (t.gpu.concat_one_hot(&stacks_g, &i.zg, 6), t.cpu.concat_one_hot(&stacks_c, &i.zc, 6));
            t.same(&format!("concat_one_hot of {n} stacks"), &g, &c);
            let last = t.cpu.concat_cols(&[stacks_c[n - 1], &t.cpu.one_hot(&i.zc, 6)]);
            assert_close("the last stack", &t.cpu.download(&t.cpu.runs(&c, (n - 1) * i.p, i.p)), &t.cpu.download(&last), 0.0);
        }
    }
    runs_matches_the_cpu(t, i) {
        // Runs of a tensor: a view where they start at an aligned offset (1,024 bytes a run
        // here, so nothing is recorded), a copy otherwise.
        let (sg, sc) = t.up(&normals(3 * 64 * 4, 12, 1.0), [3, 16, 16]);
        let before = t.gpu.recorded();
        let view = t.gpu.runs(&sg, 1, 2);
        assert_eq!(t.gpu.recorded(), before, "runs at an aligned offset are a view");
        t.same("runs (a view)", &view, &t.cpu.runs(&sc, 1, 2));
        t.same("runs", &t.gpu.runs(&i.xg, 1, 1), &t.cpu.runs(&i.xc, 1, 1));
    }
    gather_rows_matches_the_cpu(t, i) {
        let idx: Vec<usize> = (0..50).map(|k| (k * 13) % i.rows).collect();
        let idx_f: Vec<f32> = idx.iter().map(|&i| i as f32).collect();
        let ig = t.gpu.upload(&idx_f, [1, 50, 1]);
        let (rg, rc) = t.up(&normals(i.rows * 9, 5, 1.0), [1, i.rows, 9]);
        t.same("gather_rows", &t.gpu.gather_rows(&rg, &ig), &t.cpu.gather_rows(&rc, &idx));
    }
    write_rows_matches_the_cpu(t, i) {
        // Rows written into a large tensor land where the CPU puts them.
        let (mut big_g, mut big_c) = (t.gpu.zeros([1, 200, 3]), t.cpu.zeros([1, 200, 3]));
        let rows_in = normals(30, 16, 1.0);
        t.gpu.write_rows(&mut big_g, 190, &rows_in);
        t.cpu.write_rows(&mut big_c, 190, &rows_in);
        t.same("write_rows", &big_g, &big_c);
    }
}

#[test]
fn random_kernels_match_the_cpu() {
    let t = pair();
    let rows = 37;
    // A replay batch drawn and gathered in the same dispatches (three blocks each), the offset
    // across 2³²; three runs, each drawing from its own stream among its own rows.
    let widths = [9, 2, 9, 1, 1];
    let runs = 3;
    let (blocks_g, blocks_c): (Vec<_>, Vec<_>) = widths
        .iter()
        .enumerate()
        .map(|(i, &w)| t.up(&normals(runs * rows * w, 20 + i as u64, 1.0), [runs, rows, w]))
        .unzip();
    // A grid's seeds: run 2 shares run 0's, run 1 has one below both.
    let key = AxisKey::new(Seeds::of(&[77, 5, 77]), Stream::Replay);
    let offset = (1 << 32) - 20;
    let with = RowDraw::WithReplacement;
    let drawn_g = t.gpu.sample_rows(&blocks_g.iter().collect::<Vec<_>>(), &key, offset, rows - 3, 50, with);
    let drawn_c = t.cpu.sample_rows(&blocks_c.iter().collect::<Vec<_>>(), &key, offset, rows - 3, 50, with);
    for (i, (g, c)) in drawn_g.iter().zip(&drawn_c).enumerate() {
        assert_close(&format!("sample_rows block {i}"), &t.gpu.download(g), &t.cpu.download(c), 0.0);
        // Run r is run r's rows at the indices of its seed, as a one-run buffer draws them.
        for r in 0..runs {
            let idx = t.cpu.random_indices(key.run(r), offset, rows - 3, 50);
            let expected = t.cpu.gather_rows(&t.cpu.runs(&blocks_c[i], r, 1), &idx);
            let what = format!("sample_rows block {i} run {r}");
            assert_close(&what, &t.cpu.download(&t.cpu.runs(c, r, 1)), &t.cpu.download(&expected), 0.0);
        }
    }
    // Without replacement (the published code's batches): the same distinct rows on both.
    let without = RowDraw::WithoutReplacement;
    let distinct_g = t.gpu.sample_rows(&blocks_g.iter().collect::<Vec<_>>(), &key, offset, rows - 3, 30, without);
    let distinct_c = t.cpu.sample_rows(&blocks_c.iter().collect::<Vec<_>>(), &key, offset, rows - 3, 30, without);
    for (i, (g, c)) in distinct_g.iter().zip(&distinct_c).enumerate() {
        assert_close(
            &format!("sample_rows without replacement, block {i}"),
            &t.gpu.download(g),
            &t.cpu.download(c),
            0.0,
        );
    }
    // Random numbers: the same generator on both devices.
    let key = RngKey::new(0x1234_5678_9abc, Stream::UpdateNoise);
    t.same(
        "normal",
        &t.gpu.normal(&key.axis(), (1u64 << 32) - 3, [1, 100, 3]),
        &t.cpu.normal(&key.axis(), (1u64 << 32) - 3, [1, 100, 3]),
    );
    // Seeds counting up from one past 2^32 − 1 carry into the high word.
    let carry = RngKey::new((1u64 << 32) - 2, Stream::UpdateNoise).axis();
    t.same("normal, seeds across 2^32", &t.gpu.normal(&carry, 9, [4, 10, 3]), &t.cpu.normal(&carry, 9, [4, 10, 3]));
    // Both draws of a pair in one dispatch, for three runs, stacked; the second is a single
    // draw at the positions after the first's.
    let grid = AxisKey::new(Seeds::of(&[9, 2, 9]), Stream::UpdateNoise);
    for key in [key.axis(), grid] {
        let (pair_g, pair_c) = (t.gpu.normal_pair(&key, 50, [3, 40, 3]), t.cpu.normal_pair(&key, 50, [3, 40, 3]));
        t.same("normal_pair", &pair_g, &pair_c);
        let second = t.cpu.normal(&key, 50 + 120, [3, 40, 3]);
        assert_close(
            "the second draw follows the first",
            &t.cpu.download(&t.cpu.runs(&pair_c, 3, 3)),
            &t.cpu.download(&second),
            0.0,
        );
        for r in 0..3 {
            let alone = t.cpu.normal(&key.run(r).axis(), 50, [1, 40, 3]);
            assert_close(
                "run r draws its own seed's numbers",
                &t.cpu.download(&t.cpu.runs(&pair_c, r, 1)),
                &t.cpu.download(&alone),
                0.0,
            );
        }
    }
    let gi = t.gpu.download(&t.gpu.random_indices(key, 77, 1000, 300));
    let ci: Vec<f32> = t.cpu.random_indices(key, 77, 1000, 300).iter().map(|&i| i as f32).collect();
    assert_eq!(gi, ci, "replay indices");
}

#[test]
fn policy_kernels_match_the_cpu() {
    let t = pair();
    let (p, rows) = (2, 37);
    // Policy head.
    let a = 3;
    let mut head = normals(p * rows * 2 * a, 6, 1.0);
    head[a] = 2.5;
    head[2 * a + a] = -21.0;
    let (hg, hc) = t.up(&head, [p, rows, 2 * a]);
    let (eg, ec) = t.up(&normals(p * rows * a, 7, 1.0), [p, rows, a]);
    let ((ag, lg), (ac, lc)) = (t.gpu.tanh_gaussian(&hg, &eg), t.cpu.tanh_gaussian(&hc, &ec));
    t.same("tanh_gaussian action", &ag, &ac);
    // Where tanh saturates in f32, log(1 − a² + 1e-6) depends on the last bit of tanh, which the
    // devices' tanh need not share: compare log π on the unsaturated rows.
    let (lgh, lch, ach) = (t.gpu.download(&lg), t.cpu.download(&lc), t.cpu.download(&ac));
    let mut compared = 0;
    for r in 0..p * rows {
        if ach[r * a..(r + 1) * a].iter().all(|x| x.abs() < 0.999) {
            assert_close("tanh_gaussian logp", &lgh[r..r + 1], &lch[r..r + 1], TOL);
            compared += 1;
        }
    }
    assert!(compared > p * rows / 2, "{compared} rows compared");
    t.same("tanh_mean", &t.gpu.tanh_mean(&hg), &t.cpu.tanh_mean(&hc));
    let (dag, dac) = t.up(&normals(p * rows * a, 8, 1.0), [p, rows, a]);
    let (dlg, dlc) = t.up(&normals(p * rows, 9, 1.0), [p, rows, 1]);
    let dhg = t.gpu.download(&t.gpu.tanh_gaussian_backward(&hg, &eg, &dag, &dlg));
    let dhc = t.cpu.download(&t.cpu.tanh_gaussian_backward(&hc, &ec, &dac, &dlc));
    for r in (0..p * rows).filter(|&r| ach[r * a..(r + 1) * a].iter().all(|x| x.abs() < 0.999)) {
        assert_close("tanh_gaussian_backward", &dhg[r * 2 * a..(r + 1) * 2 * a], &dhc[r * 2 * a..(r + 1) * 2 * a], TOL);
    }
    // The clamped log σ entries get no gradient on either device.
    assert_eq!((dhg[a], dhg[2 * a + a]), (0.0, 0.0));
}

#[test]
fn loss_kernels_match_the_cpu() {
    let t = pair();
    let (p, rows) = (2, 37);
    let (dlg, dlc) = t.up(&normals(p * rows, 9, 1.0), [p, rows, 1]);
    let lch = t.cpu.download(&t.cpu.upload(&normals(p * rows, 30, 1.0), [p, rows, 1]));
    // Critics and losses, on inputs uploaded alike (not the saturated log π above).
    let (lg, lc) = t.up(&lch, [p, rows, 1]);
    let (qg, qc) = t.up(&normals(2 * p * rows, 10, 1.0), [2 * p, rows, 1]);
    // log α of each run.
    let (alg, alc) = t.up(&[0.1f32.ln(), 0.3f32.ln()], [p, 1, 1]);
    let done: Vec<f32> = (0..p * rows).map(|i| (i % 4 == 0) as u8 as f32).collect();
    let (dng, dnc) = t.up(&done, [p, rows, 1]);
    t.same(
        "soft_target",
        &t.gpu.soft_target(&dlg, &dng, &qg, &dlg, &alg, 0.97),
        &t.cpu.soft_target(&dlc, &dnc, &qc, &dlc, &alc, 0.97),
    );
    // SAC v1's targets, and the squared error of one network's values.
    t.same("soft_value", &t.gpu.soft_value(&qg, &lg, &alg), &t.cpu.soft_value(&qc, &lc, &alc));
    t.same("value_target", &t.gpu.value_target(&dlg, &dng, &lg, 0.97), &t.cpu.value_target(&dlc, &dnc, &lc, 0.97));
    let (vg, vc) = t.up(&normals(p * rows, 31, 1.0), [p, rows, 1]);
    let ((vlg, vdg), (vlc, vdc)) = (t.gpu.mse(&vg, &lg), t.cpu.mse(&vc, &lc));
    t.same("mse loss of one network", &vlg, &vlc);
    t.same("mse dv of one network", &vdg, &vdc);
    t.same_losses(&(lg.clone(), lc.clone()), &(qg.clone(), qc.clone()), &(alg.clone(), alc.clone()));
    t.same("alpha_grad", &t.gpu.alpha_grad(&lg, -3.0), &t.cpu.alpha_grad(&lc, -3.0));
}

#[test]
fn softmax_kernels_match_the_cpu() {
    let t = pair();
    let (p, rows) = (2, 37);
    let labels: Vec<f32> = (0..p * rows).map(|i| ((i * 7) % 5) as f32).collect();
    let (zg, zc) = t.up(&labels, [p, rows, 1]);
    let (log_g, log_c) = t.up(&normals(p * rows * 6, 11, 2.0), [p, rows, 6]);
    // Each run its own softmax width and ln n: run 0 over 5 of the 6 outputs, run 1 over all.
    let (sk_g, sk_c) = t.up(&[5.0, 0.3, 6.0, -0.2], [p, 1, 2]);
    let ((pg, hg2), (pc, hc2)) = (
        t.gpu.log_softmax_pick(&log_g, &zg, &sk_g, Pick::LogQ),
        t.cpu.log_softmax_pick(&log_c, &zc, &sk_c, Pick::LogQ),
    );
    t.same("log_softmax_pick", &pg, &pc);
    t.same("argmax hits", &hg2, &hc2);
    // Shifted by each run's ln n (the pseudo-reward's log n) in the same dispatch.
    let (shifted_g, shifted_c) = (
        t.gpu.log_softmax_pick(&log_g, &zg, &sk_g, Pick::PseudoReward).0,
        t.cpu.log_softmax_pick(&log_c, &zc, &sk_c, Pick::PseudoReward).0,
    );
    t.same("log_softmax_pick shifted", &shifted_g, &shifted_c);
    let shifts: Vec<f32> = (0..p * rows).map(|i| if i < rows { 0.3 } else { -0.2 }).collect();
    let expected: Vec<f32> = t.cpu.download(&pc).iter().zip(&shifts).map(|(x, s)| x + s).collect();
    assert_close("a run's shift adds to its log q", &t.cpu.download(&shifted_c), &expected, 1e-6);
    t.same_cross_entropy(&(log_g.clone(), log_c.clone()), &(zg.clone(), zc.clone()), &(sk_g.clone(), sk_c.clone()));
}

#[test]
fn optim_kernels_match_the_cpu() {
    let t = pair();
    let (p, rows, inp) = (2, 37, 29);
    let xg = t.gpu.upload(&normals(p * rows * inp, 1, 1.0), [p, rows, inp]);
    // Optimiser steps, in place, on groups (one dispatch each, padding between members of
    // unaligned sizes) and on tensors stored apart (one dispatch per tensor).
    let shapes = [[1, 10, 100], [1, 1, 7], [2, 3, 5]];
    let step = AdamStep { lr: 1e-3, beta1: 0.9, beta2: 0.999, eps: 1e-8, t: 3 };
    for grouped in [true, false] {
        let up = |salt: u64, scale: f32, square: bool| {
            let data: Vec<Vec<f32>> = shapes
                .iter()
                .enumerate()
                .map(|(i, s)| normals(s.iter().product(), salt + 10 * i as u64, scale))
                .map(|d| if square { d.iter().map(|x| x * x).collect() } else { d })
                .collect();
            let parts: Vec<_> = data.iter().zip(shapes).map(|(d, s)| (&d[..], s)).collect();
            if grouped {
                (t.gpu.upload_group(&parts), t.cpu.upload_group(&parts))
            } else {
                parts.iter().map(|(d, s)| t.up(d, *s)).unzip()
            }
        };
        let ((mut pg_, mut pc_), (grad_g, grad_c)) = (up(12, 1.0, false), up(13, 1.0, false));
        let ((mut mg, mut mc), (mut vg, mut vc)) = (up(14, 0.1, false), up(15, 0.1, true));
        let before = t.gpu.recorded();
        t.gpu.adam(&mut pg_, &grad_g, &mut mg, &mut vg, step);
        t.cpu.adam(&mut pc_, &grad_c, &mut mc, &mut vc, step);
        t.gpu.polyak(&mut pg_, &grad_g, 0.05);
        t.cpu.polyak(&mut pc_, &grad_c, 0.05);
        let dispatches = t.gpu.recorded() - before;
        assert_eq!(dispatches, if grouped { 2 } else { 2 * shapes.len() }, "grouped: {grouped}");
        // Several tensors (members of a group at offsets among them) read back in one wait.
        let waits = t.gpu.submitted().1;
        let together = t.gpu.download_all(&[&pg_[2], &xg, &pg_[1]]);
        assert_eq!(t.gpu.submitted().1, waits + 1);
        assert_eq!(together, [t.gpu.download(&pg_[2]), t.gpu.download(&xg), t.gpu.download(&pg_[1])]);
        for i in 0..shapes.len() {
            t.same(&format!("adam and polyak param {i}, grouped: {grouped}"), &pg_[i], &pc_[i]);
            t.same(&format!("adam m {i}"), &mg[i], &mc[i]);
            t.same(&format!("adam v {i}"), &vg[i], &vc[i]);
        }
    }
}

#[test]
fn either_product_kernel_computes_every_shape() {
    let gpu = gpu();
    let ctx = || Arc::new(GpuContext::new(false).expect("the adapter of gpu()"));
    drop(gpu);
    // A one-column head (whose bias gradient the tiled kernel stages along k), a one-wide input,
    // and shapes on either side of the tiles.
    let shapes = [(1, 5, 3, 1), (2, 37, 1, 21), (2, 70, 67, 130), (1, 64, 64, 64), (3, 17, 80, 65)];
    for product in [GpuProduct::Tiled, GpuProduct::Small] {
        let t = Pair { gpu: GpuBackend::new(ctx()).with_product(product), cpu: CpuBackend::new() };
        linear_layers_match(&t, &shapes);
    }
}

/// Linear layers of `(runs, rows, in, out)`, forward and backward, both activations, against the
/// CPU.
fn linear_layers_match(t: &Pair, shapes: &[(usize, usize, usize, usize)]) {
    for &(p, rows, inp, out) in shapes {
        let (xg, xc) = t.up(&normals(p * rows * inp, 1, 1.0), [p, rows, inp]);
        let (wg, wc) = t.up(&normals(p * inp * out, 2, 0.3), [p, inp, out]);
        let (bg, bc) = t.up(&normals(p * out, 3, 0.3), [p, 1, out]);
        let (dyg, dyc) = t.up(&normals(p * rows * out, 4, 1.0), [p, rows, out]);
        for act in [Activation::Identity, Activation::Relu] {
            let (yg, yc) = (t.gpu.linear(&xg, &wg, &bg, act), t.cpu.linear(&xc, &wc, &bc, act));
            t.same("linear", &yg, &yc);
            let (dxg, gg) = linear_backward_alone(&t.gpu, &xg, &wg, &yg, &dyg, act, InputGrad::Computed);
            let (dxc, gc) = linear_backward_alone(&t.cpu, &xc, &wc, &yc, &dyc, act, InputGrad::Computed);
            t.same("linear dx", &dxg.unwrap(), &dxc.unwrap());
            t.same("linear dW", &gg.weight, &gc.weight);
            t.same("linear db", &gg.bias, &gc.bias);
        }
        // Two stacked inputs of the same layer: run r of x uses run r mod p of W and b.
        let (x2g, x2c) = t.up(&normals(2 * p * rows * inp, 5, 1.0), [2 * p, rows, inp]);
        let relu = Activation::Relu;
        let (y2g, y2c) = (t.gpu.linear(&x2g, &wg, &bg, relu), t.cpu.linear(&x2c, &wc, &bc, relu));
        t.same("linear on stacked inputs", &y2g, &y2c);
        let second = t.cpu.linear(&t.cpu.runs(&x2c, p, p), &wc, &bc, relu);
        assert_close("the second stack", &t.cpu.download(&t.cpu.runs(&y2c, p, p)), &t.cpu.download(&second), 1e-6);
    }
}

#[test]
fn per_run_reductions_over_more_rows_than_a_workgroup_has_threads_match_the_cpu() {
    // One workgroup of 256 per run sums its rows: 300 rows make some threads take two.
    let gpu = gpu();
    let t = Pair { gpu, cpu: CpuBackend::new() };
    let (p, rows) = (3, 300);
    let logp = t.up(&normals(p * rows, 31, 1.0), [p, rows, 1]);
    t.same("mean", &t.gpu.mean(&logp.0), &t.cpu.mean(&logp.1));
    t.same("alpha_grad", &t.gpu.alpha_grad(&logp.0, -3.0), &t.cpu.alpha_grad(&logp.1, -3.0));
    let q = t.up(&normals(2 * p * rows, 32, 1.0), [2 * p, rows, 1]);
    t.same_losses(&logp, &q, &t.up(&[0.05f32.ln(), 0.1f32.ln(), 0.2f32.ln()], [p, 1, 1]));
    let labels: Vec<f32> = (0..p * rows).map(|i| (i % 4) as f32).collect();
    let logits = t.up(&normals(p * rows * 7, 33, 2.0), [p, rows, 7]);
    let skills = t.up(&[4.0, 1.4, 7.0, 1.4, 5.0, 1.4], [p, 1, 2]);
    t.same_cross_entropy(&logits, &t.up(&labels, [p, rows, 1]), &skills);
}

#[test]
fn ten_updates_match_the_cpu() {
    ten_updates_of(Learner::SacV2);
}

#[test]
fn ten_updates_of_the_value_learner_match_the_cpu() {
    ten_updates_of(Learner::SacV1);
}

fn ten_updates_of(learner: Learner) {
    let gpu = gpu();
    let cpu = CpuBackend::<f32>::new();
    let (obs, act, skills, hidden, batch) = (11, 3, 15, 64, 64);
    let cfg = AgentConfig { learner, ..agent_config(obs, act, skills, hidden, 1) };
    let (mut ga, mut gr) = update_fixture_of(&gpu, cfg.clone(), batch);
    let (mut ca, mut cr) = update_fixture_of(&cpu, cfg, batch);
    let counts = SkillCount::new(skills, skills);
    let (g_counts, c_counts) = (counts.for_runs(&gpu, 1), counts.for_runs(&cpu, 1));
    for _ in 0..10 {
        let (gb, cb) = (gr.sample(&gpu, batch), cr.sample(&cpu, batch));
        ga.update(&gpu, &gb, &g_counts);
        ca.update(&cpu, &cb, &c_counts);
    }
    // Every network the learner has, targets included.
    fn nets<B: Backend>(a: &Agent<B>) -> Vec<&B::Tensor> {
        let value = a.value.iter().flat_map(|v| v.net.params.iter().chain(&v.target.params));
        let targets = a.critic_target.iter().flat_map(|t| &t.params);
        a.actor.params.iter().chain(&a.critic.params).chain(&a.disc.params).chain(targets).chain(value).collect()
    }
    let (g, c) = (nets(&ga), nets(&ca));
    assert_eq!(g.len(), if learner == Learner::SacV1 { 6 * 5 } else { 6 * 4 });
    // Ten Adam steps of 3e-4 move each weight by at most ~3e-3; agreement well inside that.
    for (i, (g, c)) in g.iter().zip(c).enumerate() {
        assert_close(&format!("parameter tensor {i}"), &gpu.download(g), &cpu.download(c), 2e-4);
    }
}

#[test]
fn later_steps_and_updates_reuse_every_buffer_and_bind_group() {
    let gpu = gpu();
    let (mut agent, mut replay) = update_fixture(&gpu, 11, 3, 15, 32, 32, 2);
    let counts = SkillCount::new(15, 15).for_runs(&gpu, 2);
    let mut step = 0;
    // A rollout step (observations and skills uploaded, actions read back), then an update.
    let mut update = || {
        let obs = gpu.upload(&normals(2 * 8 * 11, step, 1.0), [2, 8, 11]);
        let z = gpu.upload(&[3.0; 16], [2, 8, 1]);
        let action = gpu.download(&agent.act(&gpu, &obs, &z, Stream::RolloutNoise, step * 16));
        assert!(action.iter().all(|a| a.abs() <= 1.0), "actions are squashed");
        step += 1;
        let batch = replay.sample(&gpu, 32);
        agent.update(&gpu, &batch, &counts);
        gpu.submit();
    };
    update();
    update();
    let made = gpu.made();
    assert!(made.0 > 20 && made.1 > 20, "an update uses pooled buffers and cached bind groups: {made:?}");
    for _ in 0..3 {
        update();
    }
    assert_eq!(gpu.made(), made, "steps after the first made new buffers or bind groups");
}

/// Dispatches and copies of one update (α held fixed): 6 for the noise, the stacked inputs with
/// their one-hot skills and the pseudo-reward, 4 for the actor at s' and s at once, 15 for the
/// critics' gradient, 15 for the actor's, 6 for the discriminator's, one Adam step per network
/// and one Polyak step, and one mean of the batch's pseudo-rewards (logged, and summed by the
/// reference rules' Diverse1). (α enters the kernels that weigh by it as log α, so it takes no
/// dispatch.) At a batch
/// of 64 every run of a stacked tensor starts 256·k bytes in, so the halves are views (no
/// copies) on any adapter.
const RECORDED_PER_UPDATE: usize = 51;

/// The storage buffer ranges those dispatches bind: each binds only those its kernel uses (7
/// each, 357 in all, when every dispatch bound them all). The two softmax kernels read each
/// run's skill count from a table, and the noise kernel each run's seed.
const BOUND_PER_UPDATE: usize = 273;

#[test]
fn an_update_is_the_same_short_sequence_of_dispatches_each_time() {
    let gpu = gpu();
    for (runs, auto_alpha) in [(1, false), (3, false), (1, true)] {
        let (mut agent, mut replay) = update_fixture(&gpu, 11, 3, 15, 32, 64, runs);
        agent.cfg.auto_alpha = auto_alpha;
        let counts = SkillCount::new(15, 15).for_runs(&gpu, runs);
        // A tuned α adds its gradient (one reduction: log π in, one number out) and its Adam
        // step (log α, its gradient and both moments).
        let (dispatches, bound) = if auto_alpha { (2, 2 + 4) } else { (0, 0) };
        for _ in 0..3 {
            let batch = replay.sample(&gpu, 64);
            let (before, bound_before) = (gpu.recorded(), gpu.bound());
            agent.update(&gpu, &batch, &counts);
            let what = format!("{runs} runs, auto α {auto_alpha}");
            assert_eq!(gpu.recorded() - before, RECORDED_PER_UPDATE + dispatches, "{what}");
            assert_eq!(gpu.bound() - bound_before, BOUND_PER_UPDATE + bound, "{what}");
            gpu.submit();
        }
    }
}

#[test]
fn a_checkpoint_loaded_on_the_gpu_keeps_its_groups_and_continues_the_run() {
    let gpu = gpu();
    // BipedalWalker's sizes, so that the checkpoint's settings fit its networks.
    let (mut agent, mut replay) = update_fixture(&gpu, 24, 4, 15, 32, 64, 1);
    let counts = SkillCount::new(15, 15).for_runs(&gpu, 1);
    agent.update(&gpu, &replay.sample(&gpu, 64), &counts);
    let state = CheckpointState {
        format: checkpoint::FORMAT,
        config: TrainConfig {
            env: iterdiayn_envs::EnvId::BipedalWalker,
            hidden: 32,
            max_skills: 15,
            ..TrainConfig::default()
        },
        agent: agent.cfg.clone(),
        n_skills: 15,
        rounds: 0,
        env_steps: 0,
        updates: agent.updates,
        adam_steps: [agent.actor_opt.t, agent.critic_opt.t, agent.disc_opt.t, agent.alpha_opt.t],
        resume: None,
        layout: checkpoint::LAYOUT.into(),
        checksums: Default::default(),
    };
    let dir = tempfile::tempdir().unwrap();
    checkpoint::save(&gpu, &agent, 0, &state, &[], dir.path()).unwrap();
    let (mut loaded, _) = checkpoint::load(&gpu, dir.path()).unwrap();
    // The same next update, from the same numbers, in the same dispatches.
    let batch = replay.sample(&gpu, 64);
    agent.update(&gpu, &batch, &counts);
    let before = gpu.recorded();
    loaded.update(&gpu, &batch, &counts);
    assert_eq!(gpu.recorded() - before, RECORDED_PER_UPDATE, "Adam and Polyak over whole groups");
    let params = |a: &Agent<GpuBackend>| {
        a.actor
            .params
            .iter()
            .chain(&a.critic.params)
            .chain(&a.critic_target.as_ref().unwrap().params)
            .chain(&a.disc.params)
            .map(|t| gpu.download(t))
            .collect::<Vec<_>>()
    };
    assert_eq!(params(&agent), params(&loaded));
}

#[test]
fn kernel_times_account_for_every_dispatch_of_the_updates_timed() {
    let gpu = gpu();
    let (mut agent, mut replay) = update_fixture(&gpu, 11, 3, 15, 64, 64, 2);
    let counts = SkillCount::new(15, 15).for_runs(&gpu, 2);
    let batches: Vec<_> = (0..2).map(|_| replay.sample(&gpu, 64)).collect();
    gpu.time_kernels().expect("lavapipe and hardware GPUs write timestamps");
    let before = gpu.recorded();
    for b in &batches {
        agent.update(&gpu, b, &counts);
        gpu.submit();
    }
    let dispatched = gpu.recorded() - before;
    let times = gpu.kernel_times();
    assert_eq!(times.iter().map(|k| k.calls).sum::<usize>(), dispatched, "{times:?}");
    assert!(times.iter().all(|k| k.seconds.is_finite() && k.seconds >= 0.0), "{times:?}");
    assert!(times.windows(2).all(|w| w[0].seconds >= w[1].seconds), "longest first: {times:?}");
    let calls = |kernel: &str| times.iter().filter(|k| k.kernel == kernel).map(|k| k.calls).sum::<usize>();
    // The tiled product at 64-wide layers; one Adam step per network and update.
    assert!(calls("matmul_tiled") > 0 && calls("adam") == 2 * 3, "{times:?}");
    assert!(times.iter().map(|k| k.seconds).sum::<f64>() > 0.0);
    // Timing stopped.
    agent.update(&gpu, &batches[0], &counts);
    assert!(gpu.kernel_times().is_empty());
}

#[test]
fn bench_times_kernels_on_the_gpu() {
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_iterdiayn-gpu"))
        .args(["bench", "--env", "mountain-car", "--envs", "2", "--hidden", "16", "--batch", "64"])
        .args(["--seconds", "0.1", "--device", "gpu", "--kernels", "--runs", "2", "--gpu-product", "tiled", "--json"])
        .args(["--warmup-steps", "0"])
        .output()
        .expect("the binary runs");
    gpu();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("one JSON object");
    let kernels = v["kernels"].as_array().expect("a kernel table");
    let calls: f64 = kernels.iter().map(|k| k["calls_per_update"].as_f64().unwrap()).sum();
    assert_eq!(calls, RECORDED_PER_UPDATE as f64, "every dispatch of an update (it makes no copies): {v}");
    // 16-wide layers, which the tiled kernel computes only when asked to.
    let products: Vec<&str> =
        kernels.iter().filter_map(|k| k["kernel"].as_str()).filter(|k| k.starts_with("matmul")).collect();
    assert!(!products.is_empty() && products.iter().all(|&k| k == "matmul_tiled"), "{products:?}");
    let total: f64 = kernels.iter().map(|k| k["us_per_update"].as_f64().unwrap()).sum();
    assert!((v["kernel_us_per_update"].as_f64().unwrap() - total).abs() <= 1e-6 * total && total > 0.0);
    // No CPU kernel in a GPU run, and none to choose.
    assert!(v["cpu_product"].is_null(), "{v}");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_iterdiayn-gpu"))
        .args(["bench", "--device", "gpu", "--cpu-product", "matrixmultiply"])
        .output()
        .expect("the binary runs");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("--cpu-product chooses a CPU kernel, but the device is the"), "{err}");
}

#[test]
fn a_training_iteration_waits_for_the_device_twice_and_submits_its_updates_once() {
    let gpu = gpu();
    let cfg = TrainConfig {
        env: iterdiayn_envs::EnvId::MountainCar,
        envs: 4,
        skills: 3,
        max_skills: 3,
        hidden: 16,
        batch: 8,
        updates_per_step: 0.5,
        seed: 2,
        ..TrainConfig::default()
    };
    let mut t = Trainer::new(&cfg, gpu).unwrap();
    // Fill the replay buffer past a batch, so the iterations measured all update.
    while t.iterate().unwrap().updates == 0 {}
    for _ in 0..3 {
        let before = t.be.submitted();
        assert_eq!(t.iterate().unwrap().updates, 2, "4 copies × 0.5 updates each");
        let after = t.be.submitted();
        // The actions, then the discriminator's scores of s' read back (one wait each, each a
        // submission), then the two updates in one submission.
        assert_eq!((after.0 - before.0, after.1 - before.1), (3, 2));
    }
}

#[test]
fn a_submission_longer_than_the_parameter_arena_is_split() {
    let gpu = gpu();
    // Each dispatch takes a parameter slot; 5000 exceed one submission's slots, and the values
    // show that every dispatch ran with its own parameters, in order.
    let mut t = gpu.upload(&[0.0; 8], [1, 1, 8]);
    for i in 0..5000 {
        t = gpu.add_scalar(&t, (i % 7) as f32);
    }
    let want: f32 = (0..5000).map(|i| (i % 7) as f32).sum();
    assert_eq!(gpu.download(&t), vec![want; 8]);
}

fn train(device: &str, out: &std::path::Path) {
    train_with(device, out, &[]);
}

fn train_with(device: &str, out: &std::path::Path, extra: &[&str]) {
    let args = vec![
        "train",
        "--env",
        "mountain-car",
        "--device",
        device,
        "--envs",
        "4",
        "--skills",
        "3",
        "--episodes",
        "8",
        "--max-episode-steps",
        "40",
        "--hidden",
        "32",
        "--batch",
        "32",
        "--seed",
        "5",
        "--out",
        out.to_str().unwrap(),
    ];
    crate::common::ok(&crate::common::run(&crate::common::with_overrides(args, extra)));
}

#[test]
fn runs_side_by_side_on_the_gpu_are_the_runs_their_seeds_give_alone() {
    gpu();
    let dir = tempfile::tempdir().unwrap();
    // Skills added on new best returns, so the runs' skill counts move apart.
    let method = ["--method", "envinformed", "--min-rounds", "2", "--max-skills", "6"];
    let together = dir.path().join("together");
    train_with("gpu", &together, &[&method[..], &["--runs", "2"]].concat());
    let mut final_n = Vec::new();
    for seed in ["5", "6"] {
        let alone = dir.path().join(seed);
        train_with("gpu", &alone, &[&method[..], &["--seed", seed]].concat());
        let side = together.join(format!("seed-{seed}"));
        for file in ["metrics.csv", "schedule.csv", "checkpoint.safetensors", "config.toml"] {
            let (a, b) = (std::fs::read(alone.join(file)).unwrap(), std::fs::read(side.join(file)).unwrap());
            assert!(a == b, "seed {seed}: {file} differs between the run alone and beside another");
        }
        final_n.push(std::fs::read_to_string(alone.join("schedule.csv")).unwrap().lines().count());
    }
    assert_ne!(final_n[0], final_n[1], "the runs' schedules never moved apart, so the test shows less than it says");
}

#[test]
fn a_gpu_run_is_the_cpu_run_up_to_rounding() {
    gpu();
    let dir = tempfile::tempdir().unwrap();
    let (g, c) = (dir.path().join("gpu"), dir.path().join("cpu"));
    train("gpu", &g);
    train("cpu", &c);
    let log = std::fs::read_to_string(g.join("log.jsonl")).unwrap();
    assert!(log.contains("gpu ("), "the run's log names the device: {log}");
    let rows = |p: &std::path::Path| {
        let text = std::fs::read_to_string(p.join("metrics.csv")).unwrap();
        text.lines().skip(1).map(|l| l.split(',').map(String::from).collect::<Vec<_>>()).collect::<Vec<_>>()
    };
    let (gr, cr) = (rows(&g), rows(&c));
    assert_eq!(gr.len(), 8);
    // The first round of each copy ran before any update: same skill, same return within 1e-3.
    for (a, b) in gr.iter().zip(&cr).take(4) {
        assert_eq!(a[2], b[2], "skill");
        let (x, y): (f64, f64) = (a[4].parse().unwrap(), b[4].parse().unwrap());
        assert!((x - y).abs() <= 1e-3 * y.abs(), "first-episode return {x} vs {y}");
    }
    // Every round's skill and n agree, and so do what the networks made of it: the return (the
    // actor's actions), log q(z|s') (the discriminator) and the logged losses, up to rounding
    // grown over the run's updates.
    let near = |what: &str, x: &str, y: &str| {
        let (x, y): (f64, f64) = (x.parse().unwrap(), y.parse().unwrap());
        assert!((x - y).abs() <= 1e-2 * y.abs().max(1.0), "{what}: gpu {x} vs cpu {y}");
    };
    for (a, b) in gr.iter().zip(&cr) {
        assert_eq!((&a[2], &a[3]), (&b[2], &b[3]));
        near("return", &a[4], &b[4]);
        near("log q", &a[6], &b[6]);
    }
    let losses = |p: &std::path::Path| -> Vec<serde_json::Value> {
        let text = std::fs::read_to_string(p.join("log.jsonl")).unwrap();
        text.lines()
            .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
            .filter(|v| v.get("losses/critic").is_some())
            .collect()
    };
    let (gl, cl) = (losses(&g), losses(&c));
    assert!(!gl.is_empty() && gl.len() == cl.len(), "both runs log their losses alike");
    for (a, b) in gl.iter().zip(&cl) {
        for key in ["losses/critic", "losses/actor", "losses/discriminator"] {
            near(key, &a[key].to_string(), &b[key].to_string());
        }
    }
}

/// A batch of `runs` stacked runs from host columns obs, action, next_obs, skill, done.
fn to_batch<B: Backend>(
    be: &B,
    runs: usize,
    batch: usize,
    [obs, act]: [usize; 2],
    cols: &[Vec<f32>],
) -> iterdiayn_gpu::algo::Batch<B::Tensor> {
    let up = |k: usize, w: usize| be.upload(&cols[k], [runs, batch, w]);
    iterdiayn_gpu::algo::Batch {
        obs: up(0, obs),
        action: up(1, act),
        next_obs: up(2, obs),
        skill: up(3, 1),
        done: up(4, 1),
        reward: None,
    }
}

#[test]
fn three_runs_in_one_dispatch_match_three_cpu_runs() {
    let gpu = gpu();
    let cpu = CpuBackend::<f32>::new();
    let (obs, act, skills, hidden, batch, runs, seed) = (5, 2, 4, 32, 48, 3, 40);
    let cfg = |runs, seed| AgentConfig {
        lr: 1e-3,
        tau: 0.01,
        auto_alpha: true,
        seed,
        ..agent_config(obs, act, skills, hidden, runs)
    };
    // A grid's seeds (not counting up): weights, action and update noise all per run.
    let seeds = [seed, 7, seed + 1];
    let mut on_gpu = Agent::new(&gpu, AgentConfig { run_seeds: Some(seeds.to_vec()), ..cfg(runs, seed) });
    let mut on_cpu: Vec<_> = seeds.iter().map(|&s| Agent::new(&cpu, cfg(1, s))).collect();
    // Each run its own skill count (the runs' schedules move apart): a softmax over 2 of 2, 4
    // of 3 (reference rules) and 3 of 3 outputs.
    let counts = [(2, 2), (3, 4), (3, 3)].map(|(active, softmax)| SkillCount::new(active, softmax));
    let on_gpu_counts = Skills::new(&gpu, counts.to_vec());
    for step in 0..6u64 {
        // Each run its own batch; the GPU gets them stacked along the run axis.
        let parts: Vec<[Vec<f32>; 5]> = (0..runs as u64)
            .map(|p| {
                let salt = 1000 * step + 10 * p;
                let skill =
                    (0..batch).map(|i| ((i as u64 + p + step) % counts[p as usize].active as u64) as f32).collect();
                let done = (0..batch).map(|i| (i % 9 == 0) as u8 as f32).collect();
                let action = normals(batch * act, salt + 1, 0.5).iter().map(|x| x.tanh()).collect();
                [normals(batch * obs, salt, 1.0), action, normals(batch * obs, salt + 2, 1.0), skill, done]
            })
            .collect();
        let stacked: Vec<Vec<f32>> = (0..5).map(|k| parts.iter().flat_map(|p| p[k].clone()).collect()).collect();
        on_gpu.update(&gpu, &to_batch(&gpu, runs, batch, [obs, act], &stacked), &on_gpu_counts);
        for (p, agent) in on_cpu.iter_mut().enumerate() {
            agent.update(&cpu, &to_batch(&cpu, 1, batch, [obs, act], &parts[p]), &counts[p].for_runs(&cpu, 1));
        }
    }
    // Run p of every GPU tensor (copy c of a twin at index c·P + p) is CPU run p's tensor.
    let nets = |a: &Agent<GpuBackend>| [a.actor.params.clone(), a.critic.params.clone(), a.disc.params.clone()];
    for (net, tensors) in nets(&on_gpu).iter().enumerate() {
        for (i, t) in tensors.iter().enumerate() {
            let [r, rows, cols] = gpu.shape(t);
            let data = gpu.download(t);
            let copies = r / runs;
            for (p, agent) in on_cpu.iter().enumerate() {
                let mine = &[&agent.actor.params, &agent.critic.params, &agent.disc.params][net][i];
                let want = cpu.download(mine);
                let n = rows * cols;
                let got: Vec<f32> =
                    (0..copies).flat_map(|c| data[(c * runs + p) * n..(c * runs + p + 1) * n].to_vec()).collect();
                assert_close(&format!("net {net} tensor {i} run {p}"), &got, &want, 2e-4);
            }
        }
    }
    let alphas = gpu.download(&on_gpu.log_alpha);
    for (p, agent) in on_cpu.iter().enumerate() {
        assert_close("log alpha", &alphas[p..p + 1], &cpu.download(&agent.log_alpha), 1e-4);
    }
}

/// Adam on the GPU flushes moments that would turn subnormal, as the CPU does, so the two keep
/// agreeing (and neither slows down) where gradients vanish.
#[test]
fn adam_on_the_gpu_leaves_no_subnormal_moments_when_gradients_vanish() {
    let gpu = gpu();
    let t = Pair { gpu, cpu: CpuBackend::new() };
    let n = 4096;
    let shape = [1, 1, n];
    let first: Vec<f32> = (0..n).map(|i| if i % 2 == 0 { 1.0 } else { 1e-20 }).collect();
    let vanishing: Vec<f32> = (0..n).map(|i| if i % 2 == 0 { 0.0 } else { 1e-20 }).collect();
    let (mut pg, mut pc) = (vec![t.gpu.upload(&vec![0.5; n], shape)], vec![t.cpu.upload(&vec![0.5; n], shape)]);
    let (mut mg, mut mc) = (vec![t.gpu.zeros(shape)], vec![t.cpu.zeros(shape)]);
    let (mut vg, mut vc) = (vec![t.gpu.zeros(shape)], vec![t.cpu.zeros(shape)]);
    let step = |t| AdamStep { lr: 3e-4, beta1: 0.9, beta2: 0.999, eps: 1e-8, t };
    for s in 1..=1000u64 {
        let g = if s == 1 { &first } else { &vanishing };
        let (gg, gc) = t.up(g, shape);
        t.gpu.adam(&mut pg, &[gg], &mut mg, &mut vg, step(s));
        t.cpu.adam(&mut pc, &[gc], &mut mc, &mut vc, step(s));
    }
    for (what, g) in [("param", &pg[0]), ("m", &mg[0]), ("v", &vg[0])] {
        let got = t.gpu.download(g);
        assert_eq!(got.iter().filter(|x| x.is_subnormal()).count(), 0, "subnormal {what} on the GPU");
    }
    t.same("adam param after vanishing gradients", &pg[0], &pc[0]);
    t.same("adam m after vanishing gradients", &mg[0], &mc[0]);
    assert!(t.gpu.download(&mg[0]).iter().step_by(2).all(|&x| x == 0.0), "m of vanished gradients is zero");
}
