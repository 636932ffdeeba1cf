//! One precision for the whole engine: change it here and nowhere else.

pub type Real = f64;
pub type Vector = glam::DVec3;

/// Symmetric or not, the stress tensor is kept as a full row-major 3x3 array.
pub type Tensor = [[Real; 3]; 3];

pub const ZERO_TENSOR: Tensor = [[0.0; 3]; 3];
