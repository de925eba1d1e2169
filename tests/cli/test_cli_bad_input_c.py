"""The bad-input matrix of the command line, as a new user meets it: every command and option,
scenario keys through ``--set``, files that are folders, devices, dangling links or not TOML,
and numbers that are 0, negative, NaN, infinite, huge, text, booleans or lists.

Each case must fail in validation: exit status 2, one line ``balsi CMD: error: ...`` (after
argparse's usage lines for a malformed option) naming the option or key and what it expected,
no traceback, and nothing written to the working folder.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from balsi.cli.main import main

POSITIVE = "expected a positive number"
GAIN = "expected a positive number, a per-joint list or a matrix (a list of rows)"


def make_inputs(folder: Path) -> None:
    """The files a confused user points commands at."""
    (folder / "notes.txt").write_text("not a scenario\n")
    (folder / "bad.toml").write_text("this is = = not toml\n")
    (folder / "empty.toml").write_text("")
    (folder / "noplant.toml").write_text('name = "x"\n')
    (folder / "binary.toml").write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00\x00")
    (folder / "adir").mkdir()
    (folder / "adir.toml").mkdir()
    os.symlink(folder / "nowhere.toml", folder / "dangling.toml")
    (folder / "fake.fmu").write_bytes(b"PK\x03\x04 not really a zip")


# -- --set KEY=VALUE: the scenario keys, with every kind of wrong value ---------------------

SET_CASES = [
    ("simulation.horizon=0", f"simulation.horizon: {POSITIVE}, got 0"),
    ("simulation.horizon=-1", f"simulation.horizon: {POSITIVE}, got -1"),
    ("simulation.horizon=nan", f"simulation.horizon: {POSITIVE} (finite), got nan"),
    ("simulation.horizon=inf", f"simulation.horizon: {POSITIVE} (finite), got inf"),
    ("simulation.horizon=true", f"simulation.horizon: {POSITIVE}, got true"),
    ("simulation.horizon=abc", f'simulation.horizon: {POSITIVE}, got "abc"'),
    ("simulation.horizon=[1,2]", f"simulation.horizon: {POSITIVE}, got [1, 2]"),
    ("simulation.horizon=1e300", "simulation.output_step: 0.01 s over 1e+300 s would record"),
    ("simulation.output_step=-1", f"simulation.output_step: {POSITIVE}, got -1"),
    ("simulation.output_step=100", "simulation.output_step: expected at most simulation.horizon = 20.0"),
    ("simulation.output_step=1e-9", "simulation.output_step: 1e-09 s over 20.0 s would record"),
    ("simulation.rtol=0", f"simulation.rtol: {POSITIVE}, got 0"),
    ("simulation.rtol=2", "simulation.rtol: rtol must be below 1"),
    ("simulation.atol=-1e-9", f"simulation.atol: {POSITIVE}, got -1e-09"),
    ("simulation.atol=[1,2]", "simulation.atol"),
    ("simulation.max_step=0", f"simulation.max_step: {POSITIVE}, got 0"),
    ("simulation.method=Euler", 'simulation.method: expected one of "BDF", "DOP853"'),
    ("simulation.method=3", 'simulation.method: expected one of "BDF", "DOP853"'),
    ("simulation.backend=gpu", 'simulation.backend: expected one of "python", "compiled", "auto", got "gpu"'),
    ("simulation.zz=1", "simulation.zz: unknown key; expected one of horizon"),
    ("identifier.period=0", 'identifier.period: expected a positive number or "none", got 0'),
    ("identifier.period=-5", 'identifier.period: expected a positive number or "none", got -5'),
    ("identifier.period=nan", 'identifier.period: expected a positive number or "none", got nan'),
    ("identifier.period=inf", 'identifier.period: expected a positive number or "none", got inf'),
    ("identifier.period=true", 'identifier.period: expected a positive number or "none", got true'),
    ("identifier.period=never", 'identifier.period: expected a positive number or "none", got "never"'),
    ("identifier.period=None", 'identifier.period: expected a positive number or "none", got "None"'),
    ("identifier.margin=-1", "identifier.margin: expected a positive number, got -1"),
    ("identifier.margin=abc", 'identifier.margin: expected a positive number, got "abc"'),
    ("identifier.gamma=0", "identifier.gamma: expected a positive number, got 0"),
    ("identifier.update=fast", 'identifier.update: expected one of "exact", "relaxed", got "fast"'),
    ("identifier.fallback=maybe", 'identifier.fallback: expected one of "relaxed", "error", got "maybe"'),
    ("identifier.parameter_set=ball", 'identifier.parameter_set: expected one of "whole"'),
    ("identifier.set_margin=-1", "identifier.set_margin"),
    ("identifier.unknown=zz", "identifier.unknown: unknown name 'zz'; expected one of a1, a2"),
    ("identifier.unknown=[]", "identifier.unknown: expected a non-empty list of names, got []"),
    ("identifier.unknown=3", "identifier.unknown: expected a non-empty list of names, got 3"),
    ("identifier.unknown=a1,a1", 'identifier.unknown: expected names without repeats, got ["a1", "a1"]'),
    ("identifier.theta_hat0.zz=1", "identifier.theta_hat0.zz: unknown parameter; expected one of a1"),
    ("identifier.theta_hat0.a1=nan", "identifier.theta_hat0.a1: expected a number (finite), got nan"),
    ("identifier.theta_hat0.a1=abc", 'identifier.theta_hat0.a1: expected a number, got "abc"'),
    ("identifier.theta_hat0=3", "identifier.theta_hat0: expected a table of initial estimates or \"model\""),
    ("identifier.lyapunov=[1]", "identifier.lyapunov"),
    ("identifier.lyapunov=[-1,1]", "identifier.lyapunov"),
    ("identifier.method=magic", 'identifier.method: expected one of "auto", "closed-form", "cvxpy", got "magic"'),
    ("identifier.trigger=1", "identifier.trigger: expected true or false, got 1"),
    ("identifier.trigger=yes", 'identifier.trigger: expected true or false, got "yes"'),
    ("controller.alpha=0", f"controller.alpha: {GAIN}, got 0"),
    ("controller.alpha=-1", f"controller.alpha: {GAIN}, got -1"),
    ("controller.alpha=true", f"controller.alpha: {GAIN}, got true"),
    ("controller.alpha=abc", f'controller.alpha: {GAIN}, got "abc"'),
    ("controller.alpha=[]", f"controller.alpha: {GAIN}, got []"),
    ("controller.alpha=[1,2,3]", "controller.alpha as a diagonal must have length 2, got 3"),
    ("controller.alpha=[[1,2],[3,-4]]", "controller.alpha must be positive definite"),
    ("controller.alpha=[[1,2],[3]]", f"controller.alpha: {GAIN}, got [[1, 2], [3]]"),
    ("controller.beta=nan", "controller.beta: expected a number (finite), got nan"),
    ("controller.beta=[1,-1]", "controller.beta must be positive definite"),
    ("controller.gamma=1", "controller.gamma: unknown key; expected one of alpha, beta"),
    ("initial.q=[1]", "initial.q: expected 2 values (one per joint), got 1"),
    ("initial.q=[0,nan]", "initial.q[1]: expected a number (finite), got nan"),
    ("initial.q=abc", 'initial.q: expected a list of numbers, got "abc"'),
    ("initial.qd=[1,2,3]", "initial.qd: expected 2 values (one per joint), got 3"),
    ("initial.qd=[true,0]", "initial.qd[0]: expected a number, got true"),
    ("reference.kind=spiral", 'reference.kind: expected one of "constant", "sinusoid", "minimum_jerk", got "spiral"'),
    ("reference.q_des=[1,2,3]", "reference.q_des: expected 2 values (one per joint), got 3"),
    ("reference.q_des=[inf,0]", "reference.q_des[0]: expected a number (finite), got inf"),
    ("reference.amplitude=[1,1]", "reference.amplitude"),
    ("noise.angle=-1", "noise.angle: expected a non-negative number, got -1"),
    ("noise.rate=nan", "noise.rate: expected a non-negative number (finite), got nan"),
    ("noise.bandwidth=0", f"noise.bandwidth: {POSITIVE}, got 0"),
    ("noise.components=0", "noise.components: expected an integer >= 1, got 0"),
    ("noise.components=2.5", "noise.components: expected an integer >= 1, got 2.5"),
    ("noise.components=1000000000", "noise.components: expected at most 100,000 cosines per channel, got 1000000000"),
    ("noise.seed=-1", "noise.seed: expected an integer >= 0, got -1"),
    ("noise.seed=true", "noise.seed: expected an integer >= 0, got true"),
    ("plant.m1=0", "plant.m1: must be positive, got 0.0"),
    ("plant.m1=-2", "plant.m1: must be positive, got -2.0"),
    ("plant.m1=nan", "plant.m1: expected a number (finite), got nan"),
    ("plant.m1=abc", 'plant.m1: expected a number, got "abc"'),
    ("plant.m1=1e308", "plant: expected physical parameters of a finite size"),
    ("plant.g=-9.81", "plant.g: must be >= 0, got -9.81"),
    ("plant.gravity_sign=2", "plant.gravity_sign: must be -1 or 1, got 2"),
    ("plant.gravity_sign=1.0", "plant.gravity_sign: expected an integer, got 1.0"),
    ("plant.zz=1", "plant.zz: unknown key; expected one of model"),
    ("plant.model=spring", "plant.model"),
    ("plant=3", "plant: expected a table, got 3"),
    ("nokey=1", "nokey: unknown key; expected name, description or a key of a section"),
    ("name=", "name: expected letters, digits"),
    ("name=a b", "name: expected letters, digits"),
    ("description=3", "description: expected a string, got 3"),
]

#: The commands that take a scenario, with what they need besides it to get that far.
SCENARIO_COMMANDS = {
    "run": ["--out", "o", "--quiet"],
    "paper": ["--out", "o", "--quiet"],
    "tune": ["--out", "o", "--quiet"],
    "compare": ["--out", "o", "--quiet"],
    "sweep": ["--n", "2", "--out", "o", "--quiet"],
    "linearise": ["--quiet"],
}
#: The keys tried through every command (all of them go through ``balsi run``).
EVERY_COMMAND = ["simulation.horizon=0", "identifier.period=never", "controller.alpha=[[1,2],[3,-4]]",
                 "initial.q=[1]", "plant.m1=0", "nokey=1", "noise.components=1000000000", "simulation.rtol=2"]

CASES: list[tuple[list[str], str]] = [(["run", "paper", "--out", "o", "--set", kv], frag) for kv, frag in SET_CASES]
CASES += [([cmd, "paper", *extra, "--set", kv], frag)
          for cmd, extra in SCENARIO_COMMANDS.items() if cmd != "run"
          for kv, frag in SET_CASES if kv in EVERY_COMMAND]

# -- SCENARIO: names, files and folders ----------------------------------------------------

SCENARIO_ARGS = [
    ("nosuch", "scenario: no built-in scenario 'nosuch'; expected one of paper"),
    ("adir", "scenario: expected a .toml file, got the folder 'adir'"),
    ("adir.toml", "scenario: expected a .toml file, got the folder 'adir.toml'"),
    ("dangling.toml", "scenario: no such file 'dangling.toml'"),
    ("missing/x.toml", "scenario: no such file 'missing/x.toml'"),
    ("/dev/null", "scenario: expected a .toml file, got '/dev/null', which is not a regular file"),
    ("bad.toml", "bad.toml: not valid TOML"),
    ("binary.toml", "binary.toml"),
    ("empty.toml", "name: missing required key"),
    ("noplant.toml", "plant: missing required table [plant]"),
    ("notes.txt", "notes.txt: not valid TOML"),
]
CASES += [(["run", arg, "--out", "o"], frag) for arg, frag in SCENARIO_ARGS]
CASES += [([cmd, arg, *extra], frag) for cmd, extra in SCENARIO_COMMANDS.items() if cmd != "run"
          for arg, frag in SCENARIO_ARGS[:3]]

# -- each command's own options -------------------------------------------------------------

CASES += [
    # --set itself
    (["run", "paper", "--out", "o", "--set", "=3"], "argument --set: expected KEY=VALUE"),
    (["run", "paper", "--out", "o", "--set", "identifier.period"], "argument --set: expected KEY=VALUE"),
    (["run", "paper", "--out", "o", "--set", "a..b=1"], "a..b: expected a dotted key"),
    (["run", "paper", "--out", "o", "--set", "controller.alpha=[[[[[[[[[[[[[[[[[[1]]]]]]]]]]]]]]]]]]"],
     "expected tables and arrays nested at most 16 deep"),
    # run
    (["run", "paper", "--out", "o", "--dpi", "0"], "--dpi must be positive, got 0"),
    (["run", "paper", "--out", "o", "--dpi", "-5"], "--dpi must be positive, got -5"),
    (["run", "paper", "--out", "o", "--dpi", "abc"], "argument --dpi: invalid int value: 'abc'"),
    (["run", "paper", "--out", "o", "--dpi", "1e9"], "argument --dpi: invalid int value: '1e9'"),
    (["run", "paper", "--out", "o", "--dpi", "100000"], "dpi is 1600000 x 1200000 pixels"),
    (["run", "paper", "--out", "notes.txt"], "--out notes.txt exists and is not a folder"),
    (["run", "paper", "--out", "notes.txt/x"], "--out notes.txt/x cannot be created: notes.txt is a file"),
    (["run", "paper", "--out", ""], "argument --out: expected a folder, got an empty path"),
    (["run", "paper", "--out", "  "], "argument --out: expected a folder, got an empty path"),
    (["run", "paper", "--out", "/proc/balsi-out"], "--out /proc/balsi-out cannot be written"),
    (["run", "paper", "--out", "dangling.toml"], "--out dangling.toml is a link to"),
    (["tune", "--out", "dangling.toml"], "--out dangling.toml is a link to"),
    (["compare", "--out", "dangling.toml"], "--out dangling.toml is a link to"),
    (["paper", "--out", "dangling.toml"], "--out dangling.toml is a link to"),
    (["sweep", "paper", "--n", "2", "--out", "dangling.toml"], "--out dangling.toml is a link to"),
    (["run", "paper"], "the following arguments are required: --out"),
    (["run", "--out", "o"], "the following arguments are required: SCENARIO"),
    (["run", "paper", "--out", "o", "--bogus"], "unrecognized arguments: --bogus"),
    # paper's shorthands
    (["paper", "--out", "o", "--horizon", "0"], f"--horizon (simulation.horizon): {POSITIVE}, got 0"),
    (["paper", "--out", "o", "--horizon", "nan"], f"--horizon (simulation.horizon): {POSITIVE} (finite), got nan"),
    (["paper", "--out", "o", "--horizon", "inf"], f"--horizon (simulation.horizon): {POSITIVE} (finite), got inf"),
    (["paper", "--out", "o", "--horizon", "abc"], f'--horizon (simulation.horizon): {POSITIVE}, got "abc"'),
    (["paper", "--out", "o", "--horizon", "true"], f"--horizon (simulation.horizon): {POSITIVE}, got true"),
    (["paper", "--out", "o", "--period", "0"], '--period (identifier.period): expected a positive number or "none"'),
    (["paper", "--out", "o", "--period", "abc"], '--period (identifier.period): expected a positive number or "none"'),
    (["paper", "--out", "o", "--alpha", "0"], f"--alpha (controller.alpha): {GAIN}, got 0"),
    (["paper", "--out", "o", "--alpha", "abc"], f'--alpha (controller.alpha): {GAIN}, got "abc"'),
    (["paper", "--out", "o", "--alpha", "1,2,3"], "controller.alpha as a diagonal must have length 2, got 3"),
    (["paper", "--out", "o", "--beta", "-1"], f"--beta (controller.beta): {GAIN}, got -1"),
    (["paper", "--out", "o", "--unknown", "zz"], "--unknown (identifier.unknown): unknown name 'zz'"),
    (["paper", "--out", "o", "--unknown", ","], "--unknown (identifier.unknown): expected a non-empty list of names"),
    (["paper", "--out", "o", "--method", "FOO"], '--method (simulation.method): expected one of "BDF"'),
    (["paper", "--out", "o", "--rtol", "0"], f"--rtol (simulation.rtol): {POSITIVE}, got 0"),
    (["paper", "--out", "o", "--rtol", "5"], "--rtol (simulation.rtol): rtol must be below 1"),
    (["paper", "--out", "o", "--atol", "-1"], f"--atol (simulation.atol): {POSITIVE}, got -1"),
    (["paper", "--out", "o", "--output-step", "0"], f"--output-step (simulation.output_step): {POSITIVE}, got 0"),
    (["paper", "--out", "o", "--output-step", "1e-12"], "--output-step (simulation.output_step): 1e-12 s over 20.0 s"),
    (["paper", "--out", "o", "--plant", "foo"], "--plant must be 'python' or 'fmu:PATH', got 'foo'"),
    (["paper", "--out", "o", "--plant", "fmu:"], "--plant must be 'python' or 'fmu:PATH', got 'fmu:'"),
    (["paper", "--out", "o", "--plant", "fmu:notes.txt"], "--plant (plant.fmu): "),
    (["paper", "--out", "o", "--plant", "fmu:fake.fmu"], "is not an FMU: not a zip archive"),
    (["paper", "--out", "o", "--plant", "fmu:adir"], "--plant (plant.fmu): no such file"),
    (["paper", "--out", "o", "--plant", "fmu:missing.fmu"], "--plant (plant.fmu): no such file"),
    (["paper", "--out", "o", "--fmu-interface", "xx"], "argument --fmu-interface: invalid choice: 'xx'"),
    (["paper", "--out", "o", "--fmu-step", "0.001"], "--fmu-interface and --fmu-step apply to --plant fmu:PATH only"),
    (["paper", "--out", "o", "--fmu-step", "abc"], "argument --fmu-step: invalid float value: 'abc'"),
    (["paper", "--out", "o", "--plant", "fmu:missing.fmu", "--fmu-interface", "cs", "--fmu-step", "-1"],
     f"--fmu-step (plant.step): {POSITIVE}, got -1"),
    (["paper", "--out", "o", "--plant", "fmu:missing.fmu", "--fmu-interface", "cs", "--fmu-step", "100",
      "--horizon", "0.5"], "--fmu-step (plant.step): expected at most simulation.horizon = 0.5, got 100.0"),
    (["paper", "--out", "o", "--dpi", "0"], "--dpi must be positive, got 0"),
    (["paper", "pendulum", "--out", "o"], "balsi paper draws the paper's two-link figures"),
    # tune
    (["tune", "--out", "o", "--alpha-values", "abc"], "argument --alpha-values: expected numbers separated by commas"),
    (["tune", "--out", "o", "--alpha-values", ""], "argument --alpha-values: expected at least one number"),
    (["tune", "--out", "o", "--alpha-values", "0"], "--alpha-values: expected positive numbers, got 0"),
    (["tune", "--out", "o", "--alpha-values", "1,nan"], "--alpha-values: expected positive numbers, got nan"),
    (["tune", "--out", "o", "--beta-values", "-1"], "--beta-values: expected positive numbers, got -1"),
    (["tune", "--out", "o", "--period-values", "inf"], "--period-values: expected positive numbers, got inf"),
    (["tune", "--out", "o", "--margin-values", "0"], "--margin-values: expected positive numbers, got 0"),
    (["tune", "--out", "o", "--min-damping", "nan"], "--min-damping must be a damping ratio in [-1, 1], got nan"),
    (["tune", "--out", "o", "--min-damping", "2"], "--min-damping must be a damping ratio in [-1, 1], got 2"),
    (["tune", "--out", "o", "--stability-points", "1"], "--stability-points must be at least 2, got 1"),
    (["tune", "--out", "o", "--stability-points", "1000000"], "--stability-points: expected at most 400 points"),
    (["tune", "--out", "o", "--stability-points", "abc"], "argument --stability-points: invalid int value"),
    (["tune", "--out", "o", "--workers", "-1"], "--workers must be >= 0, got -1"),
    (["tune", "--out", "o", "--workers", "99999"], "--workers: expected at most"),
    (["tune", "--out", "o", "--dask", "nonsense"], "dask: expected the address of a running scheduler"),
    (["tune", "--out", "o", "--dpi", "0"], "--dpi must be positive, got 0"),
    (["tune", "--out", "o", "--dpi", "100000"], "dpi is 1600000 x 1200000 pixels"),
    (["tune", "--out", "notes.txt"], "--out notes.txt exists and is not a folder"),
    (["tune", "--out", ""], "--out: expected a folder, got an empty path"),
    # compare
    (["compare", "--out", "o", "--alpha", "0"], f"controller.alpha: {GAIN}, got 0.0"),
    (["compare", "--out", "o", "--alpha", "abc"], "argument --alpha: expected a number, a per-joint list"),
    (["compare", "--out", "o", "--alpha", "true"], "argument --alpha: expected a number, a per-joint list"),
    (["compare", "--out", "o", "--alpha", "[1,2,3]"], "controller.alpha as a diagonal must have length 2, got 3"),
    (["compare", "--out", "o", "--beta", "nan"], "controller.beta: expected a number (finite), got nan"),
    (["compare", "--out", "o", "--sl-gamma", "inf"], "--sl-gamma: gamma must be a positive finite number, got inf"),
    (["compare", "--out", "o", "--sl-gamma", "0"], "--sl-gamma: gamma must be a positive finite number, got 0"),
    (["compare", "--out", "o", "--sl-gamma", "abc"], "argument --sl-gamma: invalid float value: 'abc'"),
    (["compare", "--out", "o", "--sl-kd", "[[1,2],[3,-4]]"], "--sl-kd: kd must be positive definite"),
    (["compare", "--out", "o", "--sl-kd", "0"], "--sl-kd: "),
    (["compare", "--out", "o", "--sl-lambda", "[1]"], "--sl-lambda: lam as a diagonal must have length 2, got 1"),
    (["compare", "--out", "o", "--sl-lambda", "[1,2,3]"], "--sl-lambda: lam as a diagonal must have length 2"),
    (["compare", "--out", "o", "--dpi", "-1"], "--dpi must be positive, got -1"),
    (["compare", "--out", "o", "--dpi", "100000"], "dpi is 1600000 x 1200000 pixels"),
    (["compare", "--out", "notes.txt"], "--out notes.txt exists and is not a folder"),
    # sweep
    (["sweep", "paper", "--n", "0", "--out", "o"], "--n must be a positive int, got 0"),
    (["sweep", "paper", "--n", "-1", "--out", "o"], "--n must be a positive int, got -1"),
    (["sweep", "paper", "--n", "abc", "--out", "o"], "argument --n: invalid int value: 'abc'"),
    (["sweep", "paper", "--n", "1000000000", "--out", "o"], "expected at most 200,000 runs in one sweep"),
    (["sweep", "paper", "--out", "o"], "the following arguments are required: --n"),
    (["sweep", "paper", "--n", "2", "--out", "o", "--vary", "nonsense"], "argument --vary: expected KEY=DIST"),
    (["sweep", "paper", "--n", "2", "--out", "o", "--vary", "controller.alpha=uniform(2,1)"],
     "controller.alpha: uniform(): expected LO <= HI, got 2 > 1"),
    (["sweep", "paper", "--n", "2", "--out", "o", "--vary", "controller.alpha=uniform(a,b)"],
     "controller.alpha: uniform(): expected a finite number, got 'a'"),
    (["sweep", "paper", "--n", "2", "--out", "o", "--vary", "controller.alpha=uniform(1)"],
     "controller.alpha: uniform() takes 2 arguments"),
    (["sweep", "paper", "--n", "2", "--out", "o", "--vary", "controller.alpha=grid(1,2,0)"],
     "controller.alpha: grid(): expected a positive whole number of points K, got 0"),
    (["sweep", "paper", "--n", "2", "--out", "o", "--vary", "controller.alpha=grid(1,2,1000)", "--vary",
      "controller.beta=grid(1,2,1000)"], "expected at most 200,000 runs in one sweep"),
    (["sweep", "paper", "--n", "2", "--out", "o", "--vary", "nokey=uniform(1,2)"], "nokey: unknown key"),
    (["sweep", "paper", "--n", "2", "--out", "o", "--vary", "controller.alpha=normal(1,-1)"],
     "controller.alpha: normal(): expected STD >= 0, got -1"),
    (["sweep", "paper", "--n", "2", "--out", "o", "--vary", "controller.alpha=choice()"],
     "controller.alpha: choice() needs at least one value"),
    (["sweep", "paper", "--n", "2", "--out", "o", "--vary", "controller.alpha=uniform(-2,-1)"],
     f"controller.alpha: {GAIN}, got -2.0"),
    (["sweep", "paper", "--n", "2", "--out", "o", "--vary", "identifier.period=uniform(nan,1)"],
     "identifier.period: uniform(): expected a finite number, got 'nan'"),
    (["sweep", "paper", "--n", "2", "--out", "o", "--vary", "controller.alpha=choice(a,b)"],
     f'controller.alpha: {GAIN}, got "a"'),
    (["sweep", "paper", "--n", "2", "--out", "o", "--vary", "controller.alpha=uniform(1,2)", "--vary",
      "controller.alpha=uniform(1,2)"], "--vary: each KEY may appear once"),
    (["sweep", "paper", "--n", "2", "--out", "o", "--seed", "-1"], "--seed must be >= 0, got -1"),
    (["sweep", "paper", "--n", "2", "--out", "o", "--seed", "abc"], "argument --seed: invalid int value: 'abc'"),
    (["sweep", "paper", "--n", "2", "--out", "o", "--chunk", "0"], "--chunk must be a positive int, got 0"),
    (["sweep", "paper", "--n", "2", "--out", "o", "--workers", "-1"], "--workers must be >= 0, got -1"),
    (["sweep", "paper", "--n", "2", "--out", "o", "--workers", "99999"], "--workers: expected at most"),
    (["sweep", "paper", "--n", "2", "--out", "o", "--dpi", "0"], "--dpi must be positive, got 0"),
    (["sweep", "paper", "--n", "2", "--out", "o", "--dpi", "100000", "--workers", "0"], "dpi is 1600000 x 1200000"),
    (["sweep", "paper", "--n", "2", "--out", "o", "--dask", "nonsense"], "dask: expected the address of a running"),
    (["sweep", "paper", "--n", "2", "--out", "o", "--retry-failed"], "--retry-failed needs --resume"),
    (["sweep", "paper", "--n", "2", "--out", "o", "--resume", "--overwrite"], "--resume and --overwrite exclude"),
    (["sweep", "paper", "--n", "2", "--out", "o", "--resume"], "resume: expected a folder holding a sweep"),
    (["sweep", "paper", "--n", "2", "--out", "adir", "--resume"], "resume: expected a folder holding a sweep"),
    (["sweep", "paper", "--n", "2", "--out", "notes.txt"], "--out notes.txt exists and is not a folder"),
    (["sweep", "paper", "--n", "2", "--out", ""], "--out: expected a folder, got an empty path"),
    # linearise
    (["linearise", "paper", "--at", "xyz"], "argument --at: invalid choice: 'xyz'"),
    (["linearise", "paper", "--out", "o.txt"], "--out: expected a file name ending in .csv or .json, got 'o.txt'"),
    (["linearise", "paper", "--out", "adir"], "--out: expected a file name ending in .csv or .json, got 'adir'"),
    (["linearise", "paper", "--out", "nodir/e.csv"], "--out nodir/e.csv: the folder nodir does not exist"),
    (["linearise", "paper", "--out", ""], "--out: expected a file name ending in .csv or .json"),
    (["linearise", "paper", "--out", "notes.txt/e.csv"], "--out notes.txt/e.csv"),
    (["linearise", "paper", "--out", "/proc/eigen.csv"], "--out /proc/eigen.csv cannot be written"),
    # animate, report
    (["animate"], "the following arguments are required: RUN_DIR"),
    (["animate", "nodir"], "RUN_DIR: expected a folder written by 'balsi run --out', got 'nodir'"),
    (["animate", "notes.txt"], "RUN_DIR: expected a folder written by 'balsi run --out', got 'notes.txt'"),
    (["animate", "adir"], "RUN_DIR: expected a folder written by 'balsi run --out' (summary.json, trajectory.csv)"),
    (["animate", "dangling.toml"], "RUN_DIR: expected a folder written by 'balsi run --out'"),
    (["animate", "adir", "--fps", "0"], "--fps: expected a positive number of frames per second, got 0"),
    (["animate", "adir", "--fps", "-1"], "--fps: expected a positive number of frames per second, got -1"),
    (["animate", "adir", "--fps", "nan"], "--fps: expected a positive number of frames per second, got nan"),
    (["animate", "adir", "--fps", "abc"], "argument --fps: invalid float value: 'abc'"),
    (["report", "nodir"], "DIR: expected a folder written by 'balsi run --out'"),
    (["report", "notes.txt"], "DIR: expected a folder written by 'balsi run --out'"),
    (["report", "adir"], "DIR: expected a folder written by 'balsi run --out'"),
    (["report"], "the following arguments are required: DIR"),
    # scenarios
    (["scenarios", "bogus"], "argument action: invalid choice: 'bogus'"),
    (["scenarios", "show", "nosuch"], "scenario: no built-in scenario 'nosuch'"),
    (["scenarios", "show"], "'balsi scenarios show' needs NAME"),
    (["scenarios", "show", "adir"], "scenario: expected a .toml file, got the folder 'adir'"),
    (["scenarios", "show", "bad.toml"], "bad.toml: not valid TOML"),
    (["scenarios", "show", "dangling.toml"], "scenario: no such file 'dangling.toml'"),
    (["scenarios", "list", "extra"], "'balsi scenarios' takes no NAME"),
    # fmu build, check
    (["fmu"], "the following arguments are required: ACTION"),
    (["fmu", "nosuch"], "argument ACTION: invalid choice: 'nosuch'"),
    (["fmu", "build", "--out", ""], "argument --out: expected a folder, got an empty path"),
    (["fmu", "build", "--out", "notes.txt"], "--out notes.txt exists and is not a folder"),
    (["fmu", "build"], "the following arguments are required: --out"),
    (["fmu", "build", "--out", "o", "--fmi-version", "1"], "argument --fmi-version: FMI versions are 2 and/or 3"),
    (["fmu", "build", "--out", "o", "--fmi-version", "abc"], "argument --fmi-version: FMI versions are 2 and/or 3"),
    (["fmu", "build", "--out", "o", "--fmi-version", ""], "argument --fmi-version: give at least one FMI version"),
    (["fmu", "build", "--out", "o", "--sources", "nodir"], "FMU sources not found in nodir"),
    (["fmu", "build", "--out", "o", "--sources", "notes.txt"], "FMU sources not found in notes.txt"),
    (["fmu", "build", "--out", "o", "--sources", "adir"], "FMU sources not found in adir"),
    (["fmu", "build", "--out", "o", "--backend", "xx"], "argument --backend: invalid choice: 'xx'"),
    (["fmu", "build", "--out", "o", "--cc", "/nonexistent/gcc"], "C compiler '/nonexistent/gcc' not found"),
    (["fmu", "build", "--out", "o", "--cc", ""], "argument --cc: expected a program name or path, got an empty one"),
    (["fmu", "build", "--out", "o", "--model", "Nosuch"], "model must be one of ['BouncingBall'"),
    (["fmu", "build", "--out", "o", "--model", ""], "argument --model: expected at least one name"),
    (["fmu", "build", "--out", "o", "--model", ","], "argument --model: expected at least one name"),
    (["fmu", "build", "--out", "notes.txt/x"], "--out notes.txt/x cannot be created: notes.txt is a file"),
    (["fmu", "check", "notes.txt", "--interface", "xx"], "argument --interface: invalid choice: 'xx'"),
    (["fmu", "check"], "the following arguments are required: path"),
    (["fmu", "check", "missing.fmu"], "FMU file missing.fmu does not exist"),
    (["fmu", "check", "notes.txt"], "notes.txt is not an FMU: not a zip archive"),
    (["fmu", "check", "fake.fmu"], "fake.fmu is not an FMU: not a zip archive"),
    (["fmu", "check", "adir"], "FMU adir is not a file"),
    (["fmu", "check", "dangling.toml"], "FMU file dangling.toml does not exist"),
    (["fmu", "check", "/dev/null"], "FMU /dev/null is not a file"),
    # robot describe
    (["robot"], "the following arguments are required: ACTION"),
    (["robot", "describe", "/nonexistent.urdf"], "path: no URDF file at '/nonexistent.urdf'"),
    # the top level
    ([], "the following arguments are required: COMMAND"),
    (["nosuch"], "argument COMMAND: invalid choice: 'nosuch'"),
]


#: Commands whose first argument is an action with its own parser.
ACTION_COMMANDS = ("fmu", "robot")


def _tree(folder: Path) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*")}


def _ids() -> list[str]:
    return [" ".join(argv)[:90] or "(nothing)" for argv, _ in CASES]


@pytest.mark.parametrize(("argv", "shown"), CASES, ids=_ids())
def test_bad_input_is_one_line_naming_it_and_writes_nothing(tmp_path, monkeypatch, capsys, argv, shown):
    monkeypatch.chdir(tmp_path)
    make_inputs(tmp_path)
    before = _tree(tmp_path)
    try:
        status = main(argv)
    except SystemExit as exc:  # argparse's own errors (a malformed option)
        status = exc.code
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    from balsi.cli.main import COMMAND_MODULES

    command = argv[0] if argv and argv[0] in COMMAND_MODULES else None
    if command in ACTION_COMMANDS and len(argv) > 1 and not argv[1].startswith("-") and argv[1] != "nosuch":
        command = f"{command} {argv[1]}"  # its action, as argparse names it too: "balsi fmu build: error: ..."
    assert status == 2, err
    assert "Traceback" not in err
    prefix = "balsi: error: " if command is None else f"balsi {command}: "
    # (an unknown option is reported by the top-level parser, as "balsi: error: unrecognized arguments")
    assert lines and (lines[-1].startswith(prefix) or lines[-1].startswith("balsi: error: unrecognized")), err
    assert shown in lines[-1], lines[-1]
    if "usage:" not in err:  # argparse prints its usage before the error line; balsi's own errors are one line
        assert len(lines) == 1, err
    assert _tree(tmp_path) == before  # nothing written, no empty folder


def test_the_matrix_covers_every_command():
    from balsi.cli.main import COMMAND_MODULES

    assert {argv[0] for argv, _ in CASES if argv} >= set(COMMAND_MODULES)
