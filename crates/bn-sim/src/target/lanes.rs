//! The targets of several trials stepped together: nonholonomic ones as a
//! structure of arrays (one law, [`NonholonomicLanes`]), any other model one
//! by one.

#![allow(
    clippy::needless_range_loop,
    reason = "lane loops index several arrays in step, which is what vectorises"
)]

use alloc::vec::Vec;

use super::{Nonholonomic, NonholonomicLanes, Target};

/// The lanes' targets: nonholonomic ones as a structure of arrays, any
/// other model one by one.
#[allow(
    clippy::large_enum_variant,
    reason = "one per lane group, on the stack; boxing would add a load to every step"
)]
#[derive(Debug, Clone)]
pub(crate) enum TargetLanes<const N: usize> {
    Nonholonomic(NonholonomicLanes<N>),
    Each([Target; N]),
}

impl<const N: usize> TargetLanes<N> {
    pub(crate) fn new(each: [Target; N]) -> Self {
        let nonholonomic: Vec<&Nonholonomic> = each
            .iter()
            .filter_map(|t| match t {
                Target::Nonholonomic(n) => Some(n),
                _ => None,
            })
            .collect();
        // All lanes nonholonomic (a scenario has one target model).
        let soa = <[&Nonholonomic; N]>::try_from(nonholonomic)
            .ok()
            .and_then(NonholonomicLanes::new);
        match soa {
            Some(soa) => Self::Nonholonomic(soa),
            None => Self::Each(each),
        }
    }

    /// Positions and velocities at the current step.
    #[inline(always)]
    pub(crate) fn state(
        &self,
        tx: &mut [f64; N],
        ty: &mut [f64; N],
        tvx: &mut [f64; N],
        tvy: &mut [f64; N],
    ) {
        match self {
            Self::Nonholonomic(soa) => soa.state(tx, ty, tvx, tvy),
            Self::Each(targets) => {
                for l in 0..N {
                    let p = targets[l].position();
                    let v = targets[l].velocity();
                    tx[l] = p.x;
                    ty[l] = p.y;
                    tvx[l] = v.x;
                    tvy[l] = v.y;
                }
            }
        }
    }

    #[inline(always)]
    pub(crate) fn advance(&mut self) {
        match self {
            Self::Nonholonomic(soa) => soa.advance(),
            Self::Each(targets) => {
                for t in targets {
                    t.advance();
                }
            }
        }
    }
}
