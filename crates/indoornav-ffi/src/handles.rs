//! The handle registry. A handle given to the caller is a number in pointer clothing: the library never
//! dereferences it, it looks it up here. So a NULL handle, a freed one, one never issued or one of the
//! wrong kind is an error code, never undefined behaviour. Numbers are not reused (a counter; on 32-bit
//! targets it would wrap after 4 billion handles).
//!
//! Engines and logs sit behind their own mutex (a `Shared`): calls on one handle are serialised, calls on
//! different handles run in parallel. Freeing takes the object out of the registry and then, under its
//! mutex, drops its content: a call in progress on another thread finishes first, later calls find it
//! empty. Pushes are the hot path (one per sensor sample), so each thread remembers the last engine and the
//! last log it used and reaches them without the registry's lock; the remembered shell costs a few bytes
//! once freed. Site maps are shared out as an `Arc` (engines keep theirs).

use std::cell::RefCell;
use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, LazyLock, Mutex, MutexGuard, RwLock};

use crate::engine::EngineObj;
use crate::log::LogObj;
use crate::map::MapObj;
use crate::status::{Failure, Res, INDOORNAV_ERR_INVALID_HANDLE, INDOORNAV_ERR_NULL_HANDLE, INDOORNAV_ERR_PANIC};

/// An engine or a log: `None` once freed.
pub(crate) type Shared<T> = Arc<Mutex<Option<T>>>;

/// What a handle refers to.
pub(crate) enum Object {
    Map(Arc<MapObj>),
    Engine(Shared<EngineObj>),
    Log(Shared<LogObj>),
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

/// Unregisters the object of a handle and drops it (after a call in progress on it). Freeing NULL is not an
/// error.
pub(crate) fn remove(id: usize, want: Kind) -> Res<()> {
    if id == 0 {
        return Ok(());
    }
    let obj = {
        let mut t = write_table();
        match t.get(&id).map(Object::kind) {
            None => return Err(missing(id, want)),
            Some(k) if k != want => return Err(wrong(id, want, k)),
            Some(_) => t.remove(&id),
        }
    };
    // Outside the registry's lock: waiting for a long call on this handle must not stall the others.
    match obj {
        Some(Object::Engine(e)) => drop(e.lock().unwrap_or_else(|p| p.into_inner()).take()),
        Some(Object::Log(l)) => drop(l.lock().unwrap_or_else(|p| p.into_inner()).take()),
        Some(Object::Map(_)) | None => {}
    }
    Ok(())
}

pub(crate) fn map(id: usize) -> Res<Arc<MapObj>> {
    match read_table().get(&id) {
        Some(Object::Map(m)) => Ok(m.clone()),
        Some(o) => Err(wrong(id, Kind::Map, o.kind())),
        None => Err(missing(id, Kind::Map)),
    }
}

/// A remembered handle and its object.
type Remembered<T> = Option<(usize, Shared<T>)>;

/// The engine and the log this thread used last.
#[derive(Default)]
struct Recent {
    engine: Remembered<EngineObj>,
    log: Remembered<LogObj>,
}

thread_local! {
    static RECENT: RefCell<Recent> = RefCell::new(Recent::default());
}

/// Runs `f` on the locked content of a shared object; a freed one is an invalid handle.
#[inline]
fn run<T, R>(id: usize, kind: Kind, m: &Mutex<Option<T>>, f: impl FnOnce(&mut T) -> Res<R>) -> Res<R> {
    match lock(m)?.as_mut() {
        Some(obj) => f(obj),
        None => Err(missing(id, kind)),
    }
}

/// Runs `f` on the locked object of handle `id`: this thread's remembered one when it is that handle, else
/// the registry's (then remembered). `f` must not create, free or look up handles.
#[inline]
fn with_shared<T, R>(
    id: usize,
    kind: Kind,
    slot: fn(&mut Recent) -> &mut Remembered<T>,
    of: fn(&Object) -> Option<&Shared<T>>,
    f: impl FnOnce(&mut T) -> Res<R>,
) -> Res<R> {
    let mut f = Some(f);
    // The fast path borrows the remembered object for the call: no registry lock, no reference count.
    let hit = RECENT.try_with(|r| {
        let mut r = r.try_borrow_mut().ok()?;
        match slot(&mut r) {
            Some((k, m)) if *k == id => f.take().map(|f| run(id, kind, m, f)),
            _ => None,
        }
    });
    if let Ok(Some(res)) = hit {
        return res;
    }
    let Some(f) = f else { return Err(Failure::new(INDOORNAV_ERR_PANIC, "handle lookup: the call was lost")) };
    let m = match read_table().get(&id) {
        Some(o) => match of(o) {
            Some(m) => m.clone(),
            None => return Err(wrong(id, kind, o.kind())),
        },
        None => return Err(missing(id, kind)),
    };
    let _ = RECENT.try_with(|r| {
        if let Ok(mut r) = r.try_borrow_mut() {
            *slot(&mut r) = Some((id, m.clone()));
        }
    });
    run(id, kind, &m, f)
}

/// Runs `f` on the engine of a handle, locked. `f` must not create, free or look up handles.
pub(crate) fn with_engine<R>(id: usize, f: impl FnOnce(&mut EngineObj) -> Res<R>) -> Res<R> {
    fn of(o: &Object) -> Option<&Shared<EngineObj>> {
        match o {
            Object::Engine(e) => Some(e),
            _ => None,
        }
    }
    with_shared(id, Kind::Engine, |r| &mut r.engine, of, f)
}

/// As [`with_engine`], for a log.
pub(crate) fn with_log<R>(id: usize, f: impl FnOnce(&mut LogObj) -> Res<R>) -> Res<R> {
    fn of(o: &Object) -> Option<&Shared<LogObj>> {
        match o {
            Object::Log(l) => Some(l),
            _ => None,
        }
    }
    with_shared(id, Kind::Log, |r| &mut r.log, of, f)
}

/// Locks an engine or log. A panic inside an earlier call on the same handle poisons it: its state may be
/// half-updated, so it refuses further calls.
#[inline]
pub(crate) fn lock<T>(m: &Mutex<T>) -> Res<MutexGuard<'_, T>> {
    m.lock().map_err(|_| {
        Failure::new(INDOORNAV_ERR_PANIC, "an earlier call on this handle failed inside the library; free the handle")
    })
}
