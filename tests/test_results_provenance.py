"""Every file under results/ regenerates: a committed script names it, or the archive says why not.

A script names a file when its path appears, fully spelled out, in a file under benchmarks/ or
in the Makefile, after what a reader of the shell script expands: its variables
(`OUT=results/x`, `${OUT:-results/x}`), `for v in a b c` loops, the arguments of each call of a
function defined in the script (`$1`, `local name=$1; shift`, `"$@"`) and bash brace lists
(`{md,json}`). A path that still holds a `$`, `*` or `?` after that names nothing, so a new file
is caught even beside files that a loop writes. The rest is in results/archive.yaml: the path,
what produced it, at which commit, and why it is kept although no command of today rebuilds it.
"""

from __future__ import annotations

import fnmatch
import re
import shlex
import subprocess
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import pytest
import torch
import yaml

from benchmark_scripts import load

ROOT = Path(__file__).resolve().parents[1]
MANIFEST = "results/archive.yaml"
MANIFEST_FIELDS = ("path", "produced_by", "commit", "why")

# ------------------------------------------------------------------ what the scripts name

_VAR = re.compile(r"\$\{(\w+)(?::-([^}]*))?\}|\$(\w+|@|\*)")
_PATH = re.compile(r"(?<![\w./-])results/[^\s\"'`;|&<>()]+")
_FUNC = re.compile(r"^(\w+)\(\)\s*\{(.*)$")
_FOR = re.compile(r"^\s*for\s+(\w+)\s+in\s+(.*?);\s*do\s*(#.*)?$")


def _expand(text: str, env: dict[str, str], args: list[str]) -> str:
    """Substitute the variables and positional arguments known here; leave the others."""

    def sub(m: re.Match[str]) -> str:
        name = m.group(1) or m.group(3)
        if name in ("@", "*"):
            return " ".join(args) if args or env.get("__in_function__") else m.group(0)
        if name.isdigit():
            k = int(name)
            return args[k - 1] if 0 < k <= len(args) else m.group(0)
        if name in env:
            return env[name]
        return m.group(2) if m.group(1) and m.group(2) is not None else m.group(0)

    return _VAR.sub(sub, text)


def _words(statement: str) -> list[str]:
    try:
        return shlex.split(statement, comments=True)
    except ValueError:  # an unbalanced quote inside $(...): not a statement we follow
        return []


def _statements(line: str) -> list[str]:
    """`a; b; c` -> its statements (semicolons outside quotes)."""
    out, cur, quote = [], "", ""
    for c in line:
        if quote:
            quote = "" if c == quote else quote
        elif c in "'\"":
            quote = c
        elif c == ";":
            out.append(cur)
            cur = ""
            continue
        cur += c
    return [*out, cur]


def _block(lines: list[str], start: int) -> int:
    """Index of the `done` closing the loop opened on `lines[start]`."""
    depth = 0
    for i in range(start, len(lines)):
        s = lines[i].strip()
        if re.match(r"(for|while|until)\b.*\bdo\s*(#.*)?$", s):
            depth += 1
        elif re.match(r"done\b", s):
            depth -= 1
            if depth == 0:
                return i
    return len(lines) - 1


def _run(
    lines: list[str],
    env: dict[str, str],
    args: list[str],
    funcs: dict[str, list[str]],
    out: list[str],
    depth: int = 0,
) -> None:
    """Walk a shell script as a reader would, appending every expanded line to `out`."""
    i = 0
    while i < len(lines):
        line = lines[i]
        func = _FUNC.match(line.strip())
        if func:
            rest = func.group(2).strip()
            if rest.endswith("}"):  # name() { body; }
                body, i = [rest[:-1]], i + 1
            else:
                end = next((j for j in range(i + 1, len(lines)) if lines[j].strip() == "}"), i)
                body, i = lines[i + 1 : end], end + 1
            funcs[func.group(1)] = body
            out.extend(_expand(b, env, []) for b in body)  # paths spelled out in the body
            continue
        loop = _FOR.match(line)
        if loop:
            end = _block(lines, i)
            for value in _words(_expand(loop.group(2), env, args)):
                _run(lines[i + 1 : end], {**env, loop.group(1): value}, args, funcs, out, depth)
            i = end + 1
            continue
        expanded = _expand(line, env, args)
        out.append(expanded)
        for statement in _statements(expanded):
            words = _words(statement)
            while words and words[-1] == "&":
                words.pop()
            if words and re.fullmatch(r"[\w|*-]+\)", words[0]):  # a case branch: `stage) call`
                words = words[1:]
            if not words:
                continue
            if words[0] == "local":
                words = words[1:]
            if words and all(re.match(r"\w+=", w) for w in words):
                for w in words:
                    name, value = w.split("=", 1)
                    env[name] = value
            elif words[0] == "shift":
                del args[: int(words[1]) if len(words) > 1 else 1]
            elif words[0] in funcs and depth < 8:
                call_env = {**env, "__in_function__": "1"}
                _run(funcs[words[0]], call_env, words[1:], funcs, out, depth + 1)
        i += 1


def _braces(token: str) -> list[str]:
    """Bash brace expansion, nested: `a{b,c{d,e}}` -> ab, acd, ace."""
    depth, start = 0, -1
    for k, c in enumerate(token):
        if c == "{":
            if depth == 0:
                start = k
            depth += 1
        elif c == "}" and depth:
            depth -= 1
            if depth == 0:
                inner, parts, level, cur = token[start + 1 : k], [], 0, ""
                for ch in inner:
                    level += (ch == "{") - (ch == "}")
                    if ch == "," and level == 0:
                        parts.append(cur)
                        cur = ""
                    else:
                        cur += ch
                parts.append(cur)
                if len(parts) < 2:
                    continue
                return [t for part in parts for t in _braces(token[:start] + part + token[k + 1 :])]
    return [token]


def paths_named(text: str) -> set[str]:
    """The fully spelled-out results/ paths in (already expanded) text."""
    named = set()
    for m in _PATH.finditer(text):
        for path in _braces(m.group(0).rstrip(".,:")):
            path = path.rstrip(".,:")
            if not any(c in path for c in "${}*?[]"):
                named.add(path)
    return named


def shell_paths(script: str) -> set[str]:
    lines = script.replace("\\\n", " ").splitlines()
    out: list[str] = []
    _run(lines, {}, [], {}, out)
    return paths_named("\n".join(out))


def named_by_scripts(root: Path = ROOT) -> dict[str, list[str]]:
    """results/ path -> the scripts (benchmarks/*, Makefile) that name it."""
    named: dict[str, list[str]] = {}
    scripts = sorted(p for p in (root / "benchmarks").rglob("*") if p.is_file())
    for script in [*scripts, root / "Makefile"]:
        text = script.read_text()
        found = shell_paths(text) if script.suffix == ".sh" else paths_named(text)
        for path in found:
            named.setdefault(path, []).append(str(script.relative_to(root)))
    return named


# ------------------------------------------------------------------ the archive and the check


def read_manifest(root: Path = ROOT) -> list[dict[str, Any]]:
    entries = yaml.safe_load((root / MANIFEST).read_text())["archived"]
    assert isinstance(entries, list)
    return entries


def orphans(files: Iterable[str], named: Iterable[str], archived: Iterable[str]) -> list[str]:
    """Files that no script names and the archive does not hold (archive paths are exact, or
    globs when they hold `*`)."""
    named, archived = set(named), list(archived)
    return [
        f
        for f in sorted(files)
        if f not in named and f != MANIFEST and not any(fnmatch.fnmatch(f, a) for a in archived)
    ]


def result_files(root: Path = ROOT) -> list[str]:
    """The files under results/: tracked, or new and not ignored (plain walk without git)."""
    try:
        listed = subprocess.run(
            ["git", "ls-files", "--cached", "--others", "--exclude-standard", "results"],
            cwd=root,
            capture_output=True,
            text=True,
            check=True,
        ).stdout.split()
        return [f for f in listed if (root / f).is_file()]
    except (OSError, subprocess.CalledProcessError):
        return [str(p.relative_to(root)) for p in (root / "results").rglob("*") if p.is_file()]


def test_every_result_is_named_by_a_script_or_archived() -> None:
    archived = [e["path"] for e in read_manifest()]
    missing = orphans(result_files(), named_by_scripts(), archived)
    assert not missing, (
        "no committed script names these results and results/archive.yaml does not hold them "
        "(name them in the benchmarks/ script that writes them, or archive them with why): "
        + ", ".join(missing)
    )


def test_the_archive_says_what_why_and_when() -> None:
    """Each entry: every field filled, a path that exists, a commit of this repository, and no
    file that a script names (that one regenerates: it does not belong here)."""
    files, named = set(result_files()), named_by_scripts()
    have_git = (ROOT / ".git").exists()
    for e in read_manifest():
        assert all(str(e.get(k) or "").strip() for k in MANIFEST_FIELDS), e
        matched = [f for f in files if fnmatch.fnmatch(f, e["path"])]
        assert matched, f"{e['path']}: no such file under results/"
        assert not [f for f in matched if f in named], f"{e['path']}: a script names it"
        assert re.fullmatch(r"[0-9a-f]{7,40}", str(e["commit"])), e["commit"]
        if have_git:
            ok = subprocess.run(
                ["git", "cat-file", "-e", f"{e['commit']}^{{commit}}"], cwd=ROOT
            ).returncode
            assert ok == 0, f"{e['path']}: commit {e['commit']} not in this repository"


def test_a_new_unnamed_file_is_caught(tmp_path: Path) -> None:
    """Beside files a loop or a function call writes, a new name is still an orphan; once a
    script spells it out (or the archive holds it) it is not."""
    (tmp_path / "benchmarks").mkdir()
    (tmp_path / "Makefile").write_text("demo:\n\txgx eval --agent policy\n")
    (tmp_path / "benchmarks" / "rows.sh").write_text(
        "OUT=${OUT:-results/rows}\n"
        "run() {  # name options...\n"
        "  local name=$1; shift\n"
        '  xgx eval "$@" --json > "$OUT/$name.json"\n'
        "}\n"
        "run a stop=1 &\n"
        "run b stop=2 &\n"
        "wait\n"
        "for t in 0.5 0.9; do\n"
        "  xgx segmenter eval --threshold $t --out $OUT/seg$t.json\n"
        "done\n"
        "# and the tables: results/rows/table.{md,json}\n"
        "stage() {\n"
        "  for k in x y; do\n"
        '    run "$k"\n'
        "  done\n"
        "}\n"
        'case "$1" in\n'
        "  stages) stage ;;\n"
        "esac\n"
    )
    named = named_by_scripts(tmp_path)
    ok = [f"results/rows/{n}" for n in ("a.json", "b.json", "seg0.5.json", "seg0.9.json")]
    ok += ["results/rows/x.json", "results/rows/y.json"]  # through the case branch
    ok += ["results/rows/table.md", "results/rows/table.json"]
    new = ["results/rows/c.json", "results/rows/seg0.7.json", "results/rows/table.csv"]
    assert orphans(ok + new, named, []) == sorted(new)
    assert orphans(new, named, ["results/rows/c.json", "results/rows/seg0.*.json"]) == [
        "results/rows/table.csv"
    ]
    (tmp_path / "benchmarks" / "more.sh").write_text("cp x results/rows/table.csv\n")
    assert orphans(new, named_by_scripts(tmp_path), ["results/rows/c.json"]) == [
        "results/rows/seg0.7.json"
    ]


def test_globs_and_unknown_variables_name_nothing() -> None:
    script = (
        "OUT=results/v6\n"
        "# the rows $OUT/full_*.json and $OUT/stop?.json, and $UNSET/x.json\n"
        'f() { cp "$1" "$OUT/$2"; }\n'
        "f src copied.json\n"
        "out=$OUT/{x,y{1,2}}.png\n"
        "echo $out\n"
    )
    assert shell_paths(script) == {
        "results/v6",  # a folder: it names no file in it
        "results/v6/copied.json",
        "results/v6/x.png",
        "results/v6/y1.png",
        "results/v6/y2.png",
    }


def test_the_benchmark_rows_are_named_by_its_script() -> None:
    """`xgx benchmark objectnav` writes its rows from src/xgx/bench/benchmark/stages.py: the
    script that runs it names each one (a renamed row fails here, not silently)."""
    from xgx.bench.benchmark import stages

    named = named_by_scripts()
    missing = [m.result for m in stages.methods() if m.result not in named]
    assert not missing, missing


# ------------------------------------------------------------------ the shipped checkpoint


def test_the_shipped_checkpoint_has_an_export_command() -> None:
    export_agent = load("export_agent")
    assert export_agent.SHIPPED == "results/objectnav/xgx_cpu.pt"
    assert "benchmarks/export_agent.py" in named_by_scripts()[export_agent.SHIPPED]
    shipped = torch.load(ROOT / export_agent.SHIPPED, map_location="cpu", weights_only=False)
    assert shipped["exported_from"] == export_agent.RUN_CHECKPOINT


def test_export_keeps_exactly_the_shipped_keys(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A tiny checkpoint shaped like `xgx train`'s: the export drops the optimiser state and the
    curve and has the committed file's keys, in its order; `--check` tells a match from a
    different run."""
    export_agent = load("export_agent")
    monkeypatch.chdir(tmp_path)
    assert export_agent.main([]) == 2  # no run folder: said, nothing written
    assert not Path(export_agent.SHIPPED).exists()
    run = {
        "kind": "xgx-rl",
        "version": "0.1.0",
        "train_config": {"mode": "xgx", "total_frames": 384},
        "policy_config": {"arch": "resnet9", "hidden_size": 4},
        "model": {"w": torch.arange(6.0).reshape(2, 3)},
        "optimizer": {"state": {0: {"exp_avg": torch.zeros(2, 3)}}, "param_groups": []},
        "progress": {"update": 3, "frames": 384, "seconds": 1.0},
        "curve": [{"frames": 128.0}],
        "stop_owner": "exploit",
        "embodiment": {"name": "habitat"},
    }
    Path(export_agent.RUN_CHECKPOINT).parent.mkdir(parents=True)
    torch.save(run, export_agent.RUN_CHECKPOINT)
    assert export_agent.main(["--out", "xgx_cpu.pt"]) == 0
    exported = torch.load("xgx_cpu.pt", weights_only=False)
    shipped = torch.load(ROOT / export_agent.SHIPPED, map_location="cpu", weights_only=False)
    assert list(exported) == list(shipped)
    assert "optimizer" not in exported and "curve" not in exported
    assert torch.equal(exported["model"]["w"], run["model"]["w"])
    assert exported["exported_from"] == export_agent.RUN_CHECKPOINT
    assert export_agent.main(["--out", "xgx_cpu.pt", "--check"]) == 0
    run["model"] = {"w": torch.ones(2, 3)}
    torch.save(run, export_agent.RUN_CHECKPOINT)
    problems = export_agent.differences(export_agent.RUN_CHECKPOINT, "xgx_cpu.pt")
    assert "model weights differ" in problems
    assert any(p.startswith("exported_from_sha256: ") for p in problems)
