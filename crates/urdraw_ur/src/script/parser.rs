//! URScript's grammar, as the controller reads it, and the resolution of every name before
//! anything runs.
//!
//! Statements follow each other in one token stream: a statement ends where its expression
//! can go no further, wherever the line breaks fall. Blocks (`def`, `thread`, `sec`, `if`,
//! `elif`, `else`, `while`) open with `:` and close with `end`. `return` takes a value only
//! when the value starts on its own line (`return` then `end` on the next is a bare return).
//!
//! Scoping is URScript's: the program's own variables are global; in a function or thread, a
//! parameter or a `local` variable is local, a `global` one global, and a variable with no
//! qualifier is the global of that name if the program has one, local otherwise. Functions
//! and threads are known program-wide, wherever they are defined (nested ones too). Every
//! variable read, function called and thread started is checked here: a program that names
//! something that does not exist is refused before it starts, with the place.

use std::collections::{HashMap, HashSet};

use super::lexer::{Tok, Token, tokenize};
use super::{ScriptError, Value, is_builtin};

/// A place in the text (1-based).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(super) struct Place {
    pub(super) line: usize,
    pub(super) column: usize,
}

/// Where a variable lives, once resolved.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Scope {
    Local,
    Global,
}

#[derive(Clone, Debug)]
pub(super) struct Var {
    pub(super) name: String,
    pub(super) scope: Scope,
    pub(super) at: Place,
}

/// What a call calls, once resolved.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Callee {
    Builtin,
    /// A function of the program (index into [`Program::funcs`]).
    Func(usize),
}

#[derive(Clone, Debug)]
pub(super) enum Expr {
    Lit(Value),
    Var(Var),
    List(Vec<Expr>),
    Pose(Vec<Expr>),
    Index(Box<Expr>, Box<Expr>),
    Neg(Box<Expr>),
    Not(Box<Expr>),
    Bin(&'static str, Box<Expr>, Box<Expr>),
    Call {
        name: String,
        callee: Callee,
        args: Vec<Expr>,
        kwargs: KeywordArgs,
        at: Place,
    },
    /// `run name()`: starts a thread (index into [`Program::funcs`]).
    Run {
        name: String,
        func: usize,
        at: Place,
    },
}

/// A call's keyword arguments, in order.
type KeywordArgs = Vec<(String, Expr)>;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Qualifier {
    Free,
    Local,
    Global,
}

#[derive(Clone, Debug)]
pub(super) enum Stmt {
    Assign {
        target: Var,
        /// `a[i][j] = …`: the indices, outermost first.
        indices: Vec<Expr>,
        qualifier: Qualifier,
        value: Expr,
    },
    Expr(Expr, Place),
    While(Expr, Vec<Stmt>, Place),
    If(Vec<(Expr, Vec<Stmt>)>, Vec<Stmt>, Place),
    Return(Option<Expr>, Place),
    Kill(Expr, Place),
    Join(Expr, Place),
    Break,
    Continue,
    Halt,
    EnterCritical,
    ExitCritical(Place),
}

/// A function or a thread of a program.
#[derive(Clone, Debug)]
pub(super) struct Func {
    pub(super) name: String,
    pub(super) params: Vec<String>,
    /// The parameters' default values (`def f(a, b=1)`), resolved in the program's scope.
    pub(super) defaults: Vec<Option<Expr>>,
    pub(super) body: Vec<Stmt>,
    pub(super) thread: bool,
    pub(super) at: Place,
}

/// A parsed and resolved program.
#[derive(Clone, Debug)]
pub struct Program {
    /// Its name (`def NAME():`), or `unnamed` for statements sent without one.
    pub name: String,
    /// A `sec` program (runs beside the main one, no motion).
    pub secondary: bool,
    pub(super) body: Vec<Stmt>,
    pub(super) funcs: Vec<Func>,
}

/// Nesting deeper than this is refused (the recursion of the parser is bounded).
const MAX_NESTING: usize = 64;

struct Parser {
    toks: Vec<Token>,
    at: usize,
    funcs: Vec<Func>,
    depth: usize,
}

fn is_keyword(name: &str) -> bool {
    matches!(
        name,
        "def"
            | "sec"
            | "thread"
            | "end"
            | "if"
            | "elif"
            | "else"
            | "while"
            | "return"
            | "run"
            | "kill"
            | "join"
            | "local"
            | "global"
            | "break"
            | "continue"
            | "halt"
            | "enter_critical"
            | "exit_critical"
            | "and"
            | "or"
            | "xor"
            | "not"
            | "True"
            | "False"
    )
}

impl Parser {
    fn place(&self) -> Place {
        match self.toks.get(self.at) {
            Some(t) => Place {
                line: t.line,
                column: t.column,
            },
            None => self.after_last(),
        }
    }
    fn after_last(&self) -> Place {
        self.toks
            .last()
            .map_or(Place { line: 1, column: 1 }, |t| Place {
                line: t.line,
                column: t.end_column,
            })
    }
    /// An error at the next token; when that token is on a later line than the one before
    /// it (or there is none), just after the token before, where the statement broke off.
    fn err(&self, message: impl Into<String>) -> ScriptError {
        let previous = self.at.checked_sub(1).and_then(|i| self.toks.get(i));
        let at = match (self.toks.get(self.at), previous) {
            (Some(next), Some(prev)) if next.line > prev.line => Place {
                line: prev.line,
                column: prev.end_column,
            },
            (None, _) => self.after_last(),
            _ => self.place(),
        };
        ScriptError {
            line: at.line,
            column: at.column,
            message: message.into(),
        }
    }
    fn peek(&self) -> Option<&Tok> {
        self.toks.get(self.at).map(|t| &t.tok)
    }
    fn peek_name(&self) -> Option<&str> {
        match self.peek() {
            Some(Tok::Name(n)) => Some(n.as_str()),
            _ => None,
        }
    }
    fn eat(&mut self, op: &str) -> bool {
        if matches!(self.peek(), Some(Tok::Op(o)) if *o == op) {
            self.at += 1;
            true
        } else {
            false
        }
    }
    fn eat_name(&mut self, name: &str) -> bool {
        if self.peek_name() == Some(name) {
            self.at += 1;
            true
        } else {
            false
        }
    }
    fn expect(&mut self, op: &str) -> Result<(), ScriptError> {
        if self.eat(op) {
            Ok(())
        } else {
            Err(self.err(format!("expected `{op}`")))
        }
    }
    fn name(&mut self, what: &str) -> Result<(String, Place), ScriptError> {
        let at = self.place();
        match self.peek_name() {
            Some(n) if !is_keyword(n) => {
                let n = n.to_string();
                self.at += 1;
                Ok((n, at))
            }
            _ => Err(self.err(format!("expected {what}"))),
        }
    }
    fn nest(&mut self) -> Result<(), ScriptError> {
        self.depth += 1;
        if self.depth > MAX_NESTING {
            return Err(self.err(format!("nested deeper than {MAX_NESTING} levels")));
        }
        Ok(())
    }

    fn expr(&mut self) -> Result<Expr, ScriptError> {
        self.nest()?;
        let mut e = self.and()?;
        loop {
            let op = if self.eat_name("or") {
                "or"
            } else if self.eat_name("xor") {
                "xor"
            } else {
                break;
            };
            e = Expr::Bin(op, Box::new(e), Box::new(self.and()?));
        }
        self.depth -= 1;
        Ok(e)
    }
    fn and(&mut self) -> Result<Expr, ScriptError> {
        let mut e = self.not()?;
        while self.eat_name("and") {
            e = Expr::Bin("and", Box::new(e), Box::new(self.not()?));
        }
        Ok(e)
    }
    fn not(&mut self) -> Result<Expr, ScriptError> {
        if self.eat_name("not") {
            self.nest()?;
            let e = Expr::Not(Box::new(self.not()?));
            self.depth -= 1;
            return Ok(e);
        }
        self.cmp()
    }
    fn cmp(&mut self) -> Result<Expr, ScriptError> {
        let e = self.add()?;
        for op in ["==", "!=", "<=", ">=", "<", ">"] {
            if self.eat(op) {
                return Ok(Expr::Bin(op, Box::new(e), Box::new(self.add()?)));
            }
        }
        Ok(e)
    }
    fn add(&mut self) -> Result<Expr, ScriptError> {
        let mut e = self.mul()?;
        loop {
            let op = ["+", "-"].into_iter().find(|o| self.eat(o));
            match op {
                Some(op) => e = Expr::Bin(op, Box::new(e), Box::new(self.mul()?)),
                None => return Ok(e),
            }
        }
    }
    fn mul(&mut self) -> Result<Expr, ScriptError> {
        let mut e = self.unary()?;
        loop {
            let op = ["*", "/", "%"].into_iter().find(|o| self.eat(o));
            match op {
                Some(op) => e = Expr::Bin(op, Box::new(e), Box::new(self.unary()?)),
                None => return Ok(e),
            }
        }
    }
    fn unary(&mut self) -> Result<Expr, ScriptError> {
        if self.eat("-") {
            self.nest()?;
            let e = Expr::Neg(Box::new(self.unary()?));
            self.depth -= 1;
            return Ok(e);
        }
        let mut e = self.primary()?;
        while self.eat("[") {
            let i = self.expr()?;
            self.expect("]")?;
            e = Expr::Index(Box::new(e), Box::new(i));
        }
        Ok(e)
    }
    fn items(&mut self, close: &str) -> Result<Vec<Expr>, ScriptError> {
        let mut items = Vec::new();
        if self.eat(close) {
            return Ok(items);
        }
        loop {
            items.push(self.expr()?);
            if self.eat(close) {
                return Ok(items);
            }
            self.expect(",")?;
        }
    }
    fn call_args(&mut self) -> Result<(Vec<Expr>, KeywordArgs), ScriptError> {
        let mut args = Vec::new();
        let mut kwargs = Vec::new();
        if self.eat(")") {
            return Ok((args, kwargs));
        }
        loop {
            let is_kw = matches!(self.peek(), Some(Tok::Name(_)))
                && matches!(
                    self.toks.get(self.at + 1).map(|t| &t.tok),
                    Some(Tok::Op("="))
                );
            if is_kw {
                let (k, _) = self.name("an argument name")?;
                self.at += 1;
                kwargs.push((k, self.expr()?));
            } else if !kwargs.is_empty() {
                return Err(self.err("a positional argument after a keyword argument"));
            } else {
                args.push(self.expr()?);
            }
            if self.eat(")") {
                return Ok((args, kwargs));
            }
            self.expect(",")?;
        }
    }
    fn primary(&mut self) -> Result<Expr, ScriptError> {
        let at = self.place();
        match self.peek().cloned() {
            Some(Tok::Num(n)) => {
                self.at += 1;
                Ok(Expr::Lit(Value::Number(n)))
            }
            Some(Tok::Str(s)) => {
                self.at += 1;
                Ok(Expr::Lit(Value::Str(s)))
            }
            Some(Tok::Op("(")) => {
                self.at += 1;
                let e = self.expr()?;
                self.expect(")")?;
                Ok(e)
            }
            Some(Tok::Op("[")) => {
                self.at += 1;
                Ok(Expr::List(self.items("]")?))
            }
            Some(Tok::Name(name)) => {
                match name.as_str() {
                    "True" | "False" => {
                        self.at += 1;
                        return Ok(Expr::Lit(Value::Bool(name == "True")));
                    }
                    "run" => {
                        self.at += 1;
                        let (thread, at) = self.name("a thread after `run`")?;
                        self.expect("(")?;
                        self.expect(")")?;
                        return Ok(Expr::Run {
                            name: thread,
                            func: usize::MAX,
                            at,
                        });
                    }
                    _ if is_keyword(&name) => return Err(self.err("expected a value")),
                    _ => {}
                }
                self.at += 1;
                if name == "p" && self.eat("[") {
                    // `p[a, b, …]` is a pose; `p[i]` indexes a variable named p.
                    let items = self.items("]")?;
                    if items.len() == 1 {
                        let var = Expr::Var(Var {
                            name,
                            scope: Scope::Local,
                            at,
                        });
                        let index = items.into_iter().next().map(Box::new);
                        return index
                            .map(|i| Expr::Index(Box::new(var), i))
                            .ok_or_else(|| self.err("expected an index"));
                    }
                    return Ok(Expr::Pose(items));
                }
                if self.eat("(") {
                    let (args, kwargs) = self.call_args()?;
                    return Ok(Expr::Call {
                        name,
                        callee: Callee::Builtin,
                        args,
                        kwargs,
                        at,
                    });
                }
                Ok(Expr::Var(Var {
                    name,
                    scope: Scope::Local,
                    at,
                }))
            }
            Some(Tok::Op(op)) => Err(self.err(format!("expected a value, found `{op}`"))),
            None => Err(self.err("expected a value")),
        }
    }

    /// Statements up to one of `ends` (not consumed); `opened` names the block for the error
    /// when the text ends first.
    fn block(
        &mut self,
        ends: &[&str],
        opened: Option<(&str, Place)>,
    ) -> Result<Vec<Stmt>, ScriptError> {
        let mut body = Vec::new();
        loop {
            match self.peek_name() {
                Some(n) if ends.contains(&n) => return Ok(body),
                Some(n @ ("end" | "elif" | "else")) => {
                    return Err(self.err(format!("`{n}` without a block")));
                }
                _ => {}
            }
            if self.at >= self.toks.len() {
                return match opened {
                    Some((what, at)) => Err(ScriptError {
                        line: at.line,
                        column: at.column,
                        message: format!("`{what}` has no `end`"),
                    }),
                    None => Ok(body),
                };
            }
            if let Some(stmt) = self.statement()? {
                body.push(stmt);
            }
        }
    }

    fn expect_end(&mut self) -> Result<(), ScriptError> {
        if self.eat_name("end") {
            Ok(())
        } else {
            Err(self.err("expected `end`"))
        }
    }

    /// A function, thread or `sec` definition (after its keyword): hoisted into `funcs`.
    fn definition(&mut self, keyword: &str, at: Place) -> Result<usize, ScriptError> {
        let (name, _) = self.name("a name")?;
        self.expect("(")?;
        let mut params = Vec::new();
        let mut defaults = Vec::new();
        if !self.eat(")") {
            loop {
                let (p, _) = self.name("a parameter name")?;
                if params.contains(&p) {
                    return Err(self.err(format!("parameter `{p}` is given twice")));
                }
                params.push(p);
                if self.eat("=") {
                    defaults.push(Some(self.expr()?));
                } else if defaults.last().is_some_and(Option::is_some) {
                    return Err(self.err("a parameter without a default after one with"));
                } else {
                    defaults.push(None);
                }
                if self.eat(")") {
                    break;
                }
                self.expect(",")?;
            }
        }
        self.expect(":")?;
        if keyword == "thread" && !params.is_empty() {
            return Err(ScriptError {
                line: at.line,
                column: at.column,
                message: format!("thread `{name}` cannot take parameters"),
            });
        }
        self.nest()?;
        let body = self.block(&["end"], Some((keyword, at)))?;
        self.depth -= 1;
        self.expect_end()?;
        if self.funcs.iter().any(|f| f.name == name) {
            return Err(ScriptError {
                line: at.line,
                column: at.column,
                message: format!("`{name}` is defined twice"),
            });
        }
        self.funcs.push(Func {
            name,
            params,
            defaults,
            body,
            thread: keyword == "thread",
            at,
        });
        Ok(self.funcs.len() - 1)
    }

    /// One statement; `None` for a definition (hoisted).
    fn statement(&mut self) -> Result<Option<Stmt>, ScriptError> {
        let at = self.place();
        let keyword = self.peek_name().map(str::to_string);
        let simple = |s: Stmt, p: &mut Parser| {
            p.at += 1;
            Ok(Some(s))
        };
        match keyword.as_deref() {
            Some(k @ ("def" | "thread" | "sec")) => {
                self.at += 1;
                self.definition(k, at)?;
                Ok(None)
            }
            Some("while") => {
                self.at += 1;
                let cond = self.expr()?;
                self.expect(":")?;
                self.nest()?;
                let body = self.block(&["end"], Some(("while", at)))?;
                self.depth -= 1;
                self.expect_end()?;
                Ok(Some(Stmt::While(cond, body, at)))
            }
            Some("if") => {
                self.at += 1;
                self.nest()?;
                let mut branches = Vec::new();
                let mut otherwise = Vec::new();
                loop {
                    let cond = self.expr()?;
                    self.expect(":")?;
                    let body = self.block(&["end", "elif", "else"], Some(("if", at)))?;
                    branches.push((cond, body));
                    if self.eat_name("elif") {
                        continue;
                    }
                    if self.eat_name("else") {
                        self.expect(":")?;
                        otherwise = self.block(&["end"], Some(("if", at)))?;
                    }
                    break;
                }
                self.depth -= 1;
                self.expect_end()?;
                Ok(Some(Stmt::If(branches, otherwise, at)))
            }
            Some("return") => {
                self.at += 1;
                let value_follows = self.toks.get(self.at).is_some_and(|t| {
                    t.line == at.line
                        && !matches!(&t.tok, Tok::Name(n) if matches!(n.as_str(), "end" | "elif" | "else"))
                });
                let value = if value_follows {
                    Some(self.expr()?)
                } else {
                    None
                };
                Ok(Some(Stmt::Return(value, at)))
            }
            Some("kill") | Some("join") => {
                self.at += 1;
                let e = self.expr()?;
                Ok(Some(if keyword.as_deref() == Some("kill") {
                    Stmt::Kill(e, at)
                } else {
                    Stmt::Join(e, at)
                }))
            }
            Some("break") => simple(Stmt::Break, self),
            Some("continue") => simple(Stmt::Continue, self),
            Some("halt") => simple(Stmt::Halt, self),
            Some("enter_critical") => simple(Stmt::EnterCritical, self),
            Some("exit_critical") => simple(Stmt::ExitCritical(at), self),
            Some(q @ ("local" | "global")) => {
                self.at += 1;
                let qualifier = if q == "local" {
                    Qualifier::Local
                } else {
                    Qualifier::Global
                };
                let (name, var_at) = self.name("a variable name")?;
                self.expect("=")?;
                let value = self.expr()?;
                Ok(Some(Stmt::Assign {
                    target: Var {
                        name,
                        scope: Scope::Local,
                        at: var_at,
                    },
                    indices: Vec::new(),
                    qualifier,
                    value,
                }))
            }
            _ => {
                let e = self.expr()?;
                if self.eat("=") {
                    let mut indices = Vec::new();
                    let mut target = e;
                    loop {
                        match target {
                            Expr::Index(base, index) => {
                                indices.push(*index);
                                target = *base;
                            }
                            Expr::Var(var) => {
                                indices.reverse();
                                let value = self.expr()?;
                                return Ok(Some(Stmt::Assign {
                                    target: var,
                                    indices,
                                    qualifier: Qualifier::Free,
                                    value,
                                }));
                            }
                            _ => {
                                return Err(ScriptError {
                                    line: at.line,
                                    column: at.column,
                                    message: "only a variable or a list element can be assigned"
                                        .into(),
                                });
                            }
                        }
                    }
                }
                match e {
                    Expr::Call { .. } | Expr::Run { .. } => Ok(Some(Stmt::Expr(e, at))),
                    _ => Err(ScriptError {
                        line: at.line,
                        column: at.column,
                        message: "a statement is an assignment or a call, not a bare value".into(),
                    }),
                }
            }
        }
    }
}

/// Parses and resolves a program: a `def`/`sec` block, or statements (with definitions)
/// sent without one.
pub fn parse(text: &str) -> Result<Program, ScriptError> {
    let mut p = Parser {
        toks: tokenize(text)?,
        at: 0,
        funcs: Vec::new(),
        depth: 0,
    };
    let first = p.peek_name().map(str::to_string);
    let start = p.place();
    let mut program_def = None;
    if let Some(keyword @ ("def" | "sec")) = first.as_deref() {
        p.at += 1;
        let index = p.definition(keyword, start)?;
        if p.at >= p.toks.len() {
            program_def = Some(index);
        }
    }
    let body = p.block(&[], None)?;
    let mut funcs = p.funcs;
    // A program sent as one `def`/`sec` block runs that block.
    let (name, body) = match program_def {
        Some(main) => {
            if !funcs[main].params.is_empty() {
                let f = &funcs[main];
                return Err(ScriptError {
                    line: f.at.line,
                    column: f.at.column,
                    message: format!("program `{}` cannot take parameters", f.name),
                });
            }
            let f = funcs.remove(main);
            (f.name, f.body)
        }
        None => ("unnamed".to_string(), body),
    };
    let secondary = program_def.is_some() && first.as_deref() == Some("sec");
    let mut program = Program {
        name,
        secondary,
        body,
        funcs,
    };
    resolve(&mut program)?;
    Ok(program)
}

/// The names a body assigns, with their qualifiers (not descending into definitions, which
/// are hoisted out of bodies already).
fn assigned(body: &[Stmt], out: &mut Vec<(String, Qualifier)>) {
    for s in body {
        match s {
            Stmt::Assign {
                target,
                indices,
                qualifier,
                ..
            } if indices.is_empty() => out.push((target.name.clone(), *qualifier)),
            Stmt::While(_, b, _) => assigned(b, out),
            Stmt::If(branches, otherwise, _) => {
                for (_, b) in branches {
                    assigned(b, out);
                }
                assigned(otherwise, out);
            }
            _ => {}
        }
    }
}

/// What a call needs to know of a function of the program.
struct Signature {
    index: usize,
    thread: bool,
    params: Vec<String>,
    defaults: Vec<Option<Expr>>,
}

struct Names<'a> {
    globals: &'a HashSet<String>,
    locals: HashSet<String>,
    funcs: &'a HashMap<String, Signature>,
}

impl Names<'_> {
    fn var(&self, var: &mut Var) -> Result<(), ScriptError> {
        var.scope = if self.locals.contains(&var.name) {
            Scope::Local
        } else if self.globals.contains(&var.name) {
            Scope::Global
        } else {
            return Err(ScriptError {
                line: var.at.line,
                column: var.at.column,
                message: format!("variable `{}` is not defined", var.name),
            });
        };
        Ok(())
    }

    fn expr(&self, e: &mut Expr) -> Result<(), ScriptError> {
        match e {
            Expr::Lit(_) => Ok(()),
            Expr::Var(v) => self.var(v),
            Expr::List(items) | Expr::Pose(items) => {
                items.iter_mut().try_for_each(|i| self.expr(i))
            }
            Expr::Index(a, b) | Expr::Bin(_, a, b) => {
                self.expr(a)?;
                self.expr(b)
            }
            Expr::Neg(a) | Expr::Not(a) => self.expr(a),
            Expr::Call {
                name,
                callee,
                args,
                kwargs,
                at,
            } => {
                let place = |message: String| ScriptError {
                    line: at.line,
                    column: at.column,
                    message,
                };
                match self.funcs.get(name.as_str()) {
                    Some(f) if f.thread => {
                        return Err(place(format!(
                            "`{name}` is a thread: start it with `run {name}()`"
                        )));
                    }
                    Some(f) => {
                        if args.len() > f.params.len() {
                            return Err(place(format!(
                                "`{name}` takes {} argument(s), given {}",
                                f.params.len(),
                                args.len()
                            )));
                        }
                        // Keyword arguments and defaults become positional ones.
                        let mut given: HashMap<String, Expr> =
                            std::mem::take(kwargs).into_iter().collect();
                        for i in args.len()..f.params.len() {
                            let param = &f.params[i];
                            match (given.remove(param), &f.defaults[i]) {
                                (Some(e), _) => args.push(e),
                                (None, Some(default)) => args.push(default.clone()),
                                (None, None) => {
                                    return Err(place(format!(
                                        "`{name}` takes {} argument(s), given {}: `{param}` is missing",
                                        f.params.len(),
                                        args.len()
                                    )));
                                }
                            }
                        }
                        if let Some(k) = given.keys().next() {
                            return Err(place(format!("`{name}` has no parameter `{k}`")));
                        }
                        *callee = Callee::Func(f.index);
                    }
                    None if is_builtin(name) => *callee = Callee::Builtin,
                    None => return Err(place(format!("unknown function `{name}`"))),
                }
                args.iter_mut().try_for_each(|a| self.expr(a))?;
                kwargs.iter_mut().try_for_each(|(_, v)| self.expr(v))
            }
            Expr::Run { name, func, at } => match self.funcs.get(name.as_str()) {
                Some(f) if f.thread => {
                    *func = f.index;
                    Ok(())
                }
                _ => Err(ScriptError {
                    line: at.line,
                    column: at.column,
                    message: format!("`run {name}()`: no thread `{name}`"),
                }),
            },
        }
    }

    fn body(&self, body: &mut [Stmt]) -> Result<(), ScriptError> {
        for s in body {
            match s {
                Stmt::Assign {
                    target,
                    indices,
                    value,
                    ..
                } => {
                    self.expr(value)?;
                    indices.iter_mut().try_for_each(|i| self.expr(i))?;
                    self.var(target)?;
                }
                Stmt::Expr(e, _) | Stmt::Kill(e, _) | Stmt::Join(e, _) => self.expr(e)?,
                Stmt::Return(e, _) => {
                    if let Some(e) = e {
                        self.expr(e)?;
                    }
                }
                Stmt::While(c, b, _) => {
                    self.expr(c)?;
                    self.body(b)?;
                }
                Stmt::If(branches, otherwise, _) => {
                    for (c, b) in branches {
                        self.expr(c)?;
                        self.body(b)?;
                    }
                    self.body(otherwise)?;
                }
                Stmt::Break
                | Stmt::Continue
                | Stmt::Halt
                | Stmt::EnterCritical
                | Stmt::ExitCritical(_) => {}
            }
        }
        Ok(())
    }
}

/// Resolves every variable to its scope and every call to its function, or says what is
/// missing and where.
fn resolve(program: &mut Program) -> Result<(), ScriptError> {
    let mut main_assigned = Vec::new();
    assigned(&program.body, &mut main_assigned);
    let mut globals: HashSet<String> = main_assigned.iter().map(|(n, _)| n.clone()).collect();
    let mut func_assigned = Vec::new();
    for f in &program.funcs {
        let mut a = Vec::new();
        assigned(&f.body, &mut a);
        globals.extend(
            a.iter()
                .filter(|(_, q)| *q == Qualifier::Global)
                .map(|(n, _)| n.clone()),
        );
        func_assigned.push(a);
    }
    // Defaults are values of the program's scope.
    let no_funcs = HashMap::new();
    let mut funcs: HashMap<String, Signature> = HashMap::new();
    for (index, f) in program.funcs.iter_mut().enumerate() {
        let program_scope = Names {
            globals: &globals,
            locals: HashSet::new(),
            funcs: &no_funcs,
        };
        for d in f.defaults.iter_mut().flatten() {
            program_scope.expr(d)?;
        }
        funcs.insert(
            f.name.clone(),
            Signature {
                index,
                thread: f.thread,
                params: f.params.clone(),
                defaults: f.defaults.clone(),
            },
        );
    }
    Names {
        globals: &globals,
        locals: HashSet::new(),
        funcs: &funcs,
    }
    .body(&mut program.body)?;
    for (f, assigned) in program.funcs.iter_mut().zip(func_assigned) {
        let mut locals: HashSet<String> = f.params.iter().cloned().collect();
        for (name, qualifier) in assigned {
            let local = match qualifier {
                Qualifier::Local => true,
                Qualifier::Global => false,
                Qualifier::Free => !globals.contains(&name),
            };
            if local {
                locals.insert(name);
            }
        }
        Names {
            globals: &globals,
            locals,
            funcs: &funcs,
        }
        .body(&mut f.body)?;
    }
    Ok(())
}
