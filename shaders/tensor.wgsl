// Data movement and a scalar added: each kernel its own parameter block and operands.

struct CopyColsParams {
    // Rows over all runs.
    rows: u32,
    // Columns of dst, and how many are copied from src.
    dst_cols: u32,
    len: u32,
    // The first column written in dst and read in src, and src's columns.
    dst_start: u32,
    src_start: u32,
    src_cols: u32,
}

@group(0) @binding(0) var<uniform> copy_cols_params: CopyColsParams;
@group(0) @binding(1) var<storage, read> src: array<f32>;
@group(0) @binding(5) var<storage, read_write> dst: array<f32>;

// dst[row, dst_start + j] = src[row, src_start + j] for j < len.
@compute @workgroup_size(256)
fn copy_cols(@builtin(global_invocation_id) g: vec3<u32>) {
    let s = copy_cols_params;
    let i = flat(g);
    if (i >= s.rows * s.len) {
        return;
    }
    let row = i / s.len;
    let j = i % s.len;
    dst[row * s.dst_cols + s.dst_start + j] = src[row * s.src_cols + s.src_start + j];
}

struct ConcatParams {
    rows: u32,
    dst_cols: u32,
    // The first column of dst written.
    dst_start: u32,
    // The columns of part0..part3 (0: a part not given).
    width0: u32,
    width1: u32,
    width2: u32,
    width3: u32,
    // The result is written this many times along the run axis (copy c at rows c·rows..).
    copies: u32,
}

@group(0) @binding(0) var<uniform> concat_params: ConcatParams;
@group(0) @binding(1) var<storage, read> part0: array<f32>;
@group(0) @binding(2) var<storage, read> part1: array<f32>;
@group(0) @binding(3) var<storage, read> part2: array<f32>;
@group(0) @binding(4) var<storage, read> part3: array<f32>;

// Up to four tensors side by side into columns dst_start.. of dst.
@compute @workgroup_size(256)
fn concat(@builtin(global_invocation_id) g: vec3<u32>) {
    let s = concat_params;
    let i = flat(g);
    let w0 = s.width0;
    let w1 = s.width1;
    let w2 = s.width2;
    let w3 = s.width3;
    let width = w0 + w1 + w2 + w3;
    if (i >= s.rows * width) {
        return;
    }
    let row = i / width;
    let j = i % width;
    var v: f32;
    if (j < w0) {
        v = part0[row * w0 + j];
    } else if (j < w0 + w1) {
        v = part1[row * w1 + j - w0];
    } else if (j < w0 + w1 + w2) {
        v = part2[row * w2 + j - w0 - w1];
    } else {
        v = part3[row * w3 + j - w0 - w1 - w2];
    }
    for (var copy = 0u; copy < s.copies; copy++) {
        dst[(copy * s.rows + row) * s.dst_cols + s.dst_start + j] = v;
    }
}

struct StackOneHotParams {
    // Rows per stack.
    rows: u32,
    // dst's columns: a stack's columns, then the one-hot's.
    dst_cols: u32,
    stack_cols: u32,
    stacks: u32,
    // The first element of dst written.
    dst_start: u32,
}

@group(0) @binding(0) var<uniform> stack_params: StackOneHotParams;
@group(0) @binding(1) var<storage, read> stack0: array<f32>;
@group(0) @binding(2) var<storage, read> stack1: array<f32>;
@group(0) @binding(3) var<storage, read> stack2: array<f32>;
@group(0) @binding(4) var<storage, read> stack_labels: array<f32>;

// Up to three stacks, each beside the one-hot of the labels, one stack after another along the
// run axis.
@compute @workgroup_size(256)
fn stack_one_hot(@builtin(global_invocation_id) g: vec3<u32>) {
    let s = stack_params;
    let i = flat(g);
    let per_stack = s.rows * s.dst_cols;
    if (i >= s.stacks * per_stack) {
        return;
    }
    let stack = i / per_stack;
    let row = (i % per_stack) / s.dst_cols;
    let j = i % s.dst_cols;
    let at = row * s.stack_cols + j;
    var v: f32;
    if (j >= s.stack_cols) {
        v = select(0.0, 1.0, u32(stack_labels[row]) == j - s.stack_cols);
    } else if (stack == 0u) {
        v = stack0[at];
    } else if (stack == 1u) {
        v = stack1[at];
    } else {
        v = stack2[at];
    }
    dst[s.dst_start + i] = v;
}

struct RowsParams {
    rows: u32,
    cols: u32,
}

@group(0) @binding(0) var<uniform> rows_params: RowsParams;
@group(0) @binding(2) var<storage, read> index: array<f32>;

// Gather rows: dst[i, :] = src[index[i], :]; rows = indices, cols = width.
@compute @workgroup_size(256)
fn gather(@builtin(global_invocation_id) g: vec3<u32>) {
    let s = rows_params;
    let i = flat(g);
    if (i >= s.rows * s.cols) {
        return;
    }
    let row = i / s.cols;
    let j = i % s.cols;
    dst[i] = src[u32(index[row]) * s.cols + j];
}

// One-hot rows of `cols` columns from the labels in src, one per row.
@compute @workgroup_size(256)
fn one_hot(@builtin(global_invocation_id) g: vec3<u32>) {
    let s = rows_params;
    let i = flat(g);
    if (i >= s.rows * s.cols) {
        return;
    }
    dst[i] = select(0.0, 1.0, u32(src[i / s.cols]) == i % s.cols);
}

struct SumGroupsParams {
    // Elements of dst, and its columns.
    len: u32,
    cols: u32,
    // How many groups of runs are summed, and the elements of src per group.
    groups: u32,
    group_len: u32,
    // The first column read of each src row, and src's columns.
    src_start: u32,
    src_cols: u32,
}

@group(0) @binding(0) var<uniform> sum_params: SumGroupsParams;

// dst[row, j] = Σ_g src[g·group_len + row·src_cols + src_start + j].
@compute @workgroup_size(256)
fn sum_groups(@builtin(global_invocation_id) g: vec3<u32>) {
    let s = sum_params;
    let i = flat(g);
    if (i >= s.len) {
        return;
    }
    let at = i / s.cols * s.src_cols + s.src_start + i % s.cols;
    var total = 0.0;
    for (var grp = 0u; grp < s.groups; grp++) {
        total += src[grp * s.group_len + at];
    }
    dst[i] = total;
}

struct AddScalarParams {
    len: u32,
    value: f32,
}

@group(0) @binding(0) var<uniform> add_params: AddScalarParams;

// dst = src + value.
@compute @workgroup_size(256)
fn add_scalar(@builtin(global_invocation_id) g: vec3<u32>) {
    let i = flat(g);
    if (i >= add_params.len) {
        return;
    }
    dst[i] = src[i] + add_params.value;
}
