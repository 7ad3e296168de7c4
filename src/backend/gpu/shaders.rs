//! The WGSL kernel files and naga's analysis of which bindings each entry point uses.

use std::collections::HashMap;

/// The kernel files, each compiled after `common.wgsl`, one per family (`kernels/<family>.rs`
/// dispatches its entry points).
pub const SHADERS: &[(&str, &str)] = &[
    ("linear", include_str!("../../../shaders/linear.wgsl")),
    ("tensor", include_str!("../../../shaders/tensor.wgsl")),
    ("loss", include_str!("../../../shaders/loss.wgsl")),
    ("policy", include_str!("../../../shaders/policy.wgsl")),
    ("softmax", include_str!("../../../shaders/softmax.wgsl")),
    ("optim", include_str!("../../../shaders/optim.wgsl")),
    ("random", include_str!("../../../shaders/random.wgsl")),
];

/// The helpers every kernel file is compiled after (`common.wgsl`).
pub const COMMON: &str = include_str!("../../../shaders/common.wgsl");

/// The full WGSL source of kernel file `name`.
pub fn shader_source(name: &str) -> Option<String> {
    SHADERS.iter().find(|(n, _)| *n == name).map(|(_, src)| format!("{COMMON}\n{src}"))
}

/// The most bytes a kernel's parameter block may take: each dispatch's block gets a slot of this
/// size (rounded up to the device's alignment) in one uniform buffer.
pub const PARAMS_BYTES: u64 = 64;

/// A kernel's parameter block: a `#[repr(C)]` struct of 4-byte fields, mirrored field for field
/// by the WGSL struct of the same name in its family's shader (a test holds the two together).
pub trait ParamBlock: bytemuck::Pod {
    /// The struct's name, in Rust and in WGSL.
    const NAME: &'static str;
    /// Its fields in order, with their WGSL types.
    const FIELDS: &'static [(&'static str, &'static str)];
}

/// A parameter block as the layout check sees it: which shader file declares it, its name and
/// its fields.
#[derive(Debug, Clone, Copy)]
pub struct ParamLayout {
    /// The kernel file (a name in [`SHADERS`]).
    pub file: &'static str,
    /// The struct's name.
    pub name: &'static str,
    /// Its fields in order, with their WGSL types.
    pub fields: &'static [(&'static str, &'static str)],
}

impl ParamLayout {
    /// The layout of `P`, declared in `file`.
    pub const fn of<P: ParamBlock>(file: &'static str) -> Self {
        Self { file, name: P::NAME, fields: P::FIELDS }
    }
}

/// Declares a kernel's parameter block: the struct (`#[repr(C)]`, `Pod`, named `u32` and `f32`
/// fields) and its [`ParamBlock`] description, checked at build time to be tightly packed and to
/// fit a parameter slot.
macro_rules! param_block {
    ($(#[$meta:meta])* $name:ident { $($(#[$fmeta:meta])* $field:ident: $ty:ident),+ $(,)? }) => {
        $(#[$meta])*
        #[repr(C)]
        #[derive(Debug, Clone, Copy, Default, bytemuck::Pod, bytemuck::Zeroable)]
        pub(crate) struct $name {
            $($(#[$fmeta])* pub $field: $ty),+
        }

        impl $crate::backend::gpu::shaders::ParamBlock for $name {
            const NAME: &'static str = stringify!($name);
            const FIELDS: &'static [(&'static str, &'static str)] = &[$((stringify!($field), stringify!($ty))),+];
        }

        const _: () = assert!(
            std::mem::size_of::<$name>() == 4 * <$name as $crate::backend::gpu::shaders::ParamBlock>::FIELDS.len()
                && std::mem::size_of::<$name>() as u64 <= $crate::backend::gpu::shaders::PARAMS_BYTES
        );
    };
}
pub(crate) use param_block;

/// The bindings of group 0 that each entry point of WGSL module `src` uses, as masks (bit i:
/// `@binding(i)`), from naga's analysis of which globals each entry point reaches.
pub fn entry_bindings(src: &str) -> std::result::Result<HashMap<String, u8>, String> {
    use naga::valid::{Capabilities, ValidationFlags, Validator};
    let module = naga::front::wgsl::parse_str(src).map_err(|e| e.emit_to_string(src))?;
    let info = Validator::new(ValidationFlags::all(), Capabilities::all())
        .validate(&module)
        .map_err(|e| e.emit_to_string(src))?;
    Ok(module
        .entry_points
        .iter()
        .enumerate()
        .map(|(i, entry)| {
            let reached = info.get_entry_point(i);
            let uses = module
                .global_variables
                .iter()
                .filter(|(handle, _)| !reached[*handle].is_empty())
                .filter_map(|(_, global)| global.binding.as_ref())
                .filter(|b| b.group == 0 && b.binding < 8)
                .fold(0u8, |mask, b| mask | 1 << b.binding);
            (entry.name.clone(), uses)
        })
        .collect())
}
