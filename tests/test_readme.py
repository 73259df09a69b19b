"""The READMEs stay true to the build: the variable table is the FMU's modelDescription, README.md
opens with the two commands, and every ```python block of README.md, python/README.md and
fmu_src/README_FMU.md runs as pasted."""
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_variable_table_matches_the_fmu():
    r = subprocess.run([sys.executable, str(ROOT / "docs" / "variable_table.py"), "--check"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_readme_starts_with_the_two_commands():
    text = (ROOT / "README.md").read_text()
    first_block = text.split("```sh", 1)[1].split("```", 1)[0]
    assert "./build.sh demo" in first_block and "./build.sh test" in first_block
    assert text.index("./build.sh demo") < text.index("## ")


def test_readme_pictures_exist():
    text = (ROOT / "README.md").read_text()
    for pic in ("docs/conventions.png", "docs/flagship.gif"):
        assert pic in text and (ROOT / pic).is_file()


def test_quick_start_snippets_run(monkeypatch, capsys):
    """The README's Python snippets run as printed (from the repository root)."""
    text = (ROOT / "README.md").read_text()
    quick = text.split("## Quick start", 1)[1].split("\n## ", 1)[0]
    blocks = [b.split("```", 1)[0] for b in quick.split("```python")[1:]]
    assert len(blocks) == 2
    monkeypatch.chdir(ROOT)
    for code in blocks:
        exec(compile(code, "README.md", "exec"), {})
    printed = capsys.readouterr().out.split()
    assert len(printed) == 5            # time, q6, FzL, xCoPL of the harness run; FzL of fmpy's
    t, q6, fz = float(printed[0]), float(printed[1]), float(printed[2])
    assert t == 3.0 and abs(q6) < 1e-3 and abs(fz - 39.6 * 9.81) < 1e-6 * fz   # the weight, 39.6 kg (the default masses)


CONTINUES = "# continues the block above"
READMES = ("README.md", "python/README.md", "fmu_src/README_FMU.md")


def python_blocks(name):
    """The ```python blocks of a README, each joined with the blocks it continues (a block whose
    first line is CONTINUES runs after the one above it): [(first line number, code), ...]."""
    text = (ROOT / name).read_text()
    out, pos = [], 0
    for part in text.split("```python\n")[1:]:
        code = part.split("```", 1)[0]
        pos = text.index("```python\n" + code, pos) + 1
        line = text.count("\n", 0, pos) + 2
        if code.startswith(CONTINUES):
            assert out, f"{name}:{line}: continues a block, but none is above it"
            out[-1] = (out[-1][0], out[-1][1] + code)     # the chain runs once, whole
        else:
            out.append((line, code))
    return out


BLOCKS = [(name, line, code) for name in READMES for line, code in python_blocks(name)]


def test_readmes_have_python_blocks():
    assert {name for name, _, _ in BLOCKS} >= {"README.md", "python/README.md"}


@pytest.mark.parametrize("name,line,code", BLOCKS, ids=[f"{n}:{ln}" for n, ln, _ in BLOCKS])
def test_readme_block_runs_as_pasted(name, line, code, tmp_path):
    """Every ```python block runs alone (with the blocks it says it continues), in a fresh
    interpreter started in the checkout's root, as a user pasting it into a script would (a file, so
    that a block starting worker processes, as Dask's local cluster does, can re-import it)."""
    import os
    env = dict(os.environ, MPLBACKEND="Agg")
    script = tmp_path / "block.py"
    script.write_text(code)
    r = subprocess.run([sys.executable, str(script)], cwd=ROOT, env=env, capture_output=True, text=True,
                       timeout=1800)
    assert r.returncode == 0, f"{name}, block at line {line}:\n{code}\n--- stderr:\n{r.stderr[-3000:]}"


def signature_rows(name):
    """{function name: the signature a README's function table shows} (rows | `f(...)` | ... |)."""
    import re
    text = (ROOT / name).read_text()
    return {m.group(1): m.group(1) + m.group(2) for m in re.finditer(r"^\| `(\w+)(\([^`]*\))` \|", text, flags=re.M)}


@pytest.mark.parametrize("name", ("README.md", "python/README.md"))
def test_signature_tables_are_the_code(name):
    """The function tables show the harness's signatures as inspect.signature gives them (every
    argument, every default): a changed signature fails here with the row to paste."""
    import inspect
    import biped7
    rows = signature_rows(name)
    assert {"simulate", "equilibrium_torques", "linearize", "lqr", "outputs_at_start"} <= set(rows)
    for f, shown in rows.items():
        code = f"{f}{inspect.signature(getattr(biped7, f))}"
        assert shown == code, f"{name}: the table shows\n  {shown}\nthe code is\n  {code}"


def examples_listed(name):
    import re
    text = (ROOT / name).read_text()
    sec = text.split("Examples (`examples/`", 1)[1].split("\n#", 1)[0]
    return set(re.findall(r"^\| `(\w+)\.py`", sec, flags=re.M))


@pytest.mark.parametrize("name", ("README.md", "python/README.md", "examples/README.md"))
def test_examples_tables_list_every_example(name):
    have = {p.stem for p in (ROOT / "examples").glob("*.py") if not p.name.startswith("_")}
    if name == "examples/README.md":
        import re
        listed = set(re.findall(r"^\| `(\w+)\.py`", (ROOT / name).read_text(), flags=re.M))
    else:
        listed = examples_listed(name)
    assert listed == have, f"{name}: missing {sorted(have - listed)}, gone {sorted(listed - have)}"


def test_docstrings_point_to_the_repository():
    """No docstring or README sends the user to a file the repository does not have."""
    for p in list((ROOT / "python" / "biped7").rglob("*.py")) + [ROOT / n for n in READMES]:
        assert "INTERFACE.md" not in p.read_text(), p
