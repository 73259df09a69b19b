"""The README's variable table, generated from the FMU's modelDescription.xml (itself generated from
the C variable table fmu_src/biped7_fmu_vars.h), so the three cannot disagree.

    .venv/bin/python docs/variable_table.py           # rewrite the table in README.md
    .venv/bin/python docs/variable_table.py --check   # exit 1 if README.md is out of date
"""
import argparse
import re
import sys
from pathlib import Path

from fmpy import read_model_description

ROOT = Path(__file__).resolve().parents[1]
BEGIN, END = "<!-- VARIABLES-BEGIN -->", "<!-- VARIABLES-END -->"


def _start(v):
    if v.start is None:
        return ""
    if v.declaredType is not None and v.declaredType.items:
        for item in v.declaredType.items:
            if str(item.value) == str(v.start):
                return f"{item.name} ({v.start})"
    if v.type == "Integer" and v.description:
        # a named Integer (knee, contact_*): its description lists "name (value)"
        m = re.search(r"(\w+) \(%s\)" % re.escape(str(v.start)), v.description)
        if m:
            return f"{m.group(1)} ({v.start})"
    return str(v.start)


def table(fmu):
    md = read_model_description(str(fmu))
    lines = ["| name | causality | variability | type / unit | start | description |",
             "|---|---|---|---|---|---|"]
    for v in md.modelVariables:
        kind = v.declaredType.name if v.declaredType is not None and v.type == "Enumeration" else v.type
        unit = f"{kind}, {v.unit}" if v.unit else kind
        desc = (v.description or "").replace("|", "\\|")
        lines.append(f"| `{v.name}` | {v.causality} | {v.variability} | {unit} | {_start(v)} | {desc} |")
    return "\n".join(lines)


def render(readme_text, fmu):
    head, rest = readme_text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    return f"{head}{BEGIN}\n{table(fmu)}\n{END}{tail}"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--check", action="store_true")
    ap.add_argument("--fmu", default=str(ROOT / "dist" / "Biped7.fmu"))
    args = ap.parse_args()
    readme = ROOT / "README.md"
    old = readme.read_text()
    new = render(old, args.fmu)
    if args.check:
        if new != old:
            print("README.md's variable table is out of date: run docs/variable_table.py", file=sys.stderr)
            return 1
        return 0
    readme.write_text(new)
    print(f"wrote the variable table into {readme}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
