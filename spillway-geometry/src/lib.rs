//! Shapes for Spillway's bodies: one vocabulary for fluid blocks, walls and solid blocks, in 2D and 3D.
//!
//! A case names a shape with `shape = "box" | "circle" | "sphere" | "cylinder" | "polygon" | "mesh"`
//! and that shape's keys ([`spec`]); [`resolve`] turns the keys into a [`Shape`] with located errors
//! (a key the shape does not take, a self-intersecting polygon, an STL that is not closed), reading
//! polygon and STL files; [`fill`] puts a shape on the particle lattice, filled or as wall layers
//! outside its surface. The inside tests and distances of polygons and meshes are parry's.

pub mod fill;
pub mod motion;
pub mod resolve;
pub mod shape;
pub mod spec;

pub use fill::{estimate_fill, estimate_shell, fill, lattice_sites, shell, shell_holds};
pub use motion::{resolve_motion, Motion, MotionSpec, MoveKind, MoveSpec, Pose};
pub use resolve::resolve;
pub use shape::{Primitive, Shape, P3};
pub use spec::{HasShape, ShapeKind, ShapeSpec};

/// What one body's shape produced, for `check`.
#[derive(Clone, Debug)]
pub struct Produced {
    /// The body's key (`fluid.walls[1]`).
    pub key: String,
    /// The shape, in words.
    pub shape: String,
    /// `filled` or `N layers outside`.
    pub how: String,
    /// Lattice sites made.
    pub count: usize,
    /// The shape's own area / volume (filled bodies whose measure has a closed form).
    pub measure: Option<f64>,
    /// `dx^dim`: the measure a site stands for.
    pub cell: f64,
}

impl std::fmt::Display for Produced {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}: {} ({}): {} particles",
            self.key, self.shape, self.how, self.count
        )?;
        if let Some(m) = self.measure {
            let filled = self.count as f64 * self.cell;
            write!(
                f,
                ", {filled:.6e} filled against the shape's {m:.6e} ({:+.2}%)",
                100.0 * (filled - m) / m
            )?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests;
