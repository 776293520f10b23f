//! URScript as the controller reads and runs it: the grammar, scoping resolved before the
//! program starts, user functions, and threads scheduled on the tick — against a recording
//! host whose ticks are counted.

use std::collections::HashMap;
use std::sync::{Arc, Mutex};

use urdraw_ur::script::{Gate, Host, NewHost, Value, parse, run};

/// A `textmsg` line: the tick it was sent in, the thread, the text.
type Line = (u64, u64, String);

/// What the program did.
#[derive(Default)]
struct Log {
    tick: u64,
    lines: Vec<Line>,
}

struct Recorder {
    log: Arc<Mutex<Log>>,
    gate: Gate,
    /// The program stops after this many ticks (a bound for every test).
    max_ticks: u64,
}

impl Host for Recorder {
    fn call(
        &mut self,
        name: &str,
        args: &[Value],
        _kwargs: &HashMap<String, Value>,
    ) -> Result<Value, String> {
        match name {
            "sync" => {
                self.gate.tick(&|| self.wait_tick());
            }
            "sleep" => {
                let ticks = args[0].number().unwrap() as u64;
                for _ in 0..ticks {
                    if !self.gate.tick(&|| self.wait_tick()) {
                        break;
                    }
                }
            }
            "textmsg" => {
                let text: Vec<String> = args.iter().map(|a| a.to_string()).collect();
                let mut log = self.log.lock().unwrap();
                let tick = log.tick;
                log.lines.push((tick, self.gate.id(), text.join("")));
            }
            "protective_stop" => return Err("protective stop".into()),
            _ => return Err(format!("`{name}` is not in this host")),
        }
        Ok(Value::None)
    }
    fn wait_tick(&self) -> bool {
        let mut log = self.log.lock().unwrap();
        log.tick += 1;
        log.tick < self.max_ticks
    }
    fn should_stop(&self) -> bool {
        self.log.lock().unwrap().tick >= self.max_ticks
    }
}

/// Runs `text`; the textmsg lines (tick, thread, text) and the outcome.
fn run_text(text: &str) -> (Vec<Line>, Result<(), String>) {
    let program = Arc::new(parse(text).unwrap_or_else(|e| panic!("{e}\n{text}")));
    let log = Arc::new(Mutex::new(Log::default()));
    let host_log = Arc::clone(&log);
    let new_host: Arc<NewHost> = Arc::new(move |gate| {
        Box::new(Recorder {
            log: Arc::clone(&host_log),
            gate,
            max_ticks: 1000,
        })
    });
    let outcome = run(program, new_host).map_err(|e| e.to_string());
    let lines = std::mem::take(&mut log.lock().unwrap().lines);
    (lines, outcome)
}

fn texts(lines: &[Line]) -> Vec<&str> {
    lines.iter().map(|(_, _, t)| t.as_str()).collect()
}

#[test]
fn statements_follow_each_other_wherever_the_lines_break() {
    // ur_rtde's header: a value on the next line after a comment, and two statements on it.
    let (lines, outcome) = run_text(
        "def p():\n  global a = # comment\n0  global b = # another\n7 textmsg(a, b) x = 1 textmsg(x)\nend\n",
    );
    outcome.unwrap();
    assert_eq!(texts(&lines), ["07", "1"]);
}

#[test]
fn functions_take_parameters_return_values_and_see_globals_by_urscripts_rules() {
    let (lines, outcome) = run_text(
        "def p():
  global count = 0
  shadow = 5
  def bump(by):
    count = count + by   # a free variable that is global
    local shadow = 100   # local although a global of that name exists
    return shadow + by
  end
  def nothing():
    return
  end
  r = bump(2)
  r = r + bump(3)
  nothing()
  textmsg(count, \" \", r, \" \", shadow)
  l = [1, [2, 3], 4]
  l[1][0] = 20
  pose = p[0, 0, 0, 0, 0, 0]
  pose[2] = 0.5
  textmsg(l, \" \", pose[2])
  i = 0
  total = 0
  while i < 10:
    i = i + 1
    if i % 2 == 0:
      continue
    elif i > 7:
      break
    end
    total = total + i
  end
  textmsg(total)
end
",
    );
    outcome.unwrap();
    assert_eq!(texts(&lines), ["5 205 5", "[1, [20, 3], 4] 0.5", "16"]);
}

#[test]
fn names_are_resolved_before_anything_runs() {
    for (text, place, message) in [
        (
            "def p():\n  textmsg(\"hi\")\n  x = y + 1\nend\n",
            (3, 7),
            "variable `y` is not defined",
        ),
        (
            "def p():\n  textmsg(\"hi\")\n  launch()\nend\n",
            (3, 3),
            "unknown function `launch`",
        ),
        (
            "def p():\n  def f(a):\n    return a\n  end\n  f(1, 2)\nend\n",
            (5, 3),
            "takes 1 argument",
        ),
        (
            "def p():\n  thread t():\n  end\n  t()\nend\n",
            (4, 3),
            "is a thread",
        ),
        (
            "def p():\n  h = run nothing()\nend\n",
            (2, 11),
            "no thread `nothing`",
        ),
        // A variable assigned only inside a function is that function's.
        (
            "def p():\n  def f():\n    inner = 1\n  end\n  f()\n  textmsg(inner)\nend\n",
            (6, 11),
            "`inner` is not defined",
        ),
        ("def p():\n  x = (1 + \nend\n", (2, 11), "expected a value"),
        ("def p():\n  1 + 2\nend\n", (2, 3), "not a bare value"),
    ] {
        let e = parse(text).expect_err(text);
        assert_eq!((e.line, e.column), place, "{text}: {e}");
        assert!(e.message.contains(message), "{text}: {e}");
    }
    // Nothing of a refused program ran: there is nothing to run.
}

#[test]
fn threads_take_turns_on_the_tick_and_end_with_the_program() {
    let (lines, outcome) = run_text(
        "def p():
  global n = 0
  thread counter():
    while True:
      n = n + 1
      textmsg(\"t\", n)
      sync()
    end
  end
  h = run counter()
  sync()
  sync()
  sync()
  textmsg(\"main\", n)
  none = 0
  kill none  # 0 is no thread: nothing happens
  kill h
  sync()
  sync()
  textmsg(\"after kill\", n)
end
",
    );
    outcome.unwrap();
    // The thread runs in the tick it was started in (after the program's slice), then once
    // a tick after the program's own; killed in tick 3 before its turn, it never runs again.
    assert_eq!(
        lines
            .iter()
            .map(|(t, id, s)| (*t, *id, s.as_str()))
            .collect::<Vec<_>>(),
        [
            (0, 1, "t1"),
            (1, 1, "t2"),
            (2, 1, "t3"),
            (3, 0, "main3"),
            (5, 0, "after kill3"),
        ]
    );
}

#[test]
fn join_waits_for_a_thread_and_a_critical_section_lets_others_run_only_where_time_passes() {
    let (lines, outcome) = run_text(
        "def p():
  global n = 0
  thread worker():
    sleep(3)
    textmsg(\"worker done\")
  end
  thread other():
    while True:
      textmsg(\"other\")
      sync()
    end
  end
  h = run worker()
  join h
  textmsg(\"joined\")
  o = run other()
  enter_critical
  sync()
  sync()
  textmsg(\"critical\")
  exit_critical
  sync()
  enter_critical
  kill o
  exit_critical
  sync()
  textmsg(\"end\")
end
",
    );
    outcome.unwrap();
    let got: Vec<(u64, &str)> = lines.iter().map(|(t, _, s)| (*t, s.as_str())).collect();
    // The worker sleeps 3 ticks from tick 0 and ends in tick 3, after the program's slice:
    // join returns in tick 4. The other thread, started at tick 4, runs wherever the program
    // consumes time — inside its critical section too (ticks 4 and 5), as URCL's driver needs
    // — but never between two of its statements that take no time; killed in tick 7, it
    // never runs again.
    assert_eq!(
        got,
        [
            (3, "worker done"),
            (4, "joined"),
            (4, "other"),
            (5, "other"),
            (6, "critical"),
            (6, "other"),
            (8, "end")
        ]
    );
}

#[test]
fn an_error_or_halt_in_any_thread_ends_the_program() {
    let (lines, outcome) = run_text(
        "def p():
  thread failing():
    sync()
    protective_stop()
  end
  run failing()
  while True:
    sync()
  end
end
",
    );
    assert!(
        outcome
            .as_ref()
            .is_err_and(|e| e.contains("line 4") && e.contains("protective stop")),
        "{outcome:?}"
    );
    assert!(lines.is_empty());
    let (lines, outcome) = run_text(
        "def p():
  thread stopper():
    sync()
    halt
  end
  run stopper()
  while True:
    sync()
  end
  textmsg(\"never\")
end
",
    );
    outcome.unwrap();
    assert!(lines.is_empty(), "{lines:?}");
}

#[test]
fn a_thread_started_over_and_over_stays_within_the_thread_budget() {
    // ur_rtde starts and kills a move thread for every asynchronous move.
    let (lines, outcome) = run_text(
        "def p():
  thread mover():
    while True:
      sync()
    end
  end
  i = 0
  while i < 300:
    h = run mover()
    sync()
    kill h
    i = i + 1
  end
  textmsg(\"done \", i)
end
",
    );
    outcome.unwrap();
    assert_eq!(texts(&lines), ["done 300"]);
}

#[test]
fn pure_builtins_give_their_documented_results() {
    let (lines, outcome) = run_text(
        "def p():
  textmsg(norm([3, 4]), \" \", norm(-2), \" \", pose_dist(p[0, 0, 0, 0, 0, 0], p[1, 2, 2, 1, 1, 1]))
  textmsg(sqrt(16), \" \", pow(2, 10), \" \", floor(-1.5), \" \", ceil(1.2), \" \", atan2(1, 1) * 4)
  textmsg(r2d(d2r(90)), \" \", log(10, 1000), \" \", length([1, 2, 3]), \" \", length(\"abcd\"))
  textmsg(str_cat(\"a\", 1), \" \", str_len(\"hello\"), \" \", str_empty(\"\"), \" \", to_num(\"2.5\") * 2, \" \", to_str(p[1, 2, 3, 0, 0, 0]))
  textmsg([1, 2] + [3, 4], \" \", 2 * [1, 2], \" \", p[1, 1, 1, 0, 0, 0] - p[1, 0, 0, 0, 0, 0], \" \", True xor False)
end
",
    );
    outcome.unwrap();
    let pi = std::f64::consts::PI;
    assert_eq!(
        texts(&lines),
        [
            "5 2 3".to_string(),
            format!("4 1024 -2 2 {pi}"),
            "90 2.9999999999999996 3 4".to_string(),
            "a1 5 True 5 p[1, 2, 3, 0, 0, 0]".to_string(),
            "[4, 6] [2, 4] p[0, 1, 1, 0, 0, 0] True".to_string(),
        ]
    );
    let (_, outcome) = run_text("def p():\n  textmsg(sqrt(-1))\nend\n");
    assert!(outcome.is_err_and(|e| e.contains("line 2") && e.contains("sqrt")));
}
