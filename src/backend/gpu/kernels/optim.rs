//! Optimiser steps (`optim.wgsl`): Adam and Polyak averaging, one dispatch per parameter group.

use super::super::shaders::{param_block, ParamBlock, ParamLayout};
use super::super::{GpuBackend, GpuTensor};
use crate::backend::AdamStep;
use crate::backend::OptimOps;

const FILE: &str = "optim";

param_block!(
    /// `optim.wgsl`'s `adam`.
    AdamParams {
        /// Elements stepped.
        len: u32,
        lr: f32,
        beta1: f32,
        beta2: f32,
        eps: f32,
        /// 1 − β1^t.
        bias_correction1: f32,
        /// 1 − β2^t.
        bias_correction2: f32,
    }
);

param_block!(
    /// `optim.wgsl`'s `polyak`.
    PolyakParams {
        /// Elements averaged.
        len: u32,
        tau: f32,
    }
);

/// The parameter blocks of `optim.wgsl`.
pub(crate) const LAYOUTS: &[ParamLayout] =
    &[ParamLayout::of::<AdamParams>(FILE), ParamLayout::of::<PolyakParams>(FILE)];

impl GpuBackend {
    /// One elementwise dispatch of `entry` over whole groups when every operand is one (the
    /// padding between members included, which nothing else reads), else one per member;
    /// `params(len)` is the parameter block of a dispatch over `len` elements.
    pub(crate) fn over_groups<P: ParamBlock>(
        &self,
        entry: &'static str,
        params: impl Fn(u32) -> P,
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
            self.elementwise(FILE, entry, n, params(n as u32), &i, &o);
        }
    }
}

impl OptimOps for GpuBackend {
    fn adam(
        &self,
        params: &mut [GpuTensor],
        grads: &[GpuTensor],
        m: &mut [GpuTensor],
        v: &mut [GpuTensor],
        s: AdamStep,
    ) {
        let same = |g: &[GpuTensor]| g.len() == params.len() && g.iter().zip(&*params).all(|(a, b)| a.shape == b.shape);
        GpuBackend::check(same(grads) && same(m) && same(v), "adam operands");
        let (c1, c2) = s.bias_corrections();
        let block = |len| AdamParams {
            len,
            lr: s.lr,
            beta1: s.beta1,
            beta2: s.beta2,
            eps: s.eps,
            bias_correction1: c1 as f32,
            bias_correction2: c2 as f32,
        };
        self.over_groups("adam", block, &[grads], &mut [params, m, v]);
    }

    fn polyak(&self, targets: &mut [GpuTensor], sources: &[GpuTensor], tau: f32) {
        GpuBackend::check(
            targets.len() == sources.len() && targets.iter().zip(sources).all(|(t, s)| t.shape == s.shape),
            "polyak operands",
        );
        self.over_groups("polyak", |len| PolyakParams { len, tau }, &[sources], &mut [targets]);
    }
}
