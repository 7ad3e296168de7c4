//! What runs leave, read back: the results table (`table`), the figures (`plot`), the frames and
//! videos of skills (`render`), the skills played again for evaluation (`eval`), and the paper's
//! published runs read as runs (`published`), to stand beside ours in each.

pub mod eval;
pub mod plot;
pub mod published;
pub mod render;
pub mod table;
