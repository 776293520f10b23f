//! Running a resolved program: the statements, user functions, and URScript's threads.
//!
//! Threads are cooperative, scheduled on the controller's tick as UR documents them: in each
//! control tick every live thread runs in turn (the program's own first, then the others in
//! the order they were started) until it consumes time (a motion step, `sync()`, `sleep`),
//! and only one runs at any moment. The last thread to finish its slice waits for the next
//! tick ([`Host::wait_tick`]). A thread switch happens only where a thread consumes time, so
//! the statements between two such calls are never interleaved with another thread's: that
//! is what `enter_critical`/`exit_critical` guarantee, and they need no further effect. A
//! thread that consumes time inside a critical section lets the others run meanwhile, as on
//! the controller — URCL's driver relies on it (its servo thread calls `servoj`, its main
//! loop waits on a socket, each inside a critical section). `kill` ends a thread at once
//! (it never runs again); `join` consumes ticks until the thread has ended. When the
//! program's own thread ends, halts or fails, every thread ends; an error in any thread
//! ends the program with that error.
//!
//! Each thread is an OS thread that runs only while it holds the turn, so the arm is never
//! commanded by two threads in one moment, and the order of everything a program does is
//! the order UR's scheduler gives it. A thread handle is a number (1, 2, …; 0 is "no
//! thread", so `kill 0` does nothing, as the idiom `thrd = 0 … kill thrd` needs).

use std::collections::{HashMap, VecDeque};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::Duration;

use super::parser::{Callee, Expr, Program, Scope, Stmt, Var};
use super::{Host, NewHost, ScriptError, Value};

/// Live threads a program may have at once (its own included).
pub const MAX_THREADS: usize = 64;
/// Calls of user functions a thread may have under way at once.
pub const MAX_CALL_DEPTH: usize = 64;
/// The most memory one value may hold ([`Value::size_bytes`]): a string of about a million
/// characters, a list of about 30,000 numbers. Building a larger one is a runtime error.
pub const MAX_VALUE_BYTES: usize = 1 << 20;
/// The most memory a program's variables may hold together, every thread's and every call's
/// locals and the globals: over it, the assignment is a runtime error and the program ends.
pub const MAX_PROGRAM_VALUE_BYTES: usize = 16 << 20;

/// A value no larger than [`MAX_VALUE_BYTES`], or the error naming its size.
fn bounded(v: Value) -> Result<Value, ScriptError> {
    let n = v.size_bytes();
    if n > MAX_VALUE_BYTES {
        return Err(unplaced(format!(
            "a value of {n} bytes is over the limit of {MAX_VALUE_BYTES} bytes"
        )));
    }
    Ok(v)
}

struct State {
    /// The thread whose turn it is.
    turn: u64,
    /// Live threads, in the order they run in a tick (the program's own, 0, first).
    live: Vec<u64>,
    /// The live threads that have not yet used their slice of this tick, the turn first.
    pending: VecDeque<u64>,
    /// The program is over: every thread ends.
    over: bool,
    /// The first error of any thread.
    error: Option<ScriptError>,
    next_id: u64,
}

/// The turn-taking of a program's threads.
pub(super) struct Sched {
    state: Mutex<State>,
    turn_changed: Condvar,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

impl Sched {
    fn new() -> Sched {
        Sched {
            state: Mutex::new(State {
                turn: 0,
                live: vec![0],
                pending: VecDeque::from([0]),
                over: false,
                error: None,
                next_id: 1,
            }),
            turn_changed: Condvar::new(),
        }
    }

    /// Waits for `id`'s turn: false when it must end instead (killed, or the program is over).
    fn wait_turn<'a>(&'a self, mut s: MutexGuard<'a, State>, id: u64) -> bool {
        loop {
            if s.over || !s.live.contains(&id) {
                return false;
            }
            if s.turn == id {
                return true;
            }
            s = self
                .turn_changed
                .wait_timeout(s, Duration::from_millis(50))
                .unwrap_or_else(|p| p.into_inner())
                .0;
        }
    }

    /// Hands the turn on from `id`, which is done with this tick (or has ended): to the next
    /// thread still to run in it, or, when there is none, into the next tick, which `id`
    /// waits for (`wait_tick`) before the first thread runs.
    fn pass_turn<'a>(
        &'a self,
        mut s: MutexGuard<'a, State>,
        id: u64,
        wait_tick: &dyn Fn() -> bool,
    ) -> MutexGuard<'a, State> {
        s.pending.retain(|&t| t != id);
        if let Some(&next) = s.pending.front() {
            s.turn = next;
        } else if !s.live.is_empty() {
            drop(s);
            let go_on = wait_tick();
            s = lock(&self.state);
            if go_on {
                // A new round in the same buffer (no allocation a tick).
                let State { live, pending, .. } = &mut *s;
                pending.clear();
                pending.extend(live.iter().copied());
                s.turn = s.pending.front().copied().unwrap_or(id);
            } else {
                s.over = true;
            }
        }
        self.turn_changed.notify_all();
        s
    }

    fn end_program(&self, error: Option<ScriptError>) {
        let mut s = lock(&self.state);
        s.over = true;
        if s.error.is_none() {
            s.error = error;
        }
        self.turn_changed.notify_all();
    }

    fn must_end(&self, id: u64) -> bool {
        let s = lock(&self.state);
        s.over || !s.live.contains(&id)
    }

    /// Takes `id` out of the schedule; `wait_tick` when it held the turn and was the last
    /// of this tick.
    fn finish(&self, id: u64, wait_tick: &dyn Fn() -> bool) {
        let mut s = lock(&self.state);
        let had_turn = s.turn == id && s.live.contains(&id);
        s.live.retain(|&t| t != id);
        if had_turn && !s.over {
            drop(self.pass_turn(s, id, wait_tick));
        } else {
            s.pending.retain(|&t| t != id);
            self.turn_changed.notify_all();
        }
    }
}

/// A thread's place in its program's schedule: what the [`Host`] of that thread calls to
/// consume a tick.
pub struct Gate {
    sched: Arc<Sched>,
    id: u64,
}

impl Gate {
    /// This thread consumes one tick: the other threads get their slices of it, then this
    /// thread's turn comes in the next tick. `wait_tick` waits for the controller's next tick
    /// (it runs only when this thread is the last of the tick). False when the thread must
    /// end instead (killed, or the program is over).
    pub fn tick(&self, wait_tick: &dyn Fn() -> bool) -> bool {
        let s = lock(&self.sched.state);
        if s.over || !s.live.contains(&self.id) {
            return false;
        }
        let s = self.sched.pass_turn(s, self.id, wait_tick);
        self.sched.wait_turn(s, self.id)
    }

    /// The thread's handle (0 for the program's own).
    pub fn id(&self) -> u64 {
        self.id
    }
}

struct Runtime {
    program: Arc<Program>,
    globals: Mutex<HashMap<String, Value>>,
    sched: Arc<Sched>,
    new_host: Arc<NewHost>,
    threads: Mutex<Vec<std::thread::JoinHandle<()>>>,
    /// What the program's variables hold now, bytes ([`MAX_PROGRAM_VALUE_BYTES`]).
    held_bytes: AtomicUsize,
}

enum Flow {
    Next,
    Break,
    Continue,
    Return(Value),
    /// This thread ends (killed, halted, or the program is over).
    End,
}

struct Thread {
    rt: Arc<Runtime>,
    host: Box<dyn Host>,
    id: u64,
    depth: usize,
    /// How many critical sections the thread is in.
    critical_depth: u32,
}

/// Runs `program`; `new_host` makes the [`Host`] of each of its threads (the program's own
/// first). Errors carry the place of the failing statement.
pub fn run(program: Arc<Program>, new_host: Arc<NewHost>) -> Result<(), ScriptError> {
    let sched = Arc::new(Sched::new());
    let rt = Arc::new(Runtime {
        program: Arc::clone(&program),
        globals: Mutex::new(HashMap::new()),
        sched: Arc::clone(&sched),
        new_host: Arc::clone(&new_host),
        threads: Mutex::new(Vec::new()),
        held_bytes: AtomicUsize::new(0),
    });
    let host = new_host(Gate {
        sched: Arc::clone(&sched),
        id: 0,
    });
    let mut main = Thread {
        rt: Arc::clone(&rt),
        host,
        id: 0,
        depth: 0,
        critical_depth: 0,
    };
    let mut locals = HashMap::new();
    let outcome = main.exec(&program.body, &mut locals);
    sched.end_program(outcome.as_ref().err().cloned());
    let threads = std::mem::take(&mut *lock(&rt.threads));
    for t in threads {
        let _ = t.join();
    }
    let error = lock(&sched.state).error.take();
    match (outcome, error) {
        (Err(e), _) | (Ok(_), Some(e)) => Err(e),
        (Ok(_), None) => Ok(()),
    }
}

fn err(at: super::parser::Place, message: String) -> ScriptError {
    ScriptError {
        line: at.line,
        column: at.column,
        message,
    }
}

/// Gives an error without a place (a type error inside an expression) the place of its
/// statement.
fn placed(mut e: ScriptError, at: super::parser::Place) -> ScriptError {
    if e.line == 0 {
        e.line = at.line;
        e.column = at.column;
    }
    e
}

fn unplaced(message: String) -> ScriptError {
    ScriptError {
        line: 0,
        column: 0,
        message,
    }
}

impl Thread {
    fn must_end(&self) -> bool {
        self.host.should_stop() || self.rt.sched.must_end(self.id)
    }

    fn exec(
        &mut self,
        body: &[Stmt],
        locals: &mut HashMap<String, Value>,
    ) -> Result<Flow, ScriptError> {
        for stmt in body {
            if self.must_end() {
                return Ok(Flow::End);
            }
            match stmt {
                Stmt::Assign {
                    target,
                    indices,
                    value,
                    ..
                } => {
                    let v = self.eval(value, locals).map_err(|e| placed(e, target.at))?;
                    if indices.is_empty() {
                        self.store(target, v, locals)
                            .map_err(|e| placed(e, target.at))?;
                    } else {
                        let at: Vec<usize> = indices
                            .iter()
                            .map(|i| self.index(i, locals))
                            .collect::<Result<_, _>>()
                            .map_err(|e| placed(e, target.at))?;
                        let mut whole = self
                            .load(target, locals)
                            .map_err(|e| placed(e, target.at))?;
                        set_element(&mut whole, &at, v).map_err(|m| err(target.at, m))?;
                        let whole = bounded(whole).map_err(|e| placed(e, target.at))?;
                        self.store(target, whole, locals)
                            .map_err(|e| placed(e, target.at))?;
                    }
                }
                Stmt::Expr(e, at) => {
                    self.eval(e, locals).map_err(|x| placed(x, *at))?;
                }
                Stmt::While(cond, body, at) => loop {
                    if self.must_end() {
                        return Ok(Flow::End);
                    }
                    if !self
                        .eval(cond, locals)
                        .map_err(|x| placed(x, *at))?
                        .truthy()
                    {
                        break;
                    }
                    match self.exec(body, locals)? {
                        Flow::Break => break,
                        Flow::Next | Flow::Continue => {}
                        other => return Ok(other),
                    }
                },
                Stmt::If(branches, otherwise, at) => {
                    let mut taken = otherwise;
                    for (c, b) in branches {
                        if self.eval(c, locals).map_err(|x| placed(x, *at))?.truthy() {
                            taken = b;
                            break;
                        }
                    }
                    match self.exec(taken, locals)? {
                        Flow::Next => {}
                        other => return Ok(other),
                    }
                }
                Stmt::Return(value, at) => {
                    let v = match value {
                        Some(e) => self.eval(e, locals).map_err(|x| placed(x, *at))?,
                        None => Value::None,
                    };
                    return Ok(Flow::Return(v));
                }
                Stmt::Kill(e, at) => {
                    let h = self.handle(e, locals).map_err(|x| placed(x, *at))?;
                    // 0 is no thread; a thread may kill itself.
                    if h != 0 && h == self.id {
                        return Ok(Flow::End);
                    }
                    self.kill(h);
                }
                Stmt::Join(e, at) => {
                    let h = self.handle(e, locals).map_err(|x| placed(x, *at))?;
                    while h != self.id && lock(&self.rt.sched.state).live.contains(&h) {
                        if self.must_end() {
                            return Ok(Flow::End);
                        }
                        self.host
                            .call("sync", &[], &HashMap::new())
                            .map_err(|m| err(*at, m))?;
                    }
                }
                Stmt::Break => return Ok(Flow::Break),
                Stmt::Continue => return Ok(Flow::Continue),
                Stmt::Halt => {
                    self.rt.sched.end_program(None);
                    return Ok(Flow::End);
                }
                // Switches happen only where time is consumed: the depth is kept to check
                // that every exit has its entry.
                Stmt::EnterCritical => self.critical_depth += 1,
                Stmt::ExitCritical(at) => {
                    if self.critical_depth == 0 {
                        return Err(err(*at, "`exit_critical` without `enter_critical`".into()));
                    }
                    self.critical_depth -= 1;
                }
            }
        }
        Ok(Flow::Next)
    }

    fn kill(&self, h: u64) {
        let mut s = lock(&self.rt.sched.state);
        if h == 0 || !s.live.contains(&h) {
            return;
        }
        s.live.retain(|&t| t != h);
        s.pending.retain(|&t| t != h);
        self.rt.sched.turn_changed.notify_all();
    }

    fn handle(
        &mut self,
        e: &Expr,
        locals: &mut HashMap<String, Value>,
    ) -> Result<u64, ScriptError> {
        match self.eval(e, locals)? {
            Value::Number(n) if n >= 0.0 && n.fract() == 0.0 => Ok(n as u64),
            other => Err(unplaced(format!("{other} is not a thread"))),
        }
    }

    fn index(
        &mut self,
        e: &Expr,
        locals: &mut HashMap<String, Value>,
    ) -> Result<usize, ScriptError> {
        let v = self.eval(e, locals)?;
        match v.number() {
            Some(n) if n >= 0.0 && n.fract() == 0.0 => Ok(n as usize),
            _ => Err(unplaced(format!("index {v} is not a whole number ≥ 0"))),
        }
    }

    fn load(&self, var: &Var, locals: &HashMap<String, Value>) -> Result<Value, ScriptError> {
        let found = match var.scope {
            Scope::Local => locals.get(&var.name).cloned(),
            Scope::Global => lock(&self.rt.globals).get(&var.name).cloned(),
        };
        found.ok_or_else(|| {
            err(
                var.at,
                format!("variable `{}` is read before it is assigned", var.name),
            )
        })
    }

    /// Assigns `v` (no larger than [`MAX_VALUE_BYTES`]) to `var`, refused when the program's
    /// variables would then hold more than [`MAX_PROGRAM_VALUE_BYTES`].
    fn store(
        &self,
        var: &Var,
        v: Value,
        locals: &mut HashMap<String, Value>,
    ) -> Result<(), ScriptError> {
        let v = bounded(v)?;
        let added = v.size_bytes();
        let old = match var.scope {
            Scope::Local => locals.insert(var.name.clone(), v),
            Scope::Global => lock(&self.rt.globals).insert(var.name.clone(), v),
        };
        self.hold(added, old.as_ref().map_or(0, Value::size_bytes))
    }

    /// Counts `added` bytes more and `freed` fewer in the program's variables.
    fn hold(&self, added: usize, freed: usize) -> Result<(), ScriptError> {
        let held = &self.rt.held_bytes;
        let now = held.fetch_add(added, Ordering::Relaxed) + added;
        held.fetch_sub(freed.min(now), Ordering::Relaxed);
        let now = now.saturating_sub(freed);
        if now > MAX_PROGRAM_VALUE_BYTES {
            return Err(unplaced(format!(
                "the program's variables would hold {now} bytes, over the limit of \
                 {MAX_PROGRAM_VALUE_BYTES} bytes"
            )));
        }
        Ok(())
    }

    /// Forgets the locals of a call or a thread that has ended.
    fn release(&self, locals: &HashMap<String, Value>) {
        let freed: usize = locals.values().map(Value::size_bytes).sum();
        let held = &self.rt.held_bytes;
        let _ = held.fetch_update(Ordering::Relaxed, Ordering::Relaxed, |h| {
            Some(h.saturating_sub(freed))
        });
    }

    fn start(&mut self, func: usize, name: &str) -> Result<Value, String> {
        let id = {
            let mut s = lock(&self.rt.sched.state);
            if s.live.len() >= MAX_THREADS {
                return Err(format!(
                    "`run {name}()`: {MAX_THREADS} threads are running already"
                ));
            }
            let id = s.next_id;
            s.next_id += 1;
            s.live.push(id);
            s.pending.push_back(id);
            id
        };
        let rt = Arc::clone(&self.rt);
        let spawned = std::thread::Builder::new()
            .name(format!("urscript {name}"))
            .spawn(move || thread_main(rt, id, func));
        match spawned {
            Ok(handle) => {
                let mut threads = lock(&self.rt.threads);
                // Reap the threads that have ended (a program may start thousands in a run).
                let (done, running): (Vec<_>, Vec<_>) =
                    threads.drain(..).partition(|t| t.is_finished());
                *threads = running;
                threads.push(handle);
                drop(threads);
                for t in done {
                    let _ = t.join();
                }
                Ok(Value::Number(id as f64))
            }
            Err(e) => {
                self.kill(id);
                Err(format!("`run {name}()`: cannot start a thread: {e}"))
            }
        }
    }

    fn call_func(
        &mut self,
        func: usize,
        args: Vec<Value>,
        at: super::parser::Place,
    ) -> Result<Value, ScriptError> {
        if self.depth >= MAX_CALL_DEPTH {
            return Err(err(
                at,
                format!("calls nested deeper than {MAX_CALL_DEPTH}"),
            ));
        }
        let program = Arc::clone(&self.rt.program);
        let f = &program.funcs[func];
        let mut locals: HashMap<String, Value> = f.params.iter().cloned().zip(args).collect();
        let passed: usize = locals.values().map(Value::size_bytes).sum();
        self.hold(passed, 0).map_err(|e| placed(e, at))?;
        self.depth += 1;
        let flow = self.exec(&f.body, &mut locals);
        self.depth -= 1;
        self.release(&locals);
        Ok(match flow? {
            Flow::Return(v) => bounded(v).map_err(|e| placed(e, at))?,
            _ => Value::None,
        })
    }

    fn eval(
        &mut self,
        e: &Expr,
        locals: &mut HashMap<String, Value>,
    ) -> Result<Value, ScriptError> {
        Ok(match e {
            Expr::Lit(v) => v.clone(),
            Expr::Var(var) => self.load(var, locals)?,
            Expr::List(items) => {
                // Bounded as it is built: `[x, x, x]` of a large `x` is refused on the way.
                let mut size = std::mem::size_of::<Value>();
                let mut list = Vec::with_capacity(items.len());
                for i in items {
                    let v = self.eval(i, locals)?;
                    size += v.size_bytes();
                    if size > MAX_VALUE_BYTES {
                        return Err(unplaced(format!(
                            "a list of over {size} bytes is over the limit of {MAX_VALUE_BYTES} \
                             bytes"
                        )));
                    }
                    list.push(v);
                }
                Value::List(list)
            }
            Expr::Pose(items) => {
                let v: Vec<f64> = items
                    .iter()
                    .map(|i| {
                        let v = self.eval(i, locals)?;
                        v.number()
                            .ok_or_else(|| unplaced(format!("a pose holds numbers, not {v}")))
                    })
                    .collect::<Result<_, _>>()?;
                let n = v.len();
                Value::Pose(
                    v.try_into()
                        .map_err(|_| unplaced(format!("a pose needs 6 numbers, given {n}")))?,
                )
            }
            Expr::Index(list, index) => {
                let l = self.eval(list, locals)?;
                let i = self.index(index, locals)?;
                match &l {
                    Value::List(items) => items.get(i).cloned(),
                    Value::Pose(p) => p.get(i).map(|v| Value::Number(*v)),
                    _ => return Err(unplaced(format!("{l} cannot be indexed"))),
                }
                .ok_or_else(|| unplaced(format!("index {i} is out of range for {l}")))?
            }
            Expr::Neg(x) => {
                let v = self.eval(x, locals)?;
                negate(&v).ok_or_else(|| unplaced(format!("cannot negate {v}")))?
            }
            Expr::Not(x) => Value::Bool(!self.eval(x, locals)?.truthy()),
            Expr::Bin(op, a, b) => {
                if *op == "and" {
                    return Ok(Value::Bool(
                        self.eval(a, locals)?.truthy() && self.eval(b, locals)?.truthy(),
                    ));
                }
                if *op == "or" {
                    return Ok(Value::Bool(
                        self.eval(a, locals)?.truthy() || self.eval(b, locals)?.truthy(),
                    ));
                }
                let (x, y) = (self.eval(a, locals)?, self.eval(b, locals)?);
                binary(op, &x, &y)
                    .ok_or_else(|| unplaced(format!("`{op}` cannot combine {x} and {y}")))?
            }
            Expr::Call {
                name,
                callee,
                args,
                kwargs,
                at,
            } => {
                let args: Vec<Value> = args
                    .iter()
                    .map(|a| self.eval(a, locals))
                    .collect::<Result<_, _>>()?;
                match callee {
                    Callee::Func(f) => self.call_func(*f, args, *at)?,
                    Callee::Builtin => {
                        if let Some(r) = super::pure::call(name, &args) {
                            return r
                                .map_err(|m| err(*at, format!("{name}: {m}")))
                                .and_then(|v| {
                                    bounded(v)
                                        .map_err(|e| err(*at, format!("{name}: {}", e.message)))
                                });
                        }
                        let mut kw = HashMap::new();
                        for (k, v) in kwargs {
                            kw.insert(k.clone(), self.eval(v, locals)?);
                        }
                        let v = self
                            .host
                            .call(name, &args, &kw)
                            .map_err(|m| err(*at, format!("{name}: {m}")))?;
                        bounded(v).map_err(|e| err(*at, format!("{name}: {}", e.message)))?
                    }
                }
            }
            Expr::Run { name, func, at } => self.start(*func, name).map_err(|m| err(*at, m))?,
        })
    }
}

fn thread_main(rt: Arc<Runtime>, id: u64, func: usize) {
    let sched = Arc::clone(&rt.sched);
    if !sched.wait_turn(lock(&sched.state), id) {
        sched.finish(id, &|| false);
        return;
    }
    let host = (rt.new_host)(Gate {
        sched: Arc::clone(&sched),
        id,
    });
    let program = Arc::clone(&rt.program);
    let mut thread = Thread {
        rt,
        host,
        id,
        depth: 0,
        critical_depth: 0,
    };
    let mut locals = HashMap::new();
    let outcome = thread.exec(&program.funcs[func].body, &mut locals);
    thread.release(&locals);
    match outcome {
        Ok(_) => sched.finish(id, &|| thread.host.wait_tick()),
        Err(e) => {
            sched.finish(id, &|| false);
            sched.end_program(Some(e));
        }
    }
}

fn set_element(whole: &mut Value, at: &[usize], v: Value) -> Result<(), String> {
    let Some((&i, rest)) = at.split_first() else {
        *whole = v;
        return Ok(());
    };
    match whole {
        Value::List(items) => {
            let n = items.len();
            let slot = items
                .get_mut(i)
                .ok_or_else(|| format!("index {i} is out of range for a list of {n}"))?;
            set_element(slot, rest, v)
        }
        Value::Pose(p) if rest.is_empty() => {
            let n = v
                .number()
                .ok_or_else(|| format!("a pose holds numbers, not {v}"))?;
            *p.get_mut(i)
                .ok_or_else(|| format!("index {i} is out of range for a pose"))? = n;
            Ok(())
        }
        other => Err(format!("{other} has no element {i}")),
    }
}

fn negate(v: &Value) -> Option<Value> {
    Some(match v {
        Value::Number(n) => Value::Number(-n),
        Value::List(l) => Value::List(l.iter().map(negate).collect::<Option<_>>()?),
        Value::Pose(p) => Value::Pose(p.map(|x| -x)),
        _ => return None,
    })
}

/// `+ - * / % < > <= >= == !=` and `xor`: numbers with numbers; lists and poses element by
/// element (`+ -` with their own kind, `* /` with a number).
fn binary(op: &str, x: &Value, y: &Value) -> Option<Value> {
    match op {
        "==" => return Some(Value::Bool(x == y)),
        "!=" => return Some(Value::Bool(x != y)),
        "xor" => return Some(Value::Bool(x.truthy() != y.truthy())),
        _ => {}
    }
    if let (Some(a), Some(b)) = (x.number(), y.number()) {
        return Some(match op {
            "+" => Value::Number(a + b),
            "-" => Value::Number(a - b),
            "*" => Value::Number(a * b),
            "/" => Value::Number(a / b),
            "%" => Value::Number(a % b),
            "<" => Value::Bool(a < b),
            ">" => Value::Bool(a > b),
            "<=" => Value::Bool(a <= b),
            ">=" => Value::Bool(a >= b),
            _ => return None,
        });
    }
    let apply = |a: f64, b: f64| match op {
        "+" => Some(a + b),
        "-" => Some(a - b),
        "*" => Some(a * b),
        "/" => Some(a / b),
        _ => None,
    };
    let numbers = |v: &Value| -> Option<Vec<f64>> {
        match v {
            Value::List(l) => l.iter().map(Value::number).collect(),
            Value::Pose(p) => Some(p.to_vec()),
            _ => None,
        }
    };
    let rebuild = |like: &Value, items: Vec<f64>| -> Option<Value> {
        Some(match like {
            Value::Pose(_) => Value::Pose(items.try_into().ok()?),
            _ => Value::List(items.into_iter().map(Value::Number).collect()),
        })
    };
    match (numbers(x), numbers(y), x.number(), y.number()) {
        (Some(a), Some(b), _, _) if a.len() == b.len() && matches!(op, "+" | "-") => rebuild(
            x,
            a.iter()
                .zip(&b)
                .map(|(a, b)| apply(*a, *b))
                .collect::<Option<_>>()?,
        ),
        (Some(a), None, _, Some(k)) if matches!(op, "*" | "/") => {
            rebuild(x, a.iter().map(|a| apply(*a, k)).collect::<Option<_>>()?)
        }
        (None, Some(b), Some(k), _) if op == "*" => {
            rebuild(y, b.iter().map(|b| apply(k, *b)).collect::<Option<_>>()?)
        }
        _ => None,
    }
}
