//! One module per kernel family, beside its `shaders/<family>.wgsl`: each turns the backend's
//! operations into dispatches of its kernels, checking shapes first.

pub(crate) mod linear;
pub(crate) mod loss;
pub(crate) mod optim;
pub(crate) mod policy;
pub(crate) mod random;
pub(crate) mod softmax;
pub(crate) mod tensor;
