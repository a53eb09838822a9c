#!/usr/bin/env bash
# The paper's study in one command: runs a tier of the Table 1 sweep (inputs/paper-table1.toml), fits the
# scaling laws, draws Figures 1-4 and writes docs/reproduction.md (figures in docs/figures/).
#
#   bash scripts/reproduce.sh [TIER] [--build DIR] [--update-reference-laws] [--note TEXT]
#
# TIER: smoke, ci (default), full or complete (docs/sweep.md; `sphshear sweep ... --dry-run` shows the plan
# and an estimated time). The sweep is resumable: run the same command again after an interruption and the
# finished runs are kept. --build DIR: a built tree (default build/openmp; built with scripts/build.sh if
# missing). --update-reference-laws also copies the fitted laws to inputs/reference-laws.toml (the defaults
# of `sphshear predict`, embedded at the next build). --note TEXT adds a paragraph to the report.
set -euo pipefail
say() { printf '[reproduce] %s\n' "$*" >&2; }
die() { printf '[reproduce] error: %s\n' "$*" >&2; exit 1; }

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
tier=ci
build="$root/build/openmp"
update_laws=0
note=""
while [ $# -gt 0 ]; do
  case "$1" in
    -h|--help) sed -n '2,13p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; exit 0 ;;
    --build) [ $# -ge 2 ] || die "--build needs a directory"; build="$2"; shift ;;
    --build=*) build="${1#--build=}" ;;
    --update-reference-laws) update_laws=1 ;;
    --note) [ $# -ge 2 ] || die "--note needs a text"; note="$2"; shift ;;
    -*) die "unknown option '$1'" ;;
    *) tier="$1" ;;
  esac
  shift
done
case "$build" in /*) ;; *) build="$root/$build" ;; esac
exe="$build/sphshear"
if [ ! -x "$exe" ]; then
  say "no $exe: building"
  bash "$root/scripts/build.sh"
  exe="$root/build/openmp/sphshear"
fi
py=/usr/bin/python3
[ -x "$py" ] || die "/usr/bin/python3 is needed (Debian's python3-h5py, python3-matplotlib, python3-numpy)"

input="$root/inputs/paper-table1.toml"
# The sweep's output directory, as the sweep resolves it (relative to the input file).
outdir=$("$py" - "$input" <<'PY'
import os, sys, tomllib
path = sys.argv[1]
with open(path, "rb") as f:
    d = tomllib.load(f)
out = d.get("sweep", {}).get("output_dir", "sweep")
print(os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(path)), out)))
PY
)
export OMP_PROC_BIND="${OMP_PROC_BIND:-false}"
say "tier $tier, sweep output in $outdir"
start=$(date +%s)
"$exe" sweep "$input" --tier "$tier" --progress lines
wall=$(( $(date +%s) - start ))
say "sweep took ${wall}s (runs kept from an earlier start are not counted again)"
"$exe" analyze "$outdir/sweep.h5" --out "$outdir/analysis"
mkdir -p "$root/docs/figures"
"$py" "$root/scripts/plot_figures.py" "$outdir/analysis.h5" --out "$root/docs/figures"
machine="$(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ *//')"
"$py" "$root/scripts/reproduction_report.py" --analysis "$outdir/analysis.h5" --sweep "$outdir/sweep.h5" \
  --figures figures --out "$root/docs/reproduction.md" --wall "$wall" \
  --command "bash scripts/reproduce.sh $tier" --machine "$machine" --note "$note"
if [ "$update_laws" = 1 ]; then
  {
    echo "# sphshear reference scaling laws, embedded into the binary at build time and used by \`sphshear predict\`"
    echo "# when no --fits file is given."
    echo "#"
    echo "# From the \`$tier\` tier of the paper's Table 1 sweep (inputs/paper-table1.toml), made with"
    echo "# \`bash scripts/reproduce.sh $tier --update-reference-laws\` on $(date -u +%Y-%m-%d): this is the sweep's"
    echo "# analysis.laws.toml. docs/reproduction.md shows the points, fits and figures; \`source\` below names the"
    echo "# analysis and the classes it covers."
    echo "#"
    cat "$outdir/analysis.laws.toml"
  } > "$root/inputs/reference-laws.toml.new"
  mv "$root/inputs/reference-laws.toml.new" "$root/inputs/reference-laws.toml"
  say "inputs/reference-laws.toml updated (rebuild to embed it)"
fi
say "done: docs/reproduction.md, docs/figures/fig1..4.png, $outdir/analysis.{h5,csv,md}"
