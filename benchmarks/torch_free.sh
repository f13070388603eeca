#!/usr/bin/env bash
# pourbench without torch (torch is the optional extra `pourbench[torch]`): a fresh venv
# with `pip install .` and no extras; the classical methods run (dmp, knn on the cup split)
# and the LSTM is refused before any work, exit 2, in one line that names the extra.
# Outside `make test` (it installs a venv): `make torch-free`, or benchmarks/torch_free.sh [WORKDIR].
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
work=${1:-$(mktemp -d)}
python3 -m venv "$work/venv"
"$work/venv/bin/pip" install --quiet --upgrade pip
"$work/venv/bin/pip" install --quiet -c "$root/constraints.txt" "$root"
if "$work/venv/bin/python" -c "import torch" 2>/dev/null; then
  echo "torch-free: torch got installed, so this is no torch-free install" >&2; exit 1
fi
cd "$work"
start=$(date +%s)
"$work/venv/bin/pourbench" run --methods dmp,knn --splits cup --out "$work/classical" --quiet
echo "torch-free: dmp and knn ran on cup in $(( $(date +%s) - start )) s -> $work/classical/report.md"
set +e
"$work/venv/bin/pourbench" run --methods lstm --splits cup --out "$work/lstm" --quiet 2> "$work/lstm.err"
rc=$?
set -e
if [ "$rc" -ne 2 ] || [ "$(wc -l < "$work/lstm.err")" -ne 1 ] || ! grep -q "pourbench\[torch\]" "$work/lstm.err"; then
  cat "$work/lstm.err" >&2
  echo "torch-free: --methods lstm exited $rc; expected 2 and one line naming the extra" >&2; exit 1
fi
echo "torch-free: --methods lstm exited 2: $(cat "$work/lstm.err")"
