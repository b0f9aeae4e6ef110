#!/usr/bin/env bash
# Mutation check of the scoring, per-sample index and joint-limit code (slow; not in CI).
# Which files and tests: [tool.mutmut] in pyproject.toml. Needs the `mutation` extra: pip install -e '.[mutation]'.
# Usage: tools/mutation.sh            (MAX_CHILDREN=2 to use two cores; PYTHON=... to pick the interpreter)
# Then: `mutmut results` lists the survivors, `mutmut show NAME` prints one mutant's diff.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python}
rm -rf mutants
unset PYTHONPATH  # mutmut puts its mutated copy (mutants/) first on sys.path; nothing may shadow it
nice -n 10 "$PY" -m mutmut run --max-children "${MAX_CHILDREN:-1}"
"$PY" -m mutmut results
