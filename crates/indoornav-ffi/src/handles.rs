//! The handle registry. A handle given to the caller is a number in pointer clothing: the library never
//! dereferences it, it looks it up here. So a NULL handle, a freed one, one never issued or one of the
//! wrong kind is an error code, never undefined behaviour. Numbers are not reused (a counter; on 32-bit
//! targets it would wrap after 4 billion handles).
//!
//! The registry is read-locked only for the lookup; the object is shared out as an `Arc`, so freeing a
//! handle while another thread is inside a call on it is safe (the object lives until that call returns).
//! Engines and logs sit behind their own mutex: calls on one handle are serialised, calls on different
//! handles run in parallel.

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, LazyLock, Mutex, MutexGuard, RwLock};

use crate::engine::EngineObj;
use crate::log::LogObj;
use crate::map::MapObj;
use crate::status::{Failure, Res, INDOORNAV_ERR_INVALID_HANDLE, INDOORNAV_ERR_NULL_HANDLE, INDOORNAV_ERR_PANIC};

/// What a handle refers to.
pub(crate) enum Object {
    Map(Arc<MapObj>),
    Engine(Arc<Mutex<EngineObj>>),
    Log(Arc<Mutex<LogObj>>),
}

impl Object {
    fn kind(&self) -> Kind {
        match self {
            Object::Map(_) => Kind::Map,
            Object::Engine(_) => Kind::Engine,
            Object::Log(_) => Kind::Log,
        }
    }
}

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub(crate) enum Kind {
    Map,
    Engine,
    Log,
}

impl Kind {
    fn name(self) -> &'static str {
        match self {
            Kind::Map => "a site map",
            Kind::Engine => "an engine",
            Kind::Log => "a log",
        }
    }
}

/// Handle numbers are already unique; hashing them again would only cost time on every call.
#[derive(Default)]
struct IdHasher(u64);

impl Hasher for IdHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.0 = (self.0 << 8) | u64::from(*b);
        }
    }
    fn write_usize(&mut self, n: usize) {
        // Spread the low bits (consecutive ids) over the table; any odd multiplier does.
        self.0 = (n as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    }
}

type Table = HashMap<usize, Object, BuildHasherDefault<IdHasher>>;

static REGISTRY: LazyLock<RwLock<Table>> = LazyLock::new(|| RwLock::new(Table::default()));
/// Starts high so that small integers mistaken for handles are not found.
static NEXT_ID: AtomicUsize = AtomicUsize::new(0x1000);

fn read_table() -> std::sync::RwLockReadGuard<'static, Table> {
    // Only map operations run under the lock, so a poisoned lock still holds a consistent table.
    REGISTRY.read().unwrap_or_else(|e| e.into_inner())
}

fn write_table() -> std::sync::RwLockWriteGuard<'static, Table> {
    REGISTRY.write().unwrap_or_else(|e| e.into_inner())
}

/// Registers an object; its handle number.
pub(crate) fn insert(obj: Object) -> usize {
    let mut id = NEXT_ID.fetch_add(1, Ordering::Relaxed);
    if id == 0 {
        // Wrapped (32-bit targets only): 0 is NULL.
        id = NEXT_ID.fetch_add(1, Ordering::Relaxed);
    }
    write_table().insert(id, obj);
    id
}

fn missing(id: usize, want: Kind) -> Failure {
    if id == 0 {
        return Failure::new(INDOORNAV_ERR_NULL_HANDLE, format!("the handle is NULL ({} was expected)", want.name()));
    }
    Failure::new(
        INDOORNAV_ERR_INVALID_HANDLE,
        format!("handle {id:#x} is not a live handle of this library (freed already, or never issued)"),
    )
}

fn wrong(id: usize, want: Kind, got: Kind) -> Failure {
    Failure::new(INDOORNAV_ERR_INVALID_HANDLE, format!("handle {id:#x} is {}, not {}", got.name(), want.name()))
}

/// Unregisters the object of a handle. Freeing NULL is not an error (`Ok(None)`).
pub(crate) fn remove(id: usize, want: Kind) -> Res<Option<Object>> {
    if id == 0 {
        return Ok(None);
    }
    let mut t = write_table();
    match t.get(&id).map(Object::kind) {
        None => Err(missing(id, want)),
        Some(k) if k != want => Err(wrong(id, want, k)),
        Some(_) => Ok(t.remove(&id)),
    }
}

pub(crate) fn map(id: usize) -> Res<Arc<MapObj>> {
    match read_table().get(&id) {
        Some(Object::Map(m)) => Ok(m.clone()),
        Some(o) => Err(wrong(id, Kind::Map, o.kind())),
        None => Err(missing(id, Kind::Map)),
    }
}

pub(crate) fn engine(id: usize) -> Res<Arc<Mutex<EngineObj>>> {
    match read_table().get(&id) {
        Some(Object::Engine(e)) => Ok(e.clone()),
        Some(o) => Err(wrong(id, Kind::Engine, o.kind())),
        None => Err(missing(id, Kind::Engine)),
    }
}

pub(crate) fn log(id: usize) -> Res<Arc<Mutex<LogObj>>> {
    match read_table().get(&id) {
        Some(Object::Log(l)) => Ok(l.clone()),
        Some(o) => Err(wrong(id, Kind::Log, o.kind())),
        None => Err(missing(id, Kind::Log)),
    }
}

/// Locks an engine or log. A panic inside an earlier call on the same handle poisons it: its state may be
/// half-updated, so it refuses further calls.
pub(crate) fn lock<T>(m: &Mutex<T>) -> Res<MutexGuard<'_, T>> {
    m.lock().map_err(|_| {
        Failure::new(INDOORNAV_ERR_PANIC, "an earlier call on this handle failed inside the library; free the handle")
    })
}
