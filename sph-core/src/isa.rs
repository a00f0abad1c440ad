//! The instruction set the hot loops run on, chosen at run time.
//!
//! A release build targets the baseline x86-64 (SSE2), so that it runs on every x86-64 machine. The
//! CPU fluid's density and force passes run faster with the x86-64-v3 level (AVX2, FMA, BMI1/2,
//! LZCNT, POPCNT: 256-bit vectors, three-operand instructions), which nearly every machine made since
//! 2015 has; the SPH solid's f64 2x2 arithmetic gains nothing from it and does not use it. [`fast`]
//! runs a closure compiled for that level where the processor has it, and the baseline code elsewhere
//! (pulp's `V3`, which checks the processor once and holds the only `unsafe` of the call).
//!
//! **The two paths give the same bits.** Rust never fuses a multiply and an add on its own and never
//! reorders a floating-point sum, so a wider instruction set changes how the arithmetic is scheduled,
//! not its result: vectorised loops compute the same operations lane by lane, square roots are
//! correctly rounded either way. The fluid's tests check it on a whole evaluation
//! (`cpu::stability_tests::isa_paths_agree_to_the_bit`).
//!
//! `SPILLWAY_ISA=baseline` in the environment forces the baseline path (to compare the two, or on a
//! machine where the detection is wrong); any other value, or none, lets the processor decide.

use std::sync::atomic::{AtomicU8, Ordering};

/// 0: not yet read; 1: the processor decides; 2: the baseline is forced.
static CHOICE: AtomicU8 = AtomicU8::new(0);

/// Whether the baseline path is forced (`SPILLWAY_ISA=baseline`, or [`force_baseline`]).
fn baseline_forced() -> bool {
    match CHOICE.load(Ordering::Relaxed) {
        1 => false,
        2 => true,
        _ => {
            let forced = std::env::var("SPILLWAY_ISA").is_ok_and(|v| v == "baseline");
            CHOICE.store(if forced { 2 } else { 1 }, Ordering::Relaxed);
            forced
        }
    }
}

/// Forces the baseline path (`true`) or gives the choice back to the processor (`false`), for every
/// thread; for tests and benchmarks that compare the two paths.
pub fn force_baseline(forced: bool) {
    CHOICE.store(if forced { 2 } else { 1 }, Ordering::Relaxed);
}

/// The x86-64-v3 token where the processor has the level and the baseline is not forced: the one
/// choice [`fast`] and [`active`] both read.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn v3() -> Option<pulp::x86::V3> {
    if baseline_forced() {
        None
    } else {
        pulp::x86::V3::try_new()
    }
}

/// The instruction set [`fast`] runs on at this moment: `"x86-64-v3"` or `"baseline"`.
pub fn active() -> &'static str {
    #[cfg(target_arch = "x86_64")]
    if v3().is_some() {
        return "x86-64-v3";
    }
    "baseline"
}

/// Runs `f` compiled for x86-64-v3 where the processor has it (and the baseline is not forced),
/// otherwise as built. Everything `f` inlines is compiled for the level; a call `f` does not inline
/// runs as built. Wrap the body of a parallel loop's closure (one call per chunk), not the loop:
/// rayon's workers run the closures, and a closure is compiled where it is written.
#[inline(always)]
pub fn fast<R>(f: impl FnOnce() -> R) -> R {
    fast_with(
        #[inline(always)]
        |_| f(),
    )
}

/// The instruction set a [`fast_with`] closure runs on, for the loops written out for it (the
/// neighbour filter of [`crate::filter::SortedView::filter`]); `Copy`, pass it down.
#[derive(Clone, Copy, Debug)]
pub struct Simd {
    #[cfg(target_arch = "x86_64")]
    pub(crate) v3: Option<pulp::x86::V3>,
}

impl Simd {
    /// The baseline: every loop written for the level takes its scalar form.
    pub fn baseline() -> Self {
        Self {
            #[cfg(target_arch = "x86_64")]
            v3: None,
        }
    }
}

/// [`fast`], handing `f` the level it runs on.
#[inline(always)]
pub fn fast_with<R>(f: impl FnOnce(Simd) -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    if let Some(v3) = v3() {
        return v3.vectorize(
            #[inline(always)]
            move || f(Simd { v3: Some(v3) }),
        );
    }
    f(Simd::baseline())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A reduction and an elementwise loop of the kind the particle loops hold give the same bits on
    /// both paths (the module's claim, on the smallest example; the fluid checks a whole evaluation).
    #[test]
    fn both_paths_give_the_same_bits() {
        let x: Vec<f32> = (0..1000).map(|i| (i as f32 * 0.37).sin() * 1.3).collect();
        let run = || {
            fast(|| {
                let w: Vec<f32> = x
                    .iter()
                    .map(|&r| {
                        let q = (r * r).sqrt() * 0.5;
                        let t = (1.0 - q).max(0.0);
                        t * t * t * t * (1.0 + 4.0 * q)
                    })
                    .collect();
                let s = w.iter().fold(0.0f32, |s, &v| s + v);
                (w, s)
            })
        };
        force_baseline(true);
        let (wb, sb) = run();
        force_baseline(false);
        let (wf, sf) = run();
        assert_eq!(sb.to_bits(), sf.to_bits());
        assert!(wb.iter().zip(&wf).all(|(a, b)| a.to_bits() == b.to_bits()));
    }
}
