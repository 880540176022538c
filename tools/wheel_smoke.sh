#!/usr/bin/env bash
# Packaging smoke test (run by .ci/run after `make test`; also `make wheel-smoke`).
#
# 1. Builds the wheel and checks that it holds every config of configs/.
# 2. Installs it WITHOUT extras into a fresh venv outside the checkout, then, from a
#    folder that is not a checkout: `wtftc --help`, `wtftc config list`, `wtftc validate`
#    of shipped configs by name, a 10 s `wtftc simulate`, and controller rosco without the
#    rosco wheel (exit 2 naming `pip install --no-deps rosco==2.10.6`; issue 18).
# 3. `pip install .` (no extras, no wheel step) into a second fresh venv: `wtftc --help`.
#    That install runs in the background beside step 2 (the two are independent; on 2 cores
#    this saves about a minute of CI) and its log is shown if it fails.
# Needs the package registry (PyPI) for the dependencies. Fails loudly on the first problem.
set -euo pipefail
repo="$(cd "$(dirname "$0")/.." && pwd)"
PYTHON="${PYTHON:-python3}"
tmp="$(mktemp -d /tmp/wtftc-wheel-smoke.XXXXXX)"
trap 'rm -rf "$tmp"' EXIT
fail() { echo "WHEEL SMOKE FAILURE: $*" >&2; exit 1; }
step() { echo "== wheel smoke: $*"; }

step "build the wheel"
"$PYTHON" -m pip wheel "$repo" -w "$tmp/dist" --no-deps -q || fail "pip wheel failed"
whl="$(ls "$tmp"/dist/wtftc-*.whl)"
n_src=$(cd "$repo" && ls configs/*/*.yaml | wc -l)
n_whl=$("$PYTHON" -c "import sys, zipfile; print(sum(1 for n in zipfile.ZipFile(sys.argv[1]).namelist() if n.startswith('wtftc/configs/') and n.endswith('.yaml')))" "$whl")
echo "   $(basename "$whl"): $n_whl of $n_src configs"
[ "$n_whl" -eq "$n_src" ] && [ "$n_whl" -gt 0 ] || fail "the wheel holds $n_whl configs, configs/ has $n_src"

step "pip install . (no extras) into another fresh venv, in the background"
( "$PYTHON" -m venv "$tmp/venv2" && "$tmp/venv2/bin/python" -m pip install -q "$repo" ) > "$tmp/venv2.log" 2>&1 &
venv2_pid=$!

step "install the wheel without extras into a fresh venv"
"$PYTHON" -m venv "$tmp/venv"
"$tmp/venv/bin/python" -m pip install -q "$whl" || fail "pip install of the wheel failed"
mkdir -p "$tmp/work"
cd "$tmp/work"  # not a checkout: no configs/ here, no git repository
w="$tmp/venv/bin/wtftc"

step "wtftc --help"
"$w" --help > help.txt || fail "wtftc --help failed"
grep -q "simulate" help.txt || fail "wtftc --help does not list simulate"

step "wtftc config list"
"$w" config list | tee list.txt || fail "wtftc config list failed"
grep -q "^scenario: .*fault15" list.txt || fail "config list does not show the shipped scenarios"
grep -q "^study: .*table1" list.txt || fail "config list does not show the shipped studies"

step "wtftc validate (shipped configs, by name)"
"$w" validate fault15 nominal7 aftc reference table1 sloth2010 || fail "wtftc validate failed"
grep -q "site-packages" <("$w" validate fault15) || fail "validate did not resolve the shipped config"

step "wtftc simulate, 10 s"
"$w" simulate --scenario nominal7 --controller reference --duration 10 -j 1 \
  || fail "wtftc simulate failed"
csv=results/simulate/metrics.csv
[ -f "$csv" ] || fail "no $csv"
"$tmp/venv/bin/python" - "$csv" <<'EOF' || fail "the simulated case is not ok"
import sys, pandas as pd
df = pd.read_csv(sys.argv[1], comment="#")
assert len(df) == 1 and df.status.iloc[0] == "ok", df[["case_id", "status", "reason"]]
print(f"   {df.case_id.iloc[0]}: ok, ise_omega_g = {df.ise_omega_g.iloc[0]:.4g} rad^2/s")
EOF

step "controller rosco without the rosco wheel: exit 2 and the install command (issue 18)"
set +e
"$w" simulate --study nrel5mw_table1 --controller rosco --scenario nrel5mw_nominal7 --duration 1 -j 1 \
  --out rosco_missing > rosco.out 2> rosco.err
rc=$?
set -e
[ "$rc" -eq 2 ] || { cat rosco.err >&2; fail "rosco without its wheel: exit $rc, expected 2"; }
grep -q "pip install --no-deps rosco==2.10.6" rosco.err || { cat rosco.err >&2; fail "no install command in the message"; }
! grep -q "Traceback" rosco.err || fail "rosco without its wheel: a traceback"
echo "   $(head -1 rosco.err)"

step "pip install . (no extras) into another fresh venv: wait for it, then wtftc --help"
wait "$venv2_pid" || { cat "$tmp/venv2.log" >&2; fail "pip install . failed"; }
"$tmp/venv2/bin/wtftc" --help > /dev/null || fail "wtftc --help after pip install . failed"
echo "== wheel smoke: passed"
