//! Optimiser steps (`optim.wgsl`): Adam and Polyak averaging, one dispatch per parameter group.

use super::super::shaders::Params;
use super::super::{GpuBackend, GpuTensor};
use crate::backend::AdamStep;

impl GpuBackend {
    /// One elementwise dispatch of `entry` over whole groups when every operand is one (the
    /// padding between members included, which nothing else reads), else one per member.
    pub(crate) fn over_groups(
        &self,
        entry: &'static str,
        params: Params,
        ins: &[&[GpuTensor]],
        outs: &mut [&mut [GpuTensor]],
    ) {
        let whole: Option<Vec<GpuTensor>> =
            ins.iter().copied().chain(outs.iter().map(|g| &**g)).map(|g| self.as_one(g)).collect();
        let whole = whole.filter(|w| w.iter().all(|t| t.shape == w[0].shape));
        let each: Vec<Vec<GpuTensor>> = match whole {
            Some(whole) => vec![whole],
            None => {
                let n = outs[0].len();
                (0..n)
                    .map(|i| ins.iter().map(|g| g[i].clone()).chain(outs.iter().map(|g| g[i].clone())).collect())
                    .collect()
            }
        };
        for operands in each {
            let n = operands[0].len();
            let (i, o) = operands.split_at(ins.len());
            let (i, o): (Vec<_>, Vec<_>) = (i.iter().collect(), o.iter().collect());
            self.elementwise("optim", entry, n, Params { rows: n as u32, ..params }, &i, &o);
        }
    }
}

pub(crate) fn adam(
    be: &GpuBackend,
    params: &mut [GpuTensor],
    grads: &[GpuTensor],
    m: &mut [GpuTensor],
    v: &mut [GpuTensor],
    s: AdamStep,
) {
    let same = |g: &[GpuTensor]| g.len() == params.len() && g.iter().zip(&*params).all(|(a, b)| a.shape == b.shape);
    GpuBackend::check(same(grads) && same(m) && same(v), "adam operands");
    let (c1, c2) = s.bias_corrections();
    let (c1, c2) = (c1 as f32, c2 as f32);
    let params_block =
        Params { a: c1.to_bits(), b: c2.to_bits(), f0: s.lr, f1: s.beta1, f2: s.beta2, f3: s.eps, ..Params::default() };
    be.over_groups("adam", params_block, &[grads], &mut [params, m, v]);
}

pub(crate) fn polyak(be: &GpuBackend, targets: &mut [GpuTensor], sources: &[GpuTensor], tau: f32) {
    GpuBackend::check(
        targets.len() == sources.len() && targets.iter().zip(sources).all(|(t, s)| t.shape == s.shape),
        "polyak operands",
    );
    be.over_groups("polyak", Params { f0: tau, ..Params::default() }, &[sources], &mut [targets]);
}
