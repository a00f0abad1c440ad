//! Output writers shared by the solvers: VTK `.vtu` point clouds with a `.pvd` index, probe CSV files,
//! reference data with error metrics, PNG plots and progress reporting.
//!
//! Every file that a reader may open while a run goes on (the `.pvd`, `summary.json`) is written to a
//! temporary name and renamed, so it is always complete.

pub mod atomic;
pub mod checkpoint;
pub mod frame;
pub mod plot;
pub mod probes_csv;
pub mod progress;
pub mod pvd;
pub mod reference;
pub mod vtu;
