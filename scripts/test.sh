#!/usr/bin/env bash
# The README's test command: install what the tests need (.venv) and run the default suite.
# It is .ci/run, the file CI runs (one copy of the command). Fails when no test ran.
set -euo pipefail
exec bash "$(dirname "$0")/../.ci/run" "$@"
