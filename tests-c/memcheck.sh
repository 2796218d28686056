#!/usr/bin/env bash
# Memory check of the C boundary: builds the FMUs, extracts each one and runs
# tests-c/host.c on it under valgrind memcheck. Fails on any leak, invalid access or failed check. Run: make memcheck
set -euo pipefail
cd "$(dirname "$0")/.."
command -v valgrind >/dev/null || { echo "memcheck needs valgrind (apt-get install valgrind)"; exit 1; }
make -s fmus
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
gcc -std=c11 -Wall -Wextra -Werror -Iinclude -o "$work/host" tests-c/host.c -ldl -lm
# the driveline: 1800 rpm engine speed, discharge 3000 -> 5000 psi (in Pa),
# impeller_torque (value reference 3) between 1000 and 20000 N.m at the end
driveline_args=(188.5 2.0684e7 3.4474e7 3 1000 20000)
# the manifold: 0.1 m3/s on pump_flow[1], pump_flow[2] (not in use at pump_units 1) held at 0,
# discharge_pressure (value reference 32) at the default well's 7000 psi + k Q^2 = 7710 psi
manifold_args=(0.1 0 0 32 5.0e7 5.6e7)
for fmu in dist/SimplifiedDiesel.fmu dist/DieselEngine.fmu dist/GasEngine.fmu dist/FracDriveline.fmu dist/FracManifold.fmu; do
  name=$(basename "$fmu" .fmu)
  args=()
  [ "$name" = FracDriveline ] && args=("${driveline_args[@]}")
  [ "$name" = FracManifold ] && args=("${manifold_args[@]}")
  dir="$work/$name unpacked é"
  mkdir -p "$dir"
  (cd "$dir" && python3 -c "import zipfile,sys; zipfile.ZipFile(sys.argv[1]).extractall()" "$OLDPWD/$fmu")
  guid=$(grep -o 'guid="[^"]*"' "$dir/modelDescription.xml" | head -1 | cut -d'"' -f2)
  uri="file://$(python3 -c 'import sys,urllib.parse; print(urllib.parse.quote(sys.argv[1]))' "$dir/resources")"
  echo "memcheck: $name"
  valgrind -q --leak-check=full --show-leak-kinds=definite,indirect,possible --errors-for-leak-kinds=definite,indirect,possible \
    --error-exitcode=3 "$work/host" "$dir/binaries/linux64/$name.so" "$guid" "$uri" "${args[@]}" 2> "$work/$name.log" || {
      cat "$work/$name.log"; echo "memcheck failed for $name"; exit 1; }
  grep -q "all checks passed" "$work/$name.log" || { cat "$work/$name.log"; exit 1; }
  echo "memcheck: $name clean (no leak, no invalid access, all checks passed)"
done
