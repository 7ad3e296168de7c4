//! The WGSL kernel files and naga's analysis of which bindings each entry point uses.

use std::collections::HashMap;

/// The kernel files, each compiled after `common.wgsl`.
pub const SHADERS: &[(&str, &str)] = &[
    ("linear", include_str!("../../../shaders/linear.wgsl")),
    ("tensor", include_str!("../../../shaders/tensor.wgsl")),
    ("policy", include_str!("../../../shaders/policy.wgsl")),
    ("softmax", include_str!("../../../shaders/softmax.wgsl")),
    ("optim", include_str!("../../../shaders/optim.wgsl")),
    ("random", include_str!("../../../shaders/random.wgsl")),
];

/// The parameter block every kernel shares (`common.wgsl`).
pub const COMMON: &str = include_str!("../../../shaders/common.wgsl");

/// The full WGSL source of kernel file `name`.
pub fn shader_source(name: &str) -> Option<String> {
    SHADERS.iter().find(|(n, _)| *n == name).map(|(_, src)| format!("{COMMON}\n{src}"))
}

/// The fields of [`Params`] in order with their WGSL types, as `common.wgsl` declares them (a test
/// holds the shader to this list, and the build holds the struct's size to it).
pub const PARAMS_FIELDS: &[(&str, &str)] = &[
    ("p", "u32"),
    ("rows", "u32"),
    ("cols", "u32"),
    ("k", "u32"),
    ("a", "u32"),
    ("b", "u32"),
    ("c", "u32"),
    ("d", "u32"),
    ("f0", "f32"),
    ("f1", "f32"),
    ("f2", "f32"),
    ("f3", "f32"),
    ("e", "u32"),
    ("f", "u32"),
    ("g", "u32"),
    ("h", "u32"),
];

const _: () = assert!(std::mem::size_of::<Params>() == 4 * PARAMS_FIELDS.len());

#[repr(C)]
#[derive(Debug, Clone, Copy, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub(crate) struct Params {
    pub p: u32,
    pub rows: u32,
    pub cols: u32,
    pub k: u32,
    pub a: u32,
    pub b: u32,
    pub c: u32,
    pub d: u32,
    pub f0: f32,
    pub f1: f32,
    pub f2: f32,
    pub f3: f32,
    pub e: u32,
    pub f: u32,
    pub g: u32,
    pub h: u32,
}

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
