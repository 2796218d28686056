//! The C boundary: the FMI 2.0 types generated from `include/`, and the
//! bodies of every exported function. All of Spool's `unsafe` lives here.
//!
//! The exports themselves are generated inside each FMU crate by
//! [`export_fmi2!`](crate::export_fmi2) (a cdylib only exports symbols of its
//! own crate once `--exclude-libs=ALL` hides the dependencies'); each is a
//! one-line call into a function below, wrapped in [`guard`].

#![allow(
    non_camel_case_types,
    non_snake_case,
    non_upper_case_globals,
    dead_code
)]

use std::ffi::{CStr, CString, c_void};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::PathBuf;

use crate::instance::{Fmi2Api, Instance};
use crate::logger::{Logger, Sink, Status};
use crate::model::{Model, ModelInfo};
use crate::snapshot::Snapshot;
use crate::state_table::Call;
use crate::variables::VarType;

include!(concat!(env!("OUT_DIR"), "/fmi2.rs"));

/// A new instance, or the logger back with the reason it could not be made.
pub type Created = Result<Box<dyn Fmi2Api>, (Logger, String)>;

/// How to make an instance of one model: what a registry entry holds.
pub struct Factory {
    pub info: fn() -> &'static ModelInfo,
    pub create: fn(&str, &str, PathBuf, Logger) -> Created,
}

fn create<M: Model>(name: &str, guid: &str, resources: PathBuf, log: Logger) -> Created {
    Ok(Box::new(Instance::<M>::new(name, guid, resources, log)?))
}

/// The registry entry of model `M`.
pub const fn factory<M: Model>() -> Factory {
    Factory {
        info: M::info,
        create: create::<M>,
    }
}

fn to_c(s: Status) -> fmi2Status {
    match s {
        Status::Ok => fmi2Status::fmi2OK,
        Status::Warning => fmi2Status::fmi2Warning,
        Status::Discard => fmi2Status::fmi2Discard,
        Status::Error => fmi2Status::fmi2Error,
        Status::Fatal => fmi2Status::fmi2Fatal,
    }
}

/// What the host gets as `fmi2Component`.
struct Component {
    api: Box<dyn Fmi2Api>,
}

/// The host's logger callback and environment pointer.
struct HostLogger {
    logger: unsafe extern "C" fn(
        fmi2ComponentEnvironment,
        fmi2String,
        fmi2Status,
        fmi2String,
        fmi2String,
        ...
    ),
    env: fmi2ComponentEnvironment,
    name: CString,
}

// SAFETY: FMI 2.0 lets the host call an instance from any thread (never two
// at once), and the callbacks it hands over must work on those threads; the
// environment pointer is only passed back to the host's own logger.
unsafe impl Send for HostLogger {}

impl HostLogger {
    fn emit(&self, status: Status, category: &str, msg: &str) {
        let clean = |s: &str| CString::new(s.replace('\0', " ")).unwrap_or_default();
        let (category, msg) = (clean(category), clean(msg));
        // SAFETY: the logger is the host's, called with its own environment
        // and NUL-terminated strings that outlive the call; the format "%s"
        // consumes exactly the one string argument given (hosts such as fmpy
        // format into a fixed buffer, so the text is never the format).
        unsafe {
            (self.logger)(
                self.env,
                self.name.as_ptr(),
                to_c(status),
                category.as_ptr(),
                c"%s".as_ptr(),
                msg.as_ptr(),
            )
        }
    }
}

fn panic_text(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic payload".to_string()
    }
}

/// Borrows the instance behind `c`.
///
/// # Safety
/// `c` is NULL or a pointer returned by [`instantiate`] and not yet freed,
/// and the host makes no other call on it at the same time (FMI 2.0 rule).
unsafe fn component<'a>(c: fmi2Component) -> Option<&'a mut Component> {
    // SAFETY: per the contract above, a non-NULL `c` is a live, exclusively
    // used `Box<Component>` pointer.
    unsafe { (c as *mut Component).as_mut() }
}

/// Runs one call on an instance: NULL instance and panics become fmi2Error,
/// and a panic's message reaches the host's logger.
///
/// # Safety
/// As for [`component`].
pub unsafe fn guard(
    c: fmi2Component,
    function: &str,
    f: impl FnOnce(&mut dyn Fmi2Api) -> Status,
) -> fmi2Status {
    // SAFETY: forwarded contract.
    let Some(comp) = (unsafe { component(c) }) else {
        return fmi2Status::fmi2Error;
    };
    guard_api(comp.api.as_mut(), function, f)
}

/// The panic barrier of [`guard`], on a live instance: a panic's message
/// goes to the logger and the instance into the error state.
pub fn guard_api(
    api: &mut dyn Fmi2Api,
    function: &str,
    f: impl FnOnce(&mut dyn Fmi2Api) -> Status,
) -> fmi2Status {
    match catch_unwind(AssertUnwindSafe(|| f(&mut *api))) {
        Ok(s) => to_c(s),
        Err(p) => {
            let msg = format!(
                "{function}: internal error (panic): {}",
                panic_text(p.as_ref())
            );
            let _ = catch_unwind(AssertUnwindSafe(|| api.poison(&msg)));
            fmi2Status::fmi2Error
        }
    }
}

/// Reads a C string argument; NULL or invalid UTF-8 is an error message.
///
/// # Safety
/// `s` is NULL or a NUL-terminated string valid for the call.
unsafe fn text<'a>(s: fmi2String, what: &str) -> Result<&'a str, String> {
    if s.is_null() {
        return Err(format!("{what} is NULL"));
    }
    // SAFETY: non-NULL and NUL-terminated per the contract.
    unsafe { CStr::from_ptr(s) }
        .to_str()
        .map_err(|_| format!("{what} is not valid UTF-8"))
}

/// Builds a slice from a C array; NULL is fine only when empty.
///
/// # Safety
/// `p` is NULL or points to `n` valid elements for the duration of the call.
unsafe fn slice<'a, T>(p: *const T, n: usize) -> Option<&'a [T]> {
    if n == 0 {
        return Some(&[]);
    }
    if p.is_null() {
        return None;
    }
    // SAFETY: non-NULL with n elements per the contract.
    Some(unsafe { std::slice::from_raw_parts(p, n) })
}

/// # Safety
/// As for [`slice`], writable.
unsafe fn slice_mut<'a, T>(p: *mut T, n: usize) -> Option<&'a mut [T]> {
    if n == 0 {
        return Some(&mut []);
    }
    if p.is_null() {
        return None;
    }
    // SAFETY: non-NULL with n writable elements per the contract.
    Some(unsafe { std::slice::from_raw_parts_mut(p, n) })
}

/// The folder of the shared library that holds `addr`, for hosts that pass no
/// resource location (libcosim in some paths): `<lib dir>/../../resources`.
fn resources_beside_library(addr: *const c_void) -> Option<PathBuf> {
    let mut info = libc::Dl_info {
        dli_fname: std::ptr::null(),
        dli_fbase: std::ptr::null_mut(),
        dli_sname: std::ptr::null(),
        dli_saddr: std::ptr::null_mut(),
    };
    // SAFETY: dladdr only reads the address and fills `info`; the file name it
    // returns stays valid while the library is loaded, and we copy it at once.
    let found = unsafe { libc::dladdr(addr, &mut info) } != 0;
    if !found || info.dli_fname.is_null() {
        return None;
    }
    // SAFETY: dladdr returned a NUL-terminated path.
    let lib = unsafe { CStr::from_ptr(info.dli_fname) };
    let lib = PathBuf::from(lib.to_str().ok()?);
    Some(lib.parent()?.parent()?.parent()?.join("resources"))
}

/// `fmi2Instantiate`.
///
/// # Safety
/// Arguments as the FMI 2.0 standard defines them.
#[allow(clippy::too_many_arguments)]
pub unsafe fn instantiate(
    registry: &[Factory],
    instance_name: fmi2String,
    fmu_type: fmi2Type,
    guid: fmi2String,
    resource_location: fmi2String,
    functions: *const fmi2CallbackFunctions,
    _visible: fmi2Boolean,
    logging_on: fmi2Boolean,
) -> fmi2Component {
    let body = || -> fmi2Component {
        // SAFETY: `functions` is NULL or the host's callback struct.
        let Some(functions) = (unsafe { functions.as_ref() }) else {
            return std::ptr::null_mut();
        };
        // SAFETY: a NULL or valid C string from the host.
        let name = unsafe { text(instance_name, "instanceName") };
        let sink: Option<Sink> = functions.logger.map(|logger| {
            let host = HostLogger {
                logger,
                env: functions.componentEnvironment,
                name: CString::new(name.clone().unwrap_or("?")).unwrap_or_default(),
            };
            Box::new(move |s: Status, c: &str, m: &str| host.emit(s, c, m)) as Sink
        });
        let log = Logger::new(sink, logging_on != 0);
        let refuse = |log: &Logger, msg: String| {
            log.error(&format!("fmi2Instantiate: {msg}"));
            std::ptr::null_mut()
        };
        let name = match name {
            Ok(n) => n,
            Err(e) => return refuse(&log, e),
        };
        if fmu_type != fmi2Type::fmi2CoSimulation {
            return refuse(
                &log,
                format!(
                    "fmuType {} requested; this FMU supports only co-simulation (fmi2CoSimulation = 1)",
                    fmu_type.0
                ),
            );
        }
        // SAFETY: a NULL or valid C string from the host.
        let guid = match unsafe { text(guid, "fmuGUID") } {
            Ok(g) => g,
            Err(e) => return refuse(&log, e),
        };
        let resources = if resource_location.is_null() {
            resources_beside_library(instantiate as *const c_void).ok_or_else(|| {
                "no resource location given and the library's folder is unknown".to_string()
            })
        } else {
            // SAFETY: a non-NULL C string from the host.
            unsafe { text(resource_location, "fmuResourceLocation") }
                .and_then(crate::resources::dir_from_uri)
        };
        let resources = match resources {
            Ok(r) => r,
            Err(e) => return refuse(&log, e),
        };
        let Some(f) = registry
            .iter()
            .find(|f| (f.info)().guid().is_ok_and(|g| g == guid))
        else {
            let known: Vec<String> = registry
                .iter()
                .map(|f| {
                    format!(
                        "{} {}",
                        (f.info)().identifier,
                        (f.info)().guid().unwrap_or_default()
                    )
                })
                .collect();
            return refuse(
                &log,
                format!(
                    "GUID {guid} matches no model in this binary ({}); the modelDescription.xml and the binary come from different builds",
                    known.join(", ")
                ),
            );
        };
        match (f.create)(name, guid, resources, log) {
            Ok(api) => Box::into_raw(Box::new(Component { api })) as fmi2Component,
            Err((log, e)) => {
                log.error(&e);
                std::ptr::null_mut()
            }
        }
    };
    catch_unwind(AssertUnwindSafe(body)).unwrap_or(std::ptr::null_mut())
}

/// `fmi2FreeInstance`.
///
/// # Safety
/// `c` is NULL or a live instance, not used again after this call.
pub unsafe fn free_instance(c: fmi2Component) {
    if !c.is_null() {
        // SAFETY: `c` came from Box::into_raw in `instantiate` and is freed once.
        let comp = unsafe { Box::from_raw(c as *mut Component) };
        let _ = catch_unwind(AssertUnwindSafe(move || drop(comp)));
    }
}

/// `fmi2SetDebugLogging`.
///
/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn set_debug_logging(
    c: fmi2Component,
    on: fmi2Boolean,
    n: usize,
    categories: *const fmi2String,
) -> fmi2Status {
    // SAFETY: FMI contract for c; categories holds n C strings.
    unsafe {
        guard(c, "fmi2SetDebugLogging", |api| {
            let Some(list) = slice(categories, n) else {
                api.log_error("fmi2SetDebugLogging: categories is NULL with nCategories > 0");
                return Status::Error;
            };
            let mut names = Vec::with_capacity(n);
            for &p in list {
                match text(p, "a log category") {
                    Ok(s) => names.push(s),
                    Err(e) => {
                        api.log_error(&format!("fmi2SetDebugLogging: {e}"));
                        return Status::Error;
                    }
                }
            }
            api.set_debug_logging(on != 0, &names)
        })
    }
}

/// `fmi2SetupExperiment`.
///
/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn setup_experiment(
    c: fmi2Component,
    tolerance_defined: fmi2Boolean,
    tolerance: fmi2Real,
    start: fmi2Real,
    stop_defined: fmi2Boolean,
    stop: fmi2Real,
) -> fmi2Status {
    // SAFETY: FMI contract for c.
    unsafe {
        guard(c, "fmi2SetupExperiment", |api| {
            api.setup_experiment(
                start,
                (stop_defined != 0).then_some(stop),
                (tolerance_defined != 0).then_some(tolerance),
            )
        })
    }
}

/// The simple calls that take only the instance.
///
/// # Safety
/// FMI 2.0 contract for c.
pub unsafe fn simple(
    c: fmi2Component,
    function: &str,
    f: fn(&mut dyn Fmi2Api) -> Status,
) -> fmi2Status {
    // SAFETY: forwarded.
    unsafe { guard(c, function, f) }
}

fn type_of(function: &str) -> VarType {
    if function.ends_with("Real") {
        VarType::Real
    } else if function.ends_with("Integer") {
        VarType::Integer
    } else {
        VarType::Boolean
    }
}

/// `fmi2GetReal`: values written straight into the host's array.
///
/// # Safety
/// FMI 2.0 arguments: vr and value hold nvr elements.
pub unsafe fn get_real(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *mut fmi2Real,
) -> fmi2Status {
    // SAFETY: FMI contract for c, vr and value.
    unsafe {
        guard(c, "fmi2GetReal", |api| {
            match (slice(vr, n), slice_mut(value, n)) {
                (Some(vr), Some(out)) => api.get(VarType::Real, vr, out),
                _ => {
                    api.log_error("fmi2GetReal: vr or value is NULL with nvr > 0");
                    Status::Error
                }
            }
        })
    }
}

/// `fmi2GetInteger` and `fmi2GetBoolean` (both C ints), in chunks on the stack.
///
/// # Safety
/// FMI 2.0 arguments: vr and value hold nvr elements.
pub unsafe fn get_int(
    c: fmi2Component,
    function: &str,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *mut fmi2Integer,
) -> fmi2Status {
    let ty = type_of(function);
    // SAFETY: FMI contract for c, vr and value.
    unsafe {
        guard(c, function, |api| {
            match (slice(vr, n), slice_mut(value, n)) {
                (Some(vr), Some(out)) => {
                    let mut buf = [0.0; 32];
                    for (vrs, outs) in vr.chunks(32).zip(out.chunks_mut(32)) {
                        let b = &mut buf[..vrs.len()];
                        let s = api.get(ty, vrs, b);
                        if s != Status::Ok {
                            return s;
                        }
                        for (o, x) in outs.iter_mut().zip(b.iter()) {
                            *o = *x as i32;
                        }
                    }
                    Status::Ok
                }
                _ => {
                    api.log_error(&format!("{function}: vr or value is NULL with nvr > 0"));
                    Status::Error
                }
            }
        })
    }
}

/// `fmi2SetReal`.
///
/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn set_real(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *const fmi2Real,
) -> fmi2Status {
    // SAFETY: FMI contract for c, vr and value.
    unsafe {
        guard(c, "fmi2SetReal", |api| {
            match (slice(vr, n), slice(value, n)) {
                (Some(vr), Some(v)) => api.set(VarType::Real, vr, v),
                _ => {
                    api.log_error("fmi2SetReal: vr or value is NULL with nvr > 0");
                    Status::Error
                }
            }
        })
    }
}

/// `fmi2SetInteger` and `fmi2SetBoolean`.
///
/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn set_int(
    c: fmi2Component,
    function: &str,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *const fmi2Integer,
) -> fmi2Status {
    let ty = type_of(function);
    // SAFETY: FMI contract for c, vr and value.
    unsafe {
        guard(c, function, |api| match (slice(vr, n), slice(value, n)) {
            (Some(vr), Some(v)) => {
                let mut buf = [0.0; 32];
                // Booleans arrive as any int; FMI says nonzero is true.
                for (vrs, vals) in vr.chunks(32).zip(v.chunks(32)) {
                    let b = &mut buf[..vrs.len()];
                    for (x, &i) in b.iter_mut().zip(vals) {
                        *x = if ty == VarType::Boolean {
                            f64::from(u8::from(i != 0))
                        } else {
                            f64::from(i)
                        };
                    }
                    let s = api.set(ty, vrs, b);
                    if s != Status::Ok {
                        return s;
                    }
                }
                Status::Ok
            }
            _ => {
                api.log_error(&format!("{function}: vr or value is NULL with nvr > 0"));
                Status::Error
            }
        })
    }
}

/// `fmi2GetString` / `fmi2SetString`: Spool FMUs have no String variables.
///
/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn string_access(
    c: fmi2Component,
    set: bool,
    vr: *const fmi2ValueReference,
    n: usize,
) -> fmi2Status {
    let function = if set {
        "fmi2SetString"
    } else {
        "fmi2GetString"
    };
    // SAFETY: FMI contract for c and vr.
    unsafe {
        guard(c, function, |api| match slice(vr, n) {
            Some(vr) if set => api.set_string(vr),
            Some(vr) => api.get_string(vr),
            None => {
                api.log_error(&format!("{function}: vr is NULL with nvr > 0"));
                Status::Error
            }
        })
    }
}

/// `fmi2GetFMUstate`: a new state, or the host's earlier one overwritten.
///
/// # Safety
/// FMI 2.0 arguments; `*state` is NULL or a state this FMU returned.
pub unsafe fn get_fmu_state(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    // SAFETY: FMI contract for c and state.
    unsafe {
        guard(c, "fmi2GetFMUstate", |api| {
            let Some(slot) = state.as_mut() else {
                api.log_error("fmi2GetFMUstate: FMUstate is NULL");
                return Status::Error;
            };
            match api.get_fmu_state() {
                Ok(s) => {
                    match (*slot as *mut Snapshot).as_mut() {
                        Some(old) => *old = s,
                        None => *slot = Box::into_raw(Box::new(s)) as fmi2FMUstate,
                    }
                    Status::Ok
                }
                Err(e) => e,
            }
        })
    }
}

/// # Safety
/// `state` is NULL or a state this FMU returned and not freed.
unsafe fn snapshot_ref<'a>(state: fmi2FMUstate) -> Option<&'a Snapshot> {
    // SAFETY: per the contract, a live Box<Snapshot> pointer.
    unsafe { (state as *const Snapshot).as_ref() }
}

/// `fmi2SetFMUstate`.
///
/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn set_fmu_state(c: fmi2Component, state: fmi2FMUstate) -> fmi2Status {
    // SAFETY: FMI contract for c and state.
    unsafe {
        guard(c, "fmi2SetFMUstate", |api| match snapshot_ref(state) {
            Some(s) => api.set_fmu_state(s),
            None => {
                api.log_error("fmi2SetFMUstate: FMUstate is NULL");
                Status::Error
            }
        })
    }
}

/// `fmi2FreeFMUstate`.
///
/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn free_fmu_state(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    // SAFETY: FMI contract for c and state.
    unsafe {
        guard(c, "fmi2FreeFMUstate", |_| {
            if let Some(slot) = state.as_mut()
                && !slot.is_null()
            {
                drop(Box::from_raw(*slot as *mut Snapshot));
                *slot = std::ptr::null_mut();
            }
            Status::Ok
        })
    }
}

/// `fmi2SerializedFMUstateSize`.
///
/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn serialized_size(
    c: fmi2Component,
    state: fmi2FMUstate,
    size: *mut usize,
) -> fmi2Status {
    // SAFETY: FMI contract for c, state and size.
    unsafe {
        guard(c, "fmi2SerializedFMUstateSize", |api| {
            match (snapshot_ref(state), size.as_mut()) {
                (Some(s), Some(out)) => match api.serialize_fmu_state(s) {
                    Ok(b) => {
                        *out = b.len();
                        Status::Ok
                    }
                    Err(e) => e,
                },
                _ => {
                    api.log_error("fmi2SerializedFMUstateSize: FMUstate or size is NULL");
                    Status::Error
                }
            }
        })
    }
}

/// `fmi2SerializeFMUstate`.
///
/// # Safety
/// FMI 2.0 arguments: `buf` holds `size` bytes.
pub unsafe fn serialize(
    c: fmi2Component,
    state: fmi2FMUstate,
    buf: *mut fmi2Byte,
    size: usize,
) -> fmi2Status {
    // SAFETY: FMI contract for c, state and buf.
    unsafe {
        guard(c, "fmi2SerializeFMUstate", |api| {
            let Some(s) = snapshot_ref(state) else {
                api.log_error("fmi2SerializeFMUstate: FMUstate is NULL");
                return Status::Error;
            };
            let bytes = match api.serialize_fmu_state(s) {
                Ok(b) => b,
                Err(e) => return e,
            };
            match slice_mut(buf as *mut u8, size) {
                Some(out) if out.len() >= bytes.len() => {
                    out[..bytes.len()].copy_from_slice(&bytes);
                    Status::Ok
                }
                _ => {
                    api.log_error(&format!(
                        "fmi2SerializeFMUstate: buffer of {size} bytes is NULL or smaller than the {} bytes fmi2SerializedFMUstateSize reports",
                        bytes.len()
                    ));
                    Status::Error
                }
            }
        })
    }
}

/// `fmi2DeSerializeFMUstate`.
///
/// # Safety
/// FMI 2.0 arguments: `buf` holds `size` bytes.
pub unsafe fn deserialize(
    c: fmi2Component,
    buf: *const fmi2Byte,
    size: usize,
    state: *mut fmi2FMUstate,
) -> fmi2Status {
    // SAFETY: FMI contract for c, buf and state.
    unsafe {
        guard(c, "fmi2DeSerializeFMUstate", |api| {
            let (Some(bytes), Some(slot)) = (slice(buf as *const u8, size), state.as_mut()) else {
                api.log_error("fmi2DeSerializeFMUstate: serializedState or FMUstate is NULL");
                return Status::Error;
            };
            match api.deserialize_fmu_state(bytes) {
                Ok(s) => {
                    match (*slot as *mut Snapshot).as_mut() {
                        Some(old) => *old = s,
                        None => *slot = Box::into_raw(Box::new(s)) as fmi2FMUstate,
                    }
                    Status::Ok
                }
                Err(e) => e,
            }
        })
    }
}

/// Calls this FMU declares unsupported in its capability flags.
///
/// # Safety
/// FMI 2.0 contract for c.
pub unsafe fn unsupported(c: fmi2Component, call: Call, function: &'static str) -> fmi2Status {
    // SAFETY: forwarded.
    unsafe { guard(c, function, |api| api.unsupported(call, function)) }
}

/// `fmi2DoStep`.
///
/// # Safety
/// FMI 2.0 contract for c.
pub unsafe fn do_step(c: fmi2Component, t: fmi2Real, h: fmi2Real) -> fmi2Status {
    // SAFETY: forwarded.
    unsafe { guard(c, "fmi2DoStep", |api| api.do_step(t, h)) }
}

/// `fmi2GetStatus`.
///
/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn get_status(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2Status,
) -> fmi2Status {
    // SAFETY: FMI contract for c and value.
    unsafe {
        guard(c, "fmi2GetStatus", |api| {
            let Some(out) = value.as_mut() else {
                api.log_error("fmi2GetStatus: value is NULL");
                return Status::Error;
            };
            if kind != fmi2StatusKind::fmi2DoStepStatus {
                api.log_error(&format!(
                    "fmi2GetStatus: status kind {} is not provided (only fmi2DoStepStatus)",
                    kind.0
                ));
                return Status::Discard;
            }
            match api.do_step_status() {
                Ok(s) => {
                    *out = to_c(s);
                    Status::Ok
                }
                Err(e) => e,
            }
        })
    }
}

/// `fmi2GetRealStatus`: fmi2LastSuccessfulTime.
///
/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn get_real_status(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2Real,
) -> fmi2Status {
    // SAFETY: FMI contract for c and value.
    unsafe {
        guard(c, "fmi2GetRealStatus", |api| {
            let Some(out) = value.as_mut() else {
                api.log_error("fmi2GetRealStatus: value is NULL");
                return Status::Error;
            };
            if kind != fmi2StatusKind::fmi2LastSuccessfulTime {
                api.log_error(&format!("fmi2GetRealStatus: status kind {} is not provided (only fmi2LastSuccessfulTime)", kind.0));
                return Status::Discard;
            }
            match api.last_successful_time() {
                Ok(t) => {
                    *out = t;
                    Status::Ok
                }
                Err(e) => e,
            }
        })
    }
}

/// `fmi2GetBooleanStatus`: fmi2Terminated.
///
/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn get_boolean_status(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    // SAFETY: FMI contract for c and value.
    unsafe {
        guard(c, "fmi2GetBooleanStatus", |api| {
            let Some(out) = value.as_mut() else {
                api.log_error("fmi2GetBooleanStatus: value is NULL");
                return Status::Error;
            };
            if kind != fmi2StatusKind::fmi2Terminated {
                api.log_error(&format!(
                    "fmi2GetBooleanStatus: status kind {} is not provided (only fmi2Terminated)",
                    kind.0
                ));
                return Status::Discard;
            }
            match api.terminated() {
                Ok(t) => {
                    *out = fmi2Boolean::from(t);
                    Status::Ok
                }
                Err(e) => e,
            }
        })
    }
}

/// `fmi2GetIntegerStatus` and `fmi2GetStringStatus`: no such statuses.
///
/// # Safety
/// FMI 2.0 contract for c.
pub unsafe fn no_status(c: fmi2Component, function: &'static str) -> fmi2Status {
    // SAFETY: forwarded.
    unsafe {
        guard(c, function, |api| {
            api.log_error(&format!(
                "{function}: this FMU provides no status of this type"
            ));
            Status::Discard
        })
    }
}
