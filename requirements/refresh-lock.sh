#!/usr/bin/env bash
# Refresh requirements/test-lock.txt: the exact versions that `.ci/run` and the README's test
# command install. It resolves the project's `[test]` extra afresh (the newest releases that
# pyproject.toml's bounds allow) in a throw-away virtual environment, runs nothing else, and
# writes the lock atomically. Run it, then run the suite (`bash .ci/run`) before committing the
# new lock: a release that breaks the tests is found here, not on a user's machine.
#
#   bash requirements/refresh-lock.sh
set -euo pipefail
cd "$(dirname "$0")/.."
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
python3 -m venv "$tmp/venv"
"$tmp/venv/bin/python" -m pip install -q --upgrade pip
"$tmp/venv/bin/python" -m pip install -q -e '.[test]'
{
  echo "# The test environment's exact versions (CPython $("$tmp/venv/bin/python" -c 'import sys; print("%d.%d" % sys.version_info[:2])'), $(uname -m) Linux)."
  echo "# Installed by .ci/run and the README's test command as constraints:"
  echo "#   pip install -c requirements/test-lock.txt -e '.[test]'"
  echo "# Refresh with: bash requirements/refresh-lock.sh (then run bash .ci/run)."
  "$tmp/venv/bin/python" -m pip freeze --exclude-editable | grep -v '^-e ' | LC_ALL=C sort -f
} > "requirements/.test-lock.txt.$$"
mv "requirements/.test-lock.txt.$$" requirements/test-lock.txt
echo "wrote requirements/test-lock.txt ($(grep -vc '^#' requirements/test-lock.txt) packages)"
