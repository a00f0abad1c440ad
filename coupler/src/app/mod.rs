//! The `coupler` binary's parts: the coupled case (`case`), the participant programs (`spawn`), the
//! run (`drive`), what can go wrong and the clean ending (`faults`), the outputs (`outputs`), and the
//! interface benchmark (`bench`).

pub mod bench;
pub mod case;
pub mod checkpoint;
pub mod compare;
pub mod drive;
pub mod faults;
pub mod implicit;
pub mod outputs;
pub mod spawn;
