"""Every command the benchmark pages cite must run from a clean checkout: the script exists and takes each flag.

The pages are BENCHMARKS.md and docs/perf-history.md. From their code spans and fenced code blocks this takes
every `python tools/<name>.py ...` (any `python[3] <path>.py`), `bash <path>.sh ...`, `python -m hairbot.<module>`
and `hairbot <sub> ...` command and checks, by reading files only (no subprocess, no import of hairbot):

- the script exists (`hairbot <sub>`: hairbot/commands/<sub>.py; `hairbot <sub> <action>`: the action is one of
  that file's `add_parser("<action>"` where it has them);
- every `--flag` after the script is in its source as `"--flag"` or `'--flag'` (a Python script's source
  includes the `add_*arguments` helpers it calls, wherever in hairbot/ they are defined);
- a .sh script gets at least the positional arguments its usage comment (`#   bash tools/<name>.sh A B ...`)
  requires; where that usage ends in `STEP ...`, the extra arguments, and the names in a `STEPS="..."`
  prefix, are `step NAME` calls of the script; other `VAR=...` prefixes are variables it reads (`${VAR`), and
  a `--flag` in them or on the line is in the script or in a tools/*.py it runs.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ("BENCHMARKS.md", "docs/perf-history.md")

FENCE = re.compile(r"^```[^\n]*\n(.*?)^```[ \t]*$", re.M | re.S)
SPAN = re.compile(r"`([^`]+)`")
SEPARATOR = re.compile(r"\s*(?:&&|\|\||;|\|)\s*")
COMMAND = re.compile(
    r"(?<![\w./-])(?:"
    r"python3?\s+-m\s+hairbot\.cli\s+(?P<cli>[a-z][\w-]*)"
    r"|python3?\s+-m\s+(?P<module>hairbot(?:\.\w+)+)"
    r"|python3?\s+(?P<py>[\w./-]+\.py)(?![\w.])"
    r"|bash\s+(?P<sh>[\w./-]+\.sh)(?![\w.])"
    r"|hairbot\s+(?P<sub>[a-z][\w-]*)"
    r")"
)
FLAG = re.compile(r"(?<![\w-])--[A-Za-z][\w-]*")
ENV_PREFIX = re.compile(r"((?:[A-Z_][A-Z0-9_]*=(?:\"[^\"]*\"|'[^']*'|\S+)\s+)*)$")
ENV_ITEM = re.compile(r"([A-Z_][A-Z0-9_]*)=(\"[^\"]*\"|'[^']*'|\S+)")
HELPER_CALL = re.compile(r"\b(add_\w*arguments)\(")
ARGUMENT = re.compile(
    r"(\w+)\.add_argument\(\s*[\"'](--[\w-]+)[\"'](.*?)(?=\w+\.add_argument\(|\w+\.add_parser\(|^def |\Z)", re.S | re.M
)
PARSER_OF = re.compile(r"(\w+)\s*=\s*\w+\.add_parser\(\s*[\"']([\w-]+)[\"']")


def snippets(text: str) -> list[str]:
    """The code of a markdown page: each fenced block's lines (backslash continuations joined) and each inline
    code span (within one paragraph, whitespace collapsed)."""
    out = []
    for block in FENCE.findall(text):
        out.extend(line for line in block.replace("\\\n", " ").splitlines() if line.strip())
    prose = FENCE.sub("\n\n", text)
    for paragraph in re.split(r"\n\s*\n", prose):
        out.extend(" ".join(s.split()) for s in SPAN.findall(paragraph))
    return out


def commands(text: str) -> list[tuple[re.Match, str, str]]:
    """(match, what precedes it in its segment, its arguments up to the next command or separator)."""
    found = []
    for snippet in snippets(text):
        for segment in SEPARATOR.split(snippet):
            matches = list(COMMAND.finditer(segment))
            for i, m in enumerate(matches):
                end = matches[i + 1].start() if i + 1 < len(matches) else len(segment)
                found.append((m, segment[: m.start()], segment[m.end() : end]))
    return found


def quoted(flag: str, source: str) -> bool:
    return f'"{flag}"' in source or f"'{flag}'" in source


def python_source(path: Path) -> str:
    """The script's text and that of the hairbot files defining the `add_*arguments` helpers it calls."""
    source = path.read_text()
    for name in set(HELPER_CALL.findall(source)) - {"add_arguments"}:
        if f"def {name}(" in source:
            continue
        for other in sorted((ROOT / "hairbot").rglob("*.py")):
            text = other.read_text()
            if f"def {name}(" in text:
                source += "\n" + text
                break
    return source


def positionals(args: str) -> list[str]:
    """The non-flag words of a .sh command line, optional `[...]` parts and redirections left out."""
    while True:
        stripped = re.sub(r"\[[^\[\]]*\]", " ", args)
        if stripped == args:
            break
        args = stripped
    words = []
    for word in args.split():
        if word.startswith(("-", ">", "<", "2>", "#")):
            break
        words.append(word)
    return words


def check_sh(path: Path, prefix: str, args: str) -> list[str]:
    source = path.read_text()
    rel = path.relative_to(ROOT).as_posix()
    errors = []
    step_names = set(re.findall(r"^\s*(?:PYTHONPATH=\S+\s+)?step\s+(\w+)\s", source, re.M))
    runs = [ROOT / p for p in re.findall(r"\btools/\w+\.py\b", source) if (ROOT / p).is_file()]
    tool_sources = [python_source(p) for p in runs]

    def takes(flag: str) -> bool:  # a word of the script, or a quoted option of a tool it runs
        return bool(re.search(rf"(?<![\w-]){re.escape(flag)}(?![\w-])", source)) or any(
            quoted(flag, s) for s in tool_sources
        )

    usage = re.search(rf"^#\s+bash\s+{re.escape(rel)}\s+(.*)$", source, re.M)
    if usage is None:
        return [f"{rel}: no '#   bash {rel} ...' usage comment to check the arguments against"]
    documented = usage.group(1).split("#")[0]
    required = positionals(documented)
    given = positionals(args)
    if len(given) < len(required):
        errors.append(f"{rel}: {len(given)} arguments, the usage '{documented.strip()}' needs {len(required)}")
    if re.search(r"\bSTEP\s*\.\.\.", documented):
        # OUT_DIR [DEVICE [STEP ...]]: the words after the required ones and the one optional before STEP.
        optional_before = len(re.findall(r"\[\s*([A-Z_]+)", documented.split("STEP")[0]))
        for name in given[len(required) + optional_before :]:
            if name not in step_names:
                errors.append(f"{rel}: no step {name!r} (steps: {sorted(step_names)})")
    for var, value in ENV_ITEM.findall(ENV_PREFIX.search(prefix).group(1)):
        value = value.strip("\"'")
        if f"${{{var}" not in source and f"${var}" not in source:
            errors.append(f"{rel}: does not read ${var}")
        if var == "STEPS":
            errors += [f"{rel}: STEPS names no step {n!r}" for n in value.split() if n not in step_names]
        for flag in FLAG.findall(value):
            if not takes(flag):
                errors.append(f"{rel}: {var} passes {flag}, which neither it nor the tools it runs take")
    for flag in FLAG.findall(args):
        if not takes(flag):
            errors.append(f"{rel}: no {flag}")
    return errors


def check(m: re.Match, prefix: str, args: str) -> list[str]:
    """What is wrong with one cited command (nothing: [])."""
    flags = FLAG.findall(args)
    if m["sh"]:
        path = ROOT / m["sh"]
        if not path.is_file():
            return [f"{m['sh']}: no such script"]
        return check_sh(path, prefix, args)
    if m["py"]:
        path, label = ROOT / m["py"], m["py"]
    elif m["module"]:
        rel = Path(*m["module"].split("."))
        candidates = [ROOT / rel.with_suffix(".py"), ROOT / rel / "__main__.py"]
        path = next((p for p in candidates if p.is_file()), candidates[0])
        label = f"python -m {m['module']}"
    else:
        sub = m["sub"] or m["cli"]
        path, label = ROOT / "hairbot" / "commands" / f"{sub}.py", f"hairbot {sub}"
    if not path.is_file():
        return [f"{label}: no such script ({path.relative_to(ROOT).as_posix()})"]
    source = python_source(path)
    errors = []
    actions = re.findall(r"\.add_parser\(\s*[\"']([\w-]+)[\"']", source)[1:]
    if (m["sub"] or m["cli"]) and actions:
        words = args.split()
        if not words or words[0] not in actions:
            errors.append(f"{label}: no action {words[0] if words else ''!r} (actions: {actions})")
    errors += [f"{label}: no {flag}" for flag in flags if not quoted(flag, source)]
    # required options: those of the action's parser for `hairbot <sub> <action>`, else all of the script's
    owner = {name: var for var, name in PARSER_OF.findall(source)}
    words = args.split()
    parser = None
    if (m["sub"] or m["cli"]) and len(owner) > 1:
        parser = owner.get(words[0] if words else "", "")
        if not parser:
            return errors
    for var, flag, rest in ARGUMENT.findall(source):
        required = re.search(r"\brequired\s*=\s*True", rest.split(")\n")[0])
        if required and (parser is None or var == parser) and flag not in flags:
            errors.append(f"{label}: {flag} is required")
    return errors


def cited(doc: str) -> list[tuple[str, list[str]]]:
    text = (ROOT / doc).read_text()
    return [(m.group(0) + args, check(m, prefix, args)) for m, prefix, args in commands(text)]


@pytest.mark.parametrize("doc", DOCS)
def test_every_cited_command_runs_from_a_clean_checkout(doc):
    assert (ROOT / doc).is_file(), f"{doc} is missing"
    results = cited(doc)
    assert len(results) >= 5, f"{doc}: only {len(results)} commands found: is the extraction broken?"
    bad = [f"{command.strip()}\n    -> " + "; ".join(errors) for command, errors in results if errors]
    assert not bad, f"{doc}: {len(bad)} of {len(results)} cited commands would not run:\n" + "\n".join(bad)


def test_the_checker_catches_missing_scripts_flags_actions_and_steps():
    page = (
        "Run `python tools/bench_sim.py --device cpu --preset paper --from-step 150 [--sim '{\"a\": 1}']`,\n"
        "`python tools/no_such_tool.py --x`, `bash tree_head/sim.sh OUT`, `hairbot data generate --styles pixie\n"
        "--motions 1 --out d --no-such-flag`, `hairbot data nosuch`, `hairbot data generate --styles pixie\n"
        "--motions 1`, `python -m hairbot.no.such` and\n"
        "```\nbash tools/gpu_benchmarks.sh out cuda:0 sim no_such_step\n"
        'STEPS="this_sim bogus" bash tools/compare_sim_gpu.sh other \\\n  out\n```\n'
        'and `SIM_ARGS="--sleep on off" bash tools/compare_sim_gpu.sh other out`; `bash tools/gpu_benchmarks.sh`.\n'
    )
    found = [(m.group(0) + args, check(m, prefix, args)) for m, prefix, args in commands(page)]
    steps = sorted(set(re.findall(r"^step (\w+) ", (ROOT / "tools/gpu_benchmarks.sh").read_text(), re.M)))
    assert [errors for _, errors in found] == [
        [f"tools/gpu_benchmarks.sh: no step 'no_such_step' (steps: {steps})"],
        ["tools/compare_sim_gpu.sh: STEPS names no step 'bogus'"],
        [],
        ["tools/no_such_tool.py: no such script (tools/no_such_tool.py)"],
        ["tree_head/sim.sh: no such script"],
        ["hairbot data: no --no-such-flag"],
        ["hairbot data: no action 'nosuch' (actions: ['generate', 'info', 'show'])"],
        ["hairbot data: --out is required"],
        ["python -m hairbot.no.such: no such script (hairbot/no/such.py)"],
        [],
        ["tools/gpu_benchmarks.sh: 0 arguments, the usage 'OUT_DIR [DEVICE [STEP ...]]' needs 1"],
    ], found
