//! bearing-nav's estimators on a Cortex-M4F, under QEMU (`mps2-an386`).
//!
//! The paper's windowed LSTM (the shipped `weights/lstm-h64.safetensors`, or
//! the file in `BN_FIRMWARE_WEIGHTS`, compiled in as `static` arrays by
//! `build.rs`; working memory one stack array), Sui 2024, Deghat 2014 and
//! every Bayesian filter of `bn_estimators::filter` (EKF, UKF, MP-EKF, PLKF,
//! BC-PLKF, IMM, the 1000-particle filter and the model-matched nonholonomic
//! EKF, default configurations) run over the observations of a closed-loop
//! trial recorded on the host (trial 0 of Table I with the embedded model in
//! the loop, see `build.rs`), and bearing-nav's control law
//! (`bn_control::ExactOrbitController`, `Gains::PAPER`) turns the
//! nonholonomic EKF's estimate into a velocity command. The
//! information-seeking stand-off law (`bn_control::StandoffController`,
//! `StandoffLaw::Info(InfoSeeking::default())`, behind the target) runs on
//! the same estimate every step, timed only: its command is not printed.
//! One agent's distributed CV EKF in a team of three
//! (`FusedEstimator::step_fused` with its own bearing and two team-mates'
//! of the synthetic scene's target 0) is timed only as well.
//! The multi-target trackers (`bn_estimators::tracker::Tracker`, default
//! `TrackerParams` with GNN and with JPDA association) are timed only too:
//! each step they take one scan of a synthetic three-target scene
//! generated on the device (`scene.rs`: three targets' bearings and two
//! clutter bearings), after [`SCENE_WARM_UP`] untimed steps, and print
//! nothing but their timings and the number of tracks they held.
//! Each step prints one line over semihosting:
//!
//! ```text
//! step lstm_dx lstm_dy lstm_vx lstm_vy sui_dx … deghat_dx deghat_dy ekf_dx … pf_vy nh_ekf_dx … nh_ekf_vy exact_orbit_ux exact_orbit_uy
//! ```
//!
//! with every float in full precision (`{:?}`), which `run.sh` compares with
//! the host's `cargo run --release --example firmware_golden` (the closed
//! loop's own LSTM estimates, and the other estimators on the same
//! observations). Lines that
//! start with `#` are comments (FLOPs, cycle counts). No heap, no `alloc`.

#![no_std]
#![no_main]

use bn_control::{
    ControlInput, Controller, ExactOrbitController, Gains, InfoSeeking, StandoffController,
    StandoffGeometry, StandoffLaw,
};
use bn_estimators::filter::{
    Ekf, FilterConfig, FusedEstimator, Imm, ImmParams, MpEkf, NonholonomicEkf, NonholonomicParams,
    ParticleFilter, ParticleParams, Plkf, TeamBearing, Ukf, UnscentedParams,
};
use bn_estimators::lstm::{Frame, LstmModel, ModelConfig, Normalization, PartialWindows};
use bn_estimators::math::Vec2;
use bn_estimators::tracker::{Association, Scan, Tracker, TrackerParams};
use bn_estimators::{Deghat, Estimate, Estimator, EstimatorError, Observation, Sui, WindowedLstm};
use cortex_m::peripheral::syst::SystClkSource;
use cortex_m::peripheral::{DWT, SYST};
use cortex_m_rt::{ExceptionFrame, entry, exception};
use cortex_m_semihosting::{debug, hprintln};
use panic_semihosting as _;

/// The compiled-in model and observations (see `build.rs`).
mod fixture {
    use super::{Frame, ModelConfig, Normalization, PartialWindows};
    include!(concat!(env!("OUT_DIR"), "/model.rs"));
}

use fixture::{HIDDEN_SIZE, HORIZON};

mod scene;

/// Peak stack use, from cortex-m-rt's `paint-stack` feature: at reset the
/// whole stack region (`_stack_end` .. `_stack_start`, here all RAM above
/// `.bss`) is filled with `STACK_PAINT_VALUE`; the deepest word no longer
/// holding it marks how far the stack has grown.
#[allow(unsafe_code)] // reading the linker-defined stack region
mod stack {
    use cortex_m_rt::STACK_PAINT_VALUE;

    unsafe extern "C" {
        static _stack_end: u32;
        static _stack_start: u32;
    }

    /// Bytes of stack used so far (the high-water mark).
    pub fn peak_bytes() -> usize {
        let bottom = (&raw const _stack_end).cast::<u32>();
        let top = (&raw const _stack_start) as usize;
        let mut p = bottom;
        while (p as usize) < top {
            // SAFETY: `p` lies in `_stack_end .. _stack_start`, RAM that
            // cortex-m-rt painted at reset and that stays mapped; a volatile
            // read of a word there has no side effects.
            if unsafe { p.read_volatile() } != STACK_PAINT_VALUE {
                break;
            }
            // SAFETY: still within (or one past) the same region.
            p = unsafe { p.add(1) };
        }
        top - p as usize
    }
}

/// The output columns after `step` (the host's `firmware_golden` prints the
/// same header).
const COLUMNS: &str = " lstm_dx lstm_dy lstm_vx lstm_vy sui_dx sui_dy sui_vx sui_vy deghat_dx deghat_dy \
ekf_dx ekf_dy ekf_vx ekf_vy ukf_dx ukf_dy ukf_vx ukf_vy mp_ekf_dx mp_ekf_dy mp_ekf_vx mp_ekf_vy \
plkf_dx plkf_dy plkf_vx plkf_vy bc_plkf_dx bc_plkf_dy bc_plkf_vx bc_plkf_vy \
imm_dx imm_dy imm_vx imm_vy pf_dx pf_dy pf_vx pf_vy nh_ekf_dx nh_ekf_dy nh_ekf_vx nh_ekf_vy \
exact_orbit_ux exact_orbit_uy";

/// `f32` elements of working memory the windowed LSTM needs.
const BUFFER_LEN: usize =
    WindowedLstm::<&'static [f32], &'static mut [f32]>::buffer_len(HIDDEN_SIZE, HORIZON);

/// Cycles spent in one estimator's updates.
#[derive(Clone, Copy)]
struct Cycles {
    total: u64,
    count: u32,
    min: u32,
    max: u32,
}

impl Cycles {
    const fn new() -> Self {
        Self {
            total: 0,
            count: 0,
            min: u32::MAX,
            max: 0,
        }
    }

    fn add(&mut self, cycles: u32) {
        self.total += u64::from(cycles);
        self.count += 1;
        self.min = self.min.min(cycles);
        self.max = self.max.max(cycles);
    }

    fn print(&self, what: &str, name: &str) {
        if self.count > 0 {
            hprintln!(
                "# {} {} updates={} mean={} min={} max={}",
                what,
                name,
                self.count,
                self.total / u64::from(self.count),
                self.min,
                self.max
            );
        }
    }
}

/// DWT cycles (on hardware) and SysTick ticks (also under QEMU, where
/// `-icount` ties them to the instruction count) of one estimator.
#[derive(Clone, Copy)]
struct Timing {
    cycles: Cycles,
    ticks: Cycles,
}

impl Timing {
    const fn new() -> Self {
        Self {
            cycles: Cycles::new(),
            ticks: Cycles::new(),
        }
    }
}

/// SysTick's 24-bit reload: it counts down from here and wraps.
const SYSTICK_RELOAD: u32 = 0x00FF_FFFF;

/// Marker functions that open and close an estimator's span in QEMU's
/// execution trace (`-d exec` names the function of every executed block):
/// `cycle_model.py` charges every block executed between `mark::<name>()`
/// and `mark::end()` to that estimator. Each returns its own constant
/// through `black_box`, so that none is removed or folded into another.
mod mark {
    /// Opens the LSTM's span (full windows).
    #[inline(never)]
    pub fn lstm() -> u32 {
        core::hint::black_box(1)
    }
    /// Opens the LSTM's span while its window fills.
    #[inline(never)]
    pub fn lstm_filling() -> u32 {
        core::hint::black_box(2)
    }
    /// Opens Sui 2024's span.
    #[inline(never)]
    pub fn sui() -> u32 {
        core::hint::black_box(3)
    }
    /// Opens Deghat 2014's span.
    #[inline(never)]
    pub fn deghat() -> u32 {
        core::hint::black_box(4)
    }
    /// Opens the EKF's span.
    #[inline(never)]
    pub fn ekf() -> u32 {
        core::hint::black_box(5)
    }
    /// Opens the UKF's span.
    #[inline(never)]
    pub fn ukf() -> u32 {
        core::hint::black_box(6)
    }
    /// Opens the MP-EKF's span.
    #[inline(never)]
    pub fn mp_ekf() -> u32 {
        core::hint::black_box(7)
    }
    /// Opens the PLKF's span.
    #[inline(never)]
    pub fn plkf() -> u32 {
        core::hint::black_box(8)
    }
    /// Opens the BC-PLKF's span.
    #[inline(never)]
    pub fn bc_plkf() -> u32 {
        core::hint::black_box(9)
    }
    /// Opens the IMM's span.
    #[inline(never)]
    pub fn imm() -> u32 {
        core::hint::black_box(10)
    }
    /// Opens the particle filter's span.
    #[inline(never)]
    pub fn pf() -> u32 {
        core::hint::black_box(11)
    }
    /// Opens the nonholonomic EKF's span.
    #[inline(never)]
    pub fn nh_ekf() -> u32 {
        core::hint::black_box(12)
    }
    /// Opens the exact-orbit control law's span.
    #[inline(never)]
    pub fn exact_orbit() -> u32 {
        core::hint::black_box(13)
    }
    /// Opens the information-seeking stand-off law's span.
    #[inline(never)]
    pub fn standoff_info() -> u32 {
        core::hint::black_box(14)
    }
    /// Opens the GNN tracker's span (`gnn-ekf`).
    #[inline(never)]
    pub fn gnn_ekf() -> u32 {
        core::hint::black_box(15)
    }
    /// Opens the JPDA tracker's span (`jpda-ekf`).
    #[inline(never)]
    pub fn jpda_ekf() -> u32 {
        core::hint::black_box(16)
    }
    /// Opens the distributed CV EKF's span (one agent of a team of three:
    /// its own bearing and two team-mates').
    #[inline(never)]
    pub fn ekf_team3() -> u32 {
        core::hint::black_box(17)
    }
    /// Closes the open span.
    #[inline(never)]
    pub fn end() -> u32 {
        core::hint::black_box(0)
    }
}

/// Runs `est` on `obs`, adding the cycles and SysTick ticks it took to
/// `timing` (one update must stay under 2^24 ticks). `begin` is the
/// estimator's trace marker.
fn timed<E: Estimator>(
    est: &mut E,
    obs: &Observation,
    timing: &mut Timing,
    begin: fn() -> u32,
) -> Estimate {
    core::hint::black_box(begin());
    let (start, tick) = (DWT::cycle_count(), SYST::get_current());
    // `black_box` keeps the compiler from moving the update's arithmetic
    // out of the timed span (the counter reads order only memory accesses).
    let e = core::hint::black_box(est.update(core::hint::black_box(obs)));
    let (end, tock) = (DWT::cycle_count(), SYST::get_current());
    timing.cycles.add(end.wrapping_sub(start));
    timing.ticks.add(tick.wrapping_sub(tock) & SYSTICK_RELOAD);
    core::hint::black_box(mark::end());
    e
}

/// [`timed`] for a control law: runs `law` on `input`.
fn timed_control<C: Controller>(
    law: &mut C,
    input: &ControlInput,
    timing: &mut Timing,
    begin: fn() -> u32,
) -> Vec2 {
    core::hint::black_box(begin());
    let (start, tick) = (DWT::cycle_count(), SYST::get_current());
    let u = core::hint::black_box(law.control(core::hint::black_box(input)));
    let (end, tock) = (DWT::cycle_count(), SYST::get_current());
    timing.cycles.add(end.wrapping_sub(start));
    timing.ticks.add(tick.wrapping_sub(tock) & SYSTICK_RELOAD);
    core::hint::black_box(mark::end());
    u
}

/// [`timed`] for a multi-target tracker: one step on `scan` (its agent's
/// position is the own position).
fn timed_tracker(
    tracker: &mut Tracker,
    scan: &Scan,
    timing: &mut Timing,
    begin: fn() -> u32,
) -> Result<Estimate, EstimatorError> {
    core::hint::black_box(begin());
    let (start, tick) = (DWT::cycle_count(), SYST::get_current());
    let scans = core::hint::black_box(core::slice::from_ref(scan));
    let e = core::hint::black_box(tracker.step_scans(scans, &scan.agent_position));
    let (end, tock) = (DWT::cycle_count(), SYST::get_current());
    timing.cycles.add(end.wrapping_sub(start));
    timing.ticks.add(tick.wrapping_sub(tock) & SYSTICK_RELOAD);
    core::hint::black_box(mark::end());
    e
}

/// [`timed`] for a team's fused filter: one step on `bearings` (its own
/// first), seen from `own`.
fn timed_fused<F: FusedEstimator>(
    filter: &mut F,
    bearings: &[TeamBearing],
    own: &Vec2,
    timing: &mut Timing,
    begin: fn() -> u32,
) -> Result<Estimate, EstimatorError> {
    core::hint::black_box(begin());
    let (start, tick) = (DWT::cycle_count(), SYST::get_current());
    let e = core::hint::black_box(
        filter.step_fused(core::hint::black_box(bearings), core::hint::black_box(own)),
    );
    let (end, tock) = (DWT::cycle_count(), SYST::get_current());
    timing.cycles.add(end.wrapping_sub(start));
    timing.ticks.add(tick.wrapping_sub(tock) & SYSTICK_RELOAD);
    core::hint::black_box(mark::end());
    e
}

/// Untimed steps of the trackers' scene before the timed ones (2 s): the
/// three targets' tracks are confirmed from the third step on (checked on
/// the host; the firmware prints how many tracks each tracker held over its
/// timed steps), and their banks pruned from 6 range components to 4.
const SCENE_WARM_UP: u32 = 100;

/// The confirmed and live (tentative and confirmed) tracks a tracker held
/// after its timed steps.
struct TrackCounts {
    confirmed: (usize, usize),
    live: (usize, usize),
    live_total: usize,
    steps: usize,
}

impl TrackCounts {
    const fn new() -> Self {
        Self {
            confirmed: (usize::MAX, 0),
            live: (usize::MAX, 0),
            live_total: 0,
            steps: 0,
        }
    }

    fn add(&mut self, tracker: &Tracker) {
        let (c, l) = (tracker.confirmed().count(), tracker.tracks().len());
        self.confirmed = (self.confirmed.0.min(c), self.confirmed.1.max(c));
        self.live = (self.live.0.min(l), self.live.1.max(l));
        self.live_total += l;
        self.steps += 1;
    }

    fn print(&self, name: &str) {
        if self.steps > 0 {
            hprintln!(
                "# tracks {} steps={} confirmed_min={} confirmed_max={} live_min={} live_max={} live_mean={}.{:02}",
                name,
                self.steps,
                self.confirmed.0,
                self.confirmed.1,
                self.live.0,
                self.live.1,
                self.live_total / self.steps,
                self.live_total % self.steps * 100 / self.steps
            );
        }
    }
}

/// Particles of the particle filter (as `bn-sim`'s `pf` method).
const PARTICLES: usize = 1000;

/// One output line, formatted on the stack (one semihosting call per line).
struct Line {
    buf: [u8; 1024],
    len: usize,
}

impl Line {
    const fn new() -> Self {
        Self {
            buf: [0; 1024],
            len: 0,
        }
    }

    fn as_str(&self) -> &str {
        core::str::from_utf8(&self.buf[..self.len]).unwrap_or("<invalid UTF-8>")
    }

    /// Appends ` x y` (`{:?}`, full precision) for each value.
    fn values(&mut self, values: &[f32]) {
        use core::fmt::Write as _;
        for v in values {
            // A full buffer truncates the line, which the host check reports.
            let _ = write!(self, " {v:?}");
        }
    }
}

impl core::fmt::Write for Line {
    fn write_str(&mut self, s: &str) -> core::fmt::Result {
        let end = self.len + s.len();
        let dst = self.buf.get_mut(self.len..end).ok_or(core::fmt::Error)?;
        dst.copy_from_slice(s.as_bytes());
        self.len = end;
        Ok(())
    }
}

/// `[d̂_x, d̂_y, v̂_x, v̂_y]`.
fn four(e: &Estimate) -> [f32; 4] {
    [
        e.relative_position.x,
        e.relative_position.y,
        e.target_velocity.x,
        e.target_velocity.y,
    ]
}

fn fail(what: &str, error: &dyn core::fmt::Display) -> ! {
    cortex_m_semihosting::heprintln!("error: {}: {}", what, error);
    debug::exit(debug::EXIT_FAILURE);
    loop {
        cortex_m::asm::wfi();
    }
}

#[entry]
fn main() -> ! {
    // The cycle counter, where the core (or emulator) has one.
    if let Some(mut cp) = cortex_m::Peripherals::take() {
        cp.DCB.enable_trace();
        cp.DWT.enable_cycle_counter();
        // SysTick free-running on the core clock: under QEMU with `-icount`
        // it advances with the instruction count (see run.sh).
        cp.SYST.set_clock_source(SystClkSource::Core);
        cp.SYST.set_reload(SYSTICK_RELOAD);
        cp.SYST.clear_current();
        cp.SYST.enable_counter();
    }

    let model = match LstmModel::from_parts(
        HIDDEN_SIZE,
        &fixture::WEIGHT_IH[..],
        &fixture::WEIGHT_HH[..],
        &fixture::BIAS_IH[..],
        &fixture::BIAS_HH[..],
        &fixture::HEAD_WEIGHT[..],
        &fixture::HEAD_BIAS[..],
    ) {
        Ok(m) => m,
        Err(e) => fail("model", &e),
    };
    let flops = model.flops_per_window(HORIZON);
    let held = Vec2::new(fixture::HELD_POSITION[0], fixture::HELD_POSITION[1]);
    let mut buffer = [0.0f32; BUFFER_LEN];
    let mut lstm = match WindowedLstm::new(model, fixture::CONFIG, &mut buffer[..], held) {
        Ok(e) => e,
        Err(e) => fail("windowed lstm", &e),
    };
    let mut sui = match Sui::new(12.0, 6.0, 0.02, held) {
        Ok(e) => e,
        Err(e) => fail("sui", &e),
    };
    let mut deghat = match Deghat::new(12.0, 0.02, held) {
        Ok(e) => e,
        Err(e) => fail("deghat", &e),
    };
    let filter = FilterConfig::new(0.02, held);
    let mut ekf = match Ekf::new(filter) {
        Ok(e) => e,
        Err(e) => fail("ekf", &e),
    };
    let mut ukf = match Ukf::new(filter, UnscentedParams::default()) {
        Ok(e) => e,
        Err(e) => fail("ukf", &e),
    };
    let mut mp_ekf = match MpEkf::new(filter) {
        Ok(e) => e,
        Err(e) => fail("mp-ekf", &e),
    };
    let mut plkf = match Plkf::plain(filter) {
        Ok(e) => e,
        Err(e) => fail("plkf", &e),
    };
    let mut bc_plkf = match Plkf::bias_compensated(filter) {
        Ok(e) => e,
        Err(e) => fail("bc-plkf", &e),
    };
    let mut imm = match Imm::new(filter, ImmParams::default()) {
        Ok(e) => e,
        Err(e) => fail("imm", &e),
    };
    let pf_config = FilterConfig {
        innovation_gate: FilterConfig::PARTICLE_INNOVATION_GATE,
        ..filter
    };
    let mut pf = match ParticleFilter::<PARTICLES>::new(pf_config, ParticleParams::default()) {
        Ok(e) => e,
        Err(e) => fail("pf", &e),
    };
    // The plain defaults (the host's `nh-ekf` method derives its limits and
    // bearing noise from the scenario instead); `firmware_golden` uses the
    // same.
    let mut nh_ekf = match NonholonomicEkf::new(NonholonomicParams::new(0.02, held)) {
        Ok(e) => e,
        Err(e) => fail("nh-ekf", &e),
    };
    let mut exact_orbit = match ExactOrbitController::new(Gains::PAPER, 0.02) {
        Ok(c) => c,
        Err(e) => fail("exact-orbit", &e),
    };
    // Timed only (no output column): 5 candidate motions × 5 steps of a
    // 4 × 4 covariance prediction and bearing update a step.
    let mut standoff_info = match StandoffController::new(
        Gains::PAPER,
        StandoffGeometry::behind(),
        StandoffLaw::Info(InfoSeeking::default()),
        0.02,
    ) {
        Ok(c) => c,
        Err(e) => fail("standoff-info", &e),
    };
    // Timed only (no output column): the trackers on the synthetic scene,
    // default parameters but the association.
    let tracker_params = |association| TrackerParams {
        association,
        ..TrackerParams::new(0.02, scene::CUE)
    };
    let mut gnn_ekf = match Tracker::new(tracker_params(Association::Gnn)) {
        Ok(t) => t,
        Err(e) => fail("gnn-ekf", &e),
    };
    let mut jpda_ekf = match Tracker::new(tracker_params(Association::Jpda)) {
        Ok(t) => t,
        Err(e) => fail("jpda-ekf", &e),
    };
    // Timed only (no output column): one agent's distributed CV EKF in a
    // team of three on the scene's target 0, its own bearing and two
    // team-mates' each step (`distributed:ekf` on a perfect network). A
    // second nonholonomic EKF here would change how the compiler lays out
    // the first one's code, which the C firmware's check compares with.
    let mut ekf_team3 = match Ekf::new(FilterConfig::new(0.02, scene::CUE)) {
        Ok(e) => e,
        Err(e) => fail("ekf team", &e),
    };
    let mut scene = scene::Scene::new(0.02);
    while scene.step() < SCENE_WARM_UP {
        let team = scene.team_bearings();
        if let Err(e) = ekf_team3.step_fused(&team, &team[0].agent_position) {
            fail("ekf team", &e);
        }
        let scan = scene.scan();
        for (tracker, name) in [(&mut gnn_ekf, "gnn-ekf"), (&mut jpda_ekf, "jpda-ekf")] {
            if let Err(e) = tracker.step_scans(&[scan], &scan.agent_position) {
                fail(name, &e);
            }
        }
    }

    hprintln!(
        "# bn-firmware: LSTM H={} l={} ({}), Sui, Deghat, the filters, exact-orbit and standoff-info on {} observations of {}; a team of three's distributed ekf, gnn-ekf and jpda-ekf on a {}-target scene, {} bearings a scan, after {} steps",
        HIDDEN_SIZE,
        HORIZON,
        fixture::WEIGHTS_NAME,
        fixture::OBSERVATIONS.len(),
        fixture::TRIAL_NAME,
        scene::TARGETS,
        scene::BEARINGS,
        SCENE_WARM_UP
    );
    hprintln!("# lstm_flops_per_update {}", flops);
    hprintln!("# step{}", COLUMNS);
    let (mut c_lstm, mut c_lstm_held) = (Timing::new(), Timing::new());
    let (mut c_sui, mut c_deghat) = (Timing::new(), Timing::new());
    let (mut c_ekf, mut c_ukf, mut c_mp_ekf) = (Timing::new(), Timing::new(), Timing::new());
    let (mut c_plkf, mut c_bc_plkf) = (Timing::new(), Timing::new());
    let (mut c_imm, mut c_pf) = (Timing::new(), Timing::new());
    let (mut c_nh_ekf, mut c_exact_orbit) = (Timing::new(), Timing::new());
    let (mut c_standoff_info, mut c_ekf_team3) = (Timing::new(), Timing::new());
    let (mut c_gnn_ekf, mut c_jpda_ekf) = (Timing::new(), Timing::new());
    let (mut n_gnn_ekf, mut n_jpda_ekf) = (TrackCounts::new(), TrackCounts::new());
    let run_start = DWT::cycle_count();
    for (step, o) in fixture::OBSERVATIONS.iter().enumerate() {
        let obs = Observation {
            bearing: Vec2::new(o[0], o[1]),
            agent_velocity: Vec2::new(o[2], o[3]),
            agent_position: Vec2::new(o[4], o[5]),
        };
        // Timed apart: the first l − 1 updates only fill the window.
        let l = if step + 1 >= HORIZON {
            timed(&mut lstm, &obs, &mut c_lstm, mark::lstm)
        } else {
            timed(&mut lstm, &obs, &mut c_lstm_held, mark::lstm_filling)
        };
        let s = timed(&mut sui, &obs, &mut c_sui, mark::sui);
        let d = timed(&mut deghat, &obs, &mut c_deghat, mark::deghat);
        let k = timed(&mut ekf, &obs, &mut c_ekf, mark::ekf);
        let u = timed(&mut ukf, &obs, &mut c_ukf, mark::ukf);
        let m = timed(&mut mp_ekf, &obs, &mut c_mp_ekf, mark::mp_ekf);
        let p = timed(&mut plkf, &obs, &mut c_plkf, mark::plkf);
        let b = timed(&mut bc_plkf, &obs, &mut c_bc_plkf, mark::bc_plkf);
        let i = timed(&mut imm, &obs, &mut c_imm, mark::imm);
        let f = timed(&mut pf, &obs, &mut c_pf, mark::pf);
        let n = timed(&mut nh_ekf, &obs, &mut c_nh_ekf, mark::nh_ekf);
        let control = ControlInput {
            step: step as u32,
            bearing: obs.bearing,
            estimate: n,
        };
        let cmd = timed_control(
            &mut exact_orbit,
            &control,
            &mut c_exact_orbit,
            mark::exact_orbit,
        );
        // `timed_control` keeps the command (`black_box`); it is not printed.
        let _ = timed_control(
            &mut standoff_info,
            &control,
            &mut c_standoff_info,
            mark::standoff_info,
        );
        // The distributed filter and the trackers: the scene, timed only.
        let team = scene.team_bearings();
        if let Err(e) = timed_fused(
            &mut ekf_team3,
            &team,
            &team[0].agent_position,
            &mut c_ekf_team3,
            mark::ekf_team3,
        ) {
            fail("ekf team", &e);
        }
        let scan = scene.scan();
        if let Err(e) = timed_tracker(&mut gnn_ekf, &scan, &mut c_gnn_ekf, mark::gnn_ekf) {
            fail("gnn-ekf", &e);
        }
        n_gnn_ekf.add(&gnn_ekf);
        if let Err(e) = timed_tracker(&mut jpda_ekf, &scan, &mut c_jpda_ekf, mark::jpda_ekf) {
            fail("jpda-ekf", &e);
        }
        n_jpda_ekf.add(&jpda_ekf);
        let mut line = Line::new();
        {
            use core::fmt::Write as _;
            let _ = write!(line, "{step}");
        }
        line.values(&four(&l));
        line.values(&four(&s));
        line.values(&four(&d)[..2]);
        for e in [&k, &u, &m, &p, &b, &i, &f, &n] {
            line.values(&four(e));
        }
        line.values(&[cmd.x, cmd.y]);
        hprintln!("{}", line.as_str());
    }
    let run_cycles = DWT::cycle_count().wrapping_sub(run_start);

    // QEMU does not model the DWT cycle counter (CYCCNT reads as 0): report
    // timings only where the counter really advanced.
    let timings = [
        ("lstm", &c_lstm),
        ("lstm_filling", &c_lstm_held),
        ("sui", &c_sui),
        ("deghat", &c_deghat),
        ("ekf", &c_ekf),
        ("ukf", &c_ukf),
        ("mp_ekf", &c_mp_ekf),
        ("plkf", &c_plkf),
        ("bc_plkf", &c_bc_plkf),
        ("imm", &c_imm),
        ("pf", &c_pf),
        ("nh_ekf", &c_nh_ekf),
        ("exact_orbit", &c_exact_orbit),
        ("standoff_info", &c_standoff_info),
        ("ekf_team3", &c_ekf_team3),
        ("gnn_ekf", &c_gnn_ekf),
        ("jpda_ekf", &c_jpda_ekf),
    ];
    if run_cycles == 0 || c_lstm.cycles.total == 0 {
        hprintln!("# cycles: DWT CYCCNT did not advance on this machine; timing skipped");
    } else {
        for (name, t) in timings {
            t.cycles.print("cycles", name);
        }
        hprintln!("# cycles whole_run_with_output={}", run_cycles);
    }
    if c_lstm.ticks.total > 0 {
        // Calibration: `delay(n)` is a loop of exactly 2 (n + 1)
        // instructions (`subs`, `bne`), so ticks per instruction come out
        // without assuming the emulated clock's frequency.
        let n = 1_000_000;
        let tick = SYST::get_current();
        cortex_m::asm::delay(n);
        let ticks = tick.wrapping_sub(SYST::get_current()) & SYSTICK_RELOAD;
        hprintln!(
            "# systick calibration instructions={} ticks={}",
            2 * (n + 1),
            ticks
        );
        for (name, t) in timings {
            t.ticks.print("systick", name);
        }
    }
    n_gnn_ekf.print("gnn_ekf");
    n_jpda_ekf.print("jpda_ekf");
    hprintln!(
        "# stack peak_bytes={} (lstm buffer {} bytes)",
        stack::peak_bytes(),
        BUFFER_LEN * core::mem::size_of::<f32>()
    );
    debug::exit(debug::EXIT_SUCCESS);
    loop {
        cortex_m::asm::wfi();
    }
}

/// A hard fault ends the run with a failure status instead of hanging QEMU.
#[allow(unsafe_code)] // cortex-m-rt requires the handler to be an `unsafe fn`
#[exception]
unsafe fn HardFault(frame: &ExceptionFrame) -> ! {
    cortex_m_semihosting::heprintln!("hard fault: {:?}", frame);
    debug::exit(debug::EXIT_FAILURE);
    loop {
        cortex_m::asm::wfi();
    }
}
