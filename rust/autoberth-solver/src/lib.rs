//! pyo3 bindings for the PANOC solver that opengen generated from `autoberth.ocp`.
//!
//! The generated crate supplies the cost and its gradient (CasADi C code). This crate builds a
//! PANOC optimizer from the `optimization_engine` crate around them, so that tolerance, L-BFGS
//! memory, iteration and time caps are run-time settings instead of compile-time constants.
//!
//! Safety rules kept here, because Python callers must never see a crash:
//! - every length and every number is checked before it reaches C (ValueError otherwise);
//! - the generated C keeps its workspaces in global statics, so all calls into it go through one
//!   process-wide lock;
//! - any Rust panic is caught and raised as RuntimeError.

use std::cell::RefCell;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use numpy::{PyArray1, PyReadonlyArray1};
use optimization_engine::constraints::Rectangle;
use optimization_engine::panoc::{PANOCCache, PANOCOptimizer};
use optimization_engine::core::{ExitStatus, SolverStatus};
use optimization_engine::{Problem, SolverError};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;

use icasadi_autoberth_mpc as icasadi;

mod native;

/// Number of decision variables (3 N, scaled controls z in [0, 1]).
const NZ: usize = autoberth_mpc::AUTOBERTH_MPC_NUM_DECISION_VARIABLES;
/// Length of the parameter vector (layout in `autoberth.ocp.ParamLayout`).
const NP: usize = autoberth_mpc::AUTOBERTH_MPC_NUM_PARAMETERS;

// The hand-written cost reads the same layout as the generated one.
const _: () = assert!(native::NZ == NZ && native::N_PARAMETERS == NP);

/// The generated C code is not re-entrant: one evaluation at a time per process.
static CASADI_LOCK: Mutex<()> = Mutex::new(());

fn lock() -> std::sync::MutexGuard<'static, ()> {
    // A panic while holding the lock poisons it; the data it guards is the C workspace, which
    // is rewritten on every call, so recovering the guard is safe.
    CASADI_LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

fn eval_cost(z: &[f64], p: &[f64], c: &mut f64) -> Result<(), SolverError> {
    if icasadi::cost(z, &[], p, c) != 0 {
        return Err(SolverError::Cost("cost evaluation failed"));
    }
    if !c.is_finite() {
        return Err(SolverError::NotFiniteComputation("cost is not finite"));
    }
    Ok(())
}

fn eval_grad(z: &[f64], p: &[f64], g: &mut [f64]) -> Result<(), SolverError> {
    if icasadi::grad(z, &[], p, g) != 0 {
        return Err(SolverError::Cost("gradient evaluation failed"));
    }
    if !g.iter().all(|x| x.is_finite()) {
        return Err(SolverError::NotFiniteComputation("gradient is not finite"));
    }
    Ok(())
}

/// Which implementation of the one formulation evaluates cost and gradient.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Backend {
    /// Hand-written cost and exact adjoint gradient (native.rs), skipping inactive terms.
    Native,
    /// The CasADi C code that opengen generated.
    Casadi,
}

impl Backend {
    fn parse(name: &str) -> PyResult<Self> {
        match name {
            "native" => Ok(Backend::Native),
            "casadi" => Ok(Backend::Casadi),
            other => Err(PyValueError::new_err(format!(
                "backend must be 'native' or 'casadi', got {other:?}"
            ))),
        }
    }

    fn name(self) -> &'static str {
        match self {
            Backend::Native => "native",
            Backend::Casadi => "casadi",
        }
    }

    fn cost(self, z: &[f64], p: &[f64], c: &mut f64) -> Result<(), SolverError> {
        match self {
            Backend::Casadi => eval_cost(z, p, c),
            Backend::Native => {
                *c = native::cost(z, p);
                if c.is_finite() {
                    Ok(())
                } else {
                    Err(SolverError::NotFiniteComputation("cost is not finite"))
                }
            }
        }
    }

    fn grad(self, z: &[f64], p: &[f64], g: &mut [f64]) -> Result<(), SolverError> {
        match self {
            Backend::Casadi => eval_grad(z, p, g),
            Backend::Native => {
                native::cost_and_gradient(z, p, g);
                if g.iter().all(|x| x.is_finite()) {
                    Ok(())
                } else {
                    Err(SolverError::NotFiniteComputation("gradient is not finite"))
                }
            }
        }
    }
}

/// The native backend's evaluations, kept with their points: the cost closure evaluates the
/// gradient too (one forward rollout and one adjoint sweep cost about 1.1 cost evaluations), and
/// PANOC asks for the cost and then the gradient at every line-search candidate, so the second
/// call is a copy. Two points are kept, so that the two gradients of the initial Lipschitz
/// estimate, evaluated before the solve to set its tolerance (`Solver::step_tolerance`), are
/// not evaluated again when OpEn's `init` asks for them. A kept cost is the one
/// `native::cost_and_gradient` returned, which is bit for bit `native::cost`.
struct Memo {
    slots: [MemoSlot; 2],
    /// the slot the next new point goes into
    next: usize,
}

struct MemoSlot {
    z: [f64; NZ],
    g: [f64; NZ],
    cost: f64,
    valid: bool,
}

impl Memo {
    fn new() -> Self {
        let empty = || MemoSlot { z: [0.0; NZ], g: [0.0; NZ], cost: f64::NAN, valid: false };
        Memo { slots: [empty(), empty()], next: 0 }
    }

    fn find(&self, u: &[f64]) -> Option<&MemoSlot> {
        self.slots.iter().find(|s| s.valid && s.z[..] == *u)
    }

    /// Evaluates cost and gradient at u into the older slot; the slot, or None if not finite.
    fn evaluate(&mut self, u: &[f64], p: &[f64]) -> Option<&MemoSlot> {
        let k = self.next;
        self.next = 1 - k;
        let s = &mut self.slots[k];
        s.cost = native::cost_and_gradient(u, p, &mut s.g);
        s.z.copy_from_slice(u);
        s.valid = s.cost.is_finite() && s.g.iter().all(|x| x.is_finite());
        if s.valid {
            Some(&self.slots[k])
        } else {
            None
        }
    }

    fn cost(&mut self, u: &[f64], p: &[f64], c: &mut f64) -> Result<(), SolverError> {
        if let Some(s) = self.find(u) {
            *c = s.cost;
            return Ok(());
        }
        match self.evaluate(u, p) {
            Some(s) => {
                *c = s.cost;
                Ok(())
            }
            None => Err(SolverError::NotFiniteComputation("cost or gradient is not finite")),
        }
    }

    /// Copies the kept gradient into g when one was evaluated at u.
    fn gradient(&self, u: &[f64], g: &mut [f64]) -> bool {
        match self.find(u) {
            Some(s) => {
                g.copy_from_slice(&s.g);
                true
            }
            None => false,
        }
    }
}

/// The point u + h at which OpEn's `init` evaluates the second gradient of its Lipschitz
/// estimate (`LipschitzEstimator`, epsilon 1e-6, delta 1e-12), element by element as it does.
fn lipschitz_probe(u: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let h: Vec<f64> = u.iter().map(|&x| if 1e-6 * x > 1e-12 { 1e-6 * x } else { 1e-12 }).collect();
    let uh = u.iter().zip(&h).map(|(x, d)| x + d).collect();
    (h, uh)
}

fn norm2(x: impl Iterator<Item = f64>) -> f64 {
    x.map(|v| v * v).sum::<f64>().sqrt()
}

fn check_vector(name: &str, x: &[f64], len: usize) -> PyResult<()> {
    if x.len() != len {
        return Err(PyValueError::new_err(format!(
            "{name} must have length {len}, got {}",
            x.len()
        )));
    }
    if let Some((i, v)) = x.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(PyValueError::new_err(format!("{name}[{i}] is {v}, not a finite number")));
    }
    Ok(())
}

fn as_slice<'a>(name: &str, a: &'a PyReadonlyArray1<'_, f64>) -> PyResult<&'a [f64]> {
    a.as_slice()
        .map_err(|_| PyValueError::new_err(format!("{name} must be a contiguous 1-D float64 array")))
}

/// The array as a slice of `len` finite numbers, else ValueError naming it.
fn checked<'a>(name: &str, a: &'a PyReadonlyArray1<'_, f64>, len: usize) -> PyResult<&'a [f64]> {
    let x = as_slice(name, a)?;
    check_vector(name, x, len)?;
    Ok(x)
}

fn guarded<T>(what: &str, f: impl FnOnce() -> T) -> PyResult<T> {
    catch_unwind(AssertUnwindSafe(f)).map_err(|e| {
        let msg = e
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| e.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown panic".to_string());
        PyRuntimeError::new_err(format!("{what} failed inside the Rust solver: {msg}"))
    })
}

/// The result of one solve.
#[pyclass(module = "autoberth._solver", frozen, get_all)]
pub struct SolveResult {
    /// Scaled decision vector z in [0, 1]^(3N) (the best iterate found).
    z: Py<PyArray1<f64>>,
    /// The same plan in physical units, nu = nu_min + (nu_max - nu_min) z, flat (3N).
    nu: Py<PyArray1<f64>>,
    /// Cost at z (NaN when the solver failed).
    cost: f64,
    /// A value of `autoberth.solvers.Status` (strings emitted into the layout file).
    status: String,
    iterations: usize,
    /// Wall time inside the solver, milliseconds.
    solve_time_ms: f64,
    /// Norm of the fixed-point residual at z (scaled).
    norm_fpr: f64,
    /// The bound on gamma * ||fpr|| this solve stopped on (`Solver::step_tolerance`).
    tolerance: f64,
    /// ||z - clamp(z - grad J(z), 0, 1)|| at the returned z: the projected gradient, the
    /// measure the gradient rule's eps is about (NaN when it could not be evaluated).
    projected_gradient: f64,
}

#[pymethods]
impl SolveResult {
    fn __repr__(&self) -> String {
        format!(
            "SolveResult(status={:?}, cost={:.6e}, iterations={}, solve_time_ms={:.3})",
            self.status, self.cost, self.iterations, self.solve_time_ms
        )
    }
}

/// PANOC on the generated docking cost, with run-time settings.
#[pyclass(module = "autoberth._solver")]
pub struct Solver {
    backend: Backend,
    cache: PANOCCache<f64>,
    tolerance: f64,
    gradient_tolerance: Option<f64>,
    max_tolerance: f64,
    lbfgs_memory: usize,
    max_iterations: usize,
    max_duration: Option<Duration>,
    max_restarts: usize,
}

#[pymethods]
impl Solver {
    #[new]
    // No defaults here: they are defined once, in `autoberth.solvers.panoc.PanocSettings`.
    #[pyo3(signature = (*, tolerance, gradient_tolerance, max_tolerance, lbfgs_memory, max_iterations,
                        max_duration_ms, max_restarts, backend))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        tolerance: f64,
        gradient_tolerance: Option<f64>,
        max_tolerance: f64,
        lbfgs_memory: usize,
        max_iterations: usize,
        max_duration_ms: Option<f64>,
        max_restarts: usize,
        backend: &str,
    ) -> PyResult<Self> {
        let backend = Backend::parse(backend)?;
        if !(tolerance.is_finite() && tolerance > 0.0) {
            return Err(PyValueError::new_err(format!(
                "tolerance must be a positive number, got {tolerance}"
            )));
        }
        if let Some(eps) = gradient_tolerance {
            if !(eps.is_finite() && eps > 0.0) {
                return Err(PyValueError::new_err(format!(
                    "gradient_tolerance must be a positive number or None, got {eps}"
                )));
            }
        }
        if !(max_tolerance.is_finite() && max_tolerance > 0.0) {
            return Err(PyValueError::new_err(format!(
                "max_tolerance must be a positive number, got {max_tolerance}"
            )));
        }
        if !(1..=500).contains(&lbfgs_memory) {
            return Err(PyValueError::new_err(format!(
                "lbfgs_memory must be between 1 and 500, got {lbfgs_memory}"
            )));
        }
        if max_iterations == 0 {
            return Err(PyValueError::new_err("max_iterations must be at least 1, got 0"));
        }
        if max_restarts > 100 {
            return Err(PyValueError::new_err(format!(
                "max_restarts must be between 0 and 100, got {max_restarts}"
            )));
        }
        let max_duration = match max_duration_ms {
            None => None,
            Some(ms) if ms.is_finite() && ms > 0.0 => Some(Duration::from_secs_f64(ms / 1000.0)),
            Some(ms) => {
                return Err(PyValueError::new_err(format!(
                    "max_duration_ms must be a positive number or None, got {ms}"
                )))
            }
        };
        let cache = guarded("creating the PANOC cache", || {
            PANOCCache::new(NZ, tolerance, lbfgs_memory)
        })?;
        {
            let _g = lock();
            icasadi::init_autoberth_mpc();
        }
        Ok(Solver {
            backend,
            cache,
            tolerance,
            gradient_tolerance,
            max_tolerance,
            lbfgs_memory,
            max_iterations,
            max_duration,
            max_restarts,
        })
    }

    /// Length of z (3 N).
    #[getter]
    fn n_decision(&self) -> usize {
        NZ
    }

    /// Length of the parameter vector.
    #[getter]
    fn n_parameters(&self) -> usize {
        NP
    }

    /// "native" (hand-written adjoint) or "casadi" (opengen-generated C).
    #[getter]
    fn backend(&self) -> &'static str {
        self.backend.name()
    }

    #[getter]
    fn tolerance(&self) -> f64 {
        self.tolerance
    }

    #[getter]
    fn gradient_tolerance(&self) -> Option<f64> {
        self.gradient_tolerance
    }

    #[getter]
    fn max_tolerance(&self) -> f64 {
        self.max_tolerance
    }

    #[getter]
    fn lbfgs_memory(&self) -> usize {
        self.lbfgs_memory
    }

    #[getter]
    fn max_iterations(&self) -> usize {
        self.max_iterations
    }

    #[getter]
    fn max_restarts(&self) -> usize {
        self.max_restarts
    }

    #[getter]
    fn max_duration_ms(&self) -> Option<f64> {
        self.max_duration.map(|d| d.as_secs_f64() * 1000.0)
    }

    /// Solve from the warm start z0 with parameters p. The GIL is released while solving.
    fn solve<'py>(
        &mut self,
        py: Python<'py>,
        params: PyReadonlyArray1<'py, f64>,
        z0: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<SolveResult> {
        let p = checked("params", &params, NP)?.to_vec();
        let z = checked("z0", &z0, NZ)?.to_vec();
        self.run(py, p, z)
    }

    /// Solve from the warm start plan nu_warm (physical units, flat 3N) with parameters p:
    /// `solve` with the scaling z = (nu - nu_min) / (nu_max - nu_min) done here, so that a call
    /// from Python costs one checked crossing. ValueError unless nu_min < nu_max everywhere.
    fn solve_plan<'py>(
        &mut self,
        py: Python<'py>,
        params: PyReadonlyArray1<'py, f64>,
        nu_warm: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<SolveResult> {
        let p = checked("params", &params, NP)?.to_vec();
        let nu = checked("nu_warm", &nu_warm, NZ)?;
        let (lo, hi) = (&p[native::OFF_NU_MIN..native::OFF_NU_MIN + 3], &p[native::OFF_NU_MAX..native::OFF_NU_MAX + 3]);
        if !(0..3).all(|i| lo[i] < hi[i]) {
            return Err(PyValueError::new_err(format!(
                "nu_max must exceed nu_min in every component, got nu_min {lo:?}, nu_max {hi:?}"
            )));
        }
        let z = nu.iter().enumerate().map(|(k, &v)| (v - lo[k % 3]) / (hi[k % 3] - lo[k % 3])).collect();
        self.run(py, p, z)
    }
    /// Mean microseconds of one cost and one gradient evaluation at (z, p), timed in Rust.
    #[pyo3(signature = (z, params, repeats = 1000))]
    fn time_evaluations(
        &self,
        z: PyReadonlyArray1<'_, f64>,
        params: PyReadonlyArray1<'_, f64>,
        repeats: usize,
    ) -> PyResult<(f64, f64)> {
        let z = checked("z", &z, NZ)?;
        let p = checked("params", &params, NP)?;
        let backend = self.backend;
        let repeats = repeats.max(1);
        guarded("timing", || {
            let _g = lock();
            let mut c = 0.0;
            let mut g = vec![0.0; NZ];
            let t0 = Instant::now();
            for _ in 0..repeats {
                let _ = backend.cost(std::hint::black_box(z), p, &mut c);
            }
            let tc = t0.elapsed().as_secs_f64() * 1e6 / repeats as f64;
            let t0 = Instant::now();
            for _ in 0..repeats {
                let _ = backend.grad(std::hint::black_box(z), p, &mut g);
            }
            let tg = t0.elapsed().as_secs_f64() * 1e6 / repeats as f64;
            (tc, tg)
        })
    }

    /// The generated cost J(z, p).
    fn cost(&self, z: PyReadonlyArray1<'_, f64>, params: PyReadonlyArray1<'_, f64>) -> PyResult<f64> {
        let z = checked("z", &z, NZ)?;
        let p = checked("params", &params, NP)?;
        let backend = self.backend;
        guarded("cost evaluation", || {
            let _g = lock();
            let mut c = f64::NAN;
            match backend.cost(z, p, &mut c) {
                Ok(()) => c,
                Err(_) => f64::NAN,
            }
        })
    }

    /// The generated gradient dJ/dz (z, p).
    fn gradient<'py>(
        &self,
        py: Python<'py>,
        z: PyReadonlyArray1<'py, f64>,
        params: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let z = checked("z", &z, NZ)?;
        let p = checked("params", &params, NP)?;
        let backend = self.backend;
        let g = guarded("gradient evaluation", || {
            let _g = lock();
            let mut g = vec![0.0; NZ];
            if backend.grad(z, p, &mut g).is_err() {
                g.iter_mut().for_each(|x| *x = f64::NAN);
            }
            g
        })?;
        Ok(PyArray1::from_vec(py, g))
    }
}

impl Solver {
    /// One solve from z (clamped into [0, 1]) with checked p; the GIL is released meanwhile.
    fn run(&mut self, py: Python<'_>, p: Vec<f64>, mut z: Vec<f64>) -> PyResult<SolveResult> {
        for zi in z.iter_mut() {
            *zi = zi.clamp(0.0, 1.0);
        }
        let z_start = z.clone();
        let rule = (self.tolerance, self.gradient_tolerance, self.max_tolerance);
        let caps = Caps { iterations: self.max_iterations, duration: self.max_duration, restarts: self.max_restarts };
        let cache = &mut self.cache;
        let backend = self.backend;
        let p_ref: &[f64] = &p;
        let outcome = py.detach(|| {
            guarded("PANOC solve", move || {
                let _g = if backend == Backend::Casadi { Some(lock()) } else { None };
                solve_loop(cache, backend, rule, caps, p_ref, z)
            })
        })?;
        let Stop { result: r, z, elapsed, tolerance, projected_gradient: pg, iterations } = outcome;
        let eps = self.gradient_tolerance;
        let ms = elapsed.as_secs_f64() * 1000.0;
        let result = match r {
            Ok(st) => {
                let status = match st.exit_status() {
                    // the step bound held, but where it was clamped, or the step size shrank
                    // during the solve, that does not make the projected gradient below eps
                    ExitStatus::Converged => match eps {
                        Some(eps) if !(pg <= eps) => native::STATUS_STEP_BOUND,
                        _ => native::STATUS_CONVERGED,
                    },
                    ExitStatus::NotConvergedIterations => native::STATUS_MAX_ITERATIONS,
                    ExitStatus::NotConvergedOutOfTime => native::STATUS_MAX_DURATION,
                };
                SolveResult {
                    nu: PyArray1::from_vec(py, physical(&z, &p)).unbind(),
                    z: PyArray1::from_vec(py, z).unbind(),
                    cost: st.cost_value(),
                    status: status.to_string(),
                    iterations,
                    solve_time_ms: ms,
                    norm_fpr: st.norm_fpr(),
                    tolerance,
                    projected_gradient: pg,
                }
            }
            Err(e) => {
                let status = match e {
                    SolverError::NotFiniteComputation(_) => native::STATUS_NOT_FINITE,
                    _ => native::STATUS_COST_ERROR,
                };
                SolveResult {
                    nu: PyArray1::from_vec(py, physical(&z_start, &p)).unbind(),
                    z: PyArray1::from_vec(py, z_start).unbind(),
                    cost: f64::NAN,
                    status: status.to_string(),
                    iterations: 0,
                    solve_time_ms: ms,
                    norm_fpr: f64::NAN,
                    tolerance,
                    projected_gradient: f64::NAN,
                }
            }
        };
        Ok(result)
    }
}

/// A solve's caps: iterations and wall time over all its restarts, and the restarts.
#[derive(Clone, Copy)]
struct Caps {
    iterations: usize,
    duration: Option<Duration>,
    restarts: usize,
}

/// How `solve_loop` ended: OpEn's last result, the plan, and what the caller reports.
struct Stop {
    result: Result<SolverStatus<f64>, SolverError>,
    z: Vec<f64>,
    elapsed: Duration,
    tolerance: f64,
    projected_gradient: f64,
    iterations: usize,
}

/// PANOC from z, restarted from its own plan while, under the gradient rule, a solve meets its
/// step bound with the projected gradient still above eps (the step size shrank during the
/// solve, so the bound set from gamma_0 let it stop early). Each restart sets its bound from
/// a fresh gamma_0 at the plan it starts from; iterations and wall time are capped over all of
/// them. A restart that fails returns the plan before it.
fn solve_loop(cache: &mut PANOCCache<f64>, backend: Backend, rule: (f64, Option<f64>, f64), caps: Caps,
              p: &[f64], mut z: Vec<f64>) -> Stop {
    let lo = vec![0.0; NZ];
    let hi = vec![1.0; NZ];
    let bounds = Rectangle::new(Some(&lo), Some(&hi));
    let memo = RefCell::new(Memo::new());
    let f = |u: &[f64], c: &mut f64| match backend {
        Backend::Native => memo.borrow_mut().cost(u, p, c),
        Backend::Casadi => backend.cost(u, p, c),
    };
    let df = |u: &[f64], g: &mut [f64]| match backend {
        Backend::Native if memo.borrow().gradient(u, g) => Ok(()),
        _ => backend.grad(u, p, g),
    };
    let t0 = Instant::now();
    let (mut iterations, mut restarts) = (0, 0);
    let mut last: Option<Stop> = None;
    loop {
        let tolerance = step_tolerance(rule, backend, &memo, &z, p);
        let mut opt = PANOCOptimizer::new(Problem::new(&bounds, &df, &f), &mut *cache)
            .with_tolerance(tolerance)
            .with_max_iter(caps.iterations - iterations);
        if let Some(d) = caps.duration {
            opt = opt.with_max_duration(d.saturating_sub(t0.elapsed()));
        }
        let before = z.clone();
        let result = opt.solve(&mut z);
        let st = match (result, last.take()) {
            (Ok(st), _) => st,
            (Err(_), Some(prev)) => return Stop { z: before, elapsed: t0.elapsed(), ..prev },
            (Err(e), None) => {
                return Stop { result: Err(e), z, elapsed: t0.elapsed(), tolerance,
                              projected_gradient: f64::NAN, iterations }
            }
        };
        iterations += st.iterations();
        let pg = projected_gradient(backend, &memo, &z, p);
        let early = st.exit_status() == ExitStatus::Converged && rule.1.is_some_and(|eps| !(pg <= eps));
        let room = iterations < caps.iterations && caps.duration.is_none_or(|d| t0.elapsed() < d);
        let again = early && room && restarts < caps.restarts;
        let stop = Stop { result: Ok(st), z: Vec::new(), elapsed: t0.elapsed(), tolerance,
                          projected_gradient: pg, iterations };
        if !again {
            return Stop { z, ..stop };
        }
        last = Some(stop);
        restarts += 1;
    }
}

/// The bound on gamma * ||fpr|| (OpEn's stopping test) for a solve from u.
///
/// `rule` = (tolerance, gradient_tolerance, max_tolerance). Without a gradient tolerance it is
/// `tolerance`. With one, eps, it is eps * gamma_0 clamped to [tolerance, max(tolerance,
/// max_tolerance)], where gamma_0 = 0.95 / L_0 is the step size OpEn starts from and L_0 its
/// finite-difference Lipschitz estimate at u, computed the same way. gamma * ||fpr|| is about
/// gamma * ||projected gradient||, so where the clamp does not bind and the step size stays
/// gamma_0 the test bounds the projected gradient by eps. Where the floor `tolerance` binds
/// (a stiff step, the hull close to a pier) or gamma shrinks during the solve, it bounds it
/// only by `tolerance` / gamma > eps; where the ceiling binds (a soft step) by less than eps.
/// The solve's status says which: `step_bound` when the returned projected gradient is above
/// eps. The two gradients are kept in the memo, so OpEn's `init` does not evaluate them again.
fn step_tolerance(rule: (f64, Option<f64>, f64), backend: Backend, memo: &RefCell<Memo>, u: &[f64], p: &[f64]) -> f64 {
    let (tolerance, gradient_tolerance, max_tolerance) = rule;
    let Some(eps) = gradient_tolerance else { return tolerance };
    let (h, uh) = lipschitz_probe(u);
    let (mut g0, mut g1) = (vec![0.0; NZ], vec![0.0; NZ]);
    let ok = match backend {
        Backend::Native => {
            let mut m = memo.borrow_mut();
            let a = m.evaluate(u, p).map(|s| g0.copy_from_slice(&s.g)).is_some();
            a && m.evaluate(&uh, p).map(|s| g1.copy_from_slice(&s.g)).is_some()
        }
        Backend::Casadi => backend.grad(u, p, &mut g0).is_ok() && backend.grad(&uh, p, &mut g1).is_ok(),
    };
    if !ok {
        return tolerance; // the solve fails on the same evaluation and reports it
    }
    let l0 = norm2(g1.iter().zip(&g0).map(|(a, b)| a - b)) / norm2(h.iter().copied());
    (eps * 0.95 / l0.max(1e-10)).clamp(tolerance, max_tolerance.max(tolerance))
}

/// ||z - clamp(z - grad J(z), 0, 1)||, the projected gradient at z (NaN if not evaluable).
fn projected_gradient(backend: Backend, memo: &RefCell<Memo>, z: &[f64], p: &[f64]) -> f64 {
    let mut g = vec![0.0; NZ];
    let ok = match backend {
        Backend::Native => memo.borrow_mut().evaluate(z, p).map(|s| g.copy_from_slice(&s.g)).is_some(),
        Backend::Casadi => backend.grad(z, p, &mut g).is_ok(),
    };
    if !ok {
        return f64::NAN;
    }
    norm2(z.iter().zip(&g).map(|(zi, gi)| zi - (zi - gi).clamp(0.0, 1.0)))
}

/// nu = nu_min + (nu_max - nu_min) z, component by component.
fn physical(z: &[f64], p: &[f64]) -> Vec<f64> {
    let (lo, hi) = (&p[native::OFF_NU_MIN..native::OFF_NU_MIN + 3], &p[native::OFF_NU_MAX..native::OFF_NU_MAX + 3]);
    z.iter().enumerate().map(|(k, &v)| lo[k % 3] + (hi[k % 3] - lo[k % 3]) * v).collect()
}

/// "release" or "debug": the cargo profile this extension was built with.
#[pyfunction]
fn build_profile() -> &'static str {
    env!("PROFILE")
}

#[pymodule]
fn _solver(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Solver>()?;
    m.add_class::<SolveResult>()?;
    m.add_function(wrap_pyfunction!(build_profile, m)?)?;
    m.add("N_DECISION", NZ)?;
    m.add("N_PARAMETERS", NP)?;
    m.add("ENGINE_VERSION", env!("ENGINE_VERSION"))?;
    m.add("RUSTFLAGS", env!("AUTOBERTH_RUSTFLAGS"))?;
    let sizes = pyo3::types::PyDict::new(m.py());
    sizes.set_item("horizon", native::HORIZON)?;
    sizes.set_item("dt", native::DT)?;
    sizes.set_item("n_static", native::N_STATIC)?;
    sizes.set_item("n_moving", native::N_MOVING)?;
    sizes.set_item("n_path", native::N_PATH)?;
    sizes.set_item("n_boundary", native::N_BOUNDARY)?;
    m.add("SIZES", sizes)?;
    Ok(())
}
