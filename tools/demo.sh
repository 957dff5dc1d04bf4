#!/usr/bin/env bash
# The README's first command: installs the system packages the build needs (or names
# them and stops), builds the stack's programs — planner, executor, operator station,
# the UR controller simulator (--backend ursim) and the demo launcher; nothing of the
# study, the tools or the tests — and runs the demo with any arguments given (e.g.
# --layout near, --backend ursim).
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/system-packages.sh build
cargo build --locked -p convey-planner -p convey-robot -p convey-operator -p convey-ursim -p convey-demo
exec "${CARGO_TARGET_DIR:-target}/debug/convey-demo" "$@"
