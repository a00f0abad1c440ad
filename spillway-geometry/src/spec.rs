//! The shape keys of a case: one vocabulary for fluid blocks, walls and solid blocks.
//!
//! A body's table holds `shape` (default `"box"`) and that shape's keys; [`shape_schema!`] declares a
//! table with these keys before its own (a wall adds `kind`, `layers`, `open`), so every body reads the
//! same words. Every key is documented in `cases/README.md` ("Shapes").

use serde::{Deserialize, Serialize};

/// The kinds of shape.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ShapeKind {
    /// Axis-aligned box `[min, max]` (2D and 3D; the default).
    Box,
    /// Disc of `radius` about `center` (2D).
    Circle,
    /// Ball of `radius` about `center` (3D).
    Sphere,
    /// Cylinder of `radius` whose axis runs from `start` to `end` (3D, any axis; flat ends).
    Cylinder,
    /// Polygon: the vertices `points`, or read from `file` (2D).
    Polygon,
    /// Closed triangulated surface read from `file`: STL, ASCII or binary (3D).
    Mesh,
}

impl ShapeKind {
    /// The name a case uses.
    pub fn name(self) -> &'static str {
        match self {
            ShapeKind::Box => "box",
            ShapeKind::Circle => "circle",
            ShapeKind::Sphere => "sphere",
            ShapeKind::Cylinder => "cylinder",
            ShapeKind::Polygon => "polygon",
            ShapeKind::Mesh => "mesh",
        }
    }
}

/// Declares a body's table: the shape keys first (`shape`, `min`, `max`, `center`, `radius`, `start`,
/// `end`, `points`, `file`, `scale`, `translate`, `anchor`, `subtract`), then the body's own, with
/// `#[serde(deny_unknown_fields)]` and [`HasShape`](crate::HasShape).
#[macro_export]
macro_rules! shape_schema {
    (
        $(#[$meta:meta])*
        pub struct $name:ident {
            $( $(#[$fmeta:meta])* pub $field:ident : $ty:ty, )*
        }
    ) => {
        $(#[$meta])*
        #[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
        #[serde(deny_unknown_fields)]
        pub struct $name {
            /// `"box"` (default), `"circle"` (2D), `"sphere"` (3D), `"cylinder"` (3D), `"polygon"`
            /// (2D) or `"mesh"` (3D, an STL file).
            pub shape: Option<$crate::ShapeKind>,
            /// Box: lower corner, m.
            pub min: Option<Vec<f64>>,
            /// Box: upper corner, m.
            pub max: Option<Vec<f64>>,
            /// Circle, sphere: centre, m.
            pub center: Option<Vec<f64>>,
            /// Circle, sphere, cylinder: radius, m.
            pub radius: Option<f64>,
            /// Cylinder: the centre of one end, m.
            pub start: Option<Vec<f64>>,
            /// Cylinder: the centre of the other end, m.
            pub end: Option<Vec<f64>>,
            /// Polygon: the vertices in order, m (the closing edge back to the first is implied).
            pub points: Option<Vec<Vec<f64>>>,
            /// Polygon: a text file of vertices (`x y` per line; `#` comments; spaces, commas or
            /// semicolons between); mesh: an STL file. Relative to the case file.
            pub file: Option<String>,
            /// Polygon file, mesh: factor applied to the file's coordinates (default 1; 0.001 for a
            /// file in millimetres).
            pub scale: Option<f64>,
            /// Polygon file, mesh: offset added after scaling, m (default 0).
            pub translate: Option<Vec<f64>>,
            /// A point of the particle lattice's offset: sites lie at `anchor + (i + 1/2) dx` (default:
            /// a box's `min`, the origin for other shapes). Shapes with the same anchor share one
            /// lattice, so an obstacle and the water around it fit without a gap or an overlap.
            pub anchor: Option<Vec<f64>>,
            /// Shapes removed from this one (water around an obstacle; a container opened by a box).
            pub subtract: Option<Vec<$crate::ShapeSpec>>,
            $( $(#[$fmeta])* pub $field: $ty, )*
        }

        impl $crate::HasShape for $name {
            fn shape_spec(&self) -> $crate::ShapeSpec {
                $crate::ShapeSpec {
                    shape: self.shape,
                    min: self.min.clone(),
                    max: self.max.clone(),
                    center: self.center.clone(),
                    radius: self.radius,
                    start: self.start.clone(),
                    end: self.end.clone(),
                    points: self.points.clone(),
                    file: self.file.clone(),
                    scale: self.scale,
                    translate: self.translate.clone(),
                    anchor: self.anchor.clone(),
                    subtract: self.subtract.clone(),
                }
            }
        }
    };
}

shape_schema! {
    /// A shape: a fluid block, a solid block, or one removed from another (`subtract`).
    pub struct ShapeSpec {}
}

impl ShapeSpec {
    /// The box `[min, max]`.
    pub fn boxed(min: Vec<f64>, max: Vec<f64>) -> Self {
        Self {
            min: Some(min),
            max: Some(max),
            ..Self::default()
        }
    }

    /// `(min, max)` if this is a plain box (no `subtract`) with both corners given.
    pub fn as_box(&self) -> Option<(&[f64], &[f64])> {
        let plain = matches!(self.shape, None | Some(ShapeKind::Box))
            && self.subtract.as_deref().unwrap_or_default().is_empty();
        match (plain, &self.min, &self.max) {
            (true, Some(a), Some(b)) => Some((a, b)),
            _ => None,
        }
    }
}

/// A table that holds the shape keys.
pub trait HasShape {
    /// Its shape keys alone.
    fn shape_spec(&self) -> ShapeSpec;
}
