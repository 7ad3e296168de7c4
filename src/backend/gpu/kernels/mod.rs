//! One module per kernel family, beside its `shaders/<family>.wgsl`: each turns the backend's
//! operations into dispatches of its kernels, checking shapes first.

pub(crate) mod linear;
pub(crate) mod loss;
pub(crate) mod optim;
pub(crate) mod policy;
pub(crate) mod random;
pub(crate) mod softmax;
pub(crate) mod tensor;

/// Every kernel's parameter block with the shader file that mirrors it.
pub fn param_layouts() -> Vec<super::shaders::ParamLayout> {
    [
        linear::LAYOUTS,
        tensor::LAYOUTS,
        loss::LAYOUTS,
        policy::LAYOUTS,
        softmax::LAYOUTS,
        optim::LAYOUTS,
        random::LAYOUTS,
    ]
    .concat()
}
