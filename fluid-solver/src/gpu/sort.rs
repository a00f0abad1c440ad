//! Cell lists on the GPU: `cell_index.wgsl` (cell of each particle + atomic counts), `prefix_sum.wgsl`
//! (exclusive scan of the counts into cell starts, multi-level), `scatter.wgsl` (slots by atomic
//! cursor, then a per-cell sort by particle index, which makes the order equal to
//! `sph_core::grid::CellGrid`'s stable counting sort; the identity after a reorder) and
//! `reorder.wgsl` (the fluid arrays permuted into cell order).

use super::shaders::module;
use super::stage::{Stage, WG};
use super::Buffers;

/// The buffers one set of cell lists works on.
pub(crate) struct ListBufs<'a> {
    /// The parameters (`n_fluid` is the count of particles sorted).
    pub prm: &'a wgpu::Buffer,
    pub pos: &'a wgpu::Buffer,
    pub cell_of: &'a wgpu::Buffer,
    pub cell_start: &'a wgpu::Buffer,
    pub cursor: &'a wgpu::Buffer,
    pub sorted: &'a wgpu::Buffer,
    pub scan_levels: &'a [wgpu::Buffer],
    pub scan_params: &'a [wgpu::Buffer],
    pub scan_top: &'a wgpu::Buffer,
}

/// The stages that build one set of cell lists (no reorder).
pub(crate) struct CellLists {
    pub cell_index: Stage,
    /// Block scans, level 0 (the cell counts) up.
    pub scan: Vec<Stage>,
    /// Offset additions, level 0 up to the level below the top.
    pub add: Vec<Stage>,
    pub scatter: Stage,
    pub cell_sort: Stage,
}

impl CellLists {
    pub fn new(dev: &wgpu::Device, b: &ListBufs<'_>) -> Self {
        let ci = module(dev, "cell_index");
        let cell_index = Stage::new(
            dev,
            &ci,
            "main",
            WG,
            &[(0, b.prm), (1, b.pos), (2, b.cell_of), (3, b.cell_start)],
        );
        let ps = module(dev, "prefix_sum");
        let levels: Vec<&wgpu::Buffer> = std::iter::once(b.cell_start)
            .chain(b.scan_levels.iter())
            .collect();
        let mut scan = Vec::new();
        let mut add = Vec::new();
        for l in 0..levels.len() {
            let sums = levels.get(l + 1).copied().unwrap_or(b.scan_top);
            let bind = [(0, &b.scan_params[l]), (1, levels[l]), (2, sums)];
            scan.push(Stage::new(dev, &ps, "scan_blocks", 256, &bind));
            if l + 1 < levels.len() {
                add.push(Stage::new(dev, &ps, "add_offsets", 256, &bind));
            }
        }
        let sc = module(dev, "scatter");
        let scatter = Stage::new(
            dev,
            &sc,
            "scatter",
            WG,
            &[
                (0, b.prm),
                (1, b.cell_of),
                (2, b.cell_start),
                (3, b.cursor),
                (4, b.sorted),
            ],
        );
        let cell_sort = Stage::new(
            dev,
            &sc,
            "cell_sort",
            WG,
            &[(0, b.prm), (2, b.cell_start), (4, b.sorted)],
        );
        Self {
            cell_index,
            scan,
            add,
            scatter,
            cell_sort,
        }
    }

    /// Encodes the lists of `n` particles over `ncells` cells (`scan_sizes` the prefix sum's levels);
    /// `cell_start` and `cursor` must be cleared before, outside the pass.
    pub fn dispatch(
        &self,
        pass: &mut wgpu::ComputePass<'_>,
        n: usize,
        ncells: usize,
        scan_sizes: &[usize],
    ) {
        self.cell_index.dispatch(pass, n);
        for (stage, &m) in self.scan.iter().zip(scan_sizes) {
            stage.dispatch(pass, m);
        }
        for (stage, &m) in self.add.iter().zip(scan_sizes).rev() {
            stage.dispatch(pass, m);
        }
        self.scatter.dispatch(pass, n);
        self.cell_sort.dispatch(pass, ncells);
    }
}

/// The fluid's sort: its cell lists, the reorder and the identity after it.
pub(crate) struct Sort {
    pub lists: CellLists,
    pub identity: Stage,
    pub permute: Stage,
}

impl Sort {
    pub fn new(dev: &wgpu::Device, b: &Buffers) -> Self {
        let lists = CellLists::new(
            dev,
            &ListBufs {
                prm: &b.prm,
                pos: &b.pos,
                cell_of: &b.cell_of,
                cell_start: &b.cell_start,
                cursor: &b.cursor,
                sorted: &b.sorted,
                scan_levels: &b.scan_levels,
                scan_params: &b.scan_params,
                scan_top: &b.scan_top,
            },
        );
        let sc = module(dev, "scatter");
        let identity = Stage::new(dev, &sc, "identity", WG, &[(0, &b.prm), (4, &b.sorted)]);
        let ro = module(dev, "reorder");
        let s = &b.scratch;
        let permute = Stage::new(
            dev,
            &ro,
            "main",
            WG,
            &[
                (0, &b.prm),
                (1, &b.sorted),
                (2, &b.pos),
                (3, &b.vel),
                (4, &b.acc),
                (5, &b.rho),
                (6, &b.drho),
                (7, &b.p),
                (8, &b.id),
                (9, &s[0]),
                (10, &s[1]),
                (11, &s[2]),
                (12, &s[3]),
                (13, &s[4]),
                (14, &s[5]),
                (15, &s[6]),
            ],
        );
        Self {
            lists,
            identity,
            permute,
        }
    }
}
