#!/usr/bin/env python3
"""Cross-check `ltlf` against rtamt (PyPI `rtamt`, discrete-time STL, offline evaluation) on
random formulas with past operators, bounded and unbounded future operators, and random traces.

Mapping (rtamt reads a boolean atom `a` as the signal `a >= 0` over values +1/-1; the sign of
the robustness is the verdict; unitless bounds are in rtamt's default unit at a sampling period
of 1, i.e. in steps):

    ours          rtamt                        ours          rtamt
    !x            not (x)                      O x / O[a,b] x   once (x) / once[a,b] (x)
    x & y, x | y  (x) and (y), (x) or (y)      H x / H[a,b] x   historically ...
    x -> y        (x) -> (y)                   x S y         (x) since (y)
    X x           next (x)                     F x / G x     eventually (x) / always (x)
    Z x           prev (x)                     F[a,b] x      eventually[a,b] (x)
    Y x           not (prev (not (x)))         G[a,b] x      always[a,b] (x)
    x U y         (x) until (y)

rtamt's `prev` is the weak previous (true, +inf, at the first position; crmonitor says so too),
so our `Z`; our strong `Y` is `not prev not`. At the end of the trace rtamt's `next` holds (+inf)
like our weak `X`, its `eventually[a,b]` fails and `always[a,b]` holds where the window leaves
the trace, like our `F[a,b]` (strong) and `G[a,b]` (weak). rtamt's `xor`/`iff` are quantitative
(robustness 0 on equal inputs), so the generator does not use them. Compared, per formula and
trace:

1. `ltlf eval` (the offline evaluator) against rtamt at every position;
2. the compiled automaton at the first position: `ltlf monitor` reports no violation and no
   final penalty exactly when rtamt's value at position 0 is positive;
3. for pure past formulas p, the monitor of `G p` at every position: a violation exactly where
   rtamt's p is negative. This is the monitor keeping the past across its resets.

Plus the catalogue's cut-in exception `G(p -> !O[0,3s](c & Z !c))` in seconds at 0.1 s and
0.2 s (`--step` against rtamt's sampling period). The empty trace is not compared (rtamt has
none), nor one-step traces: rtamt 0.4.10's offline evaluation fails on them (`duration` is
unset in `AbstractDiscreteTimeOfflineInterpreter.evaluate`), so traces have 2 to 14 steps.

usage: rtamt_crosscheck.py LTLF_BINARY [--formulas N] [--traces M] [--seed S]
Exit 0 when all agree, 1 on a disagreement, 77 when rtamt is not installed.
"""
import json
import os
import random
import subprocess
import sys
import tempfile

try:
    import rtamt
except ImportError:
    print("rtamt (`pip install rtamt`) not available: skipping")
    sys.exit(77)

ATOMS = ["a", "b", "c"]


def arg(name, default):
    if name in sys.argv:
        return int(sys.argv[sys.argv.index(name) + 1])
    return default


def gen(rng, depth, past_only):
    """A random formula tree; operands of past operators are pure past."""
    if depth == 0 or rng.random() < 0.2:
        return ("atom", rng.choice(ATOMS))
    ops = ["not", "and", "or", "implies", "Y", "Z", "O", "H", "Ob", "Hb", "S"]
    if not past_only:
        ops += ["X", "F", "G", "Fb", "Gb", "Fb", "Gb", "U"]
    op = rng.choice(ops)
    past = past_only or op in ("Y", "Z", "O", "H", "Ob", "Hb", "S")
    if op in ("and", "or", "implies", "S", "U"):
        return (op, gen(rng, depth - 1, past), gen(rng, depth - 1, past))
    if op in ("Ob", "Hb", "Fb", "Gb"):
        a = rng.randint(0, 3)
        b = rng.randint(a, 4)
        return (op, (a, b), gen(rng, depth - 1, past))
    return (op, gen(rng, depth - 1, past))


def is_past(t):
    if t[0] == "atom":
        return True
    if t[0] in ("X", "F", "G", "Fb", "Gb", "U"):
        return False
    kids = t[2:] if t[0] in ("Ob", "Hb") else t[1:]
    return all(is_past(k) for k in kids)


def ours(t):
    op = t[0]
    if op == "atom":
        return t[1]
    if op == "not":
        return "!(%s)" % ours(t[1])
    if op in ("and", "or", "implies", "S", "U"):
        sym = {"and": "&", "or": "|", "implies": "->", "S": "S", "U": "U"}[op]
        return "(%s) %s (%s)" % (ours(t[1]), sym, ours(t[2]))
    if op in ("Ob", "Hb", "Fb", "Gb"):
        return "%s[%d,%d](%s)" % (op[0], t[1][0], t[1][1], ours(t[2]))
    return "%s(%s)" % (op, ours(t[1]))


def theirs(t):
    op = t[0]
    if op == "atom":
        return "(%s >= 0)" % t[1]
    if op == "not":
        return "not (%s)" % theirs(t[1])
    if op in ("and", "or", "implies", "S", "U"):
        sym = {"and": "and", "or": "or", "implies": "->", "S": "since", "U": "until"}[op]
        return "(%s) %s (%s)" % (theirs(t[1]), sym, theirs(t[2]))
    if op in ("Ob", "Hb", "Fb", "Gb"):
        name = {"Ob": "once", "Hb": "historically", "Fb": "eventually", "Gb": "always"}[op]
        return "%s[%d,%d] (%s)" % (name, t[1][0], t[1][1], theirs(t[2]))
    if op == "Y":
        return "not (prev (not (%s)))" % theirs(t[1])
    name = {"Z": "prev", "O": "once", "H": "historically", "X": "next", "F": "eventually",
            "G": "always"}[op]
    return "%s (%s)" % (name, theirs(t[1]))


def spec_of(text, dt=None):
    spec = rtamt.StlDiscreteTimeOfflineSpecification()
    for v in ATOMS:
        spec.declare_var(v, "float")
    spec.declare_var("out", "float")
    spec.spec = "out = " + text
    if dt is not None:
        spec.set_sampling_period(dt, "s")
    spec.parse()
    return spec


def rtamt_truth(spec, trace):
    data = {"time": list(range(len(trace)))}
    for k, v in enumerate(ATOMS):
        data[v] = [1.0 if (s >> k) & 1 else -1.0 for s in trace]
    out = [x[1] for x in spec.evaluate(data)]
    if any(x == 0 for x in out):
        raise RuntimeError("rtamt robustness 0 (no verdict)")
    return [x > 0 for x in out]


def ltlf(binary, cmd, formula, path, step=None):
    args = [binary, cmd, formula, "--traces", path]
    if step is not None:
        args += ["--step", str(step)]
    out = subprocess.run(args, capture_output=True, text=True)
    if out.returncode != 0:
        raise RuntimeError("ltlf %s %r: %s" % (cmd, formula, out.stderr.strip()))
    return [json.loads(l) for l in out.stdout.splitlines()]


def write_traces(traces):
    fd, path = tempfile.mkstemp(suffix=".jsonl")
    with os.fdopen(fd, "w") as f:
        for t in traces:
            steps = [{v: bool((s >> k) & 1) for k, v in enumerate(ATOMS)} for s in t]
            f.write(json.dumps(steps) + "\n")
    return path


def check(binary, f_ours, f_rtamt, traces, pure_past, step=None, dt=None):
    """The mismatches of one formula over its traces, and the positions compared."""
    spec = spec_of(f_rtamt, dt)
    path = write_traces(traces)
    try:
        evals = ltlf(binary, "eval", f_ours, path, step)
        mons = ltlf(binary, "monitor", f_ours, path, step)
        gmons = ltlf(binary, "monitor", "G(%s)" % f_ours, path, step) if pure_past else None
    finally:
        os.unlink(path)
    bad, positions = [], 0
    for n, t in enumerate(traces):
        want = rtamt_truth(spec, t)
        positions += len(t)
        if evals[n]["truth"] != want:
            bad.append("eval on %s: ours %s, rtamt %s" % (t, evals[n]["truth"], want))
        holds = mons[n]["violations"] == 0 and mons[n]["final_penalty"] == 0
        if holds != want[0]:
            bad.append("automaton on %s: ours %s, rtamt %s" % (t, holds, want[0]))
        if gmons is not None:
            got = [p != 0 for p in gmons[n]["penalties"]]
            if got != [not w for w in want]:
                bad.append("monitor of G(...) on %s: violations %s, rtamt %s" % (t, got, want))
    return bad, positions


def main():
    binary = sys.argv[1]
    n_formulas = arg("--formulas", 400)
    n_traces = arg("--traces", 30)
    rng = random.Random(arg("--seed", 20260610))
    total_traces, total_positions, failures = 0, 0, 0
    cases = []
    for _ in range(n_formulas):
        t = gen(rng, 4, False)
        traces = [[rng.randrange(8) for _ in range(rng.randint(2, 14))] for _ in range(n_traces)]
        cases.append((ours(t), theirs(t), traces, is_past(t), None, None))
    # the catalogue's cut-in exception, in seconds (R_G1's `once[0, 3s](cut_in and prev(not
    # cut_in))`), at a recording's 0.1 s and an episode's 0.2 s
    for dt in (0.1, 0.2):
        traces = []
        for _ in range(n_traces):
            n = rng.randint(2, 80)
            traces.append([rng.choice([0, 1, 2, 3, 4, 6, 7]) for _ in range(n)])
        cases.append(("(a) -> (!(O[0,3s]((c) & (Z(!(c))))))",
                      "(a >= 0) -> (not (once[0,3s] ((c >= 0) and (prev (not (c >= 0))))))",
                      traces, True, dt, dt))
    for f_ours, f_rtamt, traces, pure, step, dt in cases:
        bad, positions = check(binary, f_ours, f_rtamt, traces, pure, step, dt)
        total_traces += len(traces)
        total_positions += positions
        if bad:
            failures += 1
            print("MISMATCH %s (rtamt %s): %s" % (f_ours, f_rtamt, bad[0]))
        else:
            print("ok %s" % f_ours)
    print("%d formulas, %d traces, %d positions, %d mismatches" % (
        len(cases), total_traces, total_positions, failures))
    sys.exit(1 if failures else 0)


if __name__ == "__main__":
    main()
