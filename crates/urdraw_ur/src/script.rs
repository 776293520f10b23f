//! A sandboxed URScript subset: parser and interpreter. No file, socket or process access
//! exists in it; everything a program does goes through [`Host`].
//!
//! Supported: `def`/`sec` programs and single lines; numbers, booleans, strings, lists,
//! `p[...]` poses, indexing; `+ - * / %`, comparisons, `and or not`; assignments (with
//! `local`/`global`), `while`, `if/elif/else`, `break`, `halt`, `return`; calls with keyword
//! arguments to the builtins in [`BUILTINS`]. Anything else is an error with its line and
//! column, found before the program starts.

use std::collections::HashMap;
use std::fmt;

/// UR's range for `servoj`'s `lookahead_time`, s (the URScript manual: 0.03–0.2).
pub const SERVOJ_LOOKAHEAD_RANGE_SECS: std::ops::RangeInclusive<f64> = 0.03..=0.2;
/// UR's range for `servoj`'s `gain` (the URScript manual: 100–2000).
pub const SERVOJ_GAIN_RANGE: std::ops::RangeInclusive<f64> = 100.0..=2000.0;

/// The functions a program may call.
pub const BUILTINS: &[&str] = &[
    "movej",
    "movel",
    "servoj",
    "speedj",
    "stopj",
    "stopl",
    "sleep",
    "sync",
    "textmsg",
    "teach_mode",
    "end_teach_mode",
    "freedrive_mode",
    "end_freedrive_mode",
    "set_tcp",
    "get_actual_joint_positions",
    "get_actual_tcp_pose",
    "get_target_joint_positions",
    "get_target_tcp_pose",
    "get_forward_kin",
    "get_inverse_kin",
    "pose_trans",
    "pose_inv",
    "get_steptime",
    "read_input_float_register",
    "read_input_integer_register",
    "read_input_boolean_register",
    "write_output_float_register",
    "write_output_integer_register",
    "write_output_boolean_register",
    "popup",
];

/// A script error with its place (1-based line and column).
#[derive(Clone, Debug, PartialEq)]
pub struct ScriptError {
    /// Line.
    pub line: usize,
    /// Column.
    pub column: usize,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for ScriptError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "line {}, column {}: {}",
            self.line, self.column, self.message
        )
    }
}

impl std::error::Error for ScriptError {}

/// A URScript value.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    /// A number (URScript's int and float).
    Number(f64),
    /// A boolean.
    Bool(bool),
    /// A string.
    Str(String),
    /// A list.
    List(Vec<Value>),
    /// A pose `p[x, y, z, rx, ry, rz]`.
    Pose([f64; 6]),
    /// No value.
    None,
}

impl Value {
    /// As a number.
    pub fn number(&self) -> Option<f64> {
        match self {
            Value::Number(n) => Some(*n),
            Value::Bool(b) => Some(f64::from(u8::from(*b))),
            _ => None,
        }
    }
    /// As six numbers (a list of six or a pose).
    pub fn six(&self) -> Option<[f64; 6]> {
        match self {
            Value::Pose(p) => Some(*p),
            Value::List(l) if l.len() == 6 => {
                let v: Option<Vec<f64>> = l.iter().map(Value::number).collect();
                v.and_then(|v| v.try_into().ok())
            }
            _ => None,
        }
    }
    fn truthy(&self) -> bool {
        match self {
            Value::Bool(b) => *b,
            Value::Number(n) => *n != 0.0,
            Value::None => false,
            _ => true,
        }
    }
}

impl fmt::Display for Value {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Value::Number(n) => write!(f, "{n}"),
            Value::Bool(b) => write!(f, "{}", if *b { "True" } else { "False" }),
            Value::Str(s) => f.write_str(s),
            Value::List(l) => {
                let items: Vec<String> = l.iter().map(|v| v.to_string()).collect();
                write!(f, "[{}]", items.join(", "))
            }
            Value::Pose(p) => {
                let items: Vec<String> = p.iter().map(|v| v.to_string()).collect();
                write!(f, "p[{}]", items.join(", "))
            }
            Value::None => f.write_str("None"),
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
enum Tok {
    Num(f64),
    Str(String),
    Name(String),
    Op(&'static str),
}

#[derive(Clone, Debug)]
struct Token {
    tok: Tok,
    col: usize,
}

fn tokenize(line: &str, line_no: usize) -> Result<Vec<Token>, ScriptError> {
    let chars: Vec<char> = line.chars().collect();
    let mut out = Vec::new();
    let mut i = 0;
    let err = |col: usize, message: String| ScriptError {
        line: line_no,
        column: col + 1,
        message,
    };
    while i < chars.len() {
        let c = chars[i];
        if c.is_whitespace() {
            i += 1;
        } else if c == '#' {
            break;
        } else if c.is_ascii_digit()
            || (c == '.' && chars.get(i + 1).is_some_and(char::is_ascii_digit))
        {
            let start = i;
            while i < chars.len()
                && (chars[i].is_ascii_digit()
                    || chars[i] == '.'
                    || chars[i] == 'e'
                    || chars[i] == 'E'
                    || ((chars[i] == '-' || chars[i] == '+') && matches!(chars[i - 1], 'e' | 'E')))
            {
                i += 1;
            }
            let text: String = chars[start..i].iter().collect();
            let n = text
                .parse::<f64>()
                .map_err(|_| err(start, format!("bad number `{text}`")))?;
            out.push(Token {
                tok: Tok::Num(n),
                col: start,
            });
        } else if c.is_alphabetic() || c == '_' {
            let start = i;
            while i < chars.len() && (chars[i].is_alphanumeric() || chars[i] == '_') {
                i += 1;
            }
            out.push(Token {
                tok: Tok::Name(chars[start..i].iter().collect()),
                col: start,
            });
        } else if c == '"' || c == '\'' {
            let start = i;
            i += 1;
            let mut s = String::new();
            while i < chars.len() && chars[i] != c {
                s.push(chars[i]);
                i += 1;
            }
            if i >= chars.len() {
                return Err(err(start, "unterminated string".into()));
            }
            i += 1;
            out.push(Token {
                tok: Tok::Str(s),
                col: start,
            });
        } else {
            let two: String = chars[i..(i + 2).min(chars.len())].iter().collect();
            let op = ["==", "!=", "<=", ">="].into_iter().find(|o| *o == two);
            if let Some(op) = op {
                out.push(Token {
                    tok: Tok::Op(op),
                    col: i,
                });
                i += 2;
            } else {
                let op = [
                    "(", ")", "[", "]", ",", ":", "=", "+", "-", "*", "/", "%", "<", ">",
                ]
                .into_iter()
                .find(|o| o.starts_with(c))
                .ok_or_else(|| err(i, format!("unexpected character `{c}`")))?;
                out.push(Token {
                    tok: Tok::Op(op),
                    col: i,
                });
                i += 1;
            }
        }
    }
    Ok(out)
}

#[derive(Clone, Debug)]
enum Expr {
    Lit(Value),
    Var(String),
    List(Vec<Expr>),
    Pose(Vec<Expr>),
    Index(Box<Expr>, Box<Expr>),
    Neg(Box<Expr>),
    Not(Box<Expr>),
    Bin(&'static str, Box<Expr>, Box<Expr>),
    Call {
        name: String,
        args: Vec<Expr>,
        kwargs: Vec<(String, Expr)>,
        line: usize,
        col: usize,
    },
}

#[derive(Clone, Debug)]
enum Stmt {
    Assign(String, Expr, usize),
    Expr(Expr, usize),
    While(Expr, Vec<Stmt>),
    If(Vec<(Expr, Vec<Stmt>)>, Vec<Stmt>),
    Break,
    Halt,
    Return,
}

/// A parsed program.
#[derive(Clone, Debug)]
pub struct Program {
    /// Its name (`def NAME():`), or `unnamed` for single lines.
    pub name: String,
    /// A `sec` program (runs beside the main one, no motion).
    pub secondary: bool,
    body: Vec<Stmt>,
}

struct Parser<'a> {
    toks: &'a [Token],
    at: usize,
    line: usize,
    end_col: usize,
}

impl Parser<'_> {
    fn err(&self, message: impl Into<String>) -> ScriptError {
        let col = self.toks.get(self.at).map_or(self.end_col, |t| t.col);
        ScriptError {
            line: self.line,
            column: col + 1,
            message: message.into(),
        }
    }
    fn peek(&self) -> Option<&Tok> {
        self.toks.get(self.at).map(|t| &t.tok)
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
        if matches!(self.peek(), Some(Tok::Name(n)) if n == name) {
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
    fn done(&self) -> bool {
        self.at >= self.toks.len()
    }
    fn expr(&mut self) -> Result<Expr, ScriptError> {
        let mut e = self.and()?;
        while self.eat_name("or") {
            e = Expr::Bin("or", Box::new(e), Box::new(self.and()?));
        }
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
            return Ok(Expr::Not(Box::new(self.not()?)));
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
            if self.eat("+") {
                e = Expr::Bin("+", Box::new(e), Box::new(self.mul()?));
            } else if self.eat("-") {
                e = Expr::Bin("-", Box::new(e), Box::new(self.mul()?));
            } else {
                return Ok(e);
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
            return Ok(Expr::Neg(Box::new(self.unary()?)));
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
    fn primary(&mut self) -> Result<Expr, ScriptError> {
        let col = self.toks.get(self.at).map_or(self.end_col, |t| t.col);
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
                self.at += 1;
                match name.as_str() {
                    "True" => return Ok(Expr::Lit(Value::Bool(true))),
                    "False" => return Ok(Expr::Lit(Value::Bool(false))),
                    "p" if self.eat("[") => return Ok(Expr::Pose(self.items("]")?)),
                    _ => {}
                }
                if self.eat("(") {
                    if !BUILTINS.contains(&name.as_str()) {
                        return Err(ScriptError {
                            line: self.line,
                            column: col + 1,
                            message: format!("unknown function `{name}`"),
                        });
                    }
                    let mut args = Vec::new();
                    let mut kwargs = Vec::new();
                    if !self.eat(")") {
                        loop {
                            let is_kw = matches!(
                                self.toks.get(self.at).map(|t| &t.tok),
                                Some(Tok::Name(_))
                            ) && matches!(
                                self.toks.get(self.at + 1).map(|t| &t.tok),
                                Some(Tok::Op("="))
                            );
                            if is_kw {
                                let Some(Tok::Name(k)) = self.peek().cloned() else {
                                    return Err(self.err("expected an argument name"));
                                };
                                self.at += 2;
                                kwargs.push((k, self.expr()?));
                            } else {
                                args.push(self.expr()?);
                            }
                            if self.eat(")") {
                                break;
                            }
                            self.expect(",")?;
                        }
                    }
                    Ok(Expr::Call {
                        name,
                        args,
                        kwargs,
                        line: self.line,
                        col: col + 1,
                    })
                } else {
                    Ok(Expr::Var(name))
                }
            }
            _ => Err(self.err("expected a value")),
        }
    }
}

enum Block {
    Top,
    While(Expr),
    If(Vec<(Expr, Vec<Stmt>)>, Option<Vec<Stmt>>),
}

/// Ends the open branch of an `if`: its statements go to the `else` part once there is one,
/// to the newest `if`/`elif` branch before.
fn close_branch(
    branches: &mut [(Expr, Vec<Stmt>)],
    otherwise: &mut Option<Vec<Stmt>>,
    body: Vec<Stmt>,
) {
    match otherwise {
        Some(o) => o.extend(body),
        None => {
            if let Some(last) = branches.last_mut() {
                last.1 = body;
            }
        }
    }
}

/// Parses a program: a `def`/`sec` block (`end` in column 1) or lines of statements.
pub fn parse(text: &str) -> Result<Program, ScriptError> {
    let mut name = "unnamed".to_string();
    let mut secondary = false;
    let mut lines: Vec<(usize, &str)> = text.lines().enumerate().map(|(i, l)| (i + 1, l)).collect();
    while lines.last().is_some_and(|(_, l)| l.trim().is_empty()) {
        lines.pop();
    }
    if let Some((n, first)) = lines.first().copied() {
        let t = first.trim_start();
        if t.starts_with("def ") || t.starts_with("sec ") {
            secondary = t.starts_with("sec ");
            let toks = tokenize(t, n)?;
            match toks.get(1).map(|t| &t.tok) {
                Some(Tok::Name(pname)) => name = pname.clone(),
                _ => {
                    return Err(ScriptError {
                        line: n,
                        column: 5,
                        message: "expected a program name".into(),
                    });
                }
            }
            match lines.last() {
                Some((_, l)) if l.trim() == "end" && lines.len() > 1 => {}
                _ => {
                    return Err(ScriptError {
                        line: lines.len(),
                        column: 1,
                        message: "the program has no closing `end`".into(),
                    });
                }
            }
            lines = lines[1..lines.len() - 1].to_vec();
        }
    }
    let mut stack: Vec<(Block, Vec<Stmt>)> = vec![(Block::Top, Vec::new())];
    for (n, raw) in lines {
        let toks = tokenize(raw, n)?;
        if toks.is_empty() {
            continue;
        }
        let mut p = Parser {
            toks: &toks,
            at: 0,
            line: n,
            end_col: raw.len(),
        };
        let first = match &toks[0].tok {
            Tok::Name(s) => s.as_str(),
            _ => "",
        };
        match first {
            "while" | "if" => {
                p.at = 1;
                let cond = p.expr()?;
                p.expect(":")?;
                let block = if first == "while" {
                    Block::While(cond)
                } else {
                    Block::If(vec![(cond, Vec::new())], None)
                };
                stack.push((block, Vec::new()));
                continue;
            }
            "elif" | "else" => {
                let Some((Block::If(branches, otherwise), body)) = stack.last_mut() else {
                    return Err(p.err(format!("`{first}` without `if`")));
                };
                close_branch(branches, otherwise, std::mem::take(body));
                p.at = 1;
                if first == "elif" {
                    let cond = p.expr()?;
                    p.expect(":")?;
                    branches.push((cond, Vec::new()));
                } else {
                    p.expect(":")?;
                    *otherwise = Some(Vec::new());
                }
                continue;
            }
            "end" => {
                let stmt = match stack.pop() {
                    Some((Block::While(c), body)) => Stmt::While(c, body),
                    Some((Block::If(mut branches, mut otherwise), body)) => {
                        close_branch(&mut branches, &mut otherwise, body);
                        Stmt::If(branches, otherwise.unwrap_or_default())
                    }
                    Some((Block::Top, _)) | None => return Err(p.err("`end` without a block")),
                };
                if let Some((_, parent)) = stack.last_mut() {
                    parent.push(stmt);
                }
                continue;
            }
            _ => {}
        }
        let stmt = match first {
            "break" => Stmt::Break,
            "halt" => Stmt::Halt,
            "return" => Stmt::Return,
            _ => {
                if matches!(first, "local" | "global") {
                    p.at = 1;
                }
                let is_assign = matches!(p.toks.get(p.at).map(|t| &t.tok), Some(Tok::Name(_)))
                    && matches!(p.toks.get(p.at + 1).map(|t| &t.tok), Some(Tok::Op("=")));
                if is_assign {
                    let Some(Tok::Name(v)) = p.peek().cloned() else {
                        return Err(p.err("expected a variable"));
                    };
                    p.at += 2;
                    Stmt::Assign(v, p.expr()?, n)
                } else {
                    Stmt::Expr(p.expr()?, n)
                }
            }
        };
        if !p.done() {
            return Err(p.err("unexpected text after the statement"));
        }
        if let Some((_, body)) = stack.last_mut() {
            body.push(stmt);
        }
    }
    if stack.len() != 1 {
        return Err(ScriptError {
            line: text.lines().count(),
            column: 1,
            message: "a block has no `end`".into(),
        });
    }
    let body = stack.pop().map(|(_, b)| b).unwrap_or_default();
    Ok(Program {
        name,
        secondary,
        body,
    })
}

/// What a program can do to the robot. Every call may fail (a protective stop, a stop
/// request), which ends the program.
pub trait Host {
    /// Calls builtin `name` with evaluated positional and keyword arguments.
    fn call(
        &mut self,
        name: &str,
        args: &[Value],
        kwargs: &HashMap<String, Value>,
    ) -> Result<Value, String>;
    /// Whether the program must stop now (replaced, stopped, protective stop).
    fn should_stop(&self) -> bool;
}

enum Flow {
    Next,
    Break,
    Halt,
}

/// Runs `program` on `host`. Errors carry the place of the failing statement.
pub fn run(program: &Program, host: &mut dyn Host) -> Result<(), ScriptError> {
    let mut vars: HashMap<String, Value> = HashMap::new();
    exec(&program.body, host, &mut vars).map(|_| ())
}

fn exec(
    body: &[Stmt],
    host: &mut dyn Host,
    vars: &mut HashMap<String, Value>,
) -> Result<Flow, ScriptError> {
    for stmt in body {
        if host.should_stop() {
            return Ok(Flow::Halt);
        }
        match stmt {
            Stmt::Assign(name, e, line) => {
                let v = eval(e, host, vars).map_err(|err| at_line(err, *line))?;
                vars.insert(name.clone(), v);
            }
            Stmt::Expr(e, line) => {
                eval(e, host, vars).map_err(|err| at_line(err, *line))?;
            }
            Stmt::While(cond, body) => {
                let mut spins: u64 = 0;
                while eval(cond, host, vars)?.truthy() {
                    spins += 1;
                    if spins.is_multiple_of(1000) && host.should_stop() {
                        return Ok(Flow::Halt);
                    }
                    match exec(body, host, vars)? {
                        Flow::Break => break,
                        Flow::Halt => return Ok(Flow::Halt),
                        Flow::Next => {}
                    }
                }
            }
            Stmt::If(branches, otherwise) => {
                let mut taken = None;
                for (c, b) in branches {
                    if eval(c, host, vars)?.truthy() {
                        taken = Some(b);
                        break;
                    }
                }
                match exec(taken.unwrap_or(otherwise), host, vars)? {
                    Flow::Next => {}
                    other => return Ok(other),
                }
            }
            Stmt::Break => return Ok(Flow::Break),
            Stmt::Halt | Stmt::Return => return Ok(Flow::Halt),
        }
    }
    Ok(Flow::Next)
}

/// Gives an error without a place (a type error inside an expression) its statement's line.
fn at_line(mut err: ScriptError, line: usize) -> ScriptError {
    if err.line == 0 {
        err.line = line;
        err.column = 1;
    }
    err
}

fn eval(
    e: &Expr,
    host: &mut dyn Host,
    vars: &mut HashMap<String, Value>,
) -> Result<Value, ScriptError> {
    let place = |line: usize, column: usize, message: String| ScriptError {
        line,
        column,
        message,
    };
    Ok(match e {
        Expr::Lit(v) => v.clone(),
        Expr::Var(n) => vars
            .get(n)
            .cloned()
            .ok_or_else(|| place(0, 0, format!("variable `{n}` is not defined")))?,
        Expr::List(items) => Value::List(
            items
                .iter()
                .map(|i| eval(i, host, vars))
                .collect::<Result<_, _>>()?,
        ),
        Expr::Pose(items) => {
            let v: Vec<f64> = items
                .iter()
                .map(|i| {
                    eval(i, host, vars)?
                        .number()
                        .ok_or_else(|| place(0, 0, "a pose holds numbers".into()))
                })
                .collect::<Result<_, _>>()?;
            Value::Pose(
                v.try_into()
                    .map_err(|_| place(0, 0, "a pose needs 6 numbers".into()))?,
            )
        }
        Expr::Index(list, index) => {
            let l = eval(list, host, vars)?;
            let i = eval(index, host, vars)?
                .number()
                .ok_or_else(|| place(0, 0, "an index is a number".into()))?;
            let i = i as usize;
            match l {
                Value::List(items) => items.get(i).cloned(),
                Value::Pose(p) => p.get(i).map(|v| Value::Number(*v)),
                _ => None,
            }
            .ok_or_else(|| place(0, 0, format!("index {i} is out of range")))?
        }
        Expr::Neg(x) => match eval(x, host, vars)? {
            Value::Number(n) => Value::Number(-n),
            Value::List(l) => Value::List(
                l.into_iter()
                    .map(|v| Value::Number(-v.number().unwrap_or(0.0)))
                    .collect(),
            ),
            Value::Pose(p) => Value::Pose(p.map(|v| -v)),
            other => return Err(place(0, 0, format!("cannot negate {other}"))),
        },
        Expr::Not(x) => Value::Bool(!eval(x, host, vars)?.truthy()),
        Expr::Bin(op, a, b) => {
            if *op == "and" {
                return Ok(Value::Bool(
                    eval(a, host, vars)?.truthy() && eval(b, host, vars)?.truthy(),
                ));
            }
            if *op == "or" {
                return Ok(Value::Bool(
                    eval(a, host, vars)?.truthy() || eval(b, host, vars)?.truthy(),
                ));
            }
            let (x, y) = (eval(a, host, vars)?, eval(b, host, vars)?);
            match (*op, x.number(), y.number()) {
                ("==", _, _) => Value::Bool(x == y),
                ("!=", _, _) => Value::Bool(x != y),
                (_, Some(x), Some(y)) => match *op {
                    "+" => Value::Number(x + y),
                    "-" => Value::Number(x - y),
                    "*" => Value::Number(x * y),
                    "/" => Value::Number(x / y),
                    "%" => Value::Number(x % y),
                    "<" => Value::Bool(x < y),
                    ">" => Value::Bool(x > y),
                    "<=" => Value::Bool(x <= y),
                    ">=" => Value::Bool(x >= y),
                    _ => Value::None,
                },
                _ => return Err(place(0, 0, format!("`{op}` needs numbers"))),
            }
        }
        Expr::Call {
            name,
            args,
            kwargs,
            line,
            col,
        } => {
            let args: Vec<Value> = args
                .iter()
                .map(|a| eval(a, host, vars))
                .collect::<Result<_, _>>()?;
            let mut kw = HashMap::new();
            for (k, v) in kwargs {
                kw.insert(k.clone(), eval(v, host, vars)?);
            }
            host.call(name, &args, &kw)
                .map_err(|m| place(*line, *col, m))?
        }
    })
}
